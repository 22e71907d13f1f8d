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


def _default_gl() -> None:
    """Offscreen rendering (videos) needs MUJOCO_GL set before mujoco is first imported: pick
    EGL on machines with an NVIDIA driver and libEGL, else OSMesa when its library is installed,
    else leave it unset (importing mujoco must never fail for want of a renderer). A user's own
    MUJOCO_GL always wins."""
    import ctypes.util
    import sys

    if "MUJOCO_GL" in _os.environ or not sys.platform.startswith("linux") or "mujoco" in sys.modules:
        return
    if _os.path.exists("/proc/driver/nvidia") and ctypes.util.find_library("EGL"):
        gl = "egl"
    elif ctypes.util.find_library("OSMesa"):
        gl = "osmesa"
    else:
        return
    _os.environ["MUJOCO_GL"] = gl
    _os.environ.setdefault("PYOPENGL_PLATFORM", gl)


_default_gl()

__version__ = "0.1.0"
