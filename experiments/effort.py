"""Effort: Consumed Endurance per tap on a 10 mm button (peak rate and total, policy-driven
muscles; l2m_jax/effort.py) per style, as box plots; the paper reports peak accurate < normal <
fast and total accurate > normal > fast.

    python -m experiments.effort [--styles accurate normal fast] [--runs 200]
"""

import numpy as np

from experiments import _common as C
from l2m_jax import effort as E
from l2m_jax.analysis import stats

START_MM, TARGET_MM = C.START_MM, C.TARGET_MM


def main(argv=None) -> int:
    p = C.parser("effort", __doc__.split("\n\n")[0])
    args = p.parse_args(argv)
    runners, missing = C.runners(args)
    out, data = {}, {}
    for style, runner in runners.items():
        rng = np.random.default_rng([args.seed, C.STYLES.index(style)])
        peaks, totals = [], []
        for _ in range(args.runs):
            res = C.tap_from(runner, rng, START_MM, TARGET_MM, 10.0)
            if res is None:
                continue
            tr = res["traj"]
            ce = E.consumed_endurance(tr.force, runner.index.fmax, runner.config.ctrl_dt,
                                      select=runner.index.free_actuators)
            peaks.append(ce["peak"])
            totals.append(ce["total"])
        data[style] = (peaks, totals)
        out[style] = {"n": len(peaks), "peak_pct_per_s": stats.summarise(peaks) if peaks else None,
                      "total_pct": stats.summarise(totals) if totals else None}
    order = [s for s in ("accurate", "normal", "fast") if s in out and out[s]["n"]]
    orderings = {}
    if len(order) >= 2:
        pk = [out[s]["peak_pct_per_s"]["median"] for s in order]
        tt = [out[s]["total_pct"]["median"] for s in order]
        orderings = {"styles": order, "peak_increasing": bool(np.all(np.diff(pk) > 0)),
                     "total_decreasing": bool(np.all(np.diff(tt) < 0))}
    plt = C.plt()
    fig, axes = plt.subplots(1, 2, figsize=(7, 3.2))
    names = list(data)
    if names:
        axes[0].boxplot([data[s][0] for s in names], tick_labels=names)
        axes[1].boxplot([data[s][1] for s in names], tick_labels=names)
    # log scale: a few taps with long corrections reach 100x the median
    axes[0].set_ylabel("peak CE rate (%/s, log scale)")
    axes[1].set_ylabel("total CE (%, log scale)")
    if names:
        for ax in axes:
            ax.set_yscale("log")
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "effort.png", dpi=120)
    path = C.write(args.out, "effort", {"styles": out, "orderings": orderings,
                                        "missing_styles": missing, "runs": args.runs,
                                        "muscles": "policy-driven (masked hand muscles excluded)",
                                        **C.provenance(runners)})
    print(f"wrote {path} and effort.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
