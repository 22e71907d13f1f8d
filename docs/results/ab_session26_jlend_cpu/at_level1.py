"""Success on the training task of curriculum level 1 (12 mm buttons, a touch within 15 mm of the
target succeeds) rather than the strict 10 mm one: for policies that stopped at level 1, from rest
with motor noise, deterministic actions, the same uniformly drawn targets for each policy; per
horizontal quarter of the screen (top first) and the failures' reasons.

Run: python docs/results/ab_session26_jlend_cpu/at_level1.py NAME=POLICY.npz ... > at_level1.txt"""
import collections
import sys

import numpy as np

from l2m_jax import policy
from l2m_jax.runner import Runner, Task

N = 120
targets = np.random.default_rng(5).uniform([-27.3, -68.0], [27.3, 68.0], size=(N, 2))
for arg in sys.argv[1:]:
    name, path = arg.split("=", 1)
    r = Runner({"tap": policy.load(path)})
    rng = np.random.default_rng(0)
    out = [r.run(Task("tap", tuple(map(float, t)), 12.0, tolerance_mm=15.0), rng=rng)[2]
           for t in targets]
    bands = []
    for hi in (68.0, 34.0, 0.0, -34.0):
        k = [i for i, t in enumerate(targets) if hi - 34.0 <= t[1] < hi + (hi == 68.0)]
        bands.append(f"{sum(out[i].success for i in k)}/{len(k)}")
    print(f"{name}: {sum(o.success for o in out)}/{N} succeed (quarters top first: "
          f"{', '.join(bands)}); reasons {dict(collections.Counter(o.reason for o in out))}",
          flush=True)
