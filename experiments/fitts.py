"""Fitts' law: tap a start button, then a target button of 4-14 mm (2 mm steps) at a fixed
distance; movement time (lift-off to contact) against the Shannon index of difficulty, a linear
fit per style (R^2, intercept, slope, throughput) and the MT-vs-ID plot.

    python -m experiments.fitts [--styles accurate normal fast] [--runs 200] [--distances 50]
"""

import numpy as np

from experiments import _common as C
from l2m_jax.analysis import fitts, stats

START_MM = C.START_MM


def main(argv=None) -> int:
    p = C.parser("fitts", __doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=float, nargs="+", default=[4, 6, 8, 10, 12, 14],
                   help="button diameters (mm)")
    p.add_argument("--distances", type=float, nargs="+", default=[50.0],
                   help="start-target distances (mm), toward the bottom of the screen")
    args = p.parse_args(argv)
    runners, missing = C.runners(args)
    rows, fits = [], {}
    for style, runner in runners.items():
        rng = np.random.default_rng([args.seed, C.STYLES.index(style)])
        for d in args.distances:
            target = (START_MM[0], START_MM[1] - d)
            for w in args.sizes:
                for r in range(args.runs):
                    res = C.tap_from(runner, rng, START_MM, target, w)
                    if res is None:
                        rows.append({"style": style, "distance_mm": d, "width_mm": w, "run": r,
                                     "start_failed": True})
                        continue
                    rows.append({"style": style, "distance_mm": d, "width_mm": w, "run": r,
                                 "start_failed": False, "movement_time_s": res["movement_time_s"],
                                 "hit": res["hit"], "success": res["success"]})
            print(f"{style}: done distance {d} mm", flush=True)
        ok = [x for x in rows if x["style"] == style and not x["start_failed"]
              and np.isfinite(x["movement_time_s"])]
        if len({x["width_mm"] for x in ok}) >= 2:
            f = fitts.fit([x["movement_time_s"] for x in ok], [x["distance_mm"] for x in ok],
                          [x["width_mm"] for x in ok])
            fits[style] = {"a_s": f.a, "b_s_per_bit": f.b, "r2": f.r2,
                           "throughput_bits_per_s": f.throughput_mean,
                           "inverse_slope": f.inverse_slope,
                           "conditions": [{"distance_mm": float(dd), "width_mm": float(ww),
                                           "id_bits": float(i), "mt_mean_s": float(m),
                                           "mt_sd_s": float(s), "n": int(n)}
                                          for dd, ww, i, m, s, n in zip(f.distance, f.width, f.id,
                                                                         f.mt_mean, f.mt_sd, f.count)]}
    per = {}
    for style in runners:
        for w in args.sizes:
            sub = [x for x in rows if x["style"] == style and x["width_mm"] == w
                   and not x["start_failed"]]
            k = sum(1 for x in sub if not x["hit"])
            ci = stats.binomial_ci(k, len(sub)) if sub else None
            per.setdefault(style, []).append({"width_mm": w, "n": len(sub),
                                              "error_rate": k / len(sub) if sub else None,
                                              "error_ci95": [ci.lo, ci.hi] if ci else None,
                                              "start_failures": sum(1 for x in rows if x["style"] == style
                                                                    and x["width_mm"] == w and x["start_failed"])})
    plt = C.plt()
    fig, ax = plt.subplots(figsize=(5, 4))
    for style, f in fits.items():
        ids = [c["id_bits"] for c in f["conditions"]]
        mts = [c["mt_mean_s"] for c in f["conditions"]]
        (dots,) = ax.plot(ids, mts, "o", label=f"{style}: MT = {f['a_s']:.3f} + "
                          f"{f['b_s_per_bit']:.3f} ID, R2 {f['r2']:.2f}")
        xs = np.linspace(min(ids), max(ids), 10)
        ax.plot(xs, f["a_s"] + f["b_s_per_bit"] * xs, "-", lw=1, color=dots.get_color())
    ax.set_xlabel("ID = log2(D/W + 1) (bits)")
    ax.set_ylabel("movement time (s)")
    if fits:
        ax.legend(fontsize=7)
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "fitts.png", dpi=120)
    path = C.write(args.out, "fitts", {"fits": fits, "errors": per, "missing_styles": missing,
                                       "runs": args.runs, "start_mm": START_MM,
                                       "distances_mm": args.distances, "sizes_mm": args.sizes,
                                       **C.provenance(runners)})
    for style in runners:
        f = fits.get(style)
        if f is None:
            print(f"{style}: no fit (fewer than two widths with a finished movement)")
        else:
            print(f"{style}: a {f['a_s']:.3f} s, b {f['b_s_per_bit']:.3f} s/bit, R2 {f['r2']:.3f}, "
                  f"TP {f['throughput_bits_per_s']:.2f} bits/s")
            if len(args.distances) == 1:                  # one condition per width
                mt = ", ".join(f"{c['width_mm']:g} mm {c['mt_mean_s']:.3f}" for c in f["conditions"])
                print(f"  mean MT by width (s): {mt}")
        err = ", ".join(f"{r['width_mm']:g} mm " + ("--" if r["error_rate"] is None
                                                     else f"{100 * r['error_rate']:.1f}")
                        for r in per[style])
        print(f"  first touch-down off the button by width (%): {err}")
    print(f"wrote {path} and fitts.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
