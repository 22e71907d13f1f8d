"""JAX settings shared by the CLI, the experiments and the tests."""

from __future__ import annotations

import os
from pathlib import Path


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path:
    """Turn on JAX's persistent compilation cache (default ``~/.cache/l2m-jax/jax``, or
    ``$L2M_JAX_CACHE``), so the MJX step compiles once per machine, not once per process."""
    import jax

    cache = Path(path or os.environ.get("L2M_JAX_CACHE", Path.home() / ".cache" / "l2m-jax" / "jax"))
    cache.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return cache
