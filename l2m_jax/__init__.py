"""l2m-jax: biomechanical motion synthesis from touch logs, on JAX/MJX.

Modules, one concept each: :mod:`scene` (the MjSpec scene), :mod:`control` (relative muscle
control), :mod:`noise` (motor noise), :mod:`touch` (the touch sensor), :mod:`reward`,
:mod:`curriculum`, :mod:`env` (the MJX environment), :mod:`effort` (Consumed Endurance),
:mod:`policy` (exported policies, numpy inference), :mod:`runner` (CPU MuJoCo replay),
:mod:`train` (Brax PPO), :mod:`logs` (touch-log readers), :mod:`synthesis` (the main job).
"""

import os as _os

# MJX on CPU needs this XLA flag, or the first step never returns (REFERENCE.md "Pitfalls").
# It must be set before JAX starts its CPU backend, hence here, at package import.
_FLAG = "--xla_cpu_use_fusion_emitters=false"
if _os.environ.get("L2M_XLA_CPU_FLAG", "1") != "0" and _FLAG not in _os.environ.get("XLA_FLAGS", ""):
    _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "") + " " + _FLAG).strip()

__version__ = "0.1.0"
