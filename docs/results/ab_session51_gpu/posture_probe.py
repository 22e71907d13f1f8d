"""Ad hoc probe (session 51): 30 chained tap pairs, a 10 mm button in the top band
(y 40..65 mm) then one in the bottom band (y -65..-40 mm), per tap policy; where the bottom tap
ends, the shoulder's elevation plane and elevation (deg), beside the guide table's bottom-band
postures (mjcf/guide_postures/flat_locked.npz, l2m_jax.guide).

    python docs/results/ab_session51_gpu/posture_probe.py [LABEL=POLICY.npz ...]
(default: shipped=checkpoints/tap_normal.npz)
"""
import sys

import numpy as np

from l2m_jax import guide, measures
from l2m_jax import policy as P
from l2m_jax.runner import Runner, Task

pols = dict(a.split("=", 1) for a in sys.argv[1:]) or {"shipped": "checkpoints/tap_normal.npz"}
rng0 = np.random.default_rng(5)
pairs = [((rng0.uniform(-25, 25), rng0.uniform(40, 65)),
          (rng0.uniform(-25, 25), rng0.uniform(-65, -40))) for _ in range(30)]
for n, (label, path) in enumerate(pols.items()):
    r = Runner({"tap": P.load(path)})
    adr, lo, hi, names = measures.posture_joints(r.model)
    k, e = names.index("elv_angle_r"), names.index("shoulder_elv_r")
    if n == 0:
        points, q = guide.load(guide.default_path("flat", "locked"), r.model)
        low = points[:, 1] < -34.0
        print(f"guide table, bottom band ({low.sum()} points): elevation plane "
              f"{np.degrees(q[low, k]).min():.1f} to {np.degrees(q[low, k]).max():.1f} deg, "
              f"elevation {np.degrees(q[low, e]).min():.1f} to {np.degrees(q[low, e]).max():.1f}")
    elv, sel, ok = [], [], 0
    for i, (a, b) in enumerate(pairs):
        rng = np.random.default_rng(i)
        _, s, _ = r.run(Task("tap", a, 10.0), rng=rng)
        _, s2, o2 = r.run(Task("tap", b, 10.0), s, rng=rng)
        ok += bool(o2.success)
        elv.append(np.degrees(s2.qpos[adr][k]))
        sel.append(np.degrees(s2.qpos[adr][e]))
    print(f"{label:14s} chained top->bottom success {ok}/30; at the end: elevation plane "
          f"median {np.median(elv):.1f} deg (range {min(elv):.1f}-{max(elv):.1f}), elevation "
          f"median {np.median(sel):.1f} deg", flush=True)
