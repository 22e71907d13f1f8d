"""Small policy files for tests, written without JAX (scripted or random MLPs)."""

from __future__ import annotations

import numpy as np

from l2m_jax import config, policy, scene, task


def write_policy(path, *, hand="full", operator="tap", style="normal", constant=None, seed=0,
                 hidden=(16,), noise=True, goal_offset=False, solver=None):
    """An l2m-policy file for the default scene. ``constant``: the policy outputs this action
    for every muscle (zero weights); otherwise small random weights. ``solver``: scene entries
    of the constraint solver it records as trained with."""
    cfg = config.default_config()
    cfg.scene.hand = hand
    cfg.operator = operator
    cfg.reward.style = style
    cfg.noise.enabled = noise
    cfg.obs_goal_offset = goal_offset
    cfg.scene.update(solver or {})        # e.g. {"iterations": 8, "ls_iterations": 16}
    idx = scene.scene_index(scene.mjx_model(config.scene_config(cfg)))
    layout = task.config_layout(idx.nu, cfg)
    n, a = sum(layout.values()), len(idx.free_actuators)
    rng = np.random.default_rng(seed)
    sizes = [n, *hidden, 2 * a]
    params = {}
    for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        w = rng.normal(0, 0.3 / np.sqrt(fan_in), (fan_in, fan_out))
        b = np.zeros(fan_out)
        if constant is not None:
            w[:] = 0.0
            if i == len(sizes) - 2:
                b[:a] = np.arctanh(constant)
        params[f"hidden_{i}"] = {"kernel": w.astype(np.float32), "bias": b.astype(np.float32)}
    return policy.export(path, None, {"params": params}, cfg.to_dict(), layout,
                         {"note": "test policy"})
