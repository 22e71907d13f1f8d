"""Relative muscle control and the sigmoid control map (REFERENCE.md, "Control").

The policy acts on the *relative control state* ``u`` (one value per muscle, in [-1, 1]):
``u_t = clip(u_{t-1} + a_t, -1, 1)``, where ``a_t`` is the (noisy) action. The muscle
excitation sent to MuJoCo is ``ctrl = 1 / (1 + exp(-5 (u - 0.5)))``. Masked hand muscles keep
a constant ``u`` so the hand holds its pointing posture; the policy drives the others.

Every function takes the array namespace ``xp`` (``jax.numpy`` by default, ``numpy`` in the CPU
runner), so the MJX environment and the CPU runner share one implementation.
"""

from __future__ import annotations

import numpy as np

from l2m_jax import numerics

SIGMOID_GAIN = 5.0
SIGMOID_CENTRE = 0.5


def control_map(u, xp=np):
    """Relative control state -> muscle excitation (MuJoCo ``ctrl``), elementwise."""
    return 1.0 / (1.0 + numerics.functions(xp).exp(-SIGMOID_GAIN * (u - SIGMOID_CENTRE)))


def inverse_control_map(ctrl, xp=np):
    """Excitation -> relative control state (inverse of :func:`control_map`)."""
    return SIGMOID_CENTRE + numerics.functions(xp).log(ctrl / (1.0 - ctrl)) / SIGMOID_GAIN


def expand_action(action, free_actuators, nu, xp=np):
    """Policy action (one value per driven muscle) -> one value per actuator (0 where masked)."""
    full = xp.zeros(action.shape[:-1] + (nu,), dtype=action.dtype)
    if xp is np:
        full[..., free_actuators] = action
        return full
    return full.at[..., free_actuators].set(action)


def integrate(u_prev, delta, masked, mask_u, xp=np):
    """One relative-control update: add, clip to [-1, 1], hold the masked muscles."""
    u = xp.clip(u_prev + delta, -1.0, 1.0)
    return xp.where(masked, mask_u, u)


def initial_u(masked, mask_u, xp=np):
    """Control state at the start of an episode from rest: 0 for driven muscles."""
    return xp.where(masked, mask_u, 0.0)
