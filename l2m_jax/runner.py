"""CPU MuJoCo replay of the touch environment, driven by exported policies (numpy only, no JAX).

The runner steps the same scene as the MJX environment (:func:`l2m_jax.scene.cpu_model`, the
visual model: same bodies, masses and inertias as the MJX model) with the same control map,
motor noise, touch sensor, task events and observation (shared functions in
:mod:`l2m_jax.env`, evaluated with numpy). One call of :meth:`Runner.run` performs one motor
operator -- a tap or a swipe -- from a given body state, and returns its trajectory, the body
state it ends in (so that the next operator can start there) and the outcome.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import mujoco
import numpy as np
from ml_collections import config_dict

from l2m_jax import config as config_lib
from l2m_jax import control, measures, noise, rest, scene, task as task_lib, touch
from l2m_jax.policy import Policy


@dataclasses.dataclass
class BodyState:
    """What carries over from one motor operator to the next."""

    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray
    u: np.ndarray
    tip_pos: np.ndarray
    tip_vel: np.ndarray
    in_contact: bool = False

    def copy(self) -> "BodyState":
        return dataclasses.replace(self, qpos=self.qpos.copy(), qvel=self.qvel.copy(),
                                   act=self.act.copy(), u=self.u.copy(),
                                   tip_pos=self.tip_pos.copy(), tip_vel=self.tip_vel.copy())


# The constraint solver's settings a Runner may override, and MuJoCo's own default (Newton, 100
# iterations, 50 line-search, tolerance 1e-8): converged. The policies were trained at 4 / 8 /
# 1e-6, which is not converged once the arm presses on the phone or on a joint's limit.
SOLVER_KEYS = ("iterations", "ls_iterations", "tolerance")
MUJOCO_SOLVER = {"iterations": 100, "ls_iterations": 50, "tolerance": 1e-8}
# The replay solvers by name (``--solver`` of the experiments and of ``l2m synthesize``):
# the policies' own setting, or MuJoCo's converged default.
REPLAY_SOLVERS = {"trained": None, "mujoco": MUJOCO_SOLVER}


@dataclasses.dataclass
class Task:
    """One motor operator to perform (phone frame, mm)."""

    operator: str                      # tap | swipe
    target_mm: tuple[float, float]
    width_mm: float
    end_mm: tuple[float, float] | None = None   # swipe end (defaults to target)
    box_mm: tuple[float, float, float, float] | None = None  # UI box for hit/miss (optional)
    tolerance_mm: float = 0.0


@dataclasses.dataclass
class Trajectory:
    """Per control step (rate 1 / ctrl_dt) records of one operator."""

    t: np.ndarray              # (T,) s since the operator started
    tip: np.ndarray            # (T, 3) fingertip sphere centre, world (m)
    tip_phone: np.ndarray      # (T, 3) same in the phone frame (m)
    qpos: np.ndarray           # (T, nq)
    act: np.ndarray            # (T, nu) muscle activations
    force: np.ndarray          # (T, nu) actuator forces (N)
    in_contact: np.ndarray     # (T,) bool
    point_mm: np.ndarray       # (T, 2) sensed contact point (NaN when not in contact)
    contact_state: np.ndarray  # (T,) int, touch.NONE / ON_TARGET / ELSEWHERE
    touch_down: np.ndarray     # (T,) bool
    touch_up: np.ndarray       # (T,) bool


@dataclasses.dataclass
class Outcome:
    success: bool
    reason: str                # success | timeout | out_of_bounds | swipe_broken | nonfinite
    steps: int
    errors: int                # touch-downs off the target before success
    first_down_step: int | None
    first_down_mm: tuple[float, float] | None
    success_step: int | None


def replay_config(policies: dict[str, Policy], posture: str | None = None,
                  solver: dict | None = None):
    """The environment config a replay of ``policies`` runs: the one they were trained on
    (they must agree on hand model, solver type and control step), with ``posture`` and the
    ``solver`` entries (:data:`SOLVER_KEYS`) overridden. Its solver entries are the first
    policy's; the policies may differ in them (a swipe trained at 8 / 16 beside taps at 4 / 8):
    each operator replays at its own (:func:`operator_solver`). Used by :class:`Runner` and by
    the MJX synthesis backend (:class:`l2m_jax.batched.BatchedRunner`)."""
    if not policies:
        raise ValueError("a replay needs at least one policy")
    first = next(iter(policies.values()))
    trained = env_config_of(first.env_config)
    for name, pol in policies.items():
        other = env_config_of(pol.env_config)
        for key in ("hand", "solver"):
            if other.scene[key] != trained.scene[key]:
                raise ValueError(f"policy {name!r} was trained with scene.{key}="
                                 f"{other.scene[key]!r}, others with {trained.scene[key]!r}")
        if other.ctrl_dt != trained.ctrl_dt:
            raise ValueError(f"policy {name!r} has ctrl_dt {other.ctrl_dt}, others "
                             f"{trained.ctrl_dt}")
    if posture is not None:
        trained.scene.posture = posture
    if solver:
        unknown = set(solver) - set(SOLVER_KEYS)
        if unknown:
            raise ValueError(f"solver: unknown entries {sorted(unknown)}; one of {SOLVER_KEYS}")
        trained.scene.update(solver)
    return trained


class Runner:
    """Runs motor operators on the CPU with exported policies.

    Args:
      policies: operator name ("tap", "swipe") -> :class:`~l2m_jax.policy.Policy`. All must
        have been trained on the same scene (posture, hand model, control step).
      posture: override the posture the policies were trained on (e.g. evaluate a flat policy
        on the handheld phone).
      solver: override the constraint solver's settings the policies were trained with, a
        dict of ``scene`` entries (``iterations``, ``ls_iterations``, ``tolerance``), e.g.
        :data:`MUJOCO_SOLVER`, MuJoCo's own converged default (docs/results.md item 10).
    """

    def __init__(self, policies: dict[str, Policy], posture: str | None = None,
                 solver: dict | None = None):
        self.policies = policies
        self.config = replay_config(policies, posture=posture, solver=solver)
        # each operator steps at the solver it was trained with (or the override, for all)
        self.solvers = {name: operator_solver(pol, solver) for name, pol in policies.items()}
        cfg = self.config
        self.scene_config = config_lib.scene_config(cfg)
        self.model = scene.cpu_model(self.scene_config)
        self.index = scene.scene_index(self.model)
        self.screen = touch.Screen.from_scene(self.index, self.scene_config.phone)
        self.data = mujoco.MjData(self.model)
        self.joint_ranges = measures.joint_ranges(self.model)   # for measures.range_excess
        self.n_substeps = int(round(cfg.ctrl_dt / cfg.sim_dt))
        self.n_steps = int(round(cfg.episode_seconds / cfg.ctrl_dt))
        self.rest_u = rest.rest_u(self.scene_config, cfg.rest_control)
        # each policy observes what it was trained on (e.g. with or without the goal offset)
        self.layouts = {name: task_lib.config_layout(self.index.nu, env_config_of(pol.env_config))
                        for name, pol in policies.items()}
        for name, pol in policies.items():
            if pol.obs_size != sum(self.layouts[name].values()):
                raise ValueError(f"policy {name!r} expects {pol.obs_size} observations; "
                                 f"this scene gives {sum(self.layouts[name].values())}")

    # ------------------------------------------------------------- states
    def rest_state(self) -> BodyState:
        m, d, idx = self.model, self.data, self.index
        mujoco.mj_resetData(m, d)
        d.qpos[:] = idx.start_qpos
        d.act[:] = control.control_map(self.rest_u)
        d.ctrl[:] = d.act
        mujoco.mj_forward(m, d)
        return BodyState(qpos=d.qpos.copy(), qvel=d.qvel.copy(), act=d.act.copy(),
                         u=self.rest_u.copy(), tip_pos=d.site_xpos[idx.fingertip_site].copy(),
                         tip_vel=np.zeros(3))

    # ------------------------------------------------------------- one operator
    def run(self, task: Task, state: BodyState | None = None, *, rng: np.random.Generator
            | None = None, noise_draws: Callable[[int], tuple] | None = None,
            noise_on: bool | None = None, max_steps: int | None = None,
            stop_on_success: bool = True) -> tuple[Trajectory, BodyState, Outcome]:
        """Perform one operator.

        Args:
          task: what to do.
          state: body state to start from (default: rest).
          rng: numpy Generator for the motor noise (default: seeded 0).
          noise_draws: ``f(step) -> (z_sdn, z_cn)`` standard-normal draws, overriding ``rng``
            (tests feed the MJX environment's draws here).
          noise_on: motor noise on/off (default: as the policy was trained).
          max_steps: episode limit (default: the training limit, 2.5 s).
          stop_on_success: end at success (else run to ``max_steps``).
        """
        if task.operator not in self.policies:
            raise KeyError(f"no policy for operator {task.operator!r}; have "
                           f"{sorted(self.policies)}")
        pol = self.policies[task.operator]
        layout = self.layouts[task.operator]
        cfg = self.config
        m, d, idx = self.model, self.data, self.index
        for key, value in self.solvers[task.operator].items():
            setattr(m.opt, key, value)
        rng = rng if rng is not None else np.random.default_rng(0)
        noise_on = cfg.noise.enabled if noise_on is None else noise_on
        state = state.copy() if state is not None else self.rest_state()
        mujoco.mj_resetData(m, d)
        d.qpos[:], d.qvel[:], d.act[:] = state.qpos, state.qvel, state.act
        d.ctrl[:] = control.control_map(state.u)
        mujoco.mj_forward(m, d)
        info = {
            "step": 0, "phase": 0, "errors": 0, "u": state.u.astype(np.float32),
            "tip_pos": state.tip_pos.copy(), "tip_vel": state.tip_vel.copy(),
            "tip_acc": np.zeros(3), "fatigue": 0.0,
            "target_mm": np.asarray(task.target_mm, np.float32),
            "end_mm": np.asarray(task.end_mm if task.end_mm is not None else task.target_mm,
                                 np.float32),
            "width_mm": np.float32(task.width_mm),
        }
        contact = bool(state.in_contact)
        touch_state = touch.ELSEWHERE if contact else touch.NONE
        limit = max_steps or self.n_steps
        rec = {k: [] for k in ("tip", "qpos", "act", "force", "in", "pt", "cs", "down", "up")}
        outcome = None
        first_down = None
        success_step = None
        free, masked, mask_u = idx.free_actuators, idx.masked, idx.mask_u
        fmax = idx.fmax[free]
        for k in range(limit):
            obs = task_lib.observation(layout, d.act.astype(np.float32), info, touch_state,
                                       self.screen, task.operator, self.n_steps, xp=np,
                                       tip_radius=self.scene_config.fingertip_radius)
            a = np.clip(pol(obs), -1.0, 1.0)
            if noise_on:
                z_sdn, z_cn = (noise_draws(k) if noise_draws is not None
                               else noise.draw_numpy(rng, a.shape))
                a = noise.apply(a, np.asarray(z_sdn), np.asarray(z_cn), cfg.noise.k_sdn,
                                cfg.noise.k_cn)
            delta = control.expand_action(a, free, idx.nu)
            info["u"] = control.integrate(info["u"], delta, masked, mask_u).astype(np.float32)
            d.ctrl[:] = control.control_map(info["u"])
            for _ in range(self.n_substeps):
                mujoco.mj_step(m, d)
            finite = (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
                      and np.all(np.isfinite(d.act)))
            if not finite:
                outcome = Outcome(False, "nonfinite", k + 1, info["errors"], *_down(first_down),
                                  success_step)
                break
            tip = d.site_xpos[idx.fingertip_site].copy()
            vel = (tip - info["tip_pos"]) / cfg.ctrl_dt
            info["tip_acc"] = (vel - info["tip_vel"]) / cfg.ctrl_dt
            info["tip_pos"], info["tip_vel"] = tip, vel
            t = touch.sense(tip, cfg.scene.fingertip_radius, self.screen, contact,
                            info["target_mm"], task.width_mm / 2 + task.tolerance_mm,
                            cfg.touch_threshold_mm)
            ev = task_lib.task_events(task.operator, t, info, touch.to_phone(tip, self.screen),
                                     task.tolerance_mm, self.n_steps if max_steps is None
                                     else limit, cfg.bounds, xp=np)
            if bool(t.down) and first_down is None:
                first_down = (k, tuple(float(x) for x in t.point_mm))
            contact = bool(t.in_contact)
            touch_state = int(t.state)
            info["phase"], info["errors"] = int(ev["phase"]), int(ev["errors"])
            info["step"] = k + 1
            info["fatigue"] += cfg.ctrl_dt * float(task_lib.effort_rate(
                d.actuator_force[free], fmax, xp=np))
            rec["tip"].append(tip)
            rec["qpos"].append(d.qpos.copy())
            rec["act"].append(d.act.copy())
            rec["force"].append(d.actuator_force.copy())
            rec["in"].append(contact)
            rec["pt"].append(np.asarray(t.point_mm) if contact else np.full(2, np.nan))
            rec["cs"].append(touch_state)
            rec["down"].append(bool(t.down))
            rec["up"].append(bool(t.up))
            if bool(ev["success"]) and success_step is None:
                success_step = k
                if stop_on_success:
                    outcome = Outcome(True, "success", k + 1, info["errors"], *_down(first_down),
                                      success_step)
                    break
            if bool(ev["oob"]) or bool(ev["swipe_broken"]):
                outcome = Outcome(False, "out_of_bounds" if bool(ev["oob"]) else "swipe_broken",
                                  k + 1, info["errors"], *_down(first_down), success_step)
                break
        if outcome is None:
            ok = success_step is not None
            outcome = Outcome(ok, "success" if ok else "timeout", len(rec["tip"]),
                              info["errors"], *_down(first_down), success_step)
        n = len(rec["tip"])
        tips = np.asarray(rec["tip"]).reshape(n, 3)
        traj = Trajectory(
            t=(np.arange(n) + 1) * cfg.ctrl_dt, tip=tips,
            tip_phone=touch.to_phone(tips, self.screen) if n else tips,
            qpos=np.asarray(rec["qpos"]).reshape(n, idx.nq),
            act=np.asarray(rec["act"]).reshape(n, idx.nu),
            force=np.asarray(rec["force"]).reshape(n, idx.nu),
            in_contact=np.asarray(rec["in"], bool), point_mm=np.asarray(rec["pt"]).reshape(n, 2),
            contact_state=np.asarray(rec["cs"], np.int32), touch_down=np.asarray(rec["down"], bool),
            touch_up=np.asarray(rec["up"], bool))
        end = BodyState(qpos=d.qpos.copy(), qvel=d.qvel.copy(), act=d.act.copy(),
                        u=info["u"].copy(), tip_pos=info["tip_pos"].copy(),
                        tip_vel=info["tip_vel"].copy(), in_contact=contact)
        if outcome.reason == "nonfinite":
            end = self.rest_state()
        return traj, end, outcome


def _down(first_down):
    if first_down is None:
        return None, None
    return first_down[0], first_down[1]


def replay_scenes(pol: Policy) -> list[scene.SceneConfig]:
    """The scenes ``pol`` can be replayed in: its training scene, with either posture and with
    MuJoCo's converged solver (``--posture``, ``--solver mujoco``). ``mjcf/rest_hold.json``
    stores the rest state of each (l2m_jax.rest, tools/rest_hold.py)."""
    out = []
    for posture in (None, "flat", "handheld"):
        for solver in (None, MUJOCO_SOLVER):
            sc = config_lib.scene_config(replay_config({"op": pol}, posture, solver))
            if sc not in out:
                out.append(sc)
    return out


def operator_solver(pol: Policy, solver: dict | None = None) -> dict:
    """The constraint solver's settings (:data:`SOLVER_KEYS`) one policy replays at: ``solver``
    where given (e.g. :data:`MUJOCO_SOLVER`, for every operator alike), else the policy's own
    training setting."""
    own = env_config_of(pol.env_config).scene
    return {k: (solver or {}).get(k, own[k]) for k in SOLVER_KEYS}


def env_config_of(d: dict) -> config_dict.ConfigDict:
    """The environment config stored in a policy file, on top of today's defaults."""
    cfg = config_lib.default_config()
    _merge(cfg, d)
    for k, v in config_lib.LEGACY_SCENE.items():   # older files: the physics they were trained in
        if k not in d.get("scene", {}):
            cfg.scene[k] = v
    return cfg


def _merge(cfg, d):
    for k, v in d.items():
        if k not in cfg:
            continue
        if isinstance(v, dict) and isinstance(cfg[k], config_dict.ConfigDict):
            _merge(cfg[k], v)
        else:
            with cfg.ignore_type():
                cfg[k] = tuple(tuple(x) if isinstance(x, list) else x for x in v) \
                    if isinstance(v, list) else v
