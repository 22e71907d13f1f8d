"""Import ``mujoco.mjx`` once, quietly.

``mujoco.mjx`` prints "Failed to import warp" on import when the optional ``warp-lang`` package
(needed only for ``impl="warp"``) is absent; that line is noise for users of ``impl="jax"``.
(The XLA flag MJX needs on CPU is set in ``l2m_jax/__init__.py``.)
"""

from __future__ import annotations

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx  # noqa: E402

WARP_AVAILABLE = bool(getattr(mjx.warp, "WARP_INSTALLED", False))

__all__ = ["mjx", "WARP_AVAILABLE"]
