"""`--backend mjx --solver mujoco` against the CPU runner at the same solver: BatchedRunner and
Runner at MuJoCo's default (100 / 50, 1e-8), motor noise off, shipped tap_normal, three bottom-band targets of
../ab_session19_solver/limits.py and the centre. Prints one line per target (mjx_solver.txt).
Run: python docs/results/ab_session20_mjx_solver/mjx_solver.py"""
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[3]
sys.path.insert(0, str(ROOT))
from l2m_jax import jax_setup
jax_setup.enable_compilation_cache()
import jax
from l2m_jax import measures, policy
from l2m_jax.batched import BatchedRunner
from l2m_jax.runner import MUJOCO_SOLVER, Runner, Task
pol = policy.load(ROOT / "checkpoints" / "tap_normal.npz")
pol.env_config["noise"]["enabled"] = False
TARGETS = [(20, -56), (24, -60), (5, -64), (0, 0)]
r = Runner({"tap": pol}, solver=MUJOCO_SOLVER)
t0 = time.time()
br = BatchedRunner({"tap": pol}, solver=MUJOCO_SOLVER)
for tgt in TARGETS:
    task = Task("tap", tgt, 10.0)
    tc, _, oc = r.run(task, noise_on=False)
    s = br.rest_states(jax.random.split(jax.random.PRNGKey(0), 1))
    s, tm, om = br.run(task, s)
    ec = measures.range_excess(tc.qpos, r.joint_ranges)
    em = measures.range_excess(tm[0].qpos, br.joint_ranges)
    n = min(len(tc.t), len(tm[0].t), 30)
    d = np.abs(tc.tip[:n] - tm[0].tip[:n]).max() * 1000
    print(f"{tgt}: cpu {oc.reason} {oc.steps} steps {ec[0]:.1f} deg | mjx {om[0].reason} {om[0].steps} steps {em[0]:.1f} deg | tip apart over first {n} steps {d:.2f} mm | {time.time()-t0:.0f}s", flush=True)
