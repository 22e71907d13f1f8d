"""Evaluation of motor operators on the CPU runner: success on targets drawn anywhere on the
screen, from rest or from the end of a previous movement (issue criteria; docs/results.md)."""

from __future__ import annotations

import numpy as np

from l2m_jax.runner import Runner, Task


def button_room(phone, width_mm: float, margin_mm: float = 1.0) -> np.ndarray:
    """Half extents (x, y; mm) of where a button's centre may lie with the whole button on the
    screen, ``margin_mm`` inside its edge."""
    return np.array([phone.screen_w_mm, phone.screen_h_mm]) / 2 - width_mm / 2 - margin_mm


def random_targets(rng: np.random.Generator, n: int, width_mm: float, phone, margin_mm=1.0):
    """``n`` target centres uniform over the screen, the whole button on it, on the 1.25 mm grid."""
    half = button_room(phone, width_mm, margin_mm)
    pts = rng.uniform(-half, half, size=(n, 2))
    return np.round(pts / phone.grid_mm) * phone.grid_mm


def tap_success(runner: Runner, width_mm: float = 10.0, n: int = 200, seed: int = 0,
                chained: bool = False) -> dict:
    """Success rate of ``n`` taps on ``width_mm`` buttons anywhere on the screen, within the
    episode limit, with motor noise. ``chained``: each tap starts where the previous ended
    (after a failure, from rest)."""
    rng = np.random.default_rng(seed)
    targets = random_targets(rng, n, width_mm, runner.scene_config.phone)
    state = None
    out = {"success": [], "errors": [], "movement_time_s": [], "reason": []}
    for t in targets:
        traj, end, o = runner.run(Task("tap", tuple(t), width_mm), state if chained else None,
                                  rng=rng)
        state = end if (chained and o.success) else None
        out["success"].append(o.success)
        out["errors"].append(o.errors)
        out["reason"].append(o.reason)
        out["movement_time_s"].append((o.success_step + 1) * runner.config.ctrl_dt
                                      if o.success else np.nan)
    s = np.array(out["success"])
    reasons = {r: int(np.sum(np.array(out["reason"]) == r)) for r in set(out["reason"])}
    return {"n": n, "width_mm": width_mm, "chained": chained, "success_rate": float(s.mean()),
            "errors_per_success": float(np.sum(out["errors"]) / max(s.sum(), 1)),
            "movement_time_s_median": float(np.nanmedian(out["movement_time_s"])) if s.any() else None,
            "reasons": reasons}
