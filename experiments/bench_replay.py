"""Speed of the CPU replay (the runner that synthesis and every study use), one process.

    python -m experiments.bench_replay [--moves 20] [--steps 100] [--repeats 3]

Chains ``--moves`` taps of the shipped ``tap_normal`` across the screen (seeded noise, each
run to ``--steps`` control steps, no early stop), ``--repeats`` times after one warm-up pass,
and reports milliseconds per control step (policy, noise, muscles, ``ctrl_dt / sim_dt``
MuJoCo steps, touch sensor, records) and the share spent in ``mujoco.mj_step``. Writes JSON
(``--out``, default docs/benchmarks/bench_replay_cpu.json).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import mujoco
import numpy as np

from experiments._common import record
from l2m_jax import policy as policy_lib
from l2m_jax.runner import Runner, Task
from l2m_jax.synthesis import PACKAGE_CHECKPOINTS

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--moves", type=int, default=20)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--checkpoint", type=Path, default=PACKAGE_CHECKPOINTS / "tap_normal.npz")
    ap.add_argument("--out", type=Path,
                    default=ROOT / "docs" / "benchmarks" / "bench_replay_cpu.json")
    args = ap.parse_args(argv)
    runner = Runner({"tap": policy_lib.load(args.checkpoint)})
    targets = [(10.0 * (i % 3 - 1), -40.0 + 10.0 * (i % 5)) for i in range(args.moves)]

    stepping = [0.0]
    step = mujoco.mj_step

    def timed_step(m, d):
        t = time.perf_counter()
        step(m, d)
        stepping[0] += time.perf_counter() - t

    def one_pass() -> tuple[float, int]:
        state, n = runner.rest_state(), 0
        t = time.perf_counter()
        for i, target in enumerate(targets):
            traj, state, _ = runner.run(Task("tap", target, 10.0), state,
                                        rng=np.random.default_rng(i), max_steps=args.steps,
                                        stop_on_success=False)
            n += len(traj.t)
        return time.perf_counter() - t, n

    one_pass()                                   # warm-up
    passes = []
    mujoco.mj_step = timed_step                  # the runner calls mujoco.mj_step
    try:
        for _ in range(args.repeats):
            stepping[0] = 0.0
            wall, n = one_pass()
            passes.append({"seconds": wall, "control_steps": n,
                           "ms_per_control_step": 1e3 * wall / n,
                           "mj_step_share": stepping[0] / wall})
    finally:
        mujoco.mj_step = step
    best = min(passes, key=lambda p: p["ms_per_control_step"])
    doc = {**record(), "checkpoint": str(args.checkpoint),
           "substeps": runner.n_substeps, "moves": args.moves, "steps": args.steps,
           "passes": passes, "best_ms_per_control_step": best["ms_per_control_step"]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1))
    for p in passes:
        print(f"{p['control_steps']} control steps in {p['seconds']:.2f} s: "
              f"{p['ms_per_control_step']:.3f} ms a step, "
              f"{100 * p['mj_step_share']:.0f} % in mj_step")
    print(f"best {best['ms_per_control_step']:.3f} ms a control step "
          f"({1e3 / best['ms_per_control_step']:.0f} steps/s, "
          f"{runner.n_substeps} MuJoCo steps each); {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
