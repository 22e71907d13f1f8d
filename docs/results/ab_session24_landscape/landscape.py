"""Is the posture a tap policy gets stuck in at the bottom of the screen a local minimum of the
kinematics, or only of the training (docs/results.md item 10, session 24)? For each target
(10 mm, from rest, motor noise off) take the policy's posture at its closest approach, then:

- ``descent``: bounded least-squares inverse kinematics (experiments.reach) started from that
  posture within the model's ranges (margin 0): where a local descent of the fingertip's
  distance goes from there, and how far from the target it stops;
- ``line``: the fingertip's distance to the target along the straight line in joint space from
  the policy's posture to the nearest in-range posture (joints >= 5 deg inside their ranges,
  as in ab_session21_posture/posture.py), the couplings' driven joints set from their drivers:
  whether the way there first goes away from the target (``rise_mm``);
- ``from_rest``: the same descent started from the rest pose, to each point of the screen map's
  4 x 8 grid (10 mm buttons): whether the rest pose lies in the basin of a posture on the target.

Run: python docs/results/ab_session24_landscape/landscape.py [CHECKPOINTS] [OUT.json]"""
import json
import os
import sys
from pathlib import Path

import mujoco
import numpy as np

from experiments import reach
from experiments.screen_map import button_grid
from l2m_jax import plan, policy
from l2m_jax.runner import Runner, Task

TARGETS = [(0, 0), (12, -51), (20, -56), (-6, -66), (27.3, -68)]
MARGIN_DEG = 5.0
LINE_POINTS = 41
ckpts = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parents[3] / "checkpoints"
dest = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(__file__).parent / "landscape.json"
pol = policy.load(ckpts / "tap_normal.npz")
r = Runner({"tap": pol})
kin0 = reach.Kinematics(r, 0.0)
kin5 = reach.Kinematics(r, MARGIN_DEG)
m = kin0.m
names = kin0.free_names
def tip_mm(q, goal):
    return float(np.linalg.norm(kin0._residual(kin0.couple(q), goal)[:3]))


def deg(q):
    return dict(zip(names, np.degrees(q[kin0.free]).round(1).tolist()))


rows = []
for tgt in TARGETS:
    traj, _, out = r.run(Task("tap", tgt, 10.0), noise_on=False)
    miss = np.linalg.norm(traj.tip_phone[:, :2] * 1000.0 - np.asarray(tgt), axis=1)
    k = int(np.argmin(miss))
    q = traj.qpos[k][kin0.qadr]
    goal = kin0._goal(tgt)
    start = np.clip(q, kin0.lo, kin0.hi)
    down = kin0._ik(goal, start)
    inr = kin5._ik(goal, np.clip(q, kin5.lo, kin5.hi))
    ts = np.linspace(0.0, 1.0, LINE_POINTS)
    line = [tip_mm(start + t * (inr.x - start), goal) for t in ts]
    at_bound = [n for n, g in zip(names, np.degrees(np.minimum(start - kin0.range_lo,
                                                               kin0.range_hi - start))[kin0.free])
                if g < 0.5]
    row = {"target_mm": list(tgt), "reason": out.reason, "closest_mm": round(float(miss[k]), 2),
           "policy_deg": deg(q), "at_bound": at_bound,
           "start_tip_mm": round(line[0], 2),
           "descent_tip_mm": round(float(np.linalg.norm(down.fun[:3])), 2),
           "descent_deg": deg(down.x), "descent_margin": kin0.margin(down.x),
           "in_range_tip_mm": round(float(np.linalg.norm(inr.fun[:3])), 2),
           "in_range_deg": deg(inr.x),
           "line_tip_mm": [round(v, 2) for v in line],
           "rise_mm": round(max(line) - line[0], 2)}
    rows.append(row)
    moved = ", ".join(f"{n} {row['policy_deg'][n]:.0f}->{row['descent_deg'][n]:.0f}"
                      for n in names if abs(row['policy_deg'][n] - row['descent_deg'][n]) > 5)
    print(f"{tgt}: {out.reason:8s} closest {miss[k]:5.1f} mm (tip to goal {line[0]:5.1f}); "
          f"at bound {at_bound}; descent -> {row['descent_tip_mm']:.1f} mm ({moved}); "
          f"line to in-range: max rise {row['rise_mm']:.1f} mm", flush=True)
xs, ys = button_grid(plan.Phone(), 4, 8, 10.0)
q_rest = np.clip(kin0.q_rest[kin0.qadr], kin0.lo, kin0.hi)
from_rest = []
for y in ys:
    for x in xs:
        res = kin0._ik(kin0._goal((x, y)), q_rest)
        from_rest.append({"target_mm": [round(float(x), 2), round(float(y), 2)],
                          "tip_mm": round(float(np.linalg.norm(res.fun[:3])), 2),
                          "deg": deg(res.x)})
worst = max(from_rest, key=lambda c: c["tip_mm"])
print(f"descent from rest to the 4 x 8 grid: largest tip error {worst['tip_mm']:.2f} mm "
      f"at {worst['target_mm']}", flush=True)
src = os.path.relpath(ckpts / "tap_normal.npz", Path(__file__).parents[3])
doc = {"what": f"{src}: from the closest-approach posture to each target (from rest, noise "
               "off, CPU runner at the policy's solver) a bounded local descent of the "
               "fingertip's distance, and the distance along the straight joint-space line to "
               f"the nearest posture >= {MARGIN_DEG} deg inside the ranges",
       "ranges_deg": {n: [round(float(np.degrees(lo)), 1), round(float(np.degrees(hi)), 1)]
                      for n, lo, hi, f in zip(kin0.names, kin0.range_lo, kin0.range_hi,
                                              kin0.free) if f},
       "rest_deg": deg(q_rest), "rows": rows, "from_rest": from_rest}
dest.write_text(json.dumps(doc, indent=1))
print(f"wrote {dest}")
