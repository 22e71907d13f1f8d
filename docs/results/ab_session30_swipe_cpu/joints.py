"""Which joints go past their range in swipes of a policy (CPU replay at its trained solver)."""
import sys, collections
import numpy as np
from l2m_jax import policy as policy_lib, measures
from l2m_jax.runner import Runner, Task

pol = policy_lib.load(sys.argv[1])
r = Runner({"swipe": pol})
adr, lo, hi, names = r.joint_ranges
post = set(measures.posture_joints(r.model)[3])
rng = np.random.default_rng(0)
worst = collections.Counter(); n = 0
for start, end in [((-20, 40), (-20, -40)), ((20, -40), (20, 40)), ((-30, 0), (30, 0)), ((30, -20), (-30, -20)),
                   ((0, 60), (0, -20)), ((-25, -60), (25, -60))]:
    for k in range(3):
        traj, last, o = r.run(Task("swipe", start, 16.0, end_mm=end), None, rng=rng)
        over = np.degrees(measures.past_range(traj.qpos[:, adr], lo, hi).max(axis=0))
        n += 1
        for i in np.flatnonzero(over > 5.0):
            worst[names[i] + ("*" if names[i] in post else "")] += 1
        print(start, end, o.success, o.reason, " ".join(f"{names[i]}:{over[i]:.1f}" for i in np.argsort(-over)[:3]))
print(n, "swipes; joints > 5 deg past range (* = watched by the end rule):", dict(worst))
