"""Joint ranges of the shipped tap_normal at the bottom of the screen, at the training solver
setting and at MuJoCo's converged default (docs/results.md item 10). Writes limits.json beside
this file. Run: python docs/results/ab_session19_solver/limits.py"""
import json
from pathlib import Path

from l2m_jax import measures, policy
from l2m_jax.runner import MUJOCO_SOLVER, Runner, Task

TARGETS = [(20, -56), (24, -60), (5, -64), (-6, -66), (12, -51), (0, 0), (10, 30)]
pol = policy.load(Path(__file__).parents[3] / "checkpoints" / "tap_normal.npz")
rows = []
for tag, solver in (("trained 4/8", None), ("mujoco 100/50", MUJOCO_SOLVER)):
    r = Runner({"tap": pol}, solver=solver)
    for tgt in TARGETS:
        traj, _, out = r.run(Task("tap", tgt, 10.0), noise_on=False)
        deg, joint = measures.range_excess(traj.qpos, r.joint_ranges)
        rows.append({"solver": tag, "target_mm": tgt, "reason": out.reason, "steps": int(out.steps),
                     "errors": int(out.errors), "range_excess_deg": round(deg, 2),
                     "range_excess_joint": joint})
        print(f"{tag:14s} target {tgt}: {out.reason:8s} {out.steps:3d} steps, {out.errors} wrong "
              f"touches, range excess {deg:5.1f} deg ({joint or '-'})", flush=True)
doc = {"what": "shipped tap_normal, 10 mm targets from rest, motor noise off, CPU runner; the "
               "largest excess of a joint past its range over the movement (deg)",
       "rows": rows}
(Path(__file__).parent / "limits.json").write_text(json.dumps(doc, indent=1))
