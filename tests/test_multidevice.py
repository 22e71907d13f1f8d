"""Data-parallel training over several devices gives the same result as one device at the same
total batch. Runs in a subprocess with 4 CPU devices (XLA_FLAGS must be set before JAX starts)."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SCRIPT = r"""
import sys
sys.path.insert(0, "tests")
import jax, numpy as np
from l2m_jax import jax_setup
jax_setup.enable_compilation_cache()
from l2m_jax import env as env_lib
from l2m_jax.train import ppo
from test_training import easy_configs
assert jax.local_device_count() == 4, jax.devices()
e, p = easy_configs()
env = env_lib.TouchEnv(e)
out = {}
for n in (1, 4):
    tr = ppo.Trainer(env, p, devices=n)
    ts = tr.init_state(0)
    state = tr.reset_envs(jax.random.PRNGKey(1), 0)
    its = []
    for _ in range(2):
        ts, state, m = tr.train_fn(ts, state, ppo.schedule_inputs(p))
        its.append((jax.device_get(ts.params.policy), np.asarray(jax.device_get(state.obs)),
                    float(m["episodes"])))
    out[n] = its
    if n == 4:
        assert len(state.obs.sharding.device_set) == 4, state.obs.sharding


def same_params(a, b, rel):
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        d = float(np.linalg.norm(x - y) / np.linalg.norm(x))
        print("param rel diff", x.shape, d)
        assert d < rel, (x.shape, d)


# Iteration 1 starts from the same parameters: the same rollouts and the same updates, up to float
# rounding (a cross-device gradient mean sums in another order than one device does; Adam turns a
# rounding difference in a near-zero gradient into up to one learning rate per step, so compare
# each weight matrix as a whole).
(p1, o1, e1), (p4, o4, e4) = out[1][0], out[4][0]
np.testing.assert_allclose(o1, o4, atol=1e-4)
same_params(p1, p4, 5e-4)   # 6e-5 seen
assert e1 == e4
# Iteration 2 acts with those slightly different parameters and contact dynamics amplify the
# rounding (1e-3 in observations seen, parameters still within 6e-5): the same training.
(p1, o1, e1), (p4, o4, e4) = out[1][1], out[4][1]
np.testing.assert_allclose(o1, o4, atol=5e-3)
same_params(p1, p4, 5e-4)
assert e1 == e4
print("OK")
"""


def test_four_devices_match_one():
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") +
                        " --xla_force_host_platform_device_count=4").strip()
    res = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=1200)
    assert res.returncode == 0 and "OK" in res.stdout, res.stdout[-3000:] + res.stderr[-3000:]
