"""Whether the arm can put its fingertip on each point of a screen grid at all, and whether
its muscles can hold it there. Reach: inverse kinematics over the arm's joints (within their
ranges and the shoulder's coupling constraints), ignoring the muscles. Hold: a static
optimisation over posture and the driven muscles' activations (within what the control map
reaches) for the fingertip just above the point with the arm at rest there (joint
accelerations ~0 against gravity, passive forces and the couplings), the rest pose's problem
(l2m_jax.rest) at each point. A point the skeleton cannot reach, or the muscles cannot hold,
is a limit of the scene; a point both can that the policy misses (experiments.screen_map) is
a limit of training. In our scene only the fingertip collides (with the screen and the table;
docs/scene.md), so the joint ranges and couplings are the only kinematic constraints.

``--margin-deg M`` keeps each joint the couplings do not drive (the shoulder's elevation plane,
elevation and rotation, the elbow, pronation, the wrist's deviation and flexion) at least M deg
inside its range, in both the reach and the hold: a point reachable and holdable so is not
reached by leaning on a joint limit. Each cell reports the margin its postures kept
(``margin_deg``, ``hold_margin_deg``) and the joint nearest a bound.

A held posture is an equilibrium, not necessarily a stable one: ``hold_drift_mm`` is how far
the fingertip moves in ``DRIFT_S`` when the arm is released there, still, with the activations
kept constant (MuJoCo's dynamics, muscles included). A small drift is what feedback (the
policy) has to correct; it says nothing about getting there from elsewhere.

    python -m experiments.reach [--grid 4 8] [--width 10] [--posture flat|handheld] [--no-hold]
                                [--margin-deg M]
"""

import mujoco
import numpy as np
from scipy.optimize import least_squares

from experiments import _common as C
from experiments.screen_map import button_grid
from l2m_jax import rest
from l2m_jax import task as task_lib

TOL_MM = 0.5          # fingertip within this of the goal
TOL_EQ_RAD = 1e-3     # coupling constraints (mjEQ_JOINT) held to this
HOLD_ABOVE_MM = 3.0   # held posture: fingertip this far above the screen (no contact force)
TOL_HOLD_QACC = 1.0   # held: every joint acceleration below this (rad/s^2; 0.2 at rest)
DRIFT_S = 0.5         # the held posture released with its activations fixed, for this long


class Kinematics:
    """Fingertip position as a function of the arm's joint angles, in a runner's scene.
    ``margin_deg``: keep the joints the couplings do not drive that far inside their ranges."""

    def __init__(self, runner, margin_deg: float = 0.0):
        m = runner.model
        self.runner, self.m, self.d = runner, m, mujoco.MjData(m)
        moving = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        self.joints = [j for j in range(m.njnt) if int(m.jnt_type[j]) in moving]
        self.qadr = np.array([m.jnt_qposadr[j] for j in self.joints])
        big = np.pi
        self.lo = np.array([m.jnt_range[j][0] if m.jnt_limited[j] else -big for j in self.joints])
        self.hi = np.array([m.jnt_range[j][1] if m.jnt_limited[j] else big for j in self.joints])
        self.eqs = [i for i in range(m.neq) if int(m.eq_type[i]) == int(mujoco.mjtEq.mjEQ_JOINT)]
        self.names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joints]
        driven = {int(m.eq_obj1id[i]) for i in self.eqs}
        # the joints a posture chooses (the couplings set the others from them), limited ones
        self.free = np.array([j not in driven and bool(m.jnt_limited[j]) for j in self.joints])
        self.free_names = [n for n, f in zip(self.names, self.free) if f]
        self.margin_deg = float(margin_deg)
        if self.margin_deg < 0:
            raise ValueError(f"margin_deg must be >= 0, not {margin_deg}")
        self.range_lo, self.range_hi = self.lo, self.hi      # the model's ranges
        shrink = np.where(self.free, np.radians(self.margin_deg), 0.0)
        self.lo, self.hi = self.lo + shrink, self.hi - shrink   # the search's bounds
        if np.any(self.lo >= self.hi):
            narrow = [n for n, lo, hi in zip(self.names, self.lo, self.hi) if lo >= hi]
            raise ValueError(f"a margin of {margin_deg} deg leaves no room in the range of "
                             f"{', '.join(narrow)}")
        rest_state = runner.rest_state()
        self.q_rest, self.act_rest = rest_state.qpos, np.asarray(rest_state.act, float)
        self.arm = rest.arm_dofs(m)

    def _residual(self, x, goal):
        m, d = self.m, self.d
        d.qpos[:] = self.q_rest
        d.qpos[self.qadr] = x
        mujoco.mj_kinematics(m, d)
        tip_mm = (d.site_xpos[self.runner.index.fingertip_site] - goal) * 1000.0
        eq = []
        for i in self.eqs:   # q1 = c0 + c1 q2 + ... + c4 q2^4 (q2 = 0 without a second joint)
            j1, j2 = m.eq_obj1id[i], m.eq_obj2id[i]
            c = m.eq_data[i][:5]
            q2 = d.qpos[m.jnt_qposadr[j2]] if j2 >= 0 else 0.0
            eq.append(d.qpos[m.jnt_qposadr[j1]] - np.polyval(c[::-1], q2))
        return np.concatenate([tip_mm, 1000.0 * np.asarray(eq)])

    def couple(self, q) -> np.ndarray:
        """The joint angles ``q`` with each coupled joint set from its driver (q1 = poly(q2))."""
        m, q = self.m, np.array(q, float)
        col = {j: i for i, j in enumerate(self.joints)}
        for i in self.eqs:
            j1, j2 = m.eq_obj1id[i], m.eq_obj2id[i]
            q[col[j1]] = np.polyval(m.eq_data[i][:5][::-1], q[col[j2]] if j2 >= 0 else 0.0)
        return q

    def margin(self, q) -> tuple[float, str]:
        """Smallest distance (deg) of the chosen joints in posture ``q`` from their anatomical
        ranges (the model's, not shrunk by ``margin_deg``), and the joint that has it."""
        gap = np.degrees(np.minimum(q - self.range_lo, self.range_hi - q))[self.free]
        k = int(np.argmin(gap))
        return float(gap[k]), self.free_names[k]

    def qpos(self, q) -> np.ndarray:
        """The full ``qpos`` of the arm's joint angles ``q`` (the rest pose elsewhere)."""
        qpos = self.q_rest.copy()
        qpos[self.qadr] = q
        return qpos

    def _goal(self, target_mm, above_mm: float = 0.0):
        r = self.runner
        goal = task_lib.phone_mm_to_world(np.asarray(target_mm, float), r.screen)
        return goal + r.screen.rot[:, 2] * (r.config.scene.fingertip_radius + above_mm / 1000.0)

    def _ik(self, goal, x0=None):
        """Least-squares inverse kinematics to the world point ``goal`` from the joint angles
        ``x0`` (default: the rest pose, clipped to the ranges)."""
        if x0 is None:
            x0 = np.clip(self.q_rest[self.qadr], self.lo, self.hi)
        return least_squares(self._residual, x0, args=(goal,), bounds=(self.lo, self.hi),
                             diff_step=1e-3, max_nfev=400)

    def solve(self, target_mm, starts: int = 4, seed: int = 0) -> dict:
        """Closest the fingertip (touching the screen) gets to ``target_mm`` (phone frame)."""
        goal = self._goal(target_mm)
        rng = np.random.default_rng(seed)
        best = None
        for k in range(starts):
            res = self._ik(goal, None if k == 0 else rng.uniform(self.lo, self.hi))
            if best is None or res.cost < best.cost:
                best = res
        err = float(np.linalg.norm(best.fun[:3]))
        eq = float(np.abs(best.fun[3:]).max() / 1000.0) if len(best.fun) > 3 else 0.0
        gap, joint = self.margin(best.x)
        return {"tip_error_mm": err, "constraint_violation_rad": eq,
                "reachable": bool(err <= TOL_MM and eq <= TOL_EQ_RAD),
                "margin_deg": gap, "margin_joint": joint}

    def qacc(self, q, act) -> np.ndarray:
        """Accelerations of the arm's joints at rest (qvel = 0) in posture ``q`` with
        activations ``act`` (hand joints left out, as in l2m_jax.rest)."""
        return rest.joint_accelerations(self.m, self.d, self.qpos(q), act, self.arm)

    def drift(self, q, act, goal, seconds: float = DRIFT_S) -> float:
        """Fingertip's distance (mm) from ``goal`` after ``seconds`` of the arm released still
        in posture ``q`` with the excitations held at the activations ``act``."""
        m, d, r = self.m, self.d, self.runner
        mujoco.mj_resetData(m, d)
        d.qpos[:] = self.qpos(q)
        d.act[:] = act
        d.ctrl[:] = act
        for _ in range(int(round(seconds / m.opt.timestep))):
            mujoco.mj_step(m, d)
        return float(np.linalg.norm(d.site_xpos[r.index.fingertip_site] - goal) * 1000.0)

    def hold(self, target_mm, max_nfev: int = 1000, rounds: int = 3) -> dict:
        """Whether the fingertip can be held still ``HOLD_ABOVE_MM`` above ``target_mm``
        (:meth:`held_posture`'s figures)."""
        return self.held_posture(target_mm, HOLD_ABOVE_MM, max_nfev, rounds)[2]

    def held_posture(self, target_mm, above_mm: float = HOLD_ABOVE_MM, max_nfev: int = 1000,
                     rounds: int = 3) -> tuple[np.ndarray, np.ndarray, dict]:
        """Posture (the full ``qpos``), activations (every actuator) and figures of a posture
        that holds the fingertip still ``above_mm`` above ``target_mm``: least squares over the
        joints and the driven muscles' activations of (fingertip error, coupling error, joint
        accelerations / 10, 0.02 x activations), from the inverse-kinematics posture and the
        rest activations. Not held means the search found no such posture in ``rounds`` x
        ``max_nfev`` evaluations, not that none exists."""
        goal = self._goal(target_mm, above_mm)
        free = self.runner.index.free_actuators
        nq = len(self.qadr)
        ik = self._ik(goal)

        def activations(a):
            act = self.act_rest.copy()
            act[free] = a
            return act

        def residual(x):
            q, a = x[:nq], x[nq:]
            return np.concatenate([self._residual(q, goal),
                                   self.qacc(q, activations(a)) / 10.0, 0.02 * a])

        lo_a, hi_a = rest.ACT_BOUNDS
        lb = np.concatenate([self.lo, np.full(len(free), lo_a)])
        ub = np.concatenate([self.hi, np.full(len(free), hi_a)])
        x = np.clip(np.concatenate([ik.x, self.act_rest[free]]), lb, ub)
        for _ in range(rounds):        # a point not held yet continues from where it stopped
            x = least_squares(residual, x, bounds=(lb, ub), diff_step=1e-3,
                              max_nfev=max_nfev).x
            q, a = x[:nq], x[nq:]
            tip = float(np.linalg.norm(self._residual(q, goal)[:3]))
            qacc = float(np.abs(self.qacc(q, activations(a))).max())
            if tip <= TOL_MM and qacc <= TOL_HOLD_QACC:
                break
        gap, joint = self.margin(q)
        act = activations(a)
        return self.qpos(q), act, {
            "hold_tip_error_mm": tip, "hold_max_qacc": qacc,
            "hold_drift_mm": self.drift(q, act, goal),
            "hold_margin_deg": gap, "hold_margin_joint": joint,
            "hold_mean_activation": float(a.mean()), "hold_max_activation": float(a.max()),
            "holdable": bool(tip <= TOL_MM and qacc <= TOL_HOLD_QACC)}


def scene_kinematics(name: str, args) -> tuple[Kinematics, dict]:
    """The :class:`Kinematics` of the scene of the first tap policy ``args`` name (its
    ``--margin-deg``), and the runners (for the provenance)."""
    runners, missing = C.runners(args)
    if not runners:
        raise SystemExit(f"{name}: no tap policy to take the scene from: {missing}")
    return Kinematics(next(iter(runners.values())), args.margin_deg), runners


def main(argv=None) -> int:
    p = C.parser("reach", __doc__.split("\n\n")[0], styles=("normal",), runs=None)
    p.add_argument("--grid", type=int, nargs=2, default=[4, 8], metavar=("COLS", "ROWS"))
    p.add_argument("--width", type=float, default=10.0,
                   help="button diameter, mm (10): the grid is that of experiments.screen_map")
    p.add_argument("--starts", type=int, default=4, help="IK starts per point (4)")
    p.add_argument("--no-hold", action="store_true",
                   help="reach only: skip the static hold check (~5 s a point)")
    p.add_argument("--margin-deg", type=float, default=0.0,
                   help="keep the joints the couplings do not drive this far inside their "
                        "ranges (deg; 0)")
    args = p.parse_args(argv)
    kin, runners = scene_kinematics("reach", args)
    runner = kin.runner
    phone = runner.scene_config.phone
    xs, ys = button_grid(phone, *args.grid, args.width)
    rest_qacc = float(np.abs(kin.qacc(kin.q_rest[kin.qadr], kin.act_rest)).max())
    cells = []
    for i, y in enumerate(ys):
        for x in xs:
            cell = {"x_mm": float(x), "y_mm": float(y),
                    **kin.solve((x, y), args.starts, args.seed)}
            if not args.no_hold:
                cell.update(kin.hold((x, y)))
            cells.append(cell)
        print(f"  row {i + 1} of {len(ys)} (y = {y:.1f} mm) done", flush=True)
    n_ok = sum(c["reachable"] for c in cells)
    n_hold = None if args.no_hold else sum(c["holdable"] for c in cells)
    path = C.write(args.out, "reach", {
        "cells": cells, "reachable": n_ok, "holdable": n_hold, "points": len(cells),
        "grid": list(args.grid), "width_mm": args.width, "posture": args.posture,
        "joints": len(kin.joints), "coupling_constraints": len(kin.eqs), "tolerance_mm": TOL_MM,
        "margin_deg": args.margin_deg, "margin_joints": kin.free_names,
        "hold_above_mm": HOLD_ABOVE_MM, "hold_tolerance_qacc": TOL_HOLD_QACC,
        "drift_seconds": DRIFT_S,
        "rest_max_qacc": rest_qacc,
        **C.provenance(runners)})
    worst = max(cells, key=lambda c: c["tip_error_mm"])
    inside = f", chosen joints >= {args.margin_deg:g} deg inside their ranges" if args.margin_deg else ""
    print(f"reach ({args.posture}, {len(kin.joints)} joints, {len(kin.eqs)} couplings{inside}): "
          f"{n_ok} of {len(cells)} screen points reachable; largest fingertip error "
          f"{worst['tip_error_mm']:.2f} mm at ({worst['x_mm']:.1f}, {worst['y_mm']:.1f}) mm")
    if n_hold is not None:
        hard = max(cells, key=lambda c: c["hold_max_qacc"])
        print(f"hold: {n_hold} of {len(cells)} points held still {HOLD_ABOVE_MM:.0f} mm above "
              f"the screen (joint accelerations <= {TOL_HOLD_QACC} rad/s^2; the rest pose's "
              f"{rest_qacc:.2f}); hardest ({hard['x_mm']:.1f}, {hard['y_mm']:.1f}) mm: "
              f"{hard['hold_max_qacc']:.2f} rad/s^2, activations mean "
              f"{hard['hold_mean_activation']:.2f}, max {hard['hold_max_activation']:.2f}")
        drifts = np.array([c["hold_drift_mm"] for c in cells])
        far = cells[int(np.argmax(drifts))]
        print(f"released still with the activations fixed, the fingertip drifts in "
              f"{DRIFT_S:g} s: median {np.median(drifts):.1f} mm, most {drifts.max():.1f} mm at "
              f"({far['x_mm']:.1f}, {far['y_mm']:.1f}) mm (an equilibrium, not a stable one: "
              f"feedback holds it)")
    tight = min(cells, key=lambda c: c["margin_deg"])
    line = (f"margin: the reaching postures keep the chosen joints >= {tight['margin_deg']:.1f} "
            f"deg inside their ranges (nearest: {tight['margin_joint']} at ({tight['x_mm']:.1f}, "
            f"{tight['y_mm']:.1f}) mm)")
    if n_hold is not None:
        tight = min(cells, key=lambda c: c["hold_margin_deg"])
        line += (f"; the held ones >= {tight['hold_margin_deg']:.1f} deg "
                 f"({tight['hold_margin_joint']} at ({tight['x_mm']:.1f}, {tight['y_mm']:.1f}) mm)")
    print(line)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
