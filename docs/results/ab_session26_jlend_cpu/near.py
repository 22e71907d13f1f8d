"""How much does a tap policy lean on its joints' bounds, and where (docs/results.md item 10,
session 26)? Per control step of each episode, the mean over the posture's seven joints of their
nearness to a bound (the ``joint_limit`` reward term's, at the run's margin: 0 inside, 1 on the bound),
for 10 mm taps from rest (motor noise on, deterministic actions) to a 5 x 9 grid over the screen,
at the policy's own solver. Prints each episode and, for the thresholds 0.30-0.45, how many
episodes ``env.reward.end_at_limit`` would have ended (and how many of them at the bottom, y <
-40 mm). Three joints on their bounds are a mean of 3/7 = 0.429; the rest pose is at 0.17.

Run: python docs/results/ab_session26_jlend_cpu/near.py POLICY.npz OUT.json"""
import json
import sys

import numpy as np

from l2m_jax import measures, policy
from l2m_jax.runner import Runner, Task, env_config_of

THRESHOLDS = (0.30, 0.35, 0.40, 0.45)
pol = policy.load(sys.argv[1])
r = Runner({"tap": pol})
adr, lo, hi, names = measures.posture_joints(r.model)
margin = np.radians(env_config_of(pol.env_config).reward.limit_margin_deg)
rng = np.random.default_rng(0)
rows = []
for y in np.linspace(68.0, -68.0, 9):
    for x in np.linspace(-27.3, 27.3, 5):
        traj, _, out = r.run(Task("tap", (float(x), float(y)), 10.0), rng=rng)
        per_joint = measures.near_limit(traj.qpos[:, adr], lo, hi, margin)
        near = per_joint.mean(axis=1)
        k = int(np.argmax(near))
        rows.append(dict(
            x=float(x), y=float(y), success=bool(out.success), reason=out.reason,
            steps=len(near), mean=float(near.mean()), max=float(near.max()),
            on_bound_at_max=[n for n, v in zip(names, per_joint[k]) if v >= 1.0],
            first_step={str(t): (int(np.argmax(near >= t)) if (near >= t).any() else None)
                        for t in THRESHOLDS}))
        w = rows[-1]
        print(f"({x:6.1f},{y:6.1f}) {out.reason:13s} steps {len(near):3d}  nearness mean "
              f"{w['mean']:.3f} max {w['max']:.3f}  on bounds at max: "
              f"{', '.join(w['on_bound_at_max']) or '-'}", flush=True)
summary = {}
for t in THRESHOLDS:
    hit = [w for w in rows if w["first_step"][str(t)] is not None]
    summary[str(t)] = dict(ended=len(hit), of=len(rows), successes_among=sum(w["success"] for w in hit),
                           bottom=sum(w["y"] < -40 for w in hit), bottom_of=sum(w["y"] < -40 for w in rows))
    s = summary[str(t)]
    print(f"end_at_limit {t}: would end {s['ended']}/{s['of']} episodes ({s['successes_among']} "
          f"of them successes); at the bottom {s['bottom']}/{s['bottom_of']}")
print(f"successes {sum(w['success'] for w in rows)}/{len(rows)}")
with open(sys.argv[2], "w") as f:
    json.dump(dict(policy=sys.argv[1], joints=list(names), rows=rows, summary=summary), f, indent=1)
