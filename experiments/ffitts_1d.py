"""The 1-D two-bar task of Bi, Li & Zhai (CHI '13, FFitts law): tap a start bar, then a target
bar of width W at distance A (A in {20, 30} mm x W in {2.4, 4.8, 7.2} mm), fast style; mean
movement time with 95 % CI and SD per condition; optionally against human means.

    python -m experiments.ffitts_1d [--runs 200] [--human means.csv]

``--human``: a CSV with columns ``A_mm,W_mm,mt_s`` (human mean movement times); they are then
plotted beside ours and the differences reported.
"""

import csv

import numpy as np

from experiments import _common as C
from l2m_jax.analysis import stats

BAR_HEIGHT_MM = 60.0
Y_MM = 0.0


def main(argv=None) -> int:
    p = C.parser("ffitts_1d", __doc__.split("\n\n")[0], styles=("fast",))
    p.add_argument("--amplitudes", type=float, nargs="+", default=[20.0, 30.0])
    p.add_argument("--widths", type=float, nargs="+", default=[2.4, 4.8, 7.2])
    p.add_argument("--human", default=None, help="CSV of human means: A_mm,W_mm,mt_s")
    args = p.parse_args(argv)
    human = {}
    if args.human:
        with open(args.human) as f:
            for i, row in enumerate(csv.DictReader(f), start=2):
                try:
                    human[(float(row["A_mm"]), float(row["W_mm"]))] = float(row["mt_s"])
                except (KeyError, ValueError) as e:
                    raise SystemExit(f"{args.human}, line {i}: expected numeric A_mm,W_mm,mt_s ({e})")
    runners, missing = C.runners(args)
    results = {}
    for style, runner in runners.items():
        rng = np.random.default_rng([args.seed, C.STYLES.index(style)])
        conds = []
        for a in args.amplitudes:
            for w in args.widths:
                start = (-a / 2, Y_MM)
                target = (a / 2, Y_MM)
                box = (a / 2 - w / 2, Y_MM - BAR_HEIGHT_MM / 2, a / 2 + w / 2, Y_MM + BAR_HEIGHT_MM / 2)
                mts, hits, failed = [], [], 0
                for _ in range(args.runs):
                    res = C.tap_from(runner, rng, start, target, w, start_width_mm=max(w, 7.2),
                                     box_mm=box)
                    if res is None:
                        failed += 1
                        continue
                    if np.isfinite(res["movement_time_s"]):
                        mts.append(res["movement_time_s"])
                    hits.append(res["hit"])
                m = stats.mean_ci(mts) if len(mts) >= 2 else None
                c = {"A_mm": a, "W_mm": w, "n": len(mts), "start_failures": failed,
                     "mt_mean_s": m.mean if m else None, "mt_ci95_s": [m.lo, m.hi] if m else None,
                     "mt_sd_s": m.sd if m else None,
                     "error_rate": 1 - float(np.mean(hits)) if hits else None}
                if (a, w) in human:
                    c["human_mt_s"] = human[(a, w)]
                    c["difference_s"] = (c["mt_mean_s"] - human[(a, w)]) if m else None
                conds.append(c)
        results[style] = conds
    plt = C.plt()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for style, conds in results.items():
        xs = np.arange(len(conds))
        y = [c["mt_mean_s"] if c["mt_mean_s"] is not None else np.nan for c in conds]
        err = [[(c["mt_mean_s"] - c["mt_ci95_s"][0]) if c["mt_ci95_s"] else 0 for c in conds],
               [(c["mt_ci95_s"][1] - c["mt_mean_s"]) if c["mt_ci95_s"] else 0 for c in conds]]
        ax.errorbar(xs, y, yerr=err, fmt="o", capsize=3, label=f"simulation ({style})")
        if human:
            ax.plot(xs, [c.get("human_mt_s", np.nan) for c in conds], "kx", label="human means")
        ax.set_xticks(xs, [f"{c['A_mm']:g}x{c['W_mm']:g}" for c in conds])
    ax.set_xlabel("A x W (mm)")
    ax.set_ylabel("movement time (s)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "ffitts_1d.png", dpi=120)
    path = C.write(args.out, "ffitts_1d", {"conditions": results, "missing_styles": missing,
                                           "runs": args.runs, "bar_height_mm": BAR_HEIGHT_MM,
                                           **C.provenance(runners)})
    print(f"wrote {path} and ffitts_1d.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
