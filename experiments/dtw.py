"""Trajectory similarity by normalised DTW (dtw-python): within participants, between
participants and simulation-participant, from motion-capture fingertip trajectories in the CSV
layout of docs/analysis.md (participant,trial,condition,t,x,y,z); without mocap, the
simulation-simulation variability of repeated taps.

    python -m experiments.dtw [--mocap trials.csv] [--styles accurate fast] [--runs 50]
"""

import numpy as np

from experiments import _common as C
from l2m_jax import touch
from l2m_jax.analysis import dtw as D

START_MM, TARGET_MM = C.START_MM, C.TARGET_MM


def main(argv=None) -> int:
    p = C.parser("dtw", __doc__.split("\n\n")[0], styles=("accurate", "fast"), runs=50)
    p.add_argument("--mocap", default=None, help="motion-capture CSV (docs/analysis.md)")
    p.add_argument("--rate", type=float, default=100.0, help="common sampling rate (Hz)")
    args = p.parse_args(argv)
    runners, missing = C.runners(args)
    sim = {}
    for style, runner in runners.items():
        rng = np.random.default_rng([args.seed, C.STYLES.index(style)])
        trajs = []
        for _ in range(args.runs):
            res = C.tap_from(runner, rng, START_MM, TARGET_MM, 10.0)
            if res is None or res["liftoff_step"] is None or res["contact_step"] is None:
                continue
            seg = touch.to_phone(res["traj"].tip[res["liftoff_step"]:res["contact_step"] + 1],
                                 runner.screen)
            if len(seg) >= 3:
                trajs.append(seg)
        sim[style] = trajs
    result = {}
    if args.mocap:
        human = D.read_mocap_csv(args.mocap, rate=args.rate)
        for style, trajs in sim.items():
            df = D.pairwise_groups(human, sim=trajs)
            result[style] = {k: float(g["distance"].median()) for k, g in df.groupby("kind")}
    else:
        for style, trajs in sim.items():
            df = D.pairwise_groups({f"sim_{style}": trajs}, between=False)
            result[style] = {"sim_within_median_m": float(df["distance"].median()) if len(df) else None,
                             "n": len(trajs)}
    path = C.write(args.out, "dtw", {"median_distances": result, "mocap": args.mocap,
                                     "units": "m (normalised DTW, dtw-python symmetric2)",
                                     "missing_styles": missing, "runs": args.runs,
                                     **C.provenance(runners)})
    print(result)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
