"""Success on the training task of curriculum level 1 (12 mm buttons, a touch within 15 mm of the
target succeeds) rather than the strict 10 mm one: for policies that stopped at level 1, from rest
with motor noise, deterministic actions, the same targets for each policy (drawn as the
evaluation suite draws them, ``l2m_jax.evaluate.random_targets``); per horizontal quarter of the
screen (``evaluate.by_row``, top first) and the failures' reasons.

Run: python docs/results/ab_session26_jlend_cpu/at_level1.py NAME=POLICY.npz ... > at_level1.txt"""
import sys

import numpy as np

from l2m_jax import evaluate, policy
from l2m_jax.runner import Runner, Task

N, WIDTH_MM, TOLERANCE_MM = 120, 12.0, 15.0
targets = None
for arg in sys.argv[1:]:
    name, path = arg.split("=", 1)
    r = Runner({"tap": policy.load(path)})
    phone = r.scene_config.phone
    if targets is None:
        targets = evaluate.random_targets(np.random.default_rng(5), N, WIDTH_MM, phone)
    rng = np.random.default_rng(0)
    rows = []
    for t in targets:
        o = r.run(Task("tap", tuple(map(float, t)), WIDTH_MM, tolerance_mm=TOLERANCE_MM), rng=rng)[2]
        rows.append({"target_mm": [float(v) for v in t], "success": o.success, "reason": o.reason})
    bands = evaluate.by_row(rows, phone, WIDTH_MM)
    reasons = {}
    for b in bands.values():
        for k, v in b["reasons"].items():
            reasons[k] = reasons.get(k, 0) + v
    print(f"{name}: {sum(x['success'] for x in rows)}/{N} succeed (quarters top first: "
          + ", ".join(f"{k}: {b['successes']}/{b['n']}" for k, b in bands.items())
          + f"); reasons {reasons}", flush=True)
