"""The paper's reward as named terms (paper Sec. 4.2-4.3; REFERENCE.md "Reward").

Shaping terms, each bounded in [-1, 0]:

* ``distance``   -- fingertip to goal, ``-min(d / dist_scale, 1)``
* ``activation`` -- mean squared activation of the policy-driven muscles
* ``wrong_contact`` -- -1 while the finger touches the screen off the target (taps only)
* ``jerk``       -- fingertip jerk from the trajectory (third difference), ``-min(|j| / jerk_scale, 1)``
* ``joint_limit`` -- not in the paper, weight 0 by default: minus the mean nearness of the
  posture's joints to a bound of their ranges (:func:`l2m_jax.measures.near_limit`, 0 at
  ``limit_margin_deg`` inside, 1 on the bound), from stage 1. A policy that leans on the
  limits is charged for it (docs/results.md item 10, session 24).
* ``posture_guide`` -- not in the paper, weight 0 by default: minus the arm's mean joint-angle
  distance from the in-range posture of the current goal (:mod:`l2m_jax.guide`),
  ``-min(dev / guide_scale_deg, 1)``, from stage 1; with ``guide_chained_only`` (the default)
  in chained episodes only, 0 in the others. A shaping aid for the bottom band, meant to be
  annealed to weight 0 over the last training legs (docs/training.md).

The weighted sum enters per step as ``scale * sum_i w_i r_i`` with
``scale = shaping_budget / (T * sum_i w_i)``, so that an episode's shaping can never exceed
``shaping_budget`` (< 1000) in magnitude: the terminal reward (+1000 success, -1000 failure or
timeout) dominates every return, as the paper requires. Terms enter by curriculum stage:
stage 1 distance (and joint limit); stage 2 + wrong contact; stage 3 + activation + jerk. Tap
styles differ only in the wrong-contact weight (fast 10, normal 20, accurate 30).

``shaping_budget=None`` drops the scaling and uses the weights as the paper states them.

One change from the paper, documented in docs/training.md: an episode that ends in failure
*before* the time limit (out of bounds, a broken swipe, non-finite physics) is also charged the
worst-case shaping of the steps it skipped, so ending early is never a way to escape penalties.
"""

from __future__ import annotations

import jax.numpy as jnp

TERMS = ("distance", "activation", "wrong_contact", "jerk", "joint_limit", "posture_guide")
STAGE_OF_TERM = {"distance": 1, "wrong_contact": 2, "activation": 3, "jerk": 3, "joint_limit": 1,
                 "posture_guide": 1}
STYLE_ERROR_WEIGHT = {"fast": 10.0, "normal": 20.0, "accurate": 30.0}


def weights(cfg, operator: str) -> dict:
    """Weights of the shaping terms for an operator and the config's style."""
    w = {"distance": cfg.w_distance, "activation": cfg.w_activation, "jerk": cfg.w_jerk,
         "wrong_contact": 0.0, "joint_limit": cfg.get("w_joint_limit", 0.0),
         "posture_guide": cfg.get("w_posture_guide", 0.0)}
    if operator == "tap":
        w["wrong_contact"] = (cfg.w_error if cfg.w_error is not None
                              else STYLE_ERROR_WEIGHT[cfg.style])
    return w


def shaping_scale(cfg, operator: str, n_steps: int) -> float:
    """The factor on the weighted shaping sum: ``shaping_budget / (T * sum w)``, or 1 (the
    paper's weights as they stand, e.g. -20 per step of wrong contact for ``normal``) when
    ``shaping_budget`` is None -- then the terminal reward no longer bounds the shaping."""
    if cfg.shaping_budget is None:
        return 1.0
    return cfg.shaping_budget / (n_steps * sum(weights(cfg, operator).values()))


def terms(dist, activation, wrong_contact, jerk, cfg, near_limit=None, guide_dev=None) -> dict:
    """Raw shaping terms, each in [-1, 0]. ``near_limit``: the posture's joints' nearness to
    their bounds (..., joints) in [0, 1]; ``guide_dev``: the posture's mean distance (rad) from
    the goal's guide posture, already 0 where the guide does not apply. None counts as 0."""
    limit = (jnp.zeros_like(dist) if near_limit is None
             else -jnp.clip(jnp.mean(near_limit, axis=-1), 0.0, 1.0))
    guide = (jnp.zeros_like(dist) if guide_dev is None
             else -jnp.clip(guide_dev / jnp.radians(cfg.guide_scale_deg), 0.0, 1.0))
    return {
        "distance": -jnp.clip(dist / cfg.dist_scale, 0.0, 1.0),
        "activation": -jnp.clip(jnp.mean(jnp.square(activation), axis=-1), 0.0, 1.0),
        "wrong_contact": -wrong_contact.astype(jnp.float32),
        "jerk": -jnp.clip(jnp.linalg.norm(jerk, axis=-1) / cfg.jerk_scale, 0.0, 1.0),
        "joint_limit": limit,
        "posture_guide": guide,
    }


def active(stage) -> dict:
    """Which terms count at a curriculum stage (1, 2, 3), as floats."""
    return {k: (stage >= s).astype(jnp.float32) for k, s in STAGE_OF_TERM.items()}


def combine(raw: dict, stage, w: dict, scale: float):
    """Per-step shaping reward and the weighted terms (for metrics)."""
    on = active(stage)
    weighted = {k: scale * w[k] * on[k] * raw[k] for k in TERMS}
    worst = scale * sum(w[k] * on[k] for k in TERMS)   # magnitude of the worst possible step
    return sum(weighted.values()), weighted, worst
