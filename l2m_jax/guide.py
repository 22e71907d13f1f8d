"""Posture guide: for a point of the screen, an in-range arm posture that puts the fingertip
over it, so that a reward term (``posture_guide``, :mod:`l2m_jax.reward`) can pay for the arm's
closeness to it. Not in the paper; off (weight 0) by default.

Why: the shipped flat tap policies and the swipe fail mostly on chained moves down into the
bottom band of the screen (y < -34 mm; docs/results.md items 4 and 10). They reach every target
in the rest pose's shoulder configuration (elevation plane ~45 deg), in which the bottom band is
at the wrist's bounds; the band is reachable and holdable with every joint well inside its range
in another configuration (elevation plane ~0 deg, shoulder raised; ``experiments.reach``) that
PPO's exploration does not find. Start postures there (:mod:`l2m_jax.starts`) did not move it
(docs/training.md, session 40); this term pays along the way instead, toward the configuration
of the goal the arm is moving to.

A guide table is a start-posture set (``python -m experiments.start_postures``) whose ``.npz``
also holds ``points_mm`` (K x 2, phone frame): the screen point each posture holds the fingertip
over. The guide posture of any goal is the table's postures averaged with Gaussian weights of the
goal's distance to their points (``sigma_mm``), a smooth blend that is the nearest point's
posture where the points are far apart. Only the joints a posture chooses
(:func:`l2m_jax.measures.posture_joints`: shoulder, elbow, pronation, wrist) are compared.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from l2m_jax import measures, scene, starts

DIR = scene.MJCF_DIR / "guide_postures"


def default_path(posture: str, hand: str) -> Path:
    return DIR / f"{posture}_{hand}.npz"


def load(path: str | Path, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """``(points_mm (K, 2), q (K, J))``: a guide table's screen points and its postures' chosen
    joint angles (:func:`l2m_jax.measures.posture_joints` order), checked as start postures are
    (:func:`l2m_jax.starts.load`) and for one finite point per posture."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"guide postures {path} not found; make them with python -m "
                                f"experiments.start_postures --grid 4 8 --above-mm 3 --dest {path}")
    qpos, _ = starts.load(path, model)
    with np.load(path) as f:
        if "points_mm" not in f:
            raise ValueError(f"guide postures {path}: no points_mm array (made before the "
                             f"points were stored? make it again with experiments.start_postures)")
        points = np.asarray(f["points_mm"], np.float64)
    if points.shape != (len(qpos), 2) or not np.isfinite(points).all():
        raise ValueError(f"guide postures {path}: points_mm has shape {points.shape} or is not "
                         f"finite; it needs ({len(qpos)}, 2) finite screen points")
    adr = measures.posture_joints(model)[0]
    return points, qpos[:, adr]


def posture_for(goal_mm, points_mm, q, sigma_mm: float, xp=np):
    """The guide posture (J,) of a goal (2,) in the phone frame (mm): the table's postures ``q``
    (K, J) weighted by ``exp(-|goal - point|^2 / (2 sigma^2))``, normalised."""
    d2 = xp.sum(xp.square(points_mm - goal_mm), axis=-1)
    logits = -d2 / (2.0 * sigma_mm ** 2)
    w = xp.exp(logits - xp.max(logits))              # the nearest point weighs 1: never 0 / 0
    return (w / xp.sum(w)) @ q


def deviation(q_now, q_guide, xp=np):
    """Mean absolute difference (rad) of the chosen joints' angles from the guide's."""
    return xp.mean(xp.abs(q_now - q_guide), axis=-1)
