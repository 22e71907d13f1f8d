"""Task logic shared by the MJX environment and the CPU runner: the observation, the task
events of one step, and the effort rate. Every function takes the array namespace ``xp``
(numpy by default; ``jax.numpy`` in :mod:`l2m_jax.env`), so both compute them with the same code.
"""

from __future__ import annotations

import numpy as np

from l2m_jax import numerics, touch

TAP, SWIPE = 0, 1


# observation layout: name -> size (nu for the activations)
def obs_layout(nu: int, with_time: bool, with_control: bool,
               with_goal_offset: bool = False) -> dict:
    layout = {"activation": nu, "tip_pos": 3, "tip_vel": 3, "goal_pos": 3, "next_goal_pos": 3,
              "distance": 1, "width": 1, "contact": 3, "fatigue": 1, "operator": 1}
    if with_time:
        layout["time"] = 1
    if with_control:
        layout["control"] = nu
    if with_goal_offset:
        layout["goal_offset"] = 3
    return layout


# the config entries that shape the observation (a policy's own, whatever its scene's)
OBS_KEYS = ("obs_time", "obs_control", "obs_goal_offset")


def config_layout(nu: int, cfg) -> dict:
    """The observation layout an environment config asks for."""
    return obs_layout(nu, cfg.obs_time, cfg.obs_control, cfg.obs_goal_offset)


# normalisation of positions (REFERENCE.md, "Observation"): world box -> [-1, 1]
POS_LO = np.array([-0.1, -0.37, 1.0], np.float32)
POS_HI = np.array([0.1, -0.12, 1.26], np.float32)


def normalise_pos(p, xp=np):
    return 2.0 * (p - POS_LO) / (POS_HI - POS_LO) - 1.0



# scale of the goal offset (``goal_offset``): tanh(offset / GOAL_OFFSET_MM), so 1 mm near the
# goal moves it by 0.1 (0.01 in the normalised world position) and it saturates beyond ~30 mm
GOAL_OFFSET_MM = 10.0


def goal_offset(tip_world, goal_world_pos, tip_radius, screen, xp=np):
    """The goal minus the fingertip's underside, phone frame (x, y along the screen, z along its
    normal; mm), squashed: ``tanh(offset / GOAL_OFFSET_MM)``. At a touch on the goal it is 0."""
    under = touch.to_phone(tip_world, screen, xp) * 1000.0
    under = under - xp.asarray([0.0, 0.0, tip_radius * 1000.0])
    goal = touch.to_phone(goal_world_pos, screen, xp) * 1000.0
    return numerics.functions(xp).tanh((goal - under) / GOAL_OFFSET_MM)


# Swipe directions in the phone frame, in the order the environment draws them.
SWIPE_DIRECTIONS = {"up": (0.0, 1.0), "down": (0.0, -1.0), "left": (-1.0, 0.0),
                    "right": (1.0, 0.0)}


def swipe_max_length(room, unit, max_length_mm, xp=np):
    """The longest swipe along the axis-aligned ``unit`` whose end regions both stay within
    ``room`` (half extents of where a region's centre may lie, mm), capped at ``max_length_mm``."""
    return xp.minimum(max_length_mm, 2 * xp.sum(xp.abs(unit) * room))


def swipe_start_bounds(room, unit, length, xp=np):
    """(lo, hi): where a swipe of ``length`` mm along ``unit`` may start with both end regions
    within ``room``."""
    return -room + xp.maximum(-unit * length, 0.0), room - xp.maximum(unit * length, 0.0)


def task_events(operator, t: touch.Touch, info, tip_phone, tol, n_steps, bounds, xp=np,
                end_on_wrong_down=False):
    """Task events of one step from the touch reading: success, failure, wrong contact, phase.

    ``info`` needs ``step`` (before this step), ``phase``, ``errors``, ``width_mm``, ``end_mm``;
    ``tip_phone`` is the fingertip in the phone frame (m). ``end_on_wrong_down`` (a training
    variant, not the paper's task: docs/training.md) makes a touch-down off the target a
    failure, so that only a first touch-down on the target succeeds."""
    step = info["step"] + 1
    timeout = step >= n_steps
    oob = xp.any(xp.abs(tip_phone) > xp.asarray(bounds))
    if operator == "tap":
        success = t.down & (t.state == touch.ON_TARGET)
        phase = info["phase"]
        broken = xp.zeros((), bool)
        wrong_contact = t.state == touch.ELSEWHERE
        wrong_down = t.down & (t.state == touch.ELSEWHERE)
    else:
        r = info["width_mm"] / 2 + tol
        starts = (info["phase"] == 0) & t.down & (t.state == touch.ON_TARGET)
        phase = xp.where(starts, 1, info["phase"])
        swiping = phase == 1
        broken = swiping & ~t.in_contact
        at_end = xp.linalg.norm(t.point_mm - info["end_mm"], axis=-1) <= r   # axis: no BLAS dot
        success = swiping & t.in_contact & at_end
        wrong_contact = xp.zeros((), bool)
        wrong_down = t.down & (t.state == touch.ELSEWHERE) & (info["phase"] == 0)
    success = success & ~oob
    failure = ~success & (timeout | oob | broken | (end_on_wrong_down & wrong_down))
    return {"success": success, "failure": failure, "timeout": timeout & ~success,
            "oob": oob, "swipe_broken": broken, "wrong_contact": wrong_contact,
            "wrong_down": wrong_down, "errors": info["errors"] + wrong_down.astype(xp.int32),
            "phase": phase}


def phone_mm_to_world(p_mm, screen, xp=np):
    p = xp.concatenate([xp.asarray(p_mm) / 1000.0, xp.zeros(1)])
    return touch.to_world(p, screen, xp)


def goal_mm(info, phase, xp=np):
    """The current goal in the phone frame (mm): the target (tap; swipe before contact) or the
    swipe's end point (during the swipe)."""
    return xp.where(phase == 1, info["end_mm"], info["target_mm"])


def goal_world(info, phase, screen, xp=np):
    """The current goal (:func:`goal_mm`) in the world frame."""
    return phone_mm_to_world(goal_mm(info, phase, xp), screen, xp)


def observation(layout, act, info, touch_state, screen, operator, n_steps, xp=np,
                tip_radius=0.006):
    """The observation vector (paper's POMDP; layout from :func:`obs_layout`)."""
    goal = goal_world(info, info["phase"], screen, xp)
    one_hot = (xp.arange(3) == touch_state).astype(xp.float32)
    parts = {
        "activation": act,
        "tip_pos": normalise_pos(info["tip_pos"], xp),
        "tip_vel": xp.clip(info["tip_vel"], -5.0, 5.0),
        "goal_pos": normalise_pos(goal, xp),
        "next_goal_pos": normalise_pos(phone_mm_to_world(info["end_mm"], screen, xp), xp),
        "distance": xp.linalg.norm(info["tip_pos"] - goal, axis=-1)[None] / 0.25,
        "width": xp.asarray(info["width_mm"])[None] / 20.0,
        "contact": one_hot,
        "fatigue": numerics.functions(xp).tanh(xp.asarray(info["fatigue"]))[None],
        "operator": xp.asarray([TAP if operator == "tap" else SWIPE], xp.float32),
        "time": (xp.asarray(info["step"]).astype(xp.float32) / n_steps)[None],
        "control": info["u"],
    }
    if "goal_offset" in layout:
        parts["goal_offset"] = goal_offset(info["tip_pos"], goal, tip_radius, screen, xp)
    obs = xp.concatenate([xp.ravel(xp.asarray(parts[k])).astype(xp.float32) for k in layout])
    return xp.where(xp.isfinite(obs), obs, 0.0)


def effort_rate(force, fmax, xp=np):
    """Consumed-endurance rate (%/s) of the most-loaded muscle (see :mod:`l2m_jax.effort`)."""
    f = 100.0 * xp.abs(force) / fmax
    e = 1236.5 / numerics.functions(xp).power(xp.maximum(f - 15.0, 1e-6), 0.618) - 72.5
    rate = xp.where(f > 15.0, 100.0 / xp.maximum(e, 1e-3), 0.0)
    return xp.max(rate)
