"""Start postures: arm postures other than the rest pose that training episodes may begin from.

The shipped tap policies reach every target from the rest pose's shoulder configuration
(elevation plane ~50 deg, the wrist's flexion at its bound) and get to the bottom of the screen
only by pushing the wrist past its range, which MuJoCo's soft limits allow at the training
solver setting and not at a converged one (docs/results.md item 10). The bottom band is
reachable and holdable with every joint well inside its range, but in another configuration
(elevation plane ~0 deg, shoulder raised 15-20 deg and rotated 30 deg): one the policies never
visit. ``env.start.prob`` > 0 begins that share of the fresh (not chained) training episodes
from one of a set of such postures, held still over points of the screen, so the policy
experiences the other configuration; evaluation always starts from rest.

A set is a ``.npz`` file with ``qpos`` (K x nq) and ``act`` (K x nu, the activations that hold
each posture, excitations equal to them), and from session 51 ``points_mm`` (K x 2, the screen
point each holds the fingertip over; :mod:`l2m_jax.guide` reads it, this module does not), made
by ``python -m experiments.start_postures``
for one scene (posture, hand model): ``mjcf/start_postures/{posture}_{hand}.npz``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from l2m_jax import control, measures, scene

DIR = scene.MJCF_DIR / "start_postures"
RANGE_TOL_RAD = 1e-3      # a stored joint may sit this far past its range (float32 rounding)


def default_path(posture: str, hand: str) -> Path:
    return DIR / f"{posture}_{hand}.npz"


def load(path: str | Path, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos, act)`` of a set of start postures, checked against ``model``: the shapes, finite
    values, activations the control map reaches, every limited joint within its range."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"start postures {path} not found; make them with "
                                f"python -m experiments.start_postures")
    with np.load(path) as f:
        missing = [k for k in ("qpos", "act") if k not in f]
        if missing:
            raise ValueError(f"start postures {path}: no {' or '.join(missing)} array")
        qpos, act = np.asarray(f["qpos"], np.float64), np.asarray(f["act"], np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq or len(qpos) == 0:
        raise ValueError(f"start postures {path}: qpos has shape {qpos.shape}, this scene needs "
                         f"(K, {model.nq}) with K >= 1 (made for another scene or hand model?)")
    if act.shape != (len(qpos), model.nu):
        raise ValueError(f"start postures {path}: act has shape {act.shape}, not "
                         f"({len(qpos)}, {model.nu})")
    bad = ~(np.isfinite(qpos).all(1) & np.isfinite(act).all(1))
    if bad.any():
        raise ValueError(f"start postures {path}: posture {int(np.argmax(bad))} is not finite")
    lo_a, hi_a = control.control_map(-1.0), control.control_map(1.0)
    off = (act < lo_a - 1e-6) | (act > hi_a + 1e-6)
    if off.any():
        k, j = np.argwhere(off)[0]
        raise ValueError(f"start postures {path}: posture {k}'s activation {act[k, j]:.4f} of "
                         f"actuator {j} is outside what the control map reaches "
                         f"({lo_a:.4f}, {hi_a:.4f})")
    adr, lo, hi, names = measures.joint_ranges(model)
    q = qpos[:, adr]
    past = measures.past_range(q, lo, hi) > RANGE_TOL_RAD
    if past.any():
        k, j = np.argwhere(past)[0]
        raise ValueError(f"start postures {path}: posture {k} has {names[j]} at "
                         f"{np.degrees(q[k, j]):.1f} deg, outside its range "
                         f"[{np.degrees(lo[j]):.1f}, {np.degrees(hi[j]):.1f}]")
    return qpos, act

