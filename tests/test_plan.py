"""Planning: events -> motor operators in the phone frame (mm, y up). Fast (no JAX)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from l2m_jax.logs import Episode, Event, LogError, read_log
from l2m_jax.plan import NAV_YX, Operator, Plan, plan_episode, px_to_mm
from l2m_jax.scene import Phone

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
PHONE = Phone()
HW, HH = PHONE.screen_w_mm / 2, PHONE.screen_h_mm / 2     # 33.3, 74.0


def episode(events, screen=(1080, 2400), **kw):
    return Episode(episode_id="e", source="log.json", screen_px=screen, events=events, **kw)


def tap(x, y, step=0, **kw):
    return Event("tap", step, touch_px=(x, y), lift_px=(x, y), where=f"log.json:e:{step}", **kw)


def json_log(tmp_path, events, w=1080, h=2400):
    p = tmp_path / "log.json"
    p.write_text(json.dumps({"format": "l2m-touchlog", "version": 1,
                             "screen": {"width_px": w, "height_px": h},
                             "episodes": [{"id": "e", "events": events}]}))
    return read_log(p)[0]


# ------------------------------------------------------------------------------- axes

def test_top_left_pixel_is_top_left_corner(tmp_path):
    ep = json_log(tmp_path, [{"type": "tap", "x": 0, "y": 0}])
    (op,) = plan_episode(ep).operators
    x, y = op.target_mm
    assert x < 0 and y > 0
    assert (x, y) == pytest.approx((-33.3, 74.0))


@pytest.mark.parametrize("px,mm", [((0, 0), (-HW, HH)), ((1080, 0), (HW, HH)),
                                   ((0, 2400), (-HW, -HH)), ((1080, 2400), (HW, -HH)),
                                   ((540, 1200), (0, 0)), ((810, 600), (HW / 2, HH / 2))])
def test_pixel_to_phone_frame(px, mm):
    assert px_to_mm(px, (1080, 2400)) == pytest.approx(mm, abs=1e-9)


def test_log_resolution_is_scaled_by_its_own_size():
    # the same normalised point in a 108 x 240 log and a 1080 x 2400 log
    assert px_to_mm((27, 60), (108, 240)) == pytest.approx(px_to_mm((270, 600), (1080, 2400)))
    (op,) = plan_episode(episode([tap(27, 60)], screen=(108, 240))).operators
    assert op.target_mm == pytest.approx((-HW / 2, HH / 2))


def test_other_phone():
    small = Phone(screen_w_mm=60.0, screen_h_mm=120.0, width_px=720, height_px=1440)
    (op,) = plan_episode(episode([tap(0, 0)]), phone=small).operators
    assert op.target_mm == pytest.approx((-30.0, 60.0))


def test_aspect_mismatch_is_noted():
    plan = plan_episode(episode([tap(10, 10)], screen=(1000, 1000)))
    assert any("differ in shape" in n for n in plan.notes)
    assert not any("differ in shape" in n for n in plan_episode(episode([tap(1, 1)])).notes)


# -------------------------------------------------------------------- the sample episode

def test_clock_sample_plan():
    (ep,) = read_log(EXAMPLES / "sample_episode_clock.json")
    plan = plan_episode(ep)
    assert isinstance(plan, Plan) and len(plan.operators) == 8
    assert [o.event_kind for o in plan.operators] == ["home"] + ["tap"] * 7
    assert all(o.kind == "tap" and o.end_mm == o.target_mm for o in plan.operators)
    assert [o.event_step for o in plan.operators] == list(range(8))
    home = plan.operators[0]
    assert home.target_mm == pytest.approx((0.0, (0.5 - 0.97) * 148.0))
    first = plan.operators[1]     # yx (0.8091, 0.5899): right of centre, lower half
    assert first.target_mm == pytest.approx(((0.5899 - 0.5) * 66.6, (0.5 - 0.8091) * 148.0))
    assert all(o.width_mm == 10.0 and o.source == "default" for o in plan.operators)
    assert [u["action_type"] for u in plan.unsupported] == ["STATUS_TASK_COMPLETE"]
    assert any("STATUS_TASK_COMPLETE not planned" in n for n in plan.notes)
    assert plan.posture == "flat"
    # our own JSON version of it plans the same
    (ep2,) = read_log(EXAMPLES / "clock.l2m.json")
    plan2 = plan_episode(ep2)
    for a, b in zip(plan2.operators, plan.operators):
        assert a.target_mm == pytest.approx(b.target_mm, abs=1e-6)
    assert len(plan2.operators) == 8 and plan2.posture == "flat"


def test_home_and_back():
    ops = plan_episode(episode([Event("home", 0), Event("back", 1)])).operators
    assert NAV_YX == {"home": (0.97, 0.5), "back": (0.97, 0.2)}
    assert ops[0].target_mm == pytest.approx((0.0, -0.47 * 148.0))
    assert ops[1].target_mm == pytest.approx(((0.2 - 0.5) * 66.6, -0.47 * 148.0))
    assert [o.kind for o in ops] == ["tap", "tap"]
    assert [o.event_kind for o in ops] == ["home", "back"]


# ----------------------------------------------------------------------- target sizes

def test_width_from_ui_box_aitw_example():
    eps = read_log(EXAMPLES / "aitw_example.tfrecord.gz")
    for ep in eps:
        plan = plan_episode(ep)
        assert len(plan.operators) == len(ep.events)
        for op, ev in zip(plan.operators, ep.events):
            if ev.kind == "tap":
                assert op.source == "ui_box"
                x0, y0, x1, y1 = op.box_mm
                assert x0 < x1 and y0 < y1
                assert x0 <= op.target_mm[0] <= x1 and y0 <= op.target_mm[1] <= y1
                assert op.width_mm == pytest.approx(max(2.0, min(20.0, min(x1 - x0, y1 - y0))))
            else:
                # home/back taps on the navigation bar: the tap default; swipes: the swipe's
                assert op.source == "default"
                assert op.width_mm == (16.0 if op.kind == "swipe" else 10.0)


def test_width_sources_and_clamping():
    evs = [tap(540, 1200, 0, ui_box_px=(500, 1180, 580, 1220)),     # 40 x 80 px box
           tap(540, 1200, 1, ui_box_px=(0, 0, 1080, 2400)),          # the whole screen
           tap(540, 1200, 2, ui_box_px=(539, 1199, 541, 1201)),      # 2 px box
           tap(540, 1200, 3, target_size_mm=7.0),
           tap(540, 1200, 4),
           tap(540, 1200, 5, ui_box_px=(0, 0, 100, 100), target_size_mm=6.0)]   # misses box
    ops = plan_episode(episode(evs), default_target_mm=9.0).operators
    assert ops[0].source == "ui_box"
    assert ops[0].width_mm == pytest.approx(min(80 / 2400 * 148, 40 / 1080 * 66.6))
    assert ops[0].box_mm == pytest.approx((-40 / 1080 * 66.6, -20 / 2400 * 148,
                                           40 / 1080 * 66.6, 20 / 2400 * 148))
    assert (ops[1].source, ops[1].width_mm) == ("ui_box", 20.0)
    assert (ops[2].source, ops[2].width_mm) == ("ui_box", 2.0)
    assert (ops[3].source, ops[3].width_mm, ops[3].box_mm) == ("log", 7.0, None)
    assert (ops[4].source, ops[4].width_mm) == ("default", 9.0)
    assert (ops[5].source, ops[5].width_mm) == ("log", 6.0)
    notes = plan_episode(episode(evs)).notes
    assert any("step 1: UI box side" in n and "clamped to 20" in n for n in notes)
    assert any("step 5: the touch lies outside its logged box" in n for n in notes)


# ---------------------------------------------------------------------------- swipes

def test_swipe_up_goes_up_in_the_phone_frame(tmp_path):
    ep = json_log(tmp_path, [{"type": "swipe", "path": [[540, 2000], [540, 1600], [540, 800]],
                              "target_mm": 12}])
    plan = plan_episode(ep)
    (op,) = plan.operators
    assert op.kind == "swipe" and op.source == "log" and op.width_mm == 12
    assert op.target_mm[1] < op.end_mm[1]          # pixels up = phone-frame y up
    assert op.target_mm == pytest.approx(px_to_mm((540, 2000), (1080, 2400)))
    assert op.end_mm == pytest.approx(px_to_mm((540, 800), (1080, 2400)))
    assert len(op.path_mm) == 3
    assert any("swipe path of 3 points" in n for n in plan.notes)


def test_aitw_swipe():
    (ep, _) = read_log(EXAMPLES / "aitw_example.tfrecord.gz")
    (op,) = [o for o in plan_episode(ep).operators if o.kind == "swipe"]
    assert op.end_mm[1] > op.target_mm[1] and op.box_mm is None
    # unsized, the swipe's regions are those the swipe operator is trained on, not the tap default
    from l2m_jax import config
    assert (op.source, op.width_mm) == ("default", 2 * config.default_config().swipe.region_radius_mm)
    taps = [o for o in plan_episode(ep).operators if o.kind == "tap" and o.source == "default"]
    assert taps and all(o.width_mm == 10.0 for o in taps)


# ------------------------------------------------------------------------ errors, style

def test_off_screen_tap_raises():
    ep = episode([tap(10, 10, 0), tap(-5, 100, 1)])
    with pytest.raises(LogError, match="^" + re.escape("log.json, episode 'e', step 1: tap target")
                       + ".*lies off the 66.6 x 148 mm screen"):
        plan_episode(ep)
    with pytest.raises(LogError, match=r"step 0: tap target .* off the"):
        plan_episode(episode([tap(540, 2401)]))
    sw = Event("swipe", 3, touch_px=(10, 10), lift_px=(10, 3000),
               path_px=((10, 10), (10, 3000)))
    with pytest.raises(LogError, match=r"episode 'e', step 3: swipe path point 1 .* off the"):
        plan_episode(episode([sw]))


def test_bad_screen_and_arguments():
    with pytest.raises(LogError, match=r"log.json, episode 'e': invalid screen size 0 x 2400"):
        plan_episode(episode([tap(0, 0)], screen=(0, 2400)))
    with pytest.raises(ValueError, match="style must be one of"):
        plan_episode(episode([tap(0, 0)]), style="sloppy")
    with pytest.raises(ValueError, match="default_target_mm"):
        plan_episode(episode([tap(0, 0)]), default_target_mm=0)
    with pytest.raises(ValueError, match="posture"):
        plan_episode(episode([tap(0, 0)]), posture="lying")


def test_style_and_posture():
    ep = episode([tap(1, 1, 0), tap(1, 1, 1, style="accurate")], posture="handheld")
    plan = plan_episode(ep, style="fast")
    assert [o.style for o in plan.operators] == ["fast", "accurate"]
    assert plan.posture == "handheld"
    plan = plan_episode(ep, posture="flat")
    assert plan.posture == "flat" and any("overrides" in n for n in plan.notes)


def test_empty_episode_plans_nothing():
    plan = plan_episode(episode([]))
    assert plan.operators == [] and any("no motor events" in n for n in plan.notes)


def test_operator_fields():
    (op,) = plan_episode(episode([tap(540, 1200, 0, ui_box_px=(500, 1180, 580, 1220))])).operators
    assert isinstance(op, Operator)
    assert (op.kind, op.event_step, op.style, op.where) == ("tap", 0, "normal", "log.json:e:0")
    assert op.end_mm == op.target_mm
