"""Physics on the host: the environment's substeps in CPU MuJoCo, called from the jitted step.

``env.impl="cpu"`` (docs/environment.md, "Physics on the host"). MJX on a CPU is an order of
magnitude slower than MuJoCo itself on the same cores (docs/benchmarks.md: ~500-1,000 env steps/s
against 47 k physics steps/s on two cores), so on a machine without an accelerator the training
loop keeps everything in JAX except the physics: each control step hands the batch's state and
controls to :class:`HostPhysics` through :func:`jax.pure_callback`, which steps one ``MjData`` per
thread over its share of the worlds and hands back what the environment reads of the new state
(joint positions and velocities, activations, the solver's warm start, the fingertip's position
and the actuator forces). The model is the CPU replay's (:func:`l2m_jax.scene.cpu_model`), so
training steps the physics that evaluation and synthesis run, in double precision; the state
crosses into JAX in float32 once per control step.

A step that MuJoCo finds unstable (it resets the data and warns, ``mjWARN_BADQ*``) comes back
as NaN, so that the environment's non-finite check ends the episode as it does under MJX.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

# the warnings with which MuJoCo resets a world whose state went bad (mj_checkPos/Vel/Acc)
_BAD = tuple(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                               mujoco.mjtWarning.mjWARN_BADQACC))

#: what one host step returns per world, in this order
OUTPUTS = ("qpos", "qvel", "act", "qacc_warmstart", "tip", "actuator_force")


class HostPhysics:
    """``n_substeps`` CPU MuJoCo steps for a batch of worlds, on ``threads`` threads.

    Args:
      model: the compiled scene (treated read-only; shared by the threads).
      n_substeps: physics steps per call (the control step over ``opt.timestep``).
      fingertip_site: the site whose world position is returned as ``tip``.
      threads: worker threads (default: the machine's cores). MuJoCo releases the GIL while it
        steps, so the threads step their worlds in parallel.
    """

    def __init__(self, model: mujoco.MjModel, n_substeps: int, fingertip_site: int,
                 threads: int | None = None):
        self.model = model
        self.n_substeps = int(n_substeps)
        self.site = int(fingertip_site)
        self.threads = max(1, int(threads or os.cpu_count() or 1))
        self._data = [mujoco.MjData(model) for _ in range(self.threads)]
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        self.sizes = {"qpos": model.nq, "qvel": model.nv, "act": model.na,
                      "qacc_warmstart": model.nv, "tip": 3, "actuator_force": model.nu}

    # ------------------------------------------------------------------ numpy
    def step(self, qpos, qvel, act, qacc_warmstart, ctrl) -> tuple[np.ndarray, ...]:
        """Step a batch (leading axes alike, or broadcastable) and return :data:`OUTPUTS`,
        float32, with the batch's leading axes."""
        ins = [np.asarray(x) for x in (qpos, qvel, act, qacc_warmstart, ctrl)]
        names = OUTPUTS[:4] + ("ctrl",)
        width = [self.sizes[k] for k in OUTPUTS[:4]] + [self.model.nu]
        for x, w, name in zip(ins, width, names):
            if x.shape[-1:] != (w,):
                raise ValueError(f"host physics: {name} has shape {x.shape}, its last axis "
                                 f"must be {w}")
        lead = np.broadcast_shapes(*(x.shape[:-1] for x in ins))
        flat = [np.broadcast_to(x, lead + x.shape[-1:]).reshape(-1, x.shape[-1]) for x in ins]
        n = flat[0].shape[0]
        out = {k: np.empty((n, self.sizes[k]), np.float32) for k in OUTPUTS}
        if self._pool is None or n < 2 * self.threads:
            self._run(self._data[0], flat, out, 0, n)
        else:
            bounds = np.linspace(0, n, self.threads + 1).astype(int)
            jobs = [self._pool.submit(self._run, self._data[i], flat, out, bounds[i],
                                      bounds[i + 1]) for i in range(self.threads)]
            for j in jobs:
                j.result()
        return tuple(out[k].reshape(lead + (self.sizes[k],)) for k in OUTPUTS)

    def _run(self, d: mujoco.MjData, flat, out, lo: int, hi: int) -> None:
        m, site, n_sub = self.model, self.site, self.n_substeps
        qpos, qvel, act, warm, ctrl = flat
        for i in range(lo, hi):
            d.qpos[:], d.qvel[:], d.act[:] = qpos[i], qvel[i], act[i]
            d.qacc_warmstart[:], d.ctrl[:] = warm[i], ctrl[i]
            for w in _BAD:
                d.warning[w].number = 0
            for _ in range(n_sub):
                mujoco.mj_step(m, d)
            if any(d.warning[w].number for w in _BAD):   # MuJoCo reset the world: NaN
                for k in OUTPUTS:
                    out[k][i] = np.nan
                continue
            out["qpos"][i], out["qvel"][i], out["act"][i] = d.qpos, d.qvel, d.act
            out["qacc_warmstart"][i] = d.qacc_warmstart
            out["tip"][i] = d.site_xpos[site]
            out["actuator_force"][i] = d.actuator_force

    # ------------------------------------------------------------------ jax
    def __call__(self, qpos, qvel, act, qacc_warmstart, ctrl):
        """The same from JAX (jittable, ``vmap``-able: one host call steps the whole batch)."""
        shapes = tuple(jax.ShapeDtypeStruct(jnp.shape(qpos)[:-1] + (self.sizes[k],), jnp.float32)
                       for k in OUTPUTS)
        return jax.pure_callback(self.step, shapes, qpos, qvel, act, qacc_warmstart, ctrl,
                                 vmap_method="expand_dims")
