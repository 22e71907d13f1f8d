"""Batched synthesis on MJX: all repetitions of an episode as one vmapped computation, split
over every local device (JAX sharding) when there are several.

The CPU runner (:mod:`l2m_jax.runner`) performs one repetition at a time; here the N repetitions
of an operator run together in the MJX environment (``TouchEnv.advance``: the same physics,
control map, noise model, touch sensor and task events), with the exported policy evaluated in
JAX. A world that has finished its operator is frozen until all have. The motor-noise draws come
from each world's JAX key (seeded from ``(seed, episode, run)``), so the runs are statistically,
not bitwise, equivalent to the CPU runner's; the same seed gives the same outputs.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from l2m_jax import measures, parallel, task as task_lib, touch
from l2m_jax import env as env_lib
from l2m_jax.policy import Policy, forward
from l2m_jax.runner import (BodyState, Outcome, Task, Trajectory, env_config_of, operator_solver,
                            replay_config)

REASONS = ("running", "success", "timeout", "out_of_bounds", "swipe_broken", "nonfinite")


class BatchedRunner:
    """Runs motor operators for many worlds at once on MJX (GPU, or CPU for tests)."""

    def __init__(self, policies: dict[str, Policy], devices: int | None = None,
                 solver: dict | None = None, impl: str = "jax"):
        """``solver``: constraint-solver settings to replay with instead of the trained ones,
        as for :class:`l2m_jax.runner.Runner` (e.g. :data:`l2m_jax.runner.MUJOCO_SOLVER`).
        ``impl``: the batch's physics (``env.impl``: MJX ``"jax"`` or ``"warp"``, or ``"cpu"``,
        host MuJoCo). It is this backend's choice, not the policy's: a policy trained with its
        physics on the host (``impl="cpu"``) or on warp replays on MJX unless asked otherwise."""
        base = replay_config(policies, solver=solver)
        base.impl = impl
        self.envs, self.params = {}, {}
        for op, pol in policies.items():
            cfg = base.copy_and_resolve_references()
            cfg.operator = op
            own = env_config_of(pol.env_config)     # each policy observes what it was trained on
            for key in task_lib.OBS_KEYS:
                cfg[key] = own[key]
            cfg.scene.update(operator_solver(pol, solver))   # and steps at its own solver
            self.envs[op] = env_lib.TouchEnv(cfg)
            if self.envs[op].observation_size != pol.obs_size:
                raise ValueError(f"policy {op!r} expects {pol.obs_size} observations; "
                                 f"this scene gives {self.envs[op].observation_size}")
            self.params[op] = (tuple((jnp.asarray(w), jnp.asarray(b)) for w, b in pol.layers),
                               jnp.asarray(pol.obs_mean), jnp.asarray(pol.obs_std))
        self.env = next(iter(self.envs.values()))
        self.joint_ranges = measures.joint_ranges(self.env.mj_model)   # for measures.range_excess
        self.config = self.env.config
        self.index = self.env.index
        self.screen = self.env.screen
        self.n_steps = self.env.n_steps
        self.mesh = parallel.data_mesh(devices)
        self.n_devices = devices or jax.local_device_count()
        P = jax.sharding.PartitionSpec
        self._reset = jax.jit(parallel.per_device(jax.vmap(self.env.reset), self.mesh,
                                                  P("data"), P("data")))
        self._rollouts = {op: jax.jit(parallel.per_device(      # each device its own worlds
            functools.partial(self._rollout, op), self.mesh,
            in_specs=(P("data"), P(), P(), P(), P()),
            out_specs=(P("data"), P("data"), P(None, "data")))) for op in self.envs}

    # ------------------------------------------------------------------ states
    def rest_states(self, keys):
        """Worlds at rest, one per key (each key seeds that world's motor noise)."""
        if len(keys) % self.n_devices:
            raise ValueError(f"{len(keys)} worlds do not split over {self.n_devices} devices")
        return self._reset(parallel.split_batch(keys, self.mesh))

    def reset_where(self, state, mask):
        """Put the worlds in ``mask`` back at rest (after out-of-bounds / non-finite ends)."""
        rest = self.env._rest
        data = jax.tree_util.tree_map(
            lambda x, r: jnp.where(mask.reshape((-1,) + (1,) * (x.ndim - 1)), r, x),
            state.data, rest)
        info = dict(state.info)
        info["u"] = jnp.where(mask[:, None], jnp.asarray(self.env.rest_u), info["u"])
        info["contact"] = jnp.where(mask, False, info["contact"])
        tip0 = rest.site_xpos[self.index.fingertip_site]
        info["tip_pos"] = jnp.where(mask[:, None], tip0, info["tip_pos"])
        info["tip_vel"] = jnp.where(mask[:, None], 0.0, info["tip_vel"])
        return state.replace(data=data, info=info)

    # ------------------------------------------------------------------ one operator
    def _rollout(self, op, state, params, target_mm, width_mm, end_mm):
        env = self.envs[op]
        layers, mean, std = params
        n = state.obs.shape[0]
        last = jnp.int32(len(env.levels) - 1)         # no curriculum tolerance: the real task
        task = {"target_mm": target_mm, "width_mm": width_mm, "end_mm": end_mm,
                "phase": jnp.int32(0), "level": last, "task_level": last}
        info = jax.vmap(env.continue_with, in_axes=(0, None))(state.info, task)
        ts = jnp.where(info["contact"], touch.ELSEWHERE, touch.NONE)
        obs = jax.vmap(env._observation)(state.data, info, ts)
        state = state.replace(info=info, obs=obs)
        advance = jax.vmap(env.advance)

        def body(carry, _):
            s, reason = carry
            active = reason == 0
            a = forward(layers, mean, std, s.obs, env.action_size, xp=jnp)
            new, aux = advance(s, a)
            t = aux["touch"]
            code = jnp.where(aux["success"], 1, jnp.where(~aux["finite"], 5, jnp.where(
                aux["oob"], 3, jnp.where(aux["swipe_broken"], 4, jnp.where(aux["timeout"], 2, 0)))))
            reason = jnp.where(active, code, reason)
            keep = lambda x, y: jnp.where(active.reshape((-1,) + (1,) * (x.ndim - 1)), x, y)
            s = jax.tree_util.tree_map(keep, new, s)
            rec = {"active": active, "tip": new.info["tip_pos"], "qpos": new.data.qpos,
                   "act": new.data.act, "force": new.data.actuator_force,
                   "in_contact": t.in_contact, "point_mm": t.point_mm, "state": t.state,
                   "down": t.down, "up": t.up, "errors": new.info["errors"]}
            return (s, reason), rec

        reason0 = jnp.zeros((n,), jnp.int32)
        (state, reason), rec = jax.lax.scan(body, (state, reason0), None, length=env.n_steps)
        return state, reason, rec

    def run(self, task: Task, state):
        """Perform ``task`` in every world of ``state``; returns ``(state, trajectories,
        outcomes)`` with one :class:`~l2m_jax.runner.Trajectory` and
        :class:`~l2m_jax.runner.Outcome` per world (numpy)."""
        op = task.operator
        if op not in self.envs:
            raise KeyError(f"no policy for operator {op!r}; have {sorted(self.envs)}")
        end = task.end_mm if task.end_mm is not None else task.target_mm
        state, reason, rec = self._rollouts[op](
            state, self.params[op], jnp.asarray(task.target_mm, jnp.float32),
            jnp.float32(task.width_mm), jnp.asarray(end, jnp.float32))
        rec = jax.device_get(rec)
        reason = np.asarray(jax.device_get(reason))
        trajs, outs = [], []
        dt = self.config.ctrl_dt
        for w in range(len(reason)):
            n = int(rec["active"][:, w].sum())
            sl = slice(0, n)
            inc = rec["in_contact"][sl, w].astype(bool)
            pts = np.where(inc[:, None], rec["point_mm"][sl, w], np.nan)
            tip = rec["tip"][sl, w]
            traj = Trajectory(t=(np.arange(n) + 1) * dt, tip=tip,
                              tip_phone=touch.to_phone(tip, self.screen), qpos=rec["qpos"][sl, w],
                              act=rec["act"][sl, w], force=rec["force"][sl, w], in_contact=inc,
                              point_mm=pts, contact_state=rec["state"][sl, w].astype(np.int32),
                              touch_down=rec["down"][sl, w].astype(bool),
                              touch_up=rec["up"][sl, w].astype(bool))
            downs = np.flatnonzero(traj.touch_down)
            first = int(downs[0]) if downs.size else None
            code = int(reason[w]) or 2
            succ = code == 1
            outs.append(Outcome(success=succ, reason=REASONS[code], steps=n,
                                errors=int(rec["errors"][n - 1, w]) if n else 0,
                                first_down_step=first,
                                first_down_mm=tuple(map(float, pts[first])) if first is not None else None,
                                success_step=n - 1 if succ else None))
            trajs.append(traj)
        return state, trajs, outs


def body_states(state) -> list[BodyState]:
    """Per-world body states (numpy), e.g. to continue on the CPU runner."""
    s = jax.device_get(state)
    return [BodyState(qpos=s.data.qpos[i], qvel=s.data.qvel[i], act=s.data.act[i],
                      u=s.info["u"][i], tip_pos=s.info["tip_pos"][i], tip_vel=s.info["tip_vel"][i],
                      in_contact=bool(s.info["contact"][i])) for i in range(len(s.obs))]
