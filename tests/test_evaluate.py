"""Geometry of the evaluation tasks: buttons and swipes wholly on the screen, as specified."""

import numpy as np
import pytest

from l2m_jax import config, evaluate
from l2m_jax import env as env_lib

PHONE = config.scene_config(env_lib.default_config()).phone


def test_random_targets_keep_the_button_on_the_screen_on_the_grid():
    pts = evaluate.random_targets(np.random.default_rng(0), 500, 10.0, PHONE)
    room = evaluate.button_room(PHONE, 10.0)
    assert np.all(np.abs(pts) <= room + PHONE.grid_mm / 2)
    assert np.allclose(pts / PHONE.grid_mm, np.round(pts / PHONE.grid_mm))
    # spread over the whole screen, not one part of it
    assert np.all(pts.max(0) > 0.8 * room) and np.all(pts.min(0) < -0.8 * room)


def test_random_swipes_cover_the_four_directions_and_lengths_that_fit():
    r = 8.0
    swipes = evaluate.random_swipes(np.random.default_rng(1), 400, PHONE, r, 20.0, 100.0)
    room = evaluate.button_room(PHONE, 2 * r)
    names = [s[0] for s in swipes]
    assert names[:4] == ["up", "down", "left", "right"]
    assert all(names.count(d) == 100 for d in evaluate.SWIPE_DIRECTIONS)
    for name, start, end in swipes:
        step = end - start
        unit = np.array(evaluate.SWIPE_DIRECTIONS[name])
        length = np.hypot(*step)
        assert np.allclose(step, unit * length)                  # straight, in its direction
        cap = 2 * (room[1] if unit[0] == 0 else room[0])
        assert 20.0 <= length <= min(100.0, cap) + 1e-9
        # both end regions wholly on the screen
        assert np.all(np.abs(start) <= room + 1e-9) and np.all(np.abs(end) <= room + 1e-9)
    vertical = [np.hypot(*(e - s)) for n, s, e in swipes if n in ("up", "down")]
    assert max(vertical) > 90.0                                 # the long swipes are drawn


def test_random_swipes_refuse_a_screen_too_small():
    with pytest.raises(ValueError, match="does not fit"):
        evaluate.random_swipes(np.random.default_rng(0), 4, PHONE, 8.0, 200.0, 300.0)


def test_taps_are_tallied_in_the_screen_band_of_their_target():
    """`by_row`: four equal bands over where a button's centre may lie, top first; a target on
    an edge between bands counts in the lower one, one rounded just past the top or bottom edge
    (the 1.25 mm grid) in the outer band; every tap in exactly one band."""
    edges = evaluate.row_edges(PHONE, 10.0)
    half = evaluate.button_room(PHONE, 10.0)[1]
    assert edges[0] == pytest.approx(half) and edges[-1] == pytest.approx(-half)
    ys = [half + 0.5, half, edges[1], (edges[1] + edges[2]) / 2, 0.0, edges[3], -half - 0.5,
          -half]
    want = [0, 0, 1, 1, 2, 3, 3, 3]
    rows = [{"target_mm": [0.0, y], "success": i % 2 == 0, "reason": "success" if i % 2 == 0
             else "timeout"} for i, y in enumerate(ys)]
    got = evaluate.by_row(rows, PHONE, 10.0)
    keys = list(got)
    assert len(keys) == 4 and keys[0].startswith(f"{edges[0]:g} to ")
    for band, key in enumerate(keys):
        mine = [r for r, w in zip(rows, want) if w == band]
        assert got[key]["n"] == len(mine)
        assert got[key]["successes"] == sum(r["success"] for r in mine)
    assert sum(v["n"] for v in got.values()) == len(rows)


def test_chained_runs_are_tallied_by_the_vertical_travel_to_their_start():
    """`by_move`: the vertical part of the move from the previous end to this start, in five
    bands (an edge in the farther band), runs from rest apart; each run counted once."""
    moves = [(0.0, -120.0), (5.0, -90.0), (-30.0, -45.0), (0.0, -44.9), (40.0, 0.0),
             (0.0, 44.9), (0.0, 45.0), (0.0, 89.9), (-3.0, 90.0), None]
    want = ["down 90+", "down 90+", "down 45-90", "within 45", "within 45", "within 45",
            "up 45-90", "up 45-90", "up 90+", "from rest"]
    rows = []
    for i, m in enumerate(moves):
        start = [1.0, -10.0]
        from_mm = None if m is None else [start[0] - m[0], start[1] - m[1]]
        rows.append({"start_mm": start, "from_mm": from_mm, "success": i % 3 != 0,
                     "reason": "success" if i % 3 else "timeout"})
    got = evaluate.by_move(rows, "start_mm")
    assert list(got) == ["down 90+", "down 45-90", "within 45", "up 45-90", "up 90+",
                         "from rest"]
    for key, tally in got.items():
        mine = [r for r, w in zip(rows, want) if w == key]
        assert tally["n"] == len(mine)
        assert tally["successes"] == sum(r["success"] for r in mine)
    assert sum(v["n"] for v in got.values()) == len(rows)
