"""What the log cannot show: per-event measures of one simulated movement.

Definitions (docs/synthesis.md):

* **movement time** -- from lift-off to the first touch-down of the operator. Lift-off is the
  first touch-up when the operator starts with the finger on the screen (a chained movement),
  else the operator's start (the finger is already in the air).
* **time in contact** -- from that touch-down to the next touch-up (or the end of the record).
* **contact point** -- the sensed point (1.25 mm grid) of the first touch-down, phone-frame mm
  and screen pixels.
* **hit** -- the first touch-down lies in the target: the UI box when the plan has one, else the
  disc of the target diameter. For swipes: the swipe started in the start region and reached
  the end region in contact (the operator's success).
* **errors** -- touch-downs off the target before the successful one.
* **path length**, **peak speed** -- of the fingertip over the whole operator.
* **effort** -- Consumed Endurance (:mod:`l2m_jax.effort`) over the operator: total (%) and
  peak rate (%/s), from the policy-driven muscles.
* **range excess** -- how far a joint went past its anatomical range over the operator (deg, 0
  if none did), and which joint. MuJoCo's joint limits are soft, and at the solver setting
  the policies were trained with they give way by tens of degrees at the wrist when the arm
  reaches for the bottom of the screen (docs/results.md item 10): a movement with a large
  excess is not one a person makes.
"""

from __future__ import annotations

import numpy as np

from l2m_jax import effort, touch
from l2m_jax.analysis.velocity import path_length


def in_box(point_mm, box_mm) -> bool:
    x0, y0, x1, y1 = box_mm
    return bool(min(x0, x1) <= point_mm[0] <= max(x0, x1) and min(y0, y1) <= point_mm[1] <= max(y0, y1))


def joint_ranges(model) -> tuple:
    """The limited hinge joints of ``model``: (qpos addresses, lower, upper (rad), names)."""
    import mujoco
    j = np.flatnonzero(model.jnt_limited.astype(bool)
                       & (model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE))
    names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(i)) for i in j)
    return model.jnt_qposadr[j], model.jnt_range[j, 0], model.jnt_range[j, 1], names


def posture_joints(model) -> tuple:
    """The joints a posture chooses: the limited hinges that no joint coupling (``mjEQ_JOINT``)
    drives and that are not the hand's -- in myoArm the shoulder's elevation plane, elevation
    and rotation, the elbow, pronation, and the wrist's deviation and flexion. Same tuple as
    :func:`joint_ranges`."""
    import mujoco
    from l2m_jax import scene
    driven = {int(model.eq_obj1id[i]) for i in range(model.neq)
              if int(model.eq_type[i]) == int(mujoco.mjtEq.mjEQ_JOINT)}
    hand = set(scene.HAND_JOINTS) | {n + "_r" for n in scene.HAND_JOINTS}
    adr, lo, hi, names = joint_ranges(model)
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
    keep = np.array([j not in driven and n not in hand for j, n in zip(ids, names)], bool)
    return adr[keep], lo[keep], hi[keep], tuple(n for n, k in zip(names, keep) if k)


def near_limit(q, lo, hi, margin, xp=np):
    """How near each joint angle of ``q`` (..., joints) is to a bound of its range, in [0, 1]:
    0 at least ``margin`` (rad) inside it, rising linearly to 1 on the bound, 1 past it."""
    inside = xp.minimum(q - lo, hi - q)
    return xp.clip((margin - inside) / margin, 0.0, 1.0)


# A movement that takes a joint further than this past its range is flagged in the synthesis's
# summary (``past_range``). MuJoCo's joint limits are soft: at its own converged solver the
# shipped policies still take the wrist up to ~4 deg past (the limit's margin); at the solver
# they were trained with, 20-30 deg (docs/results.md item 10).
PAST_RANGE_DEG = 5.0


def past_range(q, lo, hi, xp=np):
    """How far each joint angle of ``q`` (..., joints) lies past its range ``[lo, hi]`` (rad;
    negative inside it). ``xp``: numpy, or jax.numpy in the training environment."""
    return xp.maximum(q - hi, lo - q)


def range_excess(qpos, ranges) -> tuple[float, str]:
    """The largest excess of a joint past its range over ``qpos`` (T, nq): degrees and the
    joint's name (0.0 and "" when every joint stayed inside its range)."""
    adr, lo, hi, names = ranges
    if len(qpos) == 0 or len(adr) == 0:
        return 0.0, ""
    over = past_range(np.asarray(qpos)[:, adr], lo, hi).max(axis=0)
    i = int(np.argmax(over))
    return (float(np.degrees(over[i])), names[i]) if over[i] > 0 else (0.0, "")


def event_measures(traj, outcome, task, screen, dt, fmax, select, started_in_contact,
                   ranges=None) -> dict:
    """Measures of one operator from its trajectory (:class:`l2m_jax.runner.Trajectory`);
    ``ranges``: :func:`joint_ranges` of the model, for the range excess."""
    n = len(traj.t)
    downs = np.flatnonzero(traj.touch_down)
    ups = np.flatnonzero(traj.touch_up)
    liftoff = 0
    if started_in_contact:
        liftoff = int(ups[0]) + 1 if ups.size else n
    first_down = next((int(i) for i in downs if i >= liftoff), None)
    row = {
        "operator": task.operator, "target_x_mm": task.target_mm[0], "target_y_mm": task.target_mm[1],
        "width_mm": task.width_mm, "success": bool(outcome.success), "end_reason": outcome.reason,
        "steps": n, "duration_s": n * dt, "errors": int(outcome.errors),
    }
    if first_down is not None:
        p = traj.point_mm[first_down]
        px = touch.mm_to_pixel(np.asarray(p), screen)
        up_after = ups[ups > first_down]
        contact_end = int(up_after[0]) if up_after.size else n
        row.update({
            "movement_time_s": (first_down - liftoff + 1) * dt,
            "contact_time_s": (contact_end - first_down) * dt,
            "contact_x_mm": float(p[0]), "contact_y_mm": float(p[1]),
            "contact_x_px": float(px[0]), "contact_y_px": float(px[1]),
            "contact_error_mm": float(np.linalg.norm(np.asarray(p) - np.asarray(task.target_mm))),
        })
        if task.operator == "tap":
            if task.box_mm is not None:
                row["hit"] = in_box(p, task.box_mm)
            else:
                row["hit"] = bool(row["contact_error_mm"] <= task.width_mm / 2)
        else:
            row["hit"] = bool(outcome.success)
    else:
        row.update({k: np.nan for k in ("movement_time_s", "contact_time_s", "contact_x_mm",
                                        "contact_y_mm", "contact_x_px", "contact_y_px",
                                        "contact_error_mm")})
        row["hit"] = False
    if n >= 2:
        row["path_length_mm"] = path_length(traj.tip) * 1000
        row["peak_speed_mps"] = float(np.linalg.norm(np.diff(traj.tip, axis=0), axis=1).max() / dt)
    else:
        row["path_length_mm"], row["peak_speed_mps"] = 0.0, 0.0
    ce = effort.consumed_endurance(traj.force, fmax, dt, select=select)
    row["effort_total"] = ce["total"]
    row["effort_peak"] = ce["peak"]
    if ranges is not None:
        row["range_excess_deg"], row["range_excess_joint"] = range_excess(traj.qpos, ranges)
    return row, ce["per_muscle"]
