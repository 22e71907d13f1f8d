"""Where the shipped tap_normal puts the arm, and where an in-range posture for the same point
is (docs/results.md item 10, session 21). For each target (10 mm, from rest, motor noise off)
the policy's posture at its closest approach to the target, and the nearest posture that puts
the fingertip on the target with the seven joints the shoulder's couplings do not drive at
least 5 deg inside their ranges (experiments.reach's inverse kinematics, started from the
policy's posture). Writes posture.json beside this file.
Run: python docs/results/ab_session21_posture/posture.py [CHECKPOINTS] [OUT.json]"""
import json
import os
import sys
from pathlib import Path

import numpy as np

from experiments import reach
from l2m_jax import policy
from l2m_jax.runner import MUJOCO_SOLVER, Runner, Task

TARGETS = [(0, 40), (0, 0), (-27.3, -40), (12, -51), (20, -56), (-6, -66), (27.3, -68)]
MARGIN_DEG = 5.0
ckpts = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parents[3] / "checkpoints"
dest = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(__file__).parent / "posture.json"
pol = policy.load(ckpts / "tap_normal.npz")
rows = []
for tag, solver in (("trained", None), ("mujoco 100/50", MUJOCO_SOLVER)):
    r = Runner({"tap": pol}, solver=solver)
    kin = reach.Kinematics(r, MARGIN_DEG)
    names = kin.free_names
    for tgt in TARGETS:
        traj, _, out = r.run(Task("tap", tgt, 10.0), noise_on=False)
        miss = np.linalg.norm(traj.tip_phone[:, :2] * 1000.0 - np.asarray(tgt), axis=1)
        k = int(np.argmin(miss))
        q = traj.qpos[k][kin.qadr]
        ik = kin._ik(kin._goal(tgt), np.clip(q, kin.lo, kin.hi))
        gap, joint = kin.margin(q)
        row = {"solver": tag, "target_mm": list(tgt), "reason": out.reason,
               "closest_mm": round(float(miss[k]), 2), "closest_step": k,
               "policy_margin_deg": round(gap, 1), "policy_margin_joint": joint,
               "in_range_tip_error_mm": round(float(np.linalg.norm(ik.fun[:3])), 3),
               "policy_deg": dict(zip(names, np.degrees(q[kin.free]).round(1).tolist())),
               "in_range_deg": dict(zip(names, np.degrees(ik.x[kin.free]).round(1).tolist()))}
        rows.append(row)
        moves = ", ".join(f"{n} {row['policy_deg'][n]:.0f} -> {row['in_range_deg'][n]:.0f}"
                          for n in names if abs(row['policy_deg'][n] - row['in_range_deg'][n]) > 8)
        print(f"{tag:13s} {tgt}: {out.reason:8s} closest {miss[k]:5.1f} mm, nearest bound "
              f"{gap:5.1f} deg ({joint}); in range: {moves or 'the same posture'}", flush=True)
rest_q = kin.q_rest[kin.qadr]
src = os.path.relpath(ckpts / "tap_normal.npz", Path(__file__).parents[3])
doc = {"what": f"{src}: the arm's chosen joints (deg) at the closest "
               "approach to each 10 mm target (from rest, motor noise off, CPU runner) and the "
               f"nearest posture on the target with them >= {MARGIN_DEG} deg inside their ranges",
       "rest_deg": dict(zip(names, np.degrees(rest_q[kin.free]).round(1).tolist())),
       "ranges_deg": {n: [round(float(np.degrees(lo)), 1), round(float(np.degrees(hi)), 1)]
                      for n, lo, hi, f in zip(kin.names, kin.range_lo, kin.range_hi, kin.free) if f},
       "rows": rows}
dest.write_text(json.dumps(doc, indent=1))
print(f"wrote {dest}")
