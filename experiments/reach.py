"""Whether the arm can put its fingertip on each point of a screen grid at all: inverse
kinematics over the arm's joints (within their ranges and the shoulder's coupling
constraints), ignoring the muscles. A point the skeleton cannot reach is a limit of the
scene, not of the policy; a point it reaches that the policy misses (experiments.screen_map)
is a limit of training. In our scene only the fingertip collides (with the screen and the
table; docs/scene.md), so the joint ranges and couplings are the only constraints.

    python -m experiments.reach [--grid 4 8] [--width 10] [--posture flat|handheld]
"""

import mujoco
import numpy as np
from scipy.optimize import least_squares

from experiments import _common as C
from experiments.screen_map import button_grid
from l2m_jax import task as task_lib

TOL_MM = 0.5          # fingertip within this of the goal
TOL_EQ_RAD = 1e-3     # coupling constraints (mjEQ_JOINT) held to this


class Kinematics:
    """Fingertip position as a function of the arm's joint angles, in a runner's scene."""

    def __init__(self, runner):
        m = runner.model
        self.runner, self.m, self.d = runner, m, mujoco.MjData(m)
        moving = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        self.joints = [j for j in range(m.njnt) if int(m.jnt_type[j]) in moving]
        self.qadr = np.array([m.jnt_qposadr[j] for j in self.joints])
        big = np.pi
        self.lo = np.array([m.jnt_range[j][0] if m.jnt_limited[j] else -big for j in self.joints])
        self.hi = np.array([m.jnt_range[j][1] if m.jnt_limited[j] else big for j in self.joints])
        self.eqs = [i for i in range(m.neq) if int(m.eq_type[i]) == int(mujoco.mjtEq.mjEQ_JOINT)]
        self.q_rest = runner.rest_state().qpos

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

    def solve(self, target_mm, starts: int = 4, seed: int = 0) -> dict:
        """Closest the fingertip (touching the screen) gets to ``target_mm`` (phone frame)."""
        r = self.runner
        goal = task_lib.phone_mm_to_world(np.asarray(target_mm, float), r.screen)
        goal = goal + r.screen.rot[:, 2] * r.config.scene.fingertip_radius
        rng = np.random.default_rng(seed)
        best = None
        for k in range(starts):
            x0 = (np.clip(self.q_rest[self.qadr], self.lo, self.hi) if k == 0
                  else rng.uniform(self.lo, self.hi))
            res = least_squares(self._residual, x0, args=(goal,), bounds=(self.lo, self.hi),
                                diff_step=1e-3, max_nfev=400)
            if best is None or res.cost < best.cost:
                best = res
        err = float(np.linalg.norm(best.fun[:3]))
        eq = float(np.abs(best.fun[3:]).max() / 1000.0) if len(best.fun) > 3 else 0.0
        return {"tip_error_mm": err, "constraint_violation_rad": eq,
                "reachable": bool(err <= TOL_MM and eq <= TOL_EQ_RAD)}


def main(argv=None) -> int:
    p = C.parser("reach", __doc__.split("\n\n")[0], styles=("normal",), runs=None)
    p.add_argument("--grid", type=int, nargs=2, default=[4, 8], metavar=("COLS", "ROWS"))
    p.add_argument("--width", type=float, default=10.0,
                   help="button diameter, mm (10): the grid is that of experiments.screen_map")
    p.add_argument("--starts", type=int, default=4, help="IK starts per point (4)")
    args = p.parse_args(argv)
    runners, missing = C.runners(args)
    if not runners:
        raise SystemExit(f"reach: no tap policy to take the scene from: {missing}")
    runner = next(iter(runners.values()))
    kin = Kinematics(runner)
    phone = runner.scene_config.phone
    xs, ys = button_grid(phone, *args.grid, args.width)
    cells = []
    for y in ys:
        for x in xs:
            cells.append({"x_mm": float(x), "y_mm": float(y),
                          **kin.solve((x, y), args.starts, args.seed)})
    n_ok = sum(c["reachable"] for c in cells)
    path = C.write(args.out, "reach", {
        "cells": cells, "reachable": n_ok, "points": len(cells), "grid": list(args.grid),
        "width_mm": args.width, "posture": args.posture, "joints": len(kin.joints),
        "coupling_constraints": len(kin.eqs), "tolerance_mm": TOL_MM,
        **C.provenance(runners)})
    worst = max(cells, key=lambda c: c["tip_error_mm"])
    print(f"reach ({args.posture}, {len(kin.joints)} joints, {len(kin.eqs)} couplings): "
          f"{n_ok} of {len(cells)} screen points reachable; largest fingertip error "
          f"{worst['tip_error_mm']:.2f} mm at ({worst['x_mm']:.1f}, {worst['y_mm']:.1f}) mm")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
