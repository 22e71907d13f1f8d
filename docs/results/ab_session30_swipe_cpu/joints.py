"""Which joints go past their range in swipes of a policy (CPU replay at its trained solver).

    python docs/results/ab_session30_swipe_cpu/joints.py SWIPE_POLICY.npz
"""
import collections
import sys

import numpy as np

from l2m_jax import measures
from l2m_jax import policy as policy_lib
from l2m_jax.runner import Runner, Task

SWIPES = [((-20, 40), (-20, -40)), ((20, -40), (20, 40)), ((-30, 0), (30, 0)),
          ((30, -20), (-30, -20)), ((0, 60), (0, -20)), ((-25, -60), (25, -60))]
REPEATS = 3

r = Runner({"swipe": policy_lib.load(sys.argv[1])})
adr, lo, hi, names = r.joint_ranges
watched = set(measures.posture_joints(r.model)[3])        # the end rule's seven joints
rng = np.random.default_rng(0)
worst = collections.Counter()
for start, end in SWIPES:
    for _ in range(REPEATS):
        traj, _, o = r.run(Task("swipe", start, 16.0, end_mm=end), None, rng=rng)
        over = np.degrees(measures.past_range(traj.qpos[:, adr], lo, hi).max(axis=0))
        for i in np.flatnonzero(over > measures.PAST_RANGE_DEG):
            worst[names[i] + ("*" if names[i] in watched else "")] += 1
        print(start, end, o.success, o.reason,
              " ".join(f"{names[i]}:{over[i]:.1f}" for i in np.argsort(-over)[:3]))
print(len(SWIPES) * REPEATS, "swipes; joints > 5 deg past range (* = watched by the end rule):",
      dict(worst))
