"""Evaluation of motor operators on the CPU runner: success on targets drawn anywhere on the
screen, from rest or from the end of a previous movement (issue criteria; docs/results.md)."""

from __future__ import annotations

import numpy as np

from l2m_jax import touch
from l2m_jax.runner import Runner, Task
from l2m_jax.task import SWIPE_DIRECTIONS, swipe_max_length, swipe_start_bounds


def button_room(phone, width_mm: float, margin_mm: float = 1.0) -> np.ndarray:
    """Half extents (x, y; mm) of where a button's centre may lie with the whole button on the
    screen, ``margin_mm`` inside its edge."""
    return np.array([phone.screen_w_mm, phone.screen_h_mm]) / 2 - width_mm / 2 - margin_mm


def random_targets(rng: np.random.Generator, n: int, width_mm: float, phone, margin_mm=1.0):
    """``n`` target centres uniform over the screen, the whole button on it, on the 1.25 mm grid."""
    half = button_room(phone, width_mm, margin_mm)
    pts = rng.uniform(-half, half, size=(n, 2))
    return np.round(pts / phone.grid_mm) * phone.grid_mm


def _tally(rows: list[dict]) -> dict:
    """Runs, successes, success rate and end reasons of a list of run records (``success``,
    ``reason``)."""
    reasons: dict = {}
    for x in rows:
        reasons[x["reason"]] = reasons.get(x["reason"], 0) + 1
    k = sum(bool(x["success"]) for x in rows)
    return {"n": len(rows), "successes": k,
            "success_rate": k / len(rows) if rows else None, "reasons": reasons}


def _start_mm(runner: Runner, state) -> list[float] | None:
    """Where a chained movement starts (fingertip, phone frame mm); None from rest."""
    if state is None:
        return None
    return [float(v) for v in touch.to_phone(state.tip_pos, runner.screen)[:2] * 1000.0]


def _time_s(outcome, ctrl_dt: float) -> float:
    """Time to success (s), NaN for a failed run."""
    return (outcome.success_step + 1) * ctrl_dt if outcome.success else np.nan


def tap_success(runner: Runner, width_mm: float = 10.0, n: int = 200, seed: int = 0,
                chained: bool = False) -> dict:
    """Success rate of ``n`` taps on ``width_mm`` buttons anywhere on the screen, within the
    episode limit, with motor noise. ``chained``: each tap starts where the previous ended
    (after a failure, from rest). ``runs`` records each tap: target, where it started
    (``from_mm``, None from rest), outcome; chained, ``by_move_mm`` tallies them by the
    vertical travel to the target (:func:`by_move`).

    Aim: ``first_touch_on_target`` counts the runs whose first touch-down is on the button (a
    success with no wrong touch-down before it); ``wrong_downs_before_success`` is the mean
    number of wrong touch-downs over the successful runs. ``errors_per_success`` is the
    training log's ratio: every run's wrong touch-downs (the failures' too) per success."""
    rng = np.random.default_rng(seed)
    targets = random_targets(rng, n, width_mm, runner.scene_config.phone)
    state, rows = None, []
    for t in targets:
        from_mm = _start_mm(runner, state)
        traj, end, o = runner.run(Task("tap", tuple(t), width_mm), state if chained else None,
                                  rng=rng)
        state = end if (chained and o.success) else None
        rows.append({"target_mm": [float(v) for v in t], "from_mm": from_mm,
                     "success": bool(o.success), "errors": int(o.errors), "reason": o.reason,
                     "time_s": _time_s(o, runner.config.ctrl_dt)})
    d = _tally(rows)
    times = [x["time_s"] for x in rows if x["success"]]
    before = [x["errors"] for x in rows if x["success"]]
    return {**d, "width_mm": width_mm, "chained": chained,
            "first_touch_on_target": sum(x["success"] and x["errors"] == 0 for x in rows),
            "wrong_downs_before_success": float(np.mean(before)) if before else None,
            "errors_per_success": float(sum(x["errors"] for x in rows) / max(d["successes"], 1)),
            "movement_time_s_median": float(np.median(times)) if times else None,
            "by_row_mm": by_row(rows, runner.scene_config.phone, width_mm),
            **({"by_move_mm": by_move(rows, "target_mm")} if chained else {}),
            "runs": rows}


def row_edges(phone, width_mm: float, n_rows: int = 4) -> np.ndarray:
    """Edges (mm, phone frame, top first) of ``n_rows`` equal horizontal bands of the screen
    over where a ``width_mm`` button's centre may lie (:func:`button_room`)."""
    half_y = button_room(phone, width_mm)[1]
    return np.linspace(half_y, -half_y, n_rows + 1)


def by_row(rows: list[dict], phone, width_mm: float, n_rows: int = 4) -> dict:
    """The taps of ``rows`` tallied per horizontal band of the screen (:func:`row_edges`), top
    first, keyed by the band's y range in mm ("67 to 33.5", ...): where on the screen the
    failures are. A target on an edge between two bands counts in the lower one."""
    edges = row_edges(phone, width_mm, n_rows)
    height = (edges[0] - edges[-1]) / n_rows
    band = [int(np.clip((edges[0] - x["target_mm"][1]) // height, 0, n_rows - 1)) for x in rows]
    return {f"{hi:g} to {lo:g}": _tally([x for x, b in zip(rows, band) if b == i])
            for i, (hi, lo) in enumerate(zip(edges[:-1], edges[1:]))}


MOVE_BANDS_MM = (45.0, 90.0)


def by_move(rows: list[dict], start_key: str, bands_mm=MOVE_BANDS_MM) -> dict:
    """The runs of a chained study tallied by the way the finger had to travel first: the
    vertical component (phone frame, up positive) of the move from where the previous movement
    ended (``from_mm``) to where this one starts (``start_key``: a tap's ``target_mm``, a
    swipe's ``start_mm``), in bands "down 90+", "down 45-90", "within 45", "up 45-90", "up 90+"
    (mm, for the default ``bands_mm``; a move on an edge counts in the farther band); runs that
    started from rest (the first, and each after a failure) under "from rest". On a screen
    twice as tall as it is wide the long moves are the vertical ones."""
    lo, hi = bands_mm
    keys = [f"down {hi:g}+", f"down {lo:g}-{hi:g}", f"within {lo:g}", f"up {lo:g}-{hi:g}",
            f"up {hi:g}+"]
    groups: dict = {k: [] for k in [*keys, "from rest"]}
    for x in rows:
        if x["from_mm"] is None:
            groups["from rest"].append(x)
            continue
        dy = x[start_key][1] - x["from_mm"][1]
        i = 2 if abs(dy) < lo else (1 if abs(dy) < hi else 0)
        groups[keys[i] if dy < 0 else keys[4 - i]].append(x)
    return {k: _tally(v) for k, v in groups.items()}


def random_swipes(rng: np.random.Generator, n: int, phone, region_radius_mm: float = 8.0,
                  min_length_mm: float = 20.0, max_length_mm: float = 100.0,
                  margin_mm: float = 1.0) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """``n`` swipes, the four directions in turn, each of a length uniform in
    [min_length_mm, max_length_mm] (capped by the screen along that direction), starting anywhere
    that keeps both end regions wholly on the screen; the training distribution at tolerance 0.
    Returns (direction, start_mm, end_mm) triples."""
    room = button_room(phone, 2 * region_radius_mm, margin_mm)
    names = list(SWIPE_DIRECTIONS)
    out = []
    for i in range(n):
        name = names[i % 4]
        unit = np.array(SWIPE_DIRECTIONS[name])
        hi_len = float(swipe_max_length(room, unit, max_length_mm))
        if hi_len < min_length_mm:
            raise ValueError(f"a {min_length_mm:g} mm swipe {name} does not fit on the "
                             f"{phone.screen_w_mm:g} x {phone.screen_h_mm:g} mm screen")
        length = rng.uniform(min_length_mm, hi_len)
        lo, hi = swipe_start_bounds(room, unit, length)
        start = lo + rng.uniform(size=2) * (hi - lo)
        out.append((name, start, start + unit * length))
    return out


def swipe_success(runner: Runner, n: int = 200, seed: int = 0, chained: bool = False,
                  region_radius_mm: float | None = None) -> dict:
    """Share of ``n`` swipes (:func:`random_swipes`) that touch down in the start region and keep
    contact until the end region, within the episode limit, with motor noise; overall, per
    direction and per length band. ``chained``: each swipe starts where the previous ended
    (after a failure, from rest), and ``by_move_mm`` tallies them by the vertical travel to the
    start region (:func:`by_move`)."""
    cfg = runner.config
    r = cfg.swipe.region_radius_mm if region_radius_mm is None else region_radius_mm
    rng = np.random.default_rng(seed)
    swipes = random_swipes(rng, n, runner.scene_config.phone, r, cfg.swipe.min_length_mm,
                           cfg.swipe.max_length_mm)
    state, rows = None, []
    for name, start, end in swipes:
        from_mm = _start_mm(runner, state)
        traj, last, o = runner.run(Task("swipe", tuple(start), 2 * r, end_mm=tuple(end)),
                                   state if chained else None, rng=rng)
        state = last if (chained and o.success) else None
        rows.append({"direction": name, "start_mm": [float(v) for v in start],
                     "end_mm": [float(v) for v in end], "from_mm": from_mm,
                     "length_mm": float(np.hypot(*(end - start))),
                     "success": bool(o.success), "reason": o.reason, "errors": int(o.errors),
                     "time_s": _time_s(o, cfg.ctrl_dt)})

    def summary(sel):
        times = [x["time_s"] for x in sel if x["success"]]
        return {**_tally(sel), "time_s_median": float(np.median(times)) if times else None}

    bands = [(20, 40), (40, 60), (60, 80), (80, 100)]
    return {**summary(rows), "chained": chained, "region_radius_mm": r,
            "by_direction": {d: summary([x for x in rows if x["direction"] == d])
                             for d in SWIPE_DIRECTIONS},
            "by_length_mm": {f"{a}-{b}": summary([x for x in rows if a <= x["length_mm"] < b
                                                  or (b == 100 and x["length_mm"] == 100)])
                             for a, b in bands},
            **({"by_move_mm": by_move(rows, "start_mm")} if chained else {}),
            "runs": rows}
