"""The touch sensor: geometry of touches, the sensor grid, events and contact states."""

import numpy as np
import pytest

from l2m_jax import scene, touch

R = 0.006   # fingertip radius (m)


@pytest.fixture(scope="module", params=["flat", "handheld"])
def screen(request):
    cfg = scene.SceneConfig(posture=request.param)
    idx = scene.scene_index(scene.mjx_model(cfg))
    return touch.Screen.from_scene(idx, cfg.phone)


def tip_at(screen, x_mm, y_mm, height_mm=0.0):
    """World position of the fingertip centre with its lowest point ``height_mm`` above the
    phone-frame point (x_mm, y_mm)."""
    p = np.array([x_mm / 1000, y_mm / 1000, R + height_mm / 1000])
    return touch.to_world(p, screen)


@pytest.mark.parametrize("x,y", [(0, 0), (10.3, -20.7), (-31.9, 72.2), (32.0, -73.1), (5.0, 5.0)])
def test_reports_the_touched_point_within_the_pitch(screen, x, y):
    t = touch.sense(tip_at(screen, x, y), R, screen, False, np.zeros(2), 5.0)
    assert bool(t.in_contact) and bool(t.down)
    np.testing.assert_allclose(t.raw_mm, [x, y], atol=1e-4)
    assert np.all(np.abs(np.asarray(t.point_mm) - [x, y]) <= screen.pitch_mm / 2 + 1e-6)


def test_grid_cells_and_pixels(screen):
    # the top-left corner of the screen is pixel (0, 0); bottom-right is (1080, 2400)
    t = touch.sense(tip_at(screen, -33.2, 73.9), R, screen, False, np.zeros(2), 1.0)
    assert tuple(np.asarray(t.cell)) == (0, 118)
    px = np.asarray(t.pixel)
    assert 0 <= px[0] < 1080 * 1.25 / 66.6 and 0 <= px[1] < 2400 * 1.25 / 148
    t = touch.sense(tip_at(screen, 33.2, -73.9), R, screen, False, np.zeros(2), 1.0)
    assert tuple(np.asarray(t.cell)) == (53, 0)
    assert np.asarray(t.pixel)[0] > 1080 * (1 - 1.25 / 66.6) and np.asarray(t.pixel)[1] > 2400 * (1 - 1.25 / 148)


def test_pixel_round_trip(screen):
    px = np.array([[0.0, 0.0], [1080.0, 2400.0], [540.0, 1200.0], [100.0, 2000.0]])
    np.testing.assert_allclose(touch.mm_to_pixel(touch.pixel_to_mm(px, screen), screen), px)
    np.testing.assert_allclose(touch.pixel_to_mm(np.array([540.0, 1200.0]), screen), [0, 0])


def test_down_up_event_order(screen):
    heights = [10.0, 3.0, 0.3, -0.2, 0.1, 2.0, 8.0]
    was, events = False, []
    for h in heights:
        t = touch.sense(tip_at(screen, 1.0, 2.0, h), R, screen, was, np.zeros(2), 5.0)
        if bool(t.down):
            events.append("down")
        if bool(t.up):
            events.append("up")
        was = bool(t.in_contact)
    assert events == ["down", "up"]


def test_contact_state_on_target_and_elsewhere(screen):
    target = np.array([10.0, -20.0])
    hit = touch.sense(tip_at(screen, 12.0, -21.0), R, screen, False, target, 5.0)
    miss = touch.sense(tip_at(screen, 20.0, -20.0), R, screen, False, target, 5.0)
    assert int(hit.state) == touch.ON_TARGET
    assert int(miss.state) == touch.ELSEWHERE


def test_no_touch_above_or_beside_the_screen(screen):
    above = touch.sense(tip_at(screen, 0.0, 0.0, 10.0), R, screen, False, np.zeros(2), 5.0)
    assert not bool(above.in_contact) and int(above.state) == touch.NONE
    assert float(above.height_mm) == pytest.approx(10.0, abs=1e-4)
    beside = touch.sense(tip_at(screen, 40.0, 0.0), R, screen, False, np.zeros(2), 5.0)
    assert not bool(beside.in_contact)


def test_jax_and_numpy_agree(screen):
    import jax.numpy as jnp
    tip = tip_at(screen, 7.7, -3.1, 0.2)
    a = touch.sense(tip, R, screen, False, np.array([8.0, -3.0]), 5.0)
    b = touch.sense(jnp.asarray(tip, jnp.float32), R, screen, jnp.bool_(False),
                    jnp.array([8.0, -3.0]), 5.0, xp=jnp)
    np.testing.assert_allclose(np.asarray(b.point_mm), a.point_mm, atol=1e-4)
    assert int(b.state) == int(a.state) and bool(b.down) == bool(a.down)


@pytest.mark.parametrize("x,y,h", [(0, 0, 0), (10.3, -20.7, 4.0), (-31.9, 72.2, 50.0)])
def test_goal_offset_is_the_goal_minus_the_fingertip_underside(screen, x, y, h):
    """The optional observation ``goal_offset`` (config ``obs_goal_offset``): phone-frame mm from
    the fingertip's lowest point to the goal, tanh-squashed; zero for a touch on the goal."""
    import jax.numpy as jnp

    from l2m_jax import task
    goal = task.phone_mm_to_world(np.array([x, y], np.float32), screen)
    for dx, dy in [(0.0, 0.0), (1.0, 0.0), (0.0, -2.5), (-7.0, 30.0)]:
        tip = tip_at(screen, x + dx, y + dy, h)
        off = task.goal_offset(tip, goal, R, screen)
        want = np.tanh(np.array([-dx, -dy, -h]) / task.GOAL_OFFSET_MM)
        np.testing.assert_allclose(off, want, atol=2e-4)
        np.testing.assert_allclose(task.goal_offset(jnp.asarray(tip), jnp.asarray(goal), R,
                                                    screen, jnp), off, atol=1e-5)
    # 1 mm near the goal moves it ~10x more than it moves the reference's world-box position
    near = task.goal_offset(tip_at(screen, x + 1.0, y, h), goal, R, screen)
    at = task.goal_offset(tip_at(screen, x, y, h), goal, R, screen)
    box = task.normalise_pos(tip_at(screen, x + 1.0, y, h)) - task.normalise_pos(tip_at(screen, x, y, h))
    assert abs(near[0] - at[0]) > 8 * np.abs(box).max()
