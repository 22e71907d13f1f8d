"""Data parallelism over local devices with JAX's own sharding (no home-made scheme).

A 1-D mesh with axis ``"data"`` over the first ``n`` local devices; batches of worlds are split
along their leading axis; per-world computation (environment steps, rollouts) runs per device
under ``shard_map`` (no communication), and everything else is left to jit's GSPMD partitioner.
Several hosts: call ``jax.distributed.initialize()`` first (docs/scaling.md); the local mesh is
then one host's devices.
"""

from __future__ import annotations

import jax
from jax.sharding import NamedSharding, PartitionSpec as P

AXIS = "data"


def data_mesh(n: int | None = None):
    """A mesh over ``n`` local devices (default all), or None for one device."""
    n = n or jax.local_device_count()
    if n > jax.local_device_count():
        raise ValueError(f"{n} devices asked for, {jax.local_device_count()} available")
    if n == 1:
        return None
    return jax.make_mesh((n,), (AXIS,), devices=jax.local_devices()[:n],
                         axis_types=(jax.sharding.AxisType.Auto,))


# Without a mesh, arrays are committed to the one device all the same: jit keys its compiled
# programs on commitment, so a state placed here and the outputs of a jitted step on it share
# one program (a restored, committed state beside uncommitted ones compiled it twice).

def batch_sharding(mesh):
    return jax.local_devices()[0] if mesh is None else NamedSharding(mesh, P(AXIS))


def replicated(mesh):
    return jax.local_devices()[0] if mesh is None else NamedSharding(mesh, P())


def split_batch(x, mesh):
    """Put a batch (leading axis = worlds) onto the mesh, split along its leading axis."""
    return jax.device_put(x, batch_sharding(mesh))


def per_device(f, mesh, in_specs, out_specs):
    """``f`` run on each device's shard (``shard_map``); ``f`` itself when there is no mesh."""
    if mesh is None:
        return f
    return jax.shard_map(f, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False)
