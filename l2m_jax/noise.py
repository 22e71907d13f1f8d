"""Motor noise (paper, Eq. 1; REFERENCE.md "Control").

``a_noisy = (1 + eps_SDN) * a + eps_CN``, ``eps_SDN ~ LogNormal(0, k_SDN) - 1``,
``eps_CN ~ N(0, k_CN)``, clipped to [-1, 1]; k_SDN = 0.103, k_CN = 0.185. One independent draw
per muscle and control step, applied to the action before the relative integration.

The noise is split into the standard-normal draws (:func:`draw`, from a JAX key; or any other
source, e.g. numpy in the CPU runner) and the deterministic map (:func:`apply`), so that the MJX
environment and the CPU runner can be fed the very same draws.
"""

from __future__ import annotations

import numpy as np

from l2m_jax import numerics

K_SDN = 0.103
K_CN = 0.185


def apply(action, z_sdn, z_cn, k_sdn=K_SDN, k_cn=K_CN, xp=np):
    """Noisy action from standard-normal draws ``z_sdn``, ``z_cn`` (same shape as ``action``)."""
    eps_sdn = numerics.functions(xp).exp(k_sdn * z_sdn) - 1.0   # LogNormal(0, k_sdn) - 1
    eps_cn = k_cn * z_cn                             # N(0, k_cn)
    return xp.clip((1.0 + eps_sdn) * action + eps_cn, -1.0, 1.0)


def draw(key, shape):
    """The two standard-normal draws for one control step, from a JAX PRNG key."""
    import jax
    k1, k2 = jax.random.split(key)
    return jax.random.normal(k1, shape), jax.random.normal(k2, shape)


def draw_numpy(rng: np.random.Generator, shape):
    """The same draws from a numpy Generator (CPU runner)."""
    return rng.standard_normal(shape), rng.standard_normal(shape)
