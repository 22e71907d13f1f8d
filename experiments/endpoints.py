"""Endpoint accuracy: contact heat maps on the screen per operator (10 mm button), and error
rates on 4 mm and 10 mm buttons per style with binomial 95 % confidence intervals.

    python -m experiments.endpoints [--styles accurate normal fast] [--runs 200]
"""

import numpy as np

from experiments import _common as C
from l2m_jax.analysis import stats

START_MM, TARGET_MM = C.START_MM, C.TARGET_MM


def main(argv=None) -> int:
    p = C.parser("endpoints", __doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=float, nargs="+", default=[4.0, 10.0])
    args = p.parse_args(argv)
    runners, missing = C.runners(args)
    out, points = {}, {}
    for style, runner in runners.items():
        rng = np.random.default_rng([args.seed, C.STYLES.index(style)])
        out[style] = []
        for w in args.sizes:
            hits, pts, failed = [], [], 0
            for _ in range(args.runs):
                res = C.tap_from(runner, rng, START_MM, TARGET_MM, w)
                if res is None:
                    failed += 1
                    continue
                hits.append(res["hit"])
                if np.isfinite(res["contact_mm"][0]):
                    pts.append(res["contact_mm"])
            k = int(np.sum(~np.asarray(hits, bool)))
            ci = stats.binomial_ci(k, len(hits)) if hits else None
            out[style].append({"width_mm": w, "n": len(hits), "errors": k,
                               "error_rate": k / len(hits) if hits else None,
                               "error_ci95": [ci.lo, ci.hi] if ci else None,
                               "start_failures": failed,
                               "endpoint_sd_mm": np.std(np.asarray(pts), axis=0).tolist() if len(pts) > 1 else None})
            points[(style, w)] = np.asarray(pts).reshape(-1, 2)
    plt = C.plt()
    styles = list(runners)
    fig, axes = plt.subplots(1, max(len(styles), 1), figsize=(3.2 * max(len(styles), 1), 3.4),
                             squeeze=False)
    for ax, style in zip(axes[0], styles):
        pts = points.get((style, 10.0), np.zeros((0, 2)))
        if len(pts):
            ax.hist2d(pts[:, 0], pts[:, 1], bins=24, range=[[-15, 15], [-30, 0]], cmap="magma_r",
                      cmin=1)
        ax.add_patch(plt.Circle(TARGET_MM, 5.0, fill=False, ec="tab:red"))
        ax.set_aspect("equal")
        ax.set_title(f"{style}, 10 mm button", fontsize=9)
        ax.set_xlabel("x (mm)")
    axes[0][0].set_ylabel("y (mm)")
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "endpoints.png", dpi=120)
    path = C.write(args.out, "endpoints", {"error_rates": out, "missing_styles": missing,
                                           "runs": args.runs, "start_mm": START_MM,
                                           "target_mm": TARGET_MM, **C.provenance(runners)})
    for style, rows in out.items():
        for r in rows:
            print(f"{style}: {r['width_mm']:g} mm error rate {r['error_rate']}")
    print(f"wrote {path} and endpoints.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
