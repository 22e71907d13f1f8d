"""Joint ranges of the shipped tap_normal at the bottom of the screen, at the training solver
setting and at MuJoCo's converged default (docs/results.md item 10). Writes limits.json beside
this file. Run: python docs/results/ab_session19_solver/limits.py
Another policy: ... limits.py CHECKPOINTS OUT.json (CHECKPOINTS/tap_normal.npz; session 20's
CPU fine-tune gave ../ab_session20_conv_cpu/limits.json)."""
import json
import sys
from pathlib import Path

from l2m_jax import measures, policy
from l2m_jax.runner import MUJOCO_SOLVER, Runner, Task

TARGETS = [(20, -56), (24, -60), (5, -64), (-6, -66), (12, -51), (0, 0), (10, 30)]
ckpts = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parents[3] / "checkpoints"
dest = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(__file__).parent / "limits.json"
pol = policy.load(ckpts / "tap_normal.npz")
trained = f"trained {pol.env_config['scene']['iterations']}/{pol.env_config['scene']['ls_iterations']}"
rows = []
for tag, solver in ((trained, None), ("mujoco 100/50", MUJOCO_SOLVER)):
    r = Runner({"tap": pol}, solver=solver)
    for tgt in TARGETS:
        traj, _, out = r.run(Task("tap", tgt, 10.0), noise_on=False)
        deg, joint = measures.range_excess(traj.qpos, r.joint_ranges)
        rows.append({"solver": tag, "target_mm": tgt, "reason": out.reason, "steps": int(out.steps),
                     "errors": int(out.errors), "range_excess_deg": round(deg, 2),
                     "range_excess_joint": joint})
        print(f"{tag:14s} target {tgt}: {out.reason:8s} {out.steps:3d} steps, {out.errors} wrong "
              f"touches, range excess {deg:5.1f} deg ({joint or '-'})", flush=True)
steps = pol.meta.get("record", {}).get("env_steps")
doc = {"what": f"{ckpts / 'tap_normal.npz'} ({steps} steps), 10 mm targets from rest, motor noise "
               "off, CPU runner; the largest excess of a joint past its range over the movement "
               "(deg)",
       "rows": rows}
dest.write_text(json.dumps(doc, indent=1))
