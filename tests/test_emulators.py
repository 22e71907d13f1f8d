"""Emulators: prototype, AitW replay, AndroidEnv adapter, gesture recognition. Fast, no jax."""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from l2m_jax.emulators import (AitwReplayEmulator, Element, Expected, PrototypeEmulator,
                               PrototypeError, ReplayStep, classify_gesture, make_emulator)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "prototype_settings.json"


def _centre(emu, element_id):
    for el in emu.elements():
        if el.id == element_id:
            return el.centre_px
    raise KeyError(element_id)


def corners_spec():
    """100 x 200 px: a red element at the top-left, a blue one at the bottom-right."""
    return {"format": "l2m-prototype", "version": 1, "size": [100, 200], "start": "s",
            "screens": {
                "s": {"background": "#000000", "elements": [
                    {"id": "tl", "box": [0, 0, 40, 40], "kind": "button", "color": "#FF0000",
                     "on_tap": "top_left"},
                    {"id": "br", "box": [60, 160, 100, 200], "kind": "button",
                     "color": "#0000FF", "on_tap": "bottom_right"}],
                      "on_swipe": {"up": "up", "down": "down", "left": "left",
                                   "right": "right"}},
                "top_left": {"background": "#110000"},
                "bottom_right": {"background": "#000011"},
                "up": {"background": "#010101"}, "down": {"background": "#020202"},
                "left": {"background": "#030303"}, "right": {"background": "#040404"}}}


# ---- prototype -------------------------------------------------------------------------------

def test_example_prototype_transitions():
    emu = PrototypeEmulator(EXAMPLE)
    assert emu.screen_size == (1080, 2400)
    assert set(emu.screen_ids) == {"home", "settings", "display"}
    home = emu.frame()
    assert home.shape == (2400, 1080, 3) and home.dtype == np.uint8
    assert emu.state == "home"

    # a tap on empty background does nothing
    fid = emu.frame_id
    r = emu.tap(540, 1000)
    assert not r.changed and emu.state == "home" and emu.frame_id == fid
    assert r.element is None or r.element.id == "clock_widget"
    # a tap on an element without on_tap does nothing either
    r = emu.tap(*_centre(emu, "phone"))
    assert r.element.id == "phone" and not r.changed and emu.state == "home"

    # tap Settings -> settings list
    r = emu.tap(*_centre(emu, "settings"))
    assert r.changed and r.element.id == "settings" and emu.state == "settings"
    assert r.info["transition"] == ("home", "settings")
    assert not np.array_equal(emu.frame(), home)

    # tap Display -> detail page; swipe right there -> back to the list
    emu.tap(*_centre(emu, "display"))
    assert emu.state == "display"
    r = emu.swipe((100, 1000), (900, 1000))
    assert r.gesture.kind == "swipe" and r.gesture.direction == "right"
    assert r.changed and emu.state == "settings"
    emu.tap(*_centre(emu, "back"))
    assert emu.state == "home"

    # swipe up on home -> settings
    r = emu.swipe((540, 2000), (540, 900))
    assert r.gesture.direction == "up" and emu.state == "settings"

    emu.reset()
    assert emu.state == "home" and emu.history == [] and np.array_equal(emu.frame(), home)


def test_prototype_frames_deterministic_and_cached():
    a, b = PrototypeEmulator(EXAMPLE), PrototypeEmulator(EXAMPLE)
    for sid in a.screen_ids:
        fa, fb = a.render(sid), b.render(sid)
        assert np.array_equal(fa, fb)
        assert a.render(sid) is fa            # cached per screen
        assert not fa.flags.writeable
    assert len({a.render(s).tobytes() for s in a.screen_ids}) == 3
    # elements are drawn where their boxes are
    f = a.render("home")
    x0, y0, x1, y1 = next(e.box_px for e in a.elements() if e.id == "settings")
    assert tuple(f[int((y0 + y1) / 2), int(x0) + 3]) == (0x5F, 0x63, 0x68)   # left edge, mid
    assert tuple(f[int((y0 + y1) / 2), int(x0) - 3]) == (0x1E, 0x3A, 0x5F)   # background


def test_prototype_yaml_and_dict(tmp_path):
    yaml = pytest.importorskip("yaml")
    p = tmp_path / "p.yaml"
    p.write_text(yaml.safe_dump(corners_spec()))
    a, b = PrototypeEmulator(p), make_emulator("prototype", spec=corners_spec())
    assert np.array_equal(a.frame(), b.frame())


def test_orientation_top_left_and_bottom_right():
    emu = PrototypeEmulator(corners_spec())
    f = emu.frame()
    assert f.shape == (200, 100, 3)               # (H, W, 3): row = y, column = x
    assert tuple(f[5, 5]) == (255, 0, 0)          # top-left element is red
    assert tuple(f[195, 95]) == (0, 0, 255)       # bottom-right element is blue
    assert tuple(f[195, 5]) == (0, 0, 0)          # bottom-left: background
    assert emu.element_at(5, 5).id == "tl"
    assert emu.element_at(95, 195).id == "br"
    assert emu.element_at(95, 5) is None and emu.element_at(5, 195) is None
    r = emu.tap(5, 5)
    assert (r.x, r.y) == (5.0, 5.0) and r.element.id == "tl" and emu.state == "top_left"
    emu.reset()
    emu.tap(95, 195)
    assert emu.state == "bottom_right"
    emu.reset()
    emu.tap(95, 5)                                # top-right: nothing there
    assert emu.state == "s"
    # the log has the right pixel coordinates
    assert [(h.event, h.x, h.y) for h in emu.history] == [("down", 95.0, 5.0), ("up", 95.0, 5.0)]


def test_touch_outside_screen_raises():
    emu = PrototypeEmulator(EXAMPLE)
    with pytest.raises(ValueError, match=r"x=1100.*1080"):
        emu.touch_down(1100, 10)
    with pytest.raises(ValueError, match=r"y=-1.*2400"):
        emu.touch_down(10, -1)
    with pytest.raises(ValueError, match="y=nan"):
        emu.element_at(10, float("nan"))
    emu.touch_down(1080, 2400)                    # the far edges are on the screen
    with pytest.raises(ValueError, match="x=2000"):
        emu.touch_move(2000, 10)
    emu.touch_up(1080, 2400)


def test_touch_sequence_errors():
    emu = PrototypeEmulator(corners_spec())
    with pytest.raises(RuntimeError, match="without a touch_down"):
        emu.touch_move(1, 1)
    with pytest.raises(RuntimeError, match="without a touch_down"):
        emu.touch_up(1, 1)
    emu.touch_down(1, 1)
    with pytest.raises(RuntimeError, match="already down"):
        emu.touch_down(2, 2)


def _bad(tmp_path, mutate, name="bad.json"):
    spec = copy.deepcopy(corners_spec())
    mutate(spec)
    p = tmp_path / name
    p.write_text(json.dumps(spec))
    return p


@pytest.mark.parametrize("mutate, message", [
    (lambda s: s["screens"]["s"]["elements"][0].update(on_tap="nowhere"),
     r"element #0 \('tl'\): on_tap goes to unknown screen 'nowhere'"),
    (lambda s: s["screens"]["s"]["on_swipe"].update(up="nowhere"),
     r"screen 's': on_swipe 'up' goes to unknown screen 'nowhere'"),
    (lambda s: s["screens"]["s"]["elements"][1].update(box=[60, 160, 101, 200]),
     r"element #1 \('br'\): box \[60, 160, 101, 200\] extends outside the 100x200 px screen"),
    (lambda s: s["screens"]["s"]["elements"][1].update(box=[60, 160, 60, 200]),
     r"'br'.*empty"),
    (lambda s: s.pop("start"), r"missing 'start'"),
    (lambda s: s.update(start="nope"), r"start screen 'nope' is not among the screens"),
    (lambda s: s.update(format="figma"), r"'format' must be 'l2m-prototype'"),
    (lambda s: s["screens"]["s"]["elements"][0].update(on_tab="x"), r"unknown key.*on_tab"),
    (lambda s: s["screens"]["s"]["elements"][0].update(color="red"), r"'tl'.*'#RRGGBB'"),
    (lambda s: s["screens"]["s"]["on_swipe"].update(sideways="up"), r"direction 'sideways'"),
    (lambda s: s["screens"]["s"]["elements"].append(
        {"id": "tl", "box": [0, 0, 1, 1]}), r"duplicate element id"),
])
def test_prototype_validation_errors(tmp_path, mutate, message):
    p = _bad(tmp_path, mutate)
    with pytest.raises(PrototypeError, match=message) as e:
        PrototypeEmulator(p)
    assert str(p) in str(e.value)                 # the file is named


def test_prototype_malformed_files(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text('{"format": "l2m-prototype", "version": 1,\n "size": [1, 2],,}')
    with pytest.raises(PrototypeError, match=r"broken.json: malformed JSON at line 2"):
        PrototypeEmulator(p)
    q = tmp_path / "broken.yaml"
    q.write_text("format: l2m-prototype\nscreens: [unclosed\n")
    with pytest.raises(PrototypeError, match=r"broken.yaml: malformed YAML"):
        PrototypeEmulator(q)
    with pytest.raises(PrototypeError, match=r"missing.json: cannot read"):
        PrototypeEmulator(tmp_path / "missing.json")


# ---- gestures --------------------------------------------------------------------------------

def test_classify_gesture():
    assert classify_gesture((100, 100), (105, 103), 10) == ("tap", None)
    assert classify_gesture((100, 100), (100, 20), 10) == ("swipe", "up")      # y grows down
    assert classify_gesture((100, 100), (110, 300), 10) == ("swipe", "down")
    assert classify_gesture((100, 100), (20, 90), 10) == ("swipe", "left")
    assert classify_gesture((100, 100), (300, 150), 10) == ("swipe", "right")


def test_gesture_recognition_through_emulator():
    emu = PrototypeEmulator(corners_spec(), tap_threshold_px=8)
    assert emu.tap_threshold_px == 8
    # a jittery tap (moves, but ends within the threshold) is a tap
    emu.touch_down(20, 20)
    emu.touch_move(22, 23)
    r = emu.touch_up(23, 24)
    assert r.gesture.kind == "tap" and r.gesture.path == ((20, 20), (22, 23), (23, 24))
    assert emu.state == "top_left"
    for end, direction in [((50, 20), "up"), ((50, 180), "down"), ((10, 100), "left"),
                           ((90, 100), "right")]:
        emu.reset()
        r = emu.swipe((50, 100), end)
        assert r.gesture.kind == "swipe" and r.gesture.direction == direction
        assert emu.state == direction and r.changed
    # the same 6 px displacement is a swipe with a smaller threshold
    emu = PrototypeEmulator(corners_spec(), tap_threshold_px=5)
    emu.touch_down(50, 100)
    r = emu.touch_up(50, 94)
    assert r.gesture.kind == "swipe" and r.gesture.direction == "up"
    # the default threshold scales with the screen
    assert PrototypeEmulator(EXAMPLE).tap_threshold_px == pytest.approx(0.04 * 1080)


def test_history_and_times():
    emu = PrototypeEmulator(corners_spec())
    emu.touch_down(10, 10, t=0.5)
    emu.touch_move(11, 10, t=0.55)
    r = emu.touch_up(11, 11, t=0.6)
    assert [h.event for h in emu.history] == ["down", "move", "up"]
    assert [h.index for h in emu.history] == [0, 1, 2]
    assert emu.history[0].state == "s" and r.state == "top_left"
    assert r.gesture.duration == pytest.approx(0.1)
    assert emu.gestures == [r.gesture]


# ---- AitW replay -----------------------------------------------------------------------------

W, H = 200, 400


def replay_steps():
    img0 = np.full((H, W, 3), 10, np.uint8)
    img1 = np.full((H, W, 3), 20, np.uint8)
    return [
        ReplayStep(img0, ui_boxes_px=[(0, 0, 50, 50), (100, 100, 150, 150)],
                   ui_texts=["a", "b"], expected=("tap", 1)),
        ReplayStep(img1, ui_boxes_px=[], expected=("tap", (100.0, 300.0))),
        ReplayStep(None, ui_boxes_px=[(10, 10, 190, 60)], ui_texts=["list"],
                   expected=("swipe", (100, 350), (100, 50))),
        ReplayStep(None, expected=None),                     # e.g. typing: skipped
        ReplayStep(None, expected=("back",)),
        ReplayStep(None, expected=None),                     # task complete
    ]


def test_aitw_hit_advances_miss_counts():
    emu = AitwReplayEmulator(replay_steps())
    assert emu.screen_size == (W, H) and emu.state == 0
    f0 = emu.frame()
    assert tuple(f0[0, 0]) == (10, 10, 10)
    assert emu.element_at(120, 120).id == "ui1" and emu.element_at(120, 120).label == "b"

    r = emu.tap(25, 25)                          # box 0: the wrong element
    assert r.hit is False and not r.changed and emu.state == 0 and emu.misses == 1
    r = emu.tap(125, 125)                        # box 1: the logged element
    assert r.hit is True and r.changed and emu.state == 1
    assert tuple(emu.frame()[0, 0]) == (20, 20, 20)

    r = emu.tap(100 + emu.tolerance_px + 1, 300)  # just outside the point tolerance
    assert r.hit is False and emu.state == 1
    r = emu.swipe((100, 300), (100, 100))         # a swipe where a tap is expected: miss
    assert r.hit is False and emu.state == 1
    emu.tap(103, 298)
    assert emu.state == 2

    r = emu.swipe((100, 350), (100, 300))        # 50 px > the 8 px default threshold: swipe up
    assert r.gesture.direction == "up" and r.hit is True
    # step 3 (no touch) was passed over: now on the back step
    assert emu.state == 4
    placeholder = emu.frame()
    assert tuple(placeholder[H // 2, W // 2]) == (128, 128, 128)

    r = emu.tap(W * 0.5, H * 0.97)               # home position, not back
    assert r.hit is False
    r = emu.tap(W * 0.2, H * 0.5)                # back's x, but not in the navigation bar
    assert r.hit is False
    r = emu.tap(W * 0.2 + 5, H - 3)              # navigation bar, near the back button
    assert r.hit is True
    assert emu.finished and not emu.failed

    rep = emu.report()
    assert rep["hits"] == 4 and rep["misses"] == 5 and rep["finished"]
    per = rep["per_step"]
    assert [p["hits"] for p in per] == [1, 1, 1, 0, 1, 0]
    assert [p["misses"] for p in per] == [1, 2, 0, 0, 2, 0]
    assert [p["skipped"] for p in per] == [False, False, False, True, False, True]
    assert per[0]["touches"][0]["start"] == (25.0, 25.0) and per[0]["touches"][0]["hit"] is False
    # touches after the end are ignored
    r = emu.tap(10, 10)
    assert r.info["ignored"] == "finished" and emu.misses == 5


def test_aitw_end_vs_retry():
    retry = AitwReplayEmulator(replay_steps(), on_miss="retry")
    retry.tap(25, 25)
    assert not retry.finished and retry.misses == 1
    retry.tap(125, 125)
    assert retry.state == 1                      # the corrective tap still counts

    end = AitwReplayEmulator(replay_steps(), on_miss="end")
    r = end.tap(25, 25)
    assert end.finished and end.failed and end.misses == 1 and r.info["failed"]
    end.tap(125, 125)
    assert end.state == 0 and end.hits == 0       # nothing more happens

    end.reset()
    assert not end.finished and not end.failed and end.misses == 0 and end.state == 0
    with pytest.raises(ValueError, match="on_miss"):
        AitwReplayEmulator(replay_steps(), on_miss="ignore")


def test_aitw_expected_validation_and_manual_advance():
    with pytest.raises(ValueError, match=r"step 0: .*box index 5 out of range"):
        AitwReplayEmulator([ReplayStep(None, ui_boxes_px=[(0, 0, 1, 1)], expected=("tap", 5))])
    with pytest.raises(ValueError, match="unknown kind 'pinch'"):
        AitwReplayEmulator([ReplayStep(None, expected=("pinch", 1))])
    emu = AitwReplayEmulator([{"image": None, "expected": None},
                              {"image": None, "expected": ("tap", (10, 10, 20, 20))}],
                             skip_non_touch=False, screen_size=(100, 100))
    assert emu.state == 0
    r = emu.tap(15, 15)
    assert r.info["ignored"] == "non-touch step" and emu.state == 0
    emu.advance()
    assert emu.state == 1
    emu.tap(15, 15)
    assert emu.finished


def test_aitw_resizes_recorded_images():
    small = np.zeros((40, 20, 3), np.uint8)
    small[:, 10:] = 255
    emu = AitwReplayEmulator([ReplayStep(small, expected=("tap", (50, 50)))],
                             screen_size=(100, 200))
    f = emu.frame()
    assert f.shape == (200, 100, 3)
    assert f[100, 10, 0] == 0 and f[100, 90, 0] == 255


def _fake_episode():
    img = np.full((H, W, 3), 7, np.uint8)
    steps = [SimpleNamespace(step_id=10 + i, image=img if i == 0 else None,
                             ui_boxes_px=((0, 0, 100, 100),), ui_texts=("ok",),
                             ui_types=("BUTTON",)) for i in range(4)]
    events = [SimpleNamespace(kind="tap", step=10, touch_px=(50, 50), lift_px=(50, 50),
                              ui_box_px=(0, 0, 100, 100)),
              SimpleNamespace(kind="swipe", step=11, touch_px=(100, 300), lift_px=(100, 100),
                              ui_box_px=None),
              SimpleNamespace(kind="home", step=13, touch_px=None, lift_px=None,
                              ui_box_px=None)]
    return SimpleNamespace(steps=steps, events=events, screen_px=(W, H))


def test_aitw_from_episode_duck_typed():
    emu = AitwReplayEmulator.from_episode(_fake_episode(), on_miss="end")
    assert [e and e.kind for e in emu.expected] == ["tap", "swipe", None, "home"]
    assert emu.expected[0].box == (0, 0, 100, 100) and emu.expected[0].point == (50, 50)
    assert emu.element_at(10, 10).kind == "BUTTON"
    emu.tap(99, 99)
    emu.swipe((100, 300), (110, 50))
    assert emu.state == 3                          # step 12 has no event: passed over
    emu.tap(W / 2 + 3, H - 4)
    assert emu.finished and not emu.failed
    emu2 = make_emulator("aitw", episode=_fake_episode())
    emu2.tap(150, 150)
    assert emu2.misses == 1 and emu2.state == 0


def test_aitw_from_episode_without_steps():
    ep = SimpleNamespace(steps=[], screen_px=(W, H), events=[
        SimpleNamespace(kind="tap", step=0, touch_px=(20, 20), lift_px=(20, 20),
                        ui_box_px=None),
        SimpleNamespace(kind="tap", step=1, touch_px=(150, 350), lift_px=(150, 350),
                        ui_box_px=(100, 300, 200, 400))])
    emu = AitwReplayEmulator.from_episode(ep)
    assert emu.num_steps == 2 and emu.frame().shape == (H, W, 3)
    emu.tap(21, 19)
    emu.tap(199, 399)
    assert emu.finished


def test_aitw_from_log_model_if_present():
    model = pytest.importorskip("l2m_jax.logs.model")
    img = np.zeros((H, W, 3), np.uint8)
    steps = [model.Step(step_id=0, action_type="DUAL_POINT", image=img,
                        ui_boxes_px=((0, 0, 100, 100),), ui_texts=("x",), ui_types=("T",)),
             model.Step(step_id=1, action_type="PRESS_BACK", image=img),
             model.Step(step_id=2, action_type="STATUS_TASK_COMPLETE", image=img)]
    events = [model.Event(kind="tap", step=0, touch_px=(50.0, 50.0), lift_px=(50.0, 50.0),
                          ui_box_px=(0.0, 0.0, 100.0, 100.0)),
              model.Event(kind="back", step=1)]
    ep = model.Episode(episode_id="e", source="test", screen_px=(W, H), events=events,
                       steps=steps)
    emu = AitwReplayEmulator.from_episode(ep)
    assert [e and e.kind for e in emu.expected] == ["tap", "back", None]
    emu.tap(50, 50)
    emu.tap(0.2 * W, H - 2)
    assert emu.finished and emu.misses == 0


# ---- AndroidEnv ------------------------------------------------------------------------------

def test_android_missing_dependency_message(monkeypatch):
    from l2m_jax.emulators import androidenv

    monkeypatch.setitem(sys.modules, "android_env", None)
    with pytest.raises(ImportError, match=r'pip install "l2m-jax\[android\]"'):
        androidenv.AndroidEnvEmulator.fake((100, 200))


def test_android_env_fake_simulator_plumbing():
    pytest.importorskip("android_env", reason="android-env is the optional extra "
                        "l2m-jax[android]; not installed")
    fake = pytest.importorskip("android_env.components.simulators.fake.fake_simulator")
    from android_env.components import config_classes

    from l2m_jax.emulators import AndroidEnvEmulator

    class RecordingSimulator(fake.FakeSimulator):
        def __init__(self, config):
            super().__init__(config)
            self.touches = []

        def send_touch(self, touches):
            self.touches.extend(touches)

    w, h = 108, 240
    sim = RecordingSimulator(config_classes.FakeSimulatorConfig(screen_dimensions=(h, w)))
    emu = AndroidEnvEmulator.fake(simulator=sim, tap_threshold_px=5)
    try:
        assert emu.screen_size == (w, h)
        f = emu.frame()
        assert f.shape == (h, w, 3) and f.dtype == np.uint8
        sim.touches.clear()                     # reset() lifts all fingers at (0, 0)

        fid = emu.frame_id
        emu.touch_down(3, 7)                    # near the top-left
        emu.touch_move(50.9, 7.2)
        r = emu.touch_up(100.4, 235.0)          # near the bottom-right
        assert [a for a, _ in emu.actions] == [0, 0, 1]          # TOUCH, TOUCH, LIFT
        nx, ny = emu.actions[0][1]
        assert 0 < nx < 0.05 and 0 < ny < 0.05                   # (x, y) order, normalised
        # the simulator receives exactly the pixels we touched: (x, y, is_down, finger)
        assert sim.touches == [(3, 7, True, 0), (50, 7, True, 0), (100, 235, False, 0)]
        assert r.gesture.kind == "swipe" and r.gesture.direction == "down"
        assert emu.frame_id > fid               # FakeSimulator's frames are random pixels
        assert emu.element_at(3, 7) is None     # no view hierarchy

        emu.view_hierarchy = [Element("btn", (0, 0, 54, 120), "OK", "button")]
        assert emu.element_at(3, 7).id == "btn" and emu.element_at(100, 235) is None
        with pytest.raises(ValueError, match=r"x=200.*108"):
            emu.touch_down(200, 5)

        n = len(sim.touches)
        emu.refresh()                           # REPEAT: a new frame, nothing sent
        assert len(sim.touches) == n and emu.actions[-1][0] == 2
        emu.reset()
        assert emu.history == [] and emu.actions == []
    finally:
        emu.close()


def test_android_make_emulator_fake():
    pytest.importorskip("android_env", reason="android-env (l2m-jax[android]) not installed")
    emu = make_emulator("android", screen_size=(60, 120))
    try:
        assert emu.screen_size == (60, 120)
        r = emu.tap(30, 60)
        assert r.gesture.kind == "tap" and [a for a, _ in emu.actions] == [0, 1]
    finally:
        emu.close()


def test_make_emulator_unknown_kind():
    with pytest.raises(ValueError, match="unknown emulator kind 'ios'"):
        make_emulator("ios")
    emu = make_emulator("aitw", steps=[ReplayStep(None, expected=Expected("tap", point=(5, 5)))],
                        screen_size=(10, 10))
    assert emu.screen_size == (10, 10)
