"""Session-wide fixtures: JAX's persistent compilation cache and the MJX programs the tests
share, each compiled once per test session (compiling an MJX step takes ~40 s on 2 cores)."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("L2M_JAX_CACHE", os.path.join(os.path.dirname(__file__), "..", ".jax_cache"))

from l2m_jax import jax_setup  # noqa: E402  (sets the XLA CPU flag before JAX starts)

jax_setup.enable_compilation_cache()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

BATCH = 4


@pytest.fixture(scope="session")
def tap_env():
    from l2m_jax import env as env_lib
    return env_lib.TouchEnv(env_lib.default_config())


@pytest.fixture(scope="session")
def batched(tap_env):
    """jit(vmap(reset)) and jit(vmap(step)) of the default tap environment at batch 4."""
    return jax.jit(jax.vmap(tap_env.reset)), jax.jit(jax.vmap(tap_env.step))


@pytest.fixture(scope="session")
def single_step(tap_env):
    """jit(step) of the default tap environment, one world."""
    return jax.jit(tap_env.step)


@pytest.fixture(scope="session")
def random_rollout(tap_env, batched):
    """States and metrics of 60 control steps of random actions, 4 worlds (seeded)."""
    reset, step = batched
    state = reset(jax.random.split(jax.random.PRNGKey(0), BATCH))
    key = jax.random.PRNGKey(1)
    states = []
    for _ in range(60):
        key, k = jax.random.split(key)
        a = jax.random.uniform(k, (BATCH, tap_env.action_size), minval=-1.0, maxval=1.0)
        state = step(state, a)
        states.append(jax.device_get(state))
    return states
