"""The MJX touch environment: pure ``reset(rng)`` / ``step(state, action)`` over MJX state.

One environment per motor operator (``tap`` or ``swipe``), mujoco_playground style: a
:func:`default_config` beside it, named reward terms times config weights, and every term
reported as a metric. All functions are jittable and ``vmap``-able; Brax PPO drives them
thousands wide (:mod:`l2m_jax.train`).

What one step does, in order:

1. motor noise on the action (paper Eq. 1, from the state's PRNG key);
2. relative control ``u = clip(u + a, -1, 1)`` with the masked hand muscles held, sigmoid map
   to ``ctrl``;
3. ``n_substeps`` MJX physics steps (2 ms each by default; control step 10 ms);
4. the touch sensor (:mod:`l2m_jax.touch`) and the task's events;
5. the reward terms (:mod:`l2m_jax.reward`) for the curriculum stage in the state;
6. episode end: success, timeout, out of bounds, broken swipe, or non-finite physics. An ended
   episode restarts inside ``step`` (so Brax's auto-reset wrapper is not needed): from the end of
   the movement just made with probability ``chain_prob`` after a success -- this is how chained
   operators learn to start where the last one ended -- otherwise from the rest pose. A world whose
   physics went non-finite is always replaced by the rest state and counted in the metrics.
"""

from __future__ import annotations

import contextlib
import copy
import functools
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from ml_collections import config_dict

from l2m_jax import (control, curriculum, guide, host_physics, measures, noise, rest, reward,
                     scene, starts, touch)
from l2m_jax._mjx import mjx
from l2m_jax.config import OPERATORS, default_config, scene_config  # noqa: F401 (re-exported)
from l2m_jax.task import (config_layout, effort_rate, goal_mm, goal_world,  # noqa: F401
                          obs_layout, observation, phone_mm_to_world, swipe_max_length,
                          swipe_start_bounds, task_events, SWIPE_DIRECTIONS)


#: physics implementations: MJX's (jax, warp), or CPU MuJoCo on the host (cpu)
IMPLS = ("jax", "warp", "cpu")


@struct.dataclass
class State:
    """Environment state (the fields Brax's training code reads: obs, reward, done, metrics, info)."""

    data: Any
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    metrics: dict
    info: dict


def mjx_jacobian(choice: str, backend: str | None = None) -> str:
    """``dense`` or ``sparse`` for the MJX model: ``auto`` is sparse on a CPU backend, where XLA's
    batched dense Cholesky (LAPACK potrf) deadlocks at wide vmap batches (256 worlds of the
    hand-locked arm on two cores: no error, no progress), and dense elsewhere (MuJoCo's own choice
    for this arm, and what the GPU runs were trained with). Same physics, other rounding."""
    if choice not in ("auto", "dense", "sparse"):
        raise ValueError(f"env.jacobian must be auto, dense or sparse, not {choice!r}")
    if choice == "auto":
        return "sparse" if (backend or jax.default_backend()) == "cpu" else "dense"
    return choice


def _with_jacobian(m: mujoco.MjModel, choice: str) -> mujoco.MjModel:
    if mjx_jacobian(choice) == "dense":
        return m
    m = copy.copy(m)
    m.opt.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    return m


PRECISIONS = ("highest", "float32", "high", "tensorfloat32", "bfloat16", "fastest", "default")


def physics_precision(choice: str):
    """The context the MJX physics is traced in: ``jax.default_matmul_precision(choice)``, or
    JAX's default for ``"default"``."""
    if choice not in PRECISIONS:
        raise ValueError(f"env.physics_precision must be one of {PRECISIONS}, not {choice!r}")
    return contextlib.nullcontext() if choice == "default" else jax.default_matmul_precision(choice)


def _in_physics_precision(method):
    """Trace ``method`` (physics, touch geometry, observation) at ``env.physics_precision``."""
    @functools.wraps(method)
    def traced(self, *args, **kwargs):
        with self._precision():
            return method(self, *args, **kwargs)
    return traced


class TouchEnv:
    """Tap or swipe on the simulated phone. ``reset``/``step`` are pure and jittable.

    ``worlds``: under ``impl="warp"``, how many environments one ``vmap`` steps together.
    MuJoCo Warp keeps one contact buffer for all of them (``naconmax`` slots), sized here to
    ``worlds * contacts_per_world``; without it MuJoCo Warp's default (48 slots in all) holds
    the contacts of only a few worlds. ``env.naconmax`` overrides it. Ignored under ``jax``."""

    def __init__(self, config: config_dict.ConfigDict | None = None, worlds: int | None = None):
        cfg = config if config is not None else default_config()
        if cfg.operator not in OPERATORS:
            raise ValueError(f"operator must be one of {OPERATORS}, not {cfg.operator!r}")
        if cfg.reward.style not in reward.STYLE_ERROR_WEIGHT:
            raise ValueError(f"style must be one of {tuple(reward.STYLE_ERROR_WEIGHT)}, "
                             f"not {cfg.reward.style!r}")
        n_sub = cfg.ctrl_dt / cfg.sim_dt
        if abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
            raise ValueError(f"ctrl_dt ({cfg.ctrl_dt}) must be a multiple of sim_dt ({cfg.sim_dt})")
        physics_precision(cfg.get("physics_precision", "highest"))   # validates
        self.config = cfg
        self.operator = cfg.operator
        self.n_substeps = int(round(n_sub))
        self.n_steps = int(round(cfg.episode_seconds / cfg.ctrl_dt))
        self.scene_config = scene_config(cfg)
        phone = self.scene_config.phone
        _check_focus(cfg, (phone.screen_w_mm / 2, phone.screen_h_mm / 2))
        self.mj_model = scene.mjx_model(self.scene_config)
        self.index = scene.scene_index(self.mj_model)
        self.phone = self.scene_config.phone
        self.screen = touch.Screen.from_scene(self.index, self.phone)
        if cfg.impl not in IMPLS:
            raise ValueError(f"env.impl must be one of {IMPLS}, not {cfg.impl!r}")
        # impl="cpu": the physics steps in CPU MuJoCo on the host (l2m_jax.host_physics); the
        # state is still MJX data (of the jax implementation), of which the step updates the
        # fields the environment reads
        self._mjx_impl = "jax" if cfg.impl == "cpu" else cfg.impl
        self._physics_model = _with_jacobian(self.mj_model, cfg.get("jacobian", "auto"))
        self.mjx_model = mjx.put_model(self._physics_model, impl=self._mjx_impl)
        self._host = self._host_physics(cfg) if cfg.impl == "cpu" else None
        self.contacts_per_world = max_contacts(self.mj_model)
        self.naconmax = _naconmax(cfg, worlds, self.contacts_per_world)
        self.levels = curriculum.level_table(cfg.curriculum.levels)
        self.weights = reward.weights(cfg.reward, self.operator)
        self.scale = reward.shaping_scale(cfg.reward, self.operator, self.n_steps)
        idx = self.index
        if self.mj_model.na != idx.nu or not np.array_equal(self.mj_model.actuator_actadr,
                                                              np.arange(idx.nu)):
            raise ValueError("every actuator must be a muscle with one activation state")
        self._masked = jnp.asarray(idx.masked)
        self._mask_u = jnp.asarray(idx.mask_u, jnp.float32)
        self._free = jnp.asarray(idx.free_actuators)
        self._fmax = jnp.asarray(idx.fmax, jnp.float32)
        adr, lo, hi, _ = measures.joint_ranges(self.mj_model)   # for the range excess
        self._range = (jnp.asarray(adr), jnp.asarray(lo, jnp.float32), jnp.asarray(hi, jnp.float32))
        adr, lo, hi, _ = measures.posture_joints(self.mj_model)  # for the joint-limit cost
        self._posture = (jnp.asarray(adr), jnp.asarray(lo, jnp.float32), jnp.asarray(hi, jnp.float32))
        margin = cfg.reward.get("limit_margin_deg", 5.0)
        if not margin > 0:
            raise ValueError(f"env.reward.limit_margin_deg must be > 0, not {margin}")
        self._limit_margin = float(np.radians(margin))
        end = cfg.reward.get("end_at_limit", None)
        if end is not None and not 0.0 < end <= 1.0:
            raise ValueError(f"env.reward.end_at_limit must be in (0, 1] or None, not {end}")
        self._end_at_limit = end
        past = cfg.reward.get("end_past_range_deg", None)
        if past is not None and not past > 0:
            raise ValueError(f"env.reward.end_past_range_deg must be > 0 or None, not {past}")
        self._end_past_range = past
        self._guide = self._guide_table(cfg) if self.weights["posture_guide"] > 0 else None
        self.rest_u = rest.rest_u(self.scene_config, cfg.rest_control)
        self._rest = self._rest_data()
        start_prob = cfg.start.prob if cfg.get("start") else 0.0
        if not 0.0 <= start_prob <= 1.0:
            raise ValueError(f"env.start.prob must be in [0, 1], not {start_prob}")
        self._starts = self._start_data() if start_prob > 0 else None
        self._layout = config_layout(idx.nu, cfg)

    # ---------------------------------------------------------------- sizes
    @property
    def action_size(self) -> int:
        return int(self.index.free_actuators.size)

    @property
    def observation_size(self) -> int:
        return int(sum(self._layout.values()))

    @property
    def dt(self) -> float:
        return self.config.ctrl_dt

    # ---------------------------------------------------------------- rest state
    def rest_mjdata(self) -> mujoco.MjData:
        """CPU MjData of the rest state: start pose, zero velocity, activations at the
        excitation of the rest control state (steady state; :mod:`l2m_jax.rest`)."""
        m, idx = self.mj_model, self.index
        d = mujoco.MjData(m)
        d.qpos[:] = idx.start_qpos
        d.act[:] = control.control_map(self.rest_u)
        d.ctrl[:] = control.control_map(self.rest_u)
        mujoco.mj_forward(m, d)
        return d

    @_in_physics_precision
    def _rest_data(self):
        """The rest state as MJX data (made with ``make_data`` so that both implementations,
        jax and warp, get the field layout they expect under ``vmap``)."""
        cpu = self.rest_mjdata()
        # warp sizes its buffers (the constraint Jacobian) by the model's jacobian setting: the
        # data must come from the model that was put on the device (on the CPU, sparse), or
        # its kernels write past them. (The jax implementation keeps the layout it always had.)
        like = self._physics_model if self.config.impl == "warp" else self.mj_model
        sizes = {} if self.naconmax is None else {"naconmax": self.naconmax}
        d = mjx.make_data(like, impl=self._mjx_impl, **sizes)
        d = d.replace(qpos=jnp.asarray(cpu.qpos, jnp.float32), act=jnp.asarray(cpu.act, jnp.float32),
                      ctrl=jnp.asarray(cpu.ctrl, jnp.float32))
        return jax.jit(mjx.forward)(self.mjx_model, d)

    @_in_physics_precision
    def _start_data(self):
        """The fresh episodes' starts as one table: MJX data and control states with a leading
        axis, row 0 the rest state, rows 1.. the start postures (l2m_jax.starts)."""
        cfg, idx = self.config, self.index
        if cfg.impl == "warp":
            raise ValueError("env.start.prob > 0 is not supported under impl='warp' (its data "
                             "buffers are shared across worlds); use impl='jax'")
        sc = self.scene_config
        path = cfg.start.postures or starts.default_path(sc.posture, sc.hand)
        qpos, act = starts.load(path, self.mj_model)
        u = rest.control_state(act, idx.masked, idx.mask_u)
        ctrl = control.control_map(u)

        def one(q, a, c):
            d = self._rest.replace(qpos=q, qvel=jnp.zeros_like(self._rest.qvel), act=a, ctrl=c)
            return mjx.forward(self.mjx_model, d)

        data = jax.jit(jax.vmap(one))(jnp.asarray(qpos, jnp.float32),
                                      jnp.asarray(act, jnp.float32),
                                      jnp.asarray(ctrl, jnp.float32))
        data = jax.tree_util.tree_map(lambda r, s: jnp.concatenate([r[None], s]), self._rest, data)
        return data, jnp.concatenate([jnp.asarray(self.rest_u)[None], jnp.asarray(u)])

    # ---------------------------------------------------------------- tasks
    def _sample_task(self, key, level):
        """Target (phone frame, mm), button diameter (mm) and, for swipes, the end point."""
        cfg = self.config
        diff = curriculum.difficulty(self.levels, level)
        k_w, k_x, k_y, k_dir, k_len = jax.random.split(key, 5)
        if cfg.target.width_mm is not None:
            width = jnp.float32(cfg.target.width_mm)
        else:
            width = jax.random.uniform(k_w, (), minval=diff.width_min_mm, maxval=diff.width_max_mm)
        half = jnp.asarray(self.screen.half_mm)
        if self.operator == "tap":
            room = half - width / 2 - cfg.target.margin_mm
            target = _grid_point(jnp.stack([k_x, k_y]), room, diff.grid_mm)
            if cfg.target.focus_prob > 0:
                use, point, lo, hi = _focus_draw(key, cfg.target, -room, room)
                target = jnp.where(use, _snap(point, diff.grid_mm, lo, hi), target)
            return target, width, target
        # swipe: a direction, a length that fits, a start such that the end is on the screen
        r = cfg.swipe.region_radius_mm
        room = half - r - cfg.target.margin_mm
        direction = jax.random.randint(k_dir, (), 0, 4)     # up, down, left, right
        unit = jnp.asarray(list(SWIPE_DIRECTIONS.values()), jnp.float32)[direction]
        max_len = swipe_max_length(room, unit, cfg.swipe.max_length_mm, jnp)
        length = jax.random.uniform(k_len, (), minval=cfg.swipe.min_length_mm, maxval=max_len)
        lo, hi = swipe_start_bounds(room, unit, length, jnp)
        start = lo + jax.random.uniform(k_x, (2,)) * (hi - lo)
        start = _snap(start, diff.grid_mm, lo, hi)
        if cfg.target.focus_prob > 0:   # the end in the box, among the ends this swipe can have
            use, end, _, _ = _focus_draw(key, cfg.target, lo + unit * length, hi + unit * length)
            start = jnp.where(use, _snap(end - unit * length, diff.grid_mm, lo, hi), start)
        return start, jnp.float32(2 * r), start + unit * length

    def _task_info(self, key, level):
        target, width, end = self._sample_task(key, level)
        return {"target_mm": target, "width_mm": width, "end_mm": end,
                "phase": jnp.int32(0), "task_level": jnp.asarray(level, jnp.int32)}

    # ---------------------------------------------------------------- reset / step
    @_in_physics_precision
    def reset(self, rng: jax.Array) -> State:
        level = jnp.int32(self.config.curriculum.start_level)
        return self._reset_from_rest(rng, level)

    def _reset_from_rest(self, rng, level) -> State:
        """A fresh episode: the rest pose, or with probability ``start.prob`` one of the start
        postures (drawn uniformly)."""
        rng, k_task = jax.random.split(rng)
        data, u = self._rest, jnp.asarray(self.rest_u)
        if self._starts is not None:
            rng, k_use, k_pick = jax.random.split(rng, 3)
            table, table_u = self._starts
            pick = jax.random.randint(k_pick, (), 1, table_u.shape[0])
            i = jnp.where(jax.random.uniform(k_use) < self.config.start.prob, pick, 0)
            data, u = jax.tree_util.tree_map(lambda x: x[i], table), table_u[i]
        tip = data.site_xpos[self.index.fingertip_site]
        info = {
            "rng": rng,
            "u": u,
            "step": jnp.int32(0),
            "level": level,
            "contact": jnp.bool_(False),
            "tip_pos": tip, "tip_vel": jnp.zeros(3), "tip_acc": jnp.zeros(3),
            "errors": jnp.int32(0),
            "fatigue": jnp.float32(0.0),
            "truncation": jnp.float32(0.0),
            "chained": jnp.bool_(False),
            **self._task_info(k_task, level),
            **_zero_episode_stats(),
        }
        info = jax.tree_util.tree_map(jnp.asarray, info)
        obs = self._observation(data, info, touch_state=jnp.int32(touch.NONE))
        return State(data=data, obs=obs, reward=jnp.float32(0.0), done=jnp.float32(0.0),
                     metrics=_zero_metrics(), info=info)

    @_in_physics_precision
    def step(self, state: State, action: jax.Array) -> State:
        stepped, aux = self.advance(state, action)
        return self._maybe_restart(stepped, aux["done"], aux["success"] & aux["finite"],
                                   aux["k_reset"], aux["k_chain"])

    @_in_physics_precision
    def advance(self, state: State, action: jax.Array):
        """One control step without the restart of ended episodes (:meth:`step` adds it).
        Returns the new state and a dict of what happened (touch reading, events)."""
        cfg, idx = self.config, self.index
        info = state.info
        rng, k_noise, k_reset, k_chain = jax.random.split(info["rng"], 4)
        action = jnp.clip(action, -1.0, 1.0)
        if cfg.noise.enabled:
            z_sdn, z_cn = noise.draw(k_noise, action.shape)
            action = noise.apply(action, z_sdn, z_cn, cfg.noise.k_sdn, cfg.noise.k_cn, xp=jnp)
        delta = control.expand_action(action, self._free, idx.nu, xp=jnp)
        u = control.integrate(info["u"], delta, self._masked, self._mask_u, xp=jnp)
        ctrl = control.control_map(u, xp=jnp)
        data, overflow = self._physics(state.data, ctrl)

        finite = (jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
                  & jnp.all(jnp.isfinite(data.act)))
        tip = jnp.where(finite, data.site_xpos[idx.fingertip_site], info["tip_pos"])
        vel = (tip - info["tip_pos"]) / cfg.ctrl_dt
        acc = (vel - info["tip_vel"]) / cfg.ctrl_dt
        jerk = (acc - info["tip_acc"]) / cfg.ctrl_dt
        # the first steps after a (re)start have no velocity history: no jerk
        jerk = jnp.where(info["step"] >= 2, jerk, 0.0)

        # an episode keeps the difficulty it was drawn at; a level change applies from the next
        diff = curriculum.difficulty(self.levels, info["task_level"])
        tol = diff.tolerance_mm if cfg.target.tolerance_mm is None else cfg.target.tolerance_mm
        t = self._touch(tip, info, tol)
        ev = self._events(t, info, tip, tol, diff.stage)
        near = self._near_limit(data.qpos)
        excess = jnp.where(finite, self._range_excess(data.qpos), 0.0)
        ev = self._end_leaning(ev, near, excess)

        # reward terms
        goal_world = self._goal_world(info, ev["phase"])
        bottom = tip - self.config.scene.fingertip_radius * self.screen.rot[:, 2]
        dist = jnp.where(ev["phase"] == 1,
                         jnp.linalg.norm(t.raw_mm - info["end_mm"]) / 1000.0,
                         jnp.linalg.norm(bottom - goal_world))
        act_free = data.act[self._free]
        guide_dev = self._guide_deviation(data.qpos, info, ev["phase"])
        raw = reward.terms(dist, act_free, ev["wrong_contact"], jerk, cfg.reward, near, guide_dev)
        shaping, weighted, worst = reward.combine(raw, diff.stage, self.weights, self.scale)
        steps_left = (self.n_steps - (info["step"] + 1)).astype(jnp.float32)
        # (a wrong touch-down that ends the tap, end_on_wrong_touch, is charged the terminal
        # -1000 only: charging the skipped steps too would make touching down riskier than
        # timing out)
        early_fail = ev["oob"] | ev["swipe_broken"] | ev["limit_end"] | ~finite
        terminal = cfg.reward.terminal * (ev["success"].astype(jnp.float32)
                                          - (ev["failure"] | ~finite).astype(jnp.float32))
        r = shaping + terminal - jnp.where(early_fail, worst * steps_left, 0.0)
        r = jnp.where(jnp.isfinite(r), r, -cfg.reward.terminal)
        done = ev["success"] | ev["failure"] | ~finite

        fatigue = info["fatigue"] + cfg.ctrl_dt * effort_rate(data.actuator_force[self._free],
                                                              self._fmax[self._free], xp=jnp)
        fatigue = jnp.where(jnp.isfinite(fatigue), fatigue, 0.0)
        new_info = {
            **info, "rng": rng, "u": u, "step": info["step"] + 1, "contact": t.in_contact,
            "tip_pos": tip, "tip_vel": vel, "tip_acc": acc, "errors": ev["errors"],
            "fatigue": fatigue, "phase": ev["phase"], "contact_overflow": overflow,
            "range_excess_deg": excess,
        }
        new_info = _episode_stats(new_info, done, ev, r, finite)
        metrics = {
            **{f"reward/{k}": v for k, v in weighted.items()},
            **{f"term/{k}": v for k, v in raw.items()},
            "reward/terminal": terminal, "success": ev["success"].astype(jnp.float32),
            "timeout": ev["timeout"].astype(jnp.float32), "oob": ev["oob"].astype(jnp.float32),
            "wrong_touch": ev["wrong_down"].astype(jnp.float32),
            "nonfinite": (~finite).astype(jnp.float32),
            "stage": diff.stage.astype(jnp.float32), "level": info["task_level"].astype(jnp.float32),
            "distance": dist, "range_excess_deg": new_info["range_excess_deg"],
        }
        data = data.where(~finite, self._rest)          # (MJX's where: see _where_state)
        stepped = State(data=data, obs=jnp.zeros_like(state.obs), reward=r,
                        done=done.astype(jnp.float32), metrics=metrics, info=new_info)
        stepped = stepped.replace(obs=self._observation(data, new_info, t.state))
        aux = {"done": done, "success": ev["success"], "finite": finite, "touch": t,
               "oob": ev["oob"], "swipe_broken": ev["swipe_broken"], "timeout": ev["timeout"],
               "k_reset": k_reset, "k_chain": k_chain}
        return stepped, aux

    # ---------------------------------------------------------------- pieces
    def _near_limit(self, qpos):
        """Nearness of the posture's joints to their bounds (reward term ``joint_limit``)."""
        adr, lo, hi = self._posture
        near = measures.near_limit(qpos[adr], lo, hi, self._limit_margin, xp=jnp)
        return jnp.where(jnp.isfinite(near), near, 1.0)

    def _guide_table(self, cfg):
        """The posture guide's table (l2m_jax.guide), for a ``w_posture_guide`` > 0."""
        r = cfg.reward
        path = r.guide_postures or guide.default_path(self.scene_config.posture,
                                                      self.scene_config.hand)
        if not (r.guide_sigma_mm > 0 and r.guide_scale_deg > 0):
            raise ValueError(f"env.reward.guide_sigma_mm ({r.guide_sigma_mm}) and "
                             f"guide_scale_deg ({r.guide_scale_deg}) must be > 0")
        points, q = guide.load(path, self.mj_model)
        return (jnp.asarray(points, jnp.float32), jnp.asarray(q, jnp.float32),
                float(r.guide_sigma_mm), bool(r.guide_chained_only))

    def _guide_deviation(self, qpos, info, phase):
        """The posture's mean distance (rad) from the current goal's guide posture (the tap's
        target; a swipe's start, then its end), 0 where the guide does not apply: no guide, or
        an episode from rest under ``guide_chained_only``. None without a guide."""
        if self._guide is None:
            return None
        points, q, sigma, chained_only = self._guide
        target = guide.posture_for(goal_mm(info, phase, jnp), points, q, sigma, xp=jnp)
        dev = guide.deviation(qpos[self._posture[0]], target, xp=jnp)
        dev = jnp.where(jnp.isfinite(dev), dev, jnp.pi)
        if chained_only:
            dev = jnp.where(info["chained"], dev, 0.0)
        return dev

    def _end_leaning(self, ev, near, excess):
        """The training variants' end rules: with ``reward.end_at_limit``, a step whose posture
        leans that much on its bounds (mean nearness ``near``); with ``reward.end_past_range_deg``,
        a step with a joint that far past its range (``excess``, deg). Either ends the episode as
        a failure, charged as leaving the screen's bounds is (``limit_end``)."""
        leaned = jnp.bool_(False)
        if self._end_at_limit is not None:
            leaned = leaned | (jnp.mean(near) >= self._end_at_limit)
        if self._end_past_range is not None:
            leaned = leaned | (excess > self._end_past_range)
        leaned = leaned & ~ev["success"]
        return {**ev, "failure": ev["failure"] | leaned, "limit_end": leaned}

    def _range_excess(self, qpos):
        """The largest excess of a limited joint past its range (deg, 0 inside every range):
        MuJoCo's limits are soft and give way at a fast solver setting (docs/results.md item
        10); :func:`l2m_jax.measures.range_excess` is the same measure on the CPU replay."""
        adr, lo, hi = self._range
        if not adr.size:
            return jnp.float32(0.0)
        over = jnp.max(measures.past_range(qpos[adr], lo, hi, xp=jnp))
        return jnp.degrees(jnp.maximum(over, 0.0))

    def _host_physics(self, cfg) -> host_physics.HostPhysics:
        """CPU MuJoCo for ``impl="cpu"``: the replay's model of the same scene (its sizes and
        actuator order checked against the MJX model's)."""
        model = scene.cpu_model(self.scene_config)
        m = self.mj_model
        for k in ("nq", "nv", "nu", "na"):
            if getattr(model, k) != getattr(m, k):
                raise ValueError(f"impl='cpu': the CPU model's {k} ({getattr(model, k)}) is not "
                                 f"the MJX model's ({getattr(m, k)})")
        def actuators(x):
            return [mujoco.mj_id2name(x, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(x.nu)]

        if actuators(model) != actuators(m):
            raise ValueError("impl='cpu': the CPU model's actuators are not the MJX model's")
        site = scene.scene_index(model).fingertip_site
        return host_physics.HostPhysics(model, self.n_substeps, site,
                                        threads=cfg.get("host_threads"))

    def _physics(self, data, ctrl):
        """``n_substeps`` MJX steps. Also returns whether MuJoCo Warp's shared contact buffer
        overflowed in any of them (contacts past ``naconmax`` are dropped: wrong physics);
        always False under ``jax``, whose contact arrays are per world and of fixed size.
        Under ``impl="cpu"`` CPU MuJoCo takes the steps (:mod:`l2m_jax.host_physics`)."""
        data = data.replace(ctrl=ctrl)
        if self._host is not None:
            qpos, qvel, act, warm, tip, force = self._host(data.qpos, data.qvel, data.act,
                                                           data.qacc_warmstart, ctrl)
            site_xpos = data.site_xpos.at[self.index.fingertip_site].set(tip)
            data = data.replace(qpos=qpos, qvel=qvel, act=act, qacc_warmstart=warm,
                                site_xpos=site_xpos, actuator_force=force,
                                time=data.time + self.n_substeps * self.config.sim_dt)
            return data, jnp.float32(0.0)

        def body(carry, _):
            d, over = carry
            d = mjx.step(self.mjx_model, d)
            if self.config.impl == "warp":
                w = d._impl
                over = over | (w.nacon[0] > w.naconmax) | (w.ncollision[0] > w.naconmax)
            return (d, over), None

        (data, overflow), _ = jax.lax.scan(body, (data, jnp.bool_(False)), None,
                                           length=self.n_substeps)
        return data, overflow.astype(jnp.float32)

    def _precision(self):
        return physics_precision(self.config.get("physics_precision", "highest"))

    def _touch(self, tip, info, tol):
        radius = info["width_mm"] / 2 + tol
        return touch.sense(tip, self.config.scene.fingertip_radius, self.screen, info["contact"],
                           info["target_mm"], radius, self.config.touch_threshold_mm, xp=jnp)

    def _events(self, t: touch.Touch, info, tip, tol, stage):
        # the training variant ending a tap at a wrong touch-down counts from stage 2, where the
        # wrong-contact term does; off (the paper's task) it adds nothing to the graph
        end_wrong = False
        if self.operator == "tap" and self.config.reward.get("end_on_wrong_touch", False):
            end_wrong = stage >= 2
        return task_events(self.operator, t, info, touch.to_phone(tip, self.screen, jnp), tol,
                           self.n_steps, self.config.bounds, xp=jnp, end_on_wrong_down=end_wrong)

    def _goal_world(self, info, phase):
        return goal_world(info, phase, self.screen, xp=jnp)

    def _phone_mm_to_world(self, p_mm):
        return phone_mm_to_world(p_mm, self.screen, xp=jnp)

    @_in_physics_precision
    def _observation(self, data, info, touch_state):
        return observation(self._layout, data.act, info, touch_state, self.screen,
                           self.operator, self.n_steps, xp=jnp,
                           tip_radius=self.config.scene.fingertip_radius)

    @staticmethod
    def continue_with(info: dict, task: dict) -> dict:
        """``info`` for a new task (target, width, end, phase, level) performed from where the
        body is now: the episode counters start again, the body and control state carry over."""
        return {**info, **task, "step": jnp.int32(0), "errors": jnp.int32(0),
                "fatigue": jnp.float32(0.0), "tip_acc": jnp.zeros(3)}

    def _maybe_restart(self, state: State, done, success, k_reset, k_chain) -> State:
        """Start the next episode inside ``step`` where this one ended."""
        info = state.info
        fresh = self._reset_from_rest(k_reset, info["level"])
        chain = success & (jax.random.uniform(k_chain) < self.config.chain_prob)
        # chained: keep the body and its control state, draw a new task
        chained_info = {**self.continue_with(info, self._task_info(k_chain, info["level"])),
                        "chained": jnp.bool_(True)}
        chained = state.replace(info=chained_info)
        chained = chained.replace(obs=self._observation(state.data, chained_info,
                                                        jnp.where(info["contact"], touch.ELSEWHERE,
                                                                  touch.NONE)))
        restarted = self._where_state(~chain, fresh, chained)
        # keep this step's reward/done/metrics and the episode statistics
        keep = {k: info[k] for k in _EPISODE_STAT_KEYS}
        restarted = restarted.replace(
            reward=state.reward, done=state.done, metrics=state.metrics,
            info={**restarted.info, **keep, "rng": info["rng"]})
        return self._where_state(done, restarted, state)

    @staticmethod
    def _where_state(cond, a: State, b: State) -> State:
        """``where(cond, a, b)`` over states, the physics through MJX's ``Data.where``: under
        ``impl="warp"`` the contact and constraint buffers are shared by all worlds (not
        batched) and stay ``b``'s, the data just stepped (a ``tree_map`` over them inside
        ``vmap`` leaks a tracer out of MJX's warp FFI); under ``jax`` it is the plain ``where``."""
        data = b.data.where(cond, a.data)
        return _tree_where(cond, a.replace(data=None), b.replace(data=None)).replace(data=data)


# ------------------------------------------------------------------------ helpers
def max_contacts(m: mujoco.MjModel) -> int:
    """The most contacts one world of this scene can have at once: what MJX's jax
    implementation allocates per world (its contact arrays have this fixed size; the scene's
    contacts are explicit pairs, fingertip-screen and fingertip-table)."""
    return int(mjx.make_data(m, impl="jax")._impl.ncon)


def _naconmax(cfg, worlds, per_world) -> int | None:
    if cfg.impl != "warp":
        return None
    if cfg.get("naconmax") is not None:
        return int(cfg.naconmax)
    if worlds is None:
        return None                       # MuJoCo Warp's default; the step reports overflow
    if worlds < 1:
        raise ValueError(f"worlds must be at least 1, not {worlds}")
    return int(worlds) * per_world


_EPISODE_STAT_KEYS = ("ep_done", "ep_success", "ep_length", "ep_errors", "ep_return",
                      "ep_return_acc", "ep_nonfinite", "ep_timeout", "ep_limit_end",
                      "ep_current", "contact_overflow", "range_excess_deg")


def _zero_episode_stats() -> dict:
    return {"ep_done": jnp.float32(0.0), "ep_success": jnp.float32(0.0),
            "ep_length": jnp.float32(0.0), "ep_errors": jnp.float32(0.0),
            "ep_return": jnp.float32(0.0), "ep_return_acc": jnp.float32(0.0),
            "ep_nonfinite": jnp.float32(0.0), "ep_timeout": jnp.float32(0.0),
            "ep_limit_end": jnp.float32(0.0), "ep_current": jnp.float32(0.0),
            # MuJoCo Warp's shared contact buffer overflowed this step (never under jax)
            "contact_overflow": jnp.float32(0.0),
            # this step's largest excess of a joint past its range (deg; a per-step measure,
            # kept with the episode statistics so that the step that ends an episode keeps it)
            "range_excess_deg": jnp.float32(0.0)}


def _episode_stats(info, done, ev, r, finite) -> dict:
    """Per-episode statistics written on the step an episode ends (read by the trainer)."""
    acc = info["ep_return_acc"] + r
    return {**info,
            "ep_done": done.astype(jnp.float32),
            "ep_success": jnp.where(done, ev["success"].astype(jnp.float32), 0.0),
            "ep_length": jnp.where(done, info["step"].astype(jnp.float32), 0.0),
            "ep_errors": jnp.where(done, ev["errors"].astype(jnp.float32), 0.0),
            "ep_return": jnp.where(done, acc, 0.0),
            "ep_return_acc": jnp.where(done, 0.0, acc),
            "ep_nonfinite": (~finite).astype(jnp.float32),
            "ep_timeout": jnp.where(done, ev["timeout"].astype(jnp.float32), 0.0),
            "ep_limit_end": ev["limit_end"].astype(jnp.float32),
            # the episode was drawn at the current curriculum level (the switch rule counts these)
            "ep_current": (done & (info["task_level"] == info["level"])).astype(jnp.float32)}


def _zero_metrics() -> dict:
    z = jnp.float32(0.0)
    m = {f"reward/{k}": z for k in reward.TERMS}
    m.update({f"term/{k}": z for k in reward.TERMS})
    m.update({k: z for k in ("reward/terminal", "success", "timeout", "oob", "wrong_touch",
                             "nonfinite", "stage", "level", "distance", "range_excess_deg")})
    return m


def _tree_where(cond, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(cond, x, y), a, b)


def _check_focus(cfg, half_mm) -> None:
    """Validate target.focus_prob / focus_box_mm against the screen (half extents, mm)."""
    t = cfg.target
    if not 0.0 <= t.focus_prob <= 1.0:
        raise ValueError(f"target.focus_prob must be in [0, 1], not {t.focus_prob}")
    if t.focus_prob == 0:
        return
    box = t.focus_box_mm
    if box is None or len(box) != 4 or not all(np.isfinite(v) for v in box):
        raise ValueError(f"target.focus_prob = {t.focus_prob} needs target.focus_box_mm = "
                         f"(x0, y0, x1, y1) in mm, not {box!r}")
    x0, y0, x1, y1 = box
    if x0 > x1 or y0 > y1:
        raise ValueError(f"target.focus_box_mm {tuple(box)}: needs x0 <= x1 and y0 <= y1")
    hx, hy = half_mm
    if x1 < -hx or x0 > hx or y1 < -hy or y0 > hy:
        raise ValueError(f"target.focus_box_mm {tuple(box)} lies off the "
                         f"{2 * hx:g} x {2 * hy:g} mm screen")


def _focus_draw(key, target_cfg, lo, hi):
    """The focus box's draw (``target.focus_prob`` > 0): whether this task uses it, a point
    uniform in ``focus_box_mm`` clipped to ``[lo, hi]``, and that clipped box. Keys of their
    own (folded from ``key``), so that the unfocused draws stay as without a box."""
    k_use, k_box = jax.random.split(jax.random.fold_in(key, 1))
    box = jnp.asarray(target_cfg.focus_box_mm, jnp.float32)
    b_lo, b_hi = jnp.clip(box[:2], lo, hi), jnp.clip(box[2:], lo, hi)
    point = b_lo + jax.random.uniform(k_box, (2,)) * (b_hi - b_lo)
    return jax.random.uniform(k_use) < target_cfg.focus_prob, point, b_lo, b_hi


def _grid_point(keys, room, grid_mm):
    """A uniformly drawn point of the grid of pitch ``grid_mm`` centred on the screen, within
    ``[-room, room]`` (a grid coarser than the room collapses to the centre)."""
    n = jnp.floor(2 * room / grid_mm) + 1
    i = jnp.floor(jax.vmap(lambda k: jax.random.uniform(k))(keys) * n)
    return (i - (n - 1) / 2) * grid_mm


def _snap(p, grid_mm, lo, hi):
    return jnp.clip(jnp.round(p / grid_mm) * grid_mm, lo, hi)
