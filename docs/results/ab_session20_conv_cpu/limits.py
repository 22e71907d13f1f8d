"""Joint ranges of the session-20 CPU fine-tune of tap_normal at the 8 / 16 solver (its policy
copied to CHECKPOINTS/tap_normal.npz), at its own setting and at MuJoCo's default, on the targets
of docs/results/ab_session19_solver/limits.py. Writes limits.json beside this file.
Run: python docs/results/ab_session20_conv_cpu/limits.py CHECKPOINTS"""
import json
import sys
from pathlib import Path

from l2m_jax import measures, policy
from l2m_jax.runner import MUJOCO_SOLVER, Runner, Task

TARGETS = [(20, -56), (24, -60), (5, -64), (-6, -66), (12, -51), (0, 0), (10, 30)]
pol = policy.load(Path(sys.argv[1]) / "tap_normal.npz")
rows = []
for tag, solver in (("trained 8/16", None), ("mujoco 100/50", MUJOCO_SOLVER)):
    r = Runner({"tap": pol}, solver=solver)
    for tgt in TARGETS:
        traj, _, out = r.run(Task("tap", tgt, 10.0), noise_on=False)
        deg, joint = measures.range_excess(traj.qpos, r.joint_ranges)
        rows.append({"solver": tag, "target_mm": tgt, "reason": out.reason, "steps": int(out.steps),
                     "errors": int(out.errors), "range_excess_deg": round(deg, 2),
                     "range_excess_joint": joint})
        print(f"{tag:14s} target {tgt}: {out.reason:8s} {out.steps:3d} steps, {out.errors} wrong "
              f"touches, range excess {deg:5.1f} deg ({joint or '-'})", flush=True)
doc = {"what": "session-20 CPU fine-tune of tap_normal at 8 / 16 (269.0 M steps), 10 mm targets "
               "from rest, motor noise off, CPU runner; the largest excess of a joint past its "
               "range over the movement (deg)", "rows": rows}
(Path(__file__).parent / "limits.json").write_text(json.dumps(doc, indent=1))
