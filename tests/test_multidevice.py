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
    for _ in range(2):
        ts, state, m = tr.train_fn(ts, state)
    out[n] = (jax.device_get(ts.params.policy), jax.device_get(state.obs), float(m["episodes"]))
    if n == 4:
        assert len(state.obs.sharding.device_set) == 4, state.obs.sharding
a, b = out[1], out[4]
np.testing.assert_allclose(a[1], b[1], atol=1e-4)          # the same rollouts
for x, y in zip(jax.tree_util.tree_leaves(a[0]), jax.tree_util.tree_leaves(b[0])):
    np.testing.assert_allclose(x, y, atol=2e-4, rtol=1e-3)  # the same updates
assert a[2] == b[2]
print("OK")
"""


def test_four_devices_match_one():
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") +
                        " --xla_force_host_platform_device_count=4").strip()
    res = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=1200)
    assert res.returncode == 0 and "OK" in res.stdout, res.stdout[-3000:] + res.stderr[-3000:]
