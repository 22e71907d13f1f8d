"""Touch-log readers: TFRecord framing, tf.train.Example, AitW, our JSON/CSV, read_log.

Real-format data only: TFRecords are written with our writer in the AitW layout and read back.
Fast (no JAX, no MuJoCo).
"""

from __future__ import annotations

import gzip
import json
import re
import runpy
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from l2m_jax.logs import LogError, log_kind, read_csv, read_log, write_csv
from l2m_jax.logs.aitw import ACTION_IDS, TAP_THRESHOLD, dual_point_event, smallest_box_containing
from l2m_jax.logs.tfrecord import (Feature, bytes_feature, decode_example, encode_example,
                                   encode_record, float_feature, int64_feature, is_gzip,
                                   iter_records, masked_crc32c, read_records, write_records)

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
W, H = 108, 240


def at(*parts) -> str:
    """Regex for the start of a LogError message: 'file, part, part: '."""
    return "^" + re.escape(", ".join(str(p) for p in parts) + ": ")


# ------------------------------------------------------------------------ AitW data helpers

def aitw_step(ep, sid, n, action="DUAL_POINT", touch=(-1.0, -1.0), lift=None, *, w=W, h=H,
              boxes=(), texts=None, types=None, image=True, seed=0, **override):
    """One AitW step as a feature dict (real feature names). boxes: normalised (y, x, h, w)."""
    lift = touch if lift is None else lift
    img = np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)
    f = {
        "episode_id": bytes_feature(ep),
        "step_id": int64_feature(sid),
        "episode_length": int64_feature(n),
        "goal_info": bytes_feature("turn on wifi"),
        "results/action_type": int64_feature(ACTION_IDS[action] if isinstance(action, str)
                                             else action),
        "results/yx_touch": float_feature(touch),
        "results/yx_lift": float_feature(lift),
        "results/type_action": bytes_feature("hello" if action == "TYPE" else ""),
        "image/height": int64_feature(h),
        "image/width": int64_feature(w),
        "image/channels": int64_feature(3),
        "image/encoded": bytes_feature(img.tobytes() if image else b""),
        "image/ui_annotations_positions": float_feature([v for b in boxes for v in b]),
        "image/ui_annotations_text": bytes_feature(texts if texts is not None
                                                   else [f"t{i}" for i in range(len(boxes))]),
        "image/ui_annotations_ui_types": bytes_feature(types if types is not None
                                                       else ["TEXT"] * len(boxes)),
        "current_activity": bytes_feature("com.android.settings.Settings"),
        "device_type": bytes_feature("Pixel 6"),
        "android_api_level": int64_feature(31),
    }
    for k, v in override.items():
        k = k.replace("__", "/")
        if v is None:
            f.pop(k)
        else:
            f[k] = v
    return f


def write_aitw(path, steps, compression="auto"):
    write_records(path, [encode_example(s) for s in steps], compression)
    return path


def good_steps():
    """Two episodes, interleaved and out of order."""
    big = (0.3, 0.1, 0.2, 0.8)        # y, x, h, w
    small = (0.35, 0.4, 0.05, 0.2)
    a = [aitw_step("A", 0, 4, "PRESS_HOME", seed=1),
         aitw_step("A", 1, 4, "DUAL_POINT", (0.375, 0.5), (0.38, 0.5), boxes=[big, small],
                   texts=["Wi-Fi row", "Wi-Fi"], types=["TEXT", "ICON_WIFI"], seed=2),
         aitw_step("A", 2, 4, "DUAL_POINT", (0.8, 0.5), (0.2, 0.5), seed=3),
         aitw_step("A", 3, 4, "STATUS_TASK_COMPLETE", seed=4)]
    b = [aitw_step("B", 0, 3, "TYPE", seed=5),
         aitw_step("B", 1, 3, "PRESS_BACK", seed=6),
         aitw_step("B", 2, 3, "PRESS_ENTER", seed=7)]
    return [a[0], b[1], a[2], b[0], a[1], b[2], a[3]]


# ------------------------------------------------------------------------------ framing

def test_crc32c_and_masking():
    import google_crc32c
    assert google_crc32c.value(b"123456789") == 0xE3069283     # the CRC32C check value
    crc = google_crc32c.value(b"abc")
    assert masked_crc32c(b"abc") == ((((crc >> 15) | (crc << 17)) & 0xFFFFFFFF) + 0xA282EAD8) \
        % 2**32
    rec = encode_record(b"abc")
    assert struct.unpack("<Q", rec[:8])[0] == 3
    assert struct.unpack("<I", rec[8:12])[0] == masked_crc32c(rec[:8])
    assert rec[12:15] == b"abc" and struct.unpack("<I", rec[15:])[0] == masked_crc32c(b"abc")


@pytest.mark.parametrize("name,compression", [("r.tfrecord", None), ("r.tfrecord.gz", "gzip"),
                                              ("r.tfrecord", "gzip"), ("noext", "gzip")])
def test_tfrecord_roundtrip(tmp_path, name, compression):
    recs = [b"", b"x", bytes(range(256)) * 40]
    p = tmp_path / name
    write_records(p, recs, compression)
    assert is_gzip(p) == (compression == "gzip")
    assert read_records(p) == recs
    offsets = [o for _, o, _ in iter_records(p)]
    assert offsets == [0, 16, 33]


def test_gzip_output_is_deterministic(tmp_path):
    write_records(tmp_path / "a.gz", [b"abc"] * 3)
    write_records(tmp_path / "b.gz", [b"abc"] * 3)
    assert (tmp_path / "a.gz").read_bytes() == (tmp_path / "b.gz").read_bytes()


def test_bad_data_crc_names_record_and_offset(tmp_path):
    p = tmp_path / "r.tfrecord"
    write_records(p, [b"first", b"second!", b"third"])
    raw = bytearray(p.read_bytes())
    off1 = 12 + 5 + 4
    raw[off1 + 12 + 2] ^= 0xFF          # a data byte of record 1
    p.write_bytes(bytes(raw))
    with pytest.raises(LogError, match=at(p, f"record 1 at byte offset {off1}")
                       + "bad CRC of the record data"):
        read_records(p)
    assert read_records(p, check_crc=False)[1] != b"second!"


def test_bad_length_crc(tmp_path):
    p = tmp_path / "r.tfrecord"
    write_records(p, [b"first", b"second"])
    raw = bytearray(p.read_bytes())
    raw[21 + 9] ^= 0x01                 # the length CRC of record 1
    p.write_bytes(bytes(raw))
    with pytest.raises(LogError, match=at(p, "record 1 at byte offset 21")
                       + "bad CRC of the record length"):
        read_records(p)


def test_bad_crc_in_gzip_file(tmp_path):
    p = tmp_path / "r.tfrecord.gz"
    data = bytearray(encode_record(b"first") + encode_record(b"second"))
    data[-6] ^= 0x10
    p.write_bytes(gzip.compress(bytes(data)))
    with pytest.raises(LogError, match=at(p, "record 1 at byte offset 21")
                       + "bad CRC of the record data in the decompressed stream"):
        read_records(p)


@pytest.mark.parametrize("cut,msg", [(3, "truncated record: the header announces 6 data"),
                                     (9, "truncated record"),
                                     (24, "truncated record header: 9 of 12 bytes")])
def test_truncated(tmp_path, cut, msg):
    p = tmp_path / "r.tfrecord"
    write_records(p, [b"first", b"second"])   # 21 + 22 bytes
    p.write_bytes(p.read_bytes()[:-cut] if cut != 24 else p.read_bytes()[:21 + 9])
    with pytest.raises(LogError, match=at(p, "record 1 at byte offset 21") + re.escape(msg)):
        read_records(p)


def test_truncated_gzip_stream(tmp_path):
    p = tmp_path / "r.gz"
    write_records(p, [bytes(1000)] * 5, "gzip")
    p.write_bytes(p.read_bytes()[:-12])
    with pytest.raises(LogError, match=re.escape(str(p)) + ".*truncated"):
        read_records(p)


def test_empty_files(tmp_path):
    p = tmp_path / "e.tfrecord"
    p.write_bytes(b"")
    with pytest.raises(LogError, match=at(p) + "empty file"):
        read_records(p)
    g = tmp_path / "e.tfrecord.gz"
    g.write_bytes(gzip.compress(b""))
    with pytest.raises(LogError, match=at(g) + r"empty file: no records \(empty GZIP stream\)"):
        read_records(g)
    with pytest.raises(LogError, match=at(p) + "empty file"):
        read_log(p)


# ------------------------------------------------------------------------ tf.train.Example

def test_example_wire_format():
    # Example{features{feature{key: "a" value{int64_list{value: 1}}}}}, by hand
    assert encode_example({"a": 1}).hex() == "0a0c0a0a0a016112051a030a0101"
    # packed floats: FloatList.value = [1.0] -> 0a 04 0000803f
    assert encode_example({"f": float_feature(1.0)}).hex() == "0a0f0a0d0a0166120812060a040000803f"


def test_example_roundtrip():
    data = encode_example({"b": [b"x", "y"], "s": "z", "i": np.array([1, -2**40]),
                           "f": [0.5, 1.25], "e": float_feature([]), "img": bytes(range(256))})
    d = decode_example(data)
    assert d["b"] == Feature("bytes", [b"x", b"y"]) and d["s"].values == [b"z"]
    assert d["i"].kind == "int64" and d["i"].values.tolist() == [1, -2**40]
    assert d["f"].kind == "float" and d["f"].values.dtype == np.float32
    assert d["f"].values.tolist() == [0.5, 1.25]
    assert d["e"].kind == "float" and len(d["e"].values) == 0
    assert d["img"].values == [bytes(range(256))]
    with pytest.raises(ValueError, match="empty list"):
        encode_example({"x": []})


def test_not_an_example(tmp_path):
    p = tmp_path / "bad.tfrecord"
    write_records(p, [encode_example(aitw_step("A", 0, 1, "PRESS_HOME")), b"\xff\xff\xff\xff"])
    with pytest.raises(LogError, match=re.escape(str(p)) + r", record 1 at byte offset \d+: "
                       "record is not a tf.train.Example"):
        read_log(p)


# ---------------------------------------------------------------------------------- AitW

@pytest.mark.parametrize("name", ["log.tfrecord", "log.tfrecord.gz"])
def test_aitw_read_interleaved(tmp_path, name):
    p = write_aitw(tmp_path / name, good_steps())
    eps = read_log(p)
    assert [e.episode_id for e in eps] == ["A", "B"]     # order of first appearance
    a, b = eps
    assert a.screen_px == (W, H) and a.device == "Pixel 6" and a.goal == "turn on wifi"
    assert a.format == "aitw" and a.source == str(p) and a.meta == {"android_api_level": 31}
    assert [s.step_id for s in a.steps] == [0, 1, 2, 3]
    assert [s.action_type for s in a.steps] == ["PRESS_HOME", "DUAL_POINT", "DUAL_POINT",
                                                "STATUS_TASK_COMPLETE"]
    assert [e.kind for e in a.events] == ["home", "tap", "swipe"]
    assert [e.step for e in a.events] == [0, 1, 2]
    home, tap, swipe = a.events
    assert home.touch_px is None and home.where == f"{p}:A:0"
    assert tap.touch_px == pytest.approx((0.5 * W, 0.375 * H))
    assert tap.lift_px == pytest.approx((0.5 * W, 0.38 * H))
    # the smallest box containing the touch: the 'Wi-Fi' icon, in pixels (x0, y0, x1, y1)
    assert tap.ui_box_px == pytest.approx((0.4 * W, 0.35 * H, 0.6 * W, 0.4 * H), rel=1e-6)
    assert np.allclose(swipe.path_px, [(0.5 * W, 0.8 * H), (0.5 * W, 0.2 * H)])
    assert swipe.ui_box_px is None
    assert a.unsupported == [{"step": 3, "action_type": "STATUS_TASK_COMPLETE",
                              "reason": a.unsupported[0]["reason"]}]
    # every annotation is kept on the step
    st = a.steps[1]
    assert st.ui_texts == ("Wi-Fi row", "Wi-Fi") and st.ui_types == ("TEXT", "ICON_WIFI")
    assert st.ui_boxes_px[0] == pytest.approx((0.1 * W, 0.3 * H, 0.9 * W, 0.5 * H), rel=1e-6)
    assert st.activity == "com.android.settings.Settings"
    # the raw image comes back byte for byte
    img = np.random.default_rng(2).integers(0, 256, (H, W, 3), dtype=np.uint8)
    assert st.image.dtype == np.uint8 and st.image.shape == (H, W, 3)
    np.testing.assert_array_equal(st.image, img)
    # B: TYPE, PRESS_BACK, PRESS_ENTER
    assert [e.kind for e in b.events] == ["back"] and b.events[0].step == 1
    assert [(u["step"], u["action_type"]) for u in b.unsupported] == [(0, "TYPE"),
                                                                      (2, "PRESS_ENTER")]
    assert b.unsupported[0]["text"] == "hello"
    assert all(u["reason"] for u in b.unsupported)


def test_tap_swipe_rule():
    ctx = dict(file="f")
    def kind(t, l):
        return dual_point_event(t, l, (100, 100), step=0, where_="f:e:0", ctx=ctx).kind
    assert kind((0.5, 0.5), (0.5, 0.5)) == "tap"
    assert kind((0.5, 0.5), (0.5, 0.54)) == "tap"          # exactly 0.04: a tap
    assert kind((0.5, 0.5), (0.524, 0.532)) == "tap"       # 0.04 diagonally
    assert kind((0.5, 0.5), (0.5, 0.5401)) == "swipe"
    assert kind(np.float32([0.5, 0.5]), np.float32([0.5, 0.54])) == "tap"
    assert TAP_THRESHOLD == 0.04


def test_smallest_box():
    boxes = [(0, 0, 100, 100), (10, 10, 20, 20), (12, 12, 30, 30)]
    assert smallest_box_containing((15, 15), boxes) == (10, 10, 20, 20)
    assert smallest_box_containing((25, 25), boxes) == (12, 12, 30, 30)
    assert smallest_box_containing((200, 5), boxes) is None
    assert smallest_box_containing((20, 20), boxes[1:2]) == (10, 10, 20, 20)   # edges count


def _bad(tmp_path, steps, name="bad.tfrecord.gz"):
    return write_aitw(tmp_path / name, steps)


def test_aitw_missing_step(tmp_path):
    p = _bad(tmp_path, [aitw_step("E", 0, 3, "PRESS_HOME"), aitw_step("E", 2, 3, "PRESS_HOME")])
    with pytest.raises(LogError, match=at(p, "episode 'E'") + re.escape("missing step ids [1]")):
        read_log(p)


def test_aitw_duplicate_step(tmp_path):
    p = _bad(tmp_path, [aitw_step("E", 0, 2, "PRESS_HOME"), aitw_step("E", 1, 2, "PRESS_HOME"),
                        aitw_step("E", 1, 2, "PRESS_BACK")])
    with pytest.raises(LogError, match=re.escape(str(p)) + r", record 2 at byte offset \d+, "
                       r"episode 'E', step 1: duplicate step_id 1 \(records 1 and 2\)"):
        read_log(p)


def test_aitw_episode_length_mismatch(tmp_path):
    p = _bad(tmp_path, [aitw_step("E", 0, 3, "PRESS_HOME"), aitw_step("E", 1, 3, "PRESS_HOME")])
    with pytest.raises(LogError, match=at(p, "episode 'E'") + re.escape(
            "missing step ids [2]: 2 steps logged, episode_length says 3")):
        read_log(p)
    p = _bad(tmp_path, [aitw_step("E", 0, 2, "PRESS_HOME"), aitw_step("E", 1, 1, "PRESS_HOME")])
    with pytest.raises(LogError, match=r"episode 'E', step 1: inconsistent episode_length"):
        read_log(p)
    p = _bad(tmp_path, [aitw_step("E", 0, 1, "PRESS_HOME"), aitw_step("E", 1, 1, "PRESS_HOME")])
    with pytest.raises(LogError, match=at(p, "episode 'E'") + re.escape("step ids [1] outside")):
        read_log(p)


def test_aitw_empty_episode(tmp_path):
    p = _bad(tmp_path, [aitw_step("E", 0, 0, "PRESS_HOME")])
    with pytest.raises(LogError, match=at(p, "episode 'E'") + "empty episode"):
        read_log(p)


def test_aitw_unknown_action_type(tmp_path):
    p = _bad(tmp_path, [aitw_step("E", 0, 2, "PRESS_HOME"), aitw_step("E", 1, 2, 8)])
    with pytest.raises(LogError, match=re.escape(str(p)) + r", record 1 at byte offset \d+, "
                       r"episode 'E', step 1: unknown results/action_type 8"):
        read_log(p)


@pytest.mark.parametrize("touch,lift,msg", [
    ((np.nan, 0.5), (0.5, 0.5), "results/yx_touch is not finite"),
    ((0.5, 0.5), (0.5, np.inf), "results/yx_lift is not finite"),
    ((1.2, 0.5), (1.2, 0.5), r"results/yx_touch \(y, x\) = \(1.2, 0.5\) lies outside \[0, 1\]"),
    ((-1.0, -1.0), (-1.0, -1.0), r"results/yx_touch .* outside \[0, 1\]"),
])
def test_aitw_bad_coordinates(tmp_path, touch, lift, msg):
    p = _bad(tmp_path, [aitw_step("E", 0, 2, "PRESS_HOME"),
                        aitw_step("E", 1, 2, "DUAL_POINT", touch, lift)])
    with pytest.raises(LogError, match=r", episode 'E', step 1: " + msg):
        read_log(p)


def test_aitw_screen_size(tmp_path):
    p = _bad(tmp_path, [aitw_step("E", 0, 1, "PRESS_HOME", image=False,
                                  image__width=None)])
    with pytest.raises(LogError, match=r"episode 'E', step 0: missing 'image/width' or "
                       r"'image/height': the screen size is unknown"):
        read_log(p)
    p = _bad(tmp_path, [aitw_step("E", 0, 2, "PRESS_HOME"),
                        aitw_step("E", 1, 2, "PRESS_HOME", w=W + 2)])
    with pytest.raises(LogError, match=r"episode 'E', step 1: inconsistent screen size"):
        read_log(p)


def test_aitw_bad_image_and_annotations(tmp_path):
    p = _bad(tmp_path, [aitw_step("E", 0, 1, "PRESS_HOME",
                                  image__encoded=bytes_feature(b"\x89PNG\r\n\x1a\n" + bytes(8)))])
    with pytest.raises(LogError, match=r"step 0: 'image/encoded' holds 16 bytes, expected raw "
                       r"uint8 H x W x C = 240 x 108 x 3 = 77760 \(it looks PNG-encoded"):
        read_log(p)
    p = _bad(tmp_path, [aitw_step("E", 0, 1, "PRESS_HOME",
                                  image__ui_annotations_positions=float_feature([0.1] * 6))])
    with pytest.raises(LogError, match=r"step 0: 'image/ui_annotations_positions' holds 6 "
                       "values, not a multiple of 4"):
        read_log(p)
    p = _bad(tmp_path, [aitw_step("E", 0, 1, "PRESS_HOME", boxes=[(0, 0, 0.1, 0.1)],
                                  texts=["a", "b"])])
    with pytest.raises(LogError, match=r"'image/ui_annotations_text' holds 2 entries for 1 UI"):
        read_log(p)
    p = _bad(tmp_path, [aitw_step("E", 0, 1, "PRESS_HOME", step_id=float_feature(0.0))])
    with pytest.raises(LogError, match=r"feature 'step_id' must be a int64 list, found a float"):
        read_log(p)
    p = _bad(tmp_path, [aitw_step("E", 0, 1, "PRESS_HOME", episode_id=None)])
    with pytest.raises(LogError, match=re.escape(str(p)) + r", record 0 at byte offset 0: "
                       "missing feature 'episode_id'"):
        read_log(p)


def test_aitw_gzip_detected_by_magic(tmp_path):
    # AitW shards have no extension; a gzip file named .tfrecord is read as well
    for name in ("general-00000-of-00321", "log.tfrecord"):
        p = write_aitw(tmp_path / name, good_steps(), compression="gzip")
        assert log_kind(p) == ("aitw", True)
        assert [e.episode_id for e in read_log(p)] == ["A", "B"]
    plain = write_aitw(tmp_path / "plain.gz", good_steps(), compression=None)
    with pytest.raises(LogError, match=at(plain) + "named .gz but not GZIP"):
        read_log(plain)


# ------------------------------------------------------------------------- the examples

def test_aitw_example_file(tmp_path):
    p = EXAMPLES / "aitw_example.tfrecord.gz"
    assert p.stat().st_size < 500_000 and is_gzip(p)
    eps = read_log(p)
    assert len(eps) == 2 and all(3 <= len(e.steps) <= 5 for e in eps)
    kinds = [ev.kind for e in eps for ev in e.events]
    assert {"tap", "swipe", "home"} <= set(kinds)
    unsup = {u["action_type"] for e in eps for u in e.unsupported}
    assert {"TYPE", "STATUS_TASK_COMPLETE"} <= unsup
    for e in eps:
        assert e.screen_px == (108, 240)
        for s in e.steps:
            assert s.image is not None and s.image.shape == (240, 108, 3) and s.ui_boxes_px
        for ev in e.events:
            if ev.kind == "tap":
                x0, y0, x1, y1 = ev.ui_box_px
                assert x0 <= ev.touch_px[0] <= x1 and y0 <= ev.touch_px[1] <= y1
    # the script is deterministic and reproduces the kept file
    script = runpy.run_path(str(EXAMPLES / "make_aitw_example.py"), run_name="make_example")
    out = script["main"](tmp_path / "again.tfrecord.gz")
    assert read_records(out) == read_records(p)


def test_sample_episode():
    p = EXAMPLES / "sample_episode_clock.json"
    shared = Path("/work/shared/data/sample_episode_clock.json")   # the reference's copy
    if shared.exists():
        assert json.loads(p.read_text()) == json.loads(shared.read_text())
    (ep,) = read_log(p)
    assert ep.screen_px == (1080, 2400) and ep.format == "reference-sample"
    assert len(ep.steps) == 9
    assert [e.kind for e in ep.events] == ["home"] + ["tap"] * 7
    assert ep.events[1].touch_px == pytest.approx((0.5899 * 1080, 0.8091 * 2400))
    assert [(u["step"], u["action_type"]) for u in ep.unsupported] == [
        (8, "STATUS_TASK_COMPLETE")]


def test_clock_l2m_json_matches_sample():
    (a,) = read_log(EXAMPLES / "clock.l2m.json")
    (b,) = read_log(EXAMPLES / "sample_episode_clock.json")
    assert a.format == "l2m-touchlog" and a.screen_px == b.screen_px
    assert [e.kind for e in a.events] == [e.kind for e in b.events]
    for x, y in zip(a.events, b.events):
        assert (x.touch_px is None) == (y.touch_px is None)
        if x.touch_px is not None:
            assert x.touch_px == pytest.approx(y.touch_px, abs=1e-5)
    assert a.meta["unsupported"][0]["action_type"] == "STATUS_TASK_COMPLETE"


def test_sample_episode_errors(tmp_path):
    doc = json.loads((EXAMPLES / "sample_episode_clock.json").read_text())
    doc["steps"][2]["action_type"] = "LONG_PRESS"
    p = tmp_path / "s.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(LogError, match=at(p, "episode 's'", "step 2")
                       + "unknown action_type 'LONG_PRESS'"):
        read_log(p)
    doc["steps"][2]["action_type"] = "DUAL_POINT"
    doc["steps"][2]["yx_touch"] = [1.5, 0.2]
    p.write_text(json.dumps(doc))
    # named as the JSON log spells it, not as the TFRecord feature
    with pytest.raises(LogError, match=at(p, "episode 's'", "step 2") + r"yx_touch \(y, x\)"):
        read_log(p)
    del doc["screen_px"]
    p.write_text(json.dumps(doc))
    with pytest.raises(LogError, match=at(p, "episode 's'") + "missing screen size"):
        read_log(p)


# ------------------------------------------------------------------------ our JSON schema

def touchlog(events=None, **top):
    doc = {"format": "l2m-touchlog", "version": 1,
           "screen": {"width_px": 1080, "height_px": 2400},
           "episodes": [{"id": "e1", "goal": "set an alarm", "events": events or [
               {"type": "home"},
               {"type": "tap", "x": 540, "y": 1200, "t": 0.5, "target_mm": 8,
                "box": [440, 1100, 640, 1300]},
               {"type": "tap", "x": 0.25, "y": 0.75, "units": "norm", "style": "accurate"},
               {"type": "swipe", "path": [[540, 2000], [540, 1500], [540, 800]], "t": 1.5},
               {"type": "back", "t": 2.0}]}]}
    doc.update(top)
    return doc


def write_doc(tmp_path, doc, name="log.json"):
    p = tmp_path / name
    p.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return p


def test_touchlog_json(tmp_path):
    p = write_doc(tmp_path, touchlog(device="Pixel 6", posture="handheld", style="fast"))
    (ep,) = read_log(p)
    assert ep.episode_id == "e1" and ep.goal == "set an alarm" and ep.device == "Pixel 6"
    assert ep.posture == "handheld" and ep.steps == [] and ep.unsupported == []
    assert [e.kind for e in ep.events] == ["home", "tap", "tap", "swipe", "back"]
    assert [e.step for e in ep.events] == [0, 1, 2, 3, 4]
    t = ep.events[1]
    assert t.touch_px == (540, 1200) and t.t == 0.5 and t.target_size_mm == 8
    assert t.ui_box_px == (440, 1100, 640, 1300) and t.style == "fast"
    assert t.where == f"{p}:e1:1"
    assert ep.events[2].touch_px == (270, 1800) and ep.events[2].style == "accurate"
    sw = ep.events[3]
    assert sw.path_px == ((540, 2000), (540, 1500), (540, 800))
    assert sw.touch_px == (540, 2000) and sw.lift_px == (540, 800)


def test_touchlog_json_gz(tmp_path):
    p = tmp_path / "log.json.gz"
    p.write_bytes(gzip.compress(json.dumps(touchlog()).encode()))
    assert log_kind(p) == ("json", True)
    assert len(read_log(p)[0].events) == 5


def ev_err(tmp_path, events, msg, event=0, episode="e1"):
    p = write_doc(tmp_path, touchlog(events))
    with pytest.raises(LogError, match=at(p, f"episode '{episode}'", f"event {event}") + msg):
        read_log(p)


@pytest.mark.parametrize("event,msg", [
    ({"type": "tapp", "x": 1, "y": 1}, "unknown event type 'tapp'"),
    ({"x": 1, "y": 1}, "event without 'type'"),
    ({"type": "tap", "x": 1200, "y": 10}, re.escape("off-screen tap (x, y) = (1200, 10) px")),
    ({"type": "tap", "x": 10, "y": -1}, "off-screen tap"),
    ({"type": "tap", "x": 1.5, "y": 0.5, "units": "norm"}, "off-screen tap .* norm"),
    ({"type": "tap", "x": 10}, "'y' missing"),
    ({"type": "tap"}, "tap without coordinates"),
    ({"type": "tap", "x": "10", "y": 5}, "'x' must be a number"),
    ({"type": "tap", "x": 10, "y": 5, "units": "mm"}, "'units' must be one of px, norm"),
    ({"type": "swipe", "path": [[10, 10]]}, "swipe path with 1 point"),
    ({"type": "swipe", "path": []}, "swipe path with 0 point"),
    ({"type": "swipe", "x": 10, "y": 10}, "swipe without 'path'"),
    ({"type": "swipe", "path": [[10, 10], [10, 3000]]}, "off-screen swipe path point 1"),
    ({"type": "swipe", "x": 5, "y": 5, "path": [[10, 10], [10, 300]]}, ".*differ from the first path point"),
    ({"type": "home", "x": 5, "y": 5}, "a 'home' event takes no coordinates"),
    ({"type": "tap", "x": 5, "y": 5, "target_mm": -2}, "'target_mm' must be > 0"),
    ({"type": "tap", "x": 5, "y": 5, "box": [10, 10, 5, 20]}, "'box' .* x0 < x1"),
    ({"type": "tap", "x": 5, "y": 5, "box": [10, 10, 20]}, r"'box' must be \[x0, y0, x1, y1\]"),
    ({"type": "tap", "x": 5, "y": 5, "style": "sloppy"}, "'style' must be one of"),
    ({"type": "tap", "x": 5, "y": 5, "t": -1}, "negative time"),
    ({"type": "tap", "x": 5, "y": 5, "size": 3}, "unknown event field.*'size'"),
])
def test_touchlog_event_errors(tmp_path, event, msg):
    ev_err(tmp_path, [event], msg)


def test_touchlog_nan(tmp_path):
    # the JSON module reads the NaN literal; the reader refuses it
    text = json.dumps(touchlog([{"type": "tap", "x": 1, "y": 1},
                                {"type": "tap", "x": float("nan"), "y": 5}]))
    assert "NaN" in text
    p = write_doc(tmp_path, text)
    with pytest.raises(LogError, match=at(p, "episode 'e1'", "event 1") + "'x' is NaN"):
        read_log(p)


def test_touchlog_time_runs_backwards(tmp_path):
    ev_err(tmp_path, [{"type": "home", "t": 2}, {"type": "back"}, {"type": "back", "t": 1}],
           re.escape("time 't' = 1 s runs backwards (event 0 has 2 s)"), event=2)


@pytest.mark.parametrize("change,msg", [
    (dict(format="touchlog"), "wrong format 'touchlog'"),
    (dict(version=2), "unsupported version 2"),
    (dict(screen=None), "missing screen size"),
    (dict(screen={"width_px": 1080}), "missing screen size 'height_px'"),
    (dict(screen={"width_px": 1080, "height_px": 0}), "screen size 'height_px' must be a positive integer"),
    (dict(posture="lying"), "'posture' must be one of flat, handheld"),
    (dict(episodes=[]), "'episodes' must be a non-empty list"),
    (dict(colour="red"), "unknown top-level field"),
])
def test_touchlog_file_errors(tmp_path, change, msg):
    doc = touchlog()
    for k, v in change.items():
        if v is None:
            del doc[k]
        else:
            doc[k] = v
    p = write_doc(tmp_path, doc)
    with pytest.raises(LogError, match=at(p) + msg):
        read_log(p)


def test_touchlog_missing_format_and_version(tmp_path):
    doc = touchlog()
    del doc["format"]
    p = write_doc(tmp_path, doc)
    with pytest.raises(LogError, match=at(p) + "missing 'format'"):
        read_log(p)
    doc = touchlog()
    del doc["version"]
    p = write_doc(tmp_path, doc)
    with pytest.raises(LogError, match=at(p) + "missing 'version'"):
        read_log(p)


def test_touchlog_episode_errors(tmp_path):
    doc = touchlog()
    doc["episodes"][0]["events"] = []
    p = write_doc(tmp_path, doc)
    with pytest.raises(LogError, match=at(p, "episode 'e1'") + "empty episode"):
        read_log(p)
    doc = touchlog()
    doc["episodes"].append(dict(doc["episodes"][0]))
    p = write_doc(tmp_path, doc)
    with pytest.raises(LogError, match=at(p, "episode 'e1'")
                       + re.escape("duplicate episode id (also episode #0)")):
        read_log(p)
    doc = touchlog()
    del doc["episodes"][0]["id"]
    p = write_doc(tmp_path, doc)
    with pytest.raises(LogError, match=at(p, "episode '#0'") + "episode without 'id'"):
        read_log(p)


def test_malformed_json(tmp_path):
    p = write_doc(tmp_path, '{"format": "l2m-touchlog",\n "version": 1,\n "screen": {,}}')
    with pytest.raises(LogError, match=at(p) + r"malformed JSON: .*\(line 3, column 13\)"):
        read_log(p)
    p = write_doc(tmp_path, '{"format": "l2m-touchlog", "format": "x"}')
    with pytest.raises(LogError, match=at(p) + "malformed JSON: duplicate key 'format'"):
        read_log(p)
    p = write_doc(tmp_path, '[1, 2]')
    with pytest.raises(LogError, match=at(p) + "the top level must be a JSON object"):
        read_log(p)
    p = write_doc(tmp_path, '   \n')
    with pytest.raises(LogError, match=at(p) + "empty file"):
        read_log(p)


# ---------------------------------------------------------------------------------- CSV

CSV_HEAD = ("episode,type,x,y,units,t,target_mm,box_x0,box_y0,box_x1,box_y1,style,path,"
            "screen_w_px,screen_h_px\n")


def write_csv_text(tmp_path, rows, head=CSV_HEAD, name="log.csv"):
    p = tmp_path / name
    p.write_text(head + "".join(r + "\n" for r in rows))
    return p


GOOD_ROWS = [
    "e1,home,,,,0.0,,,,,,,,1080,2400",
    "e1,tap,540,1200,px,0.8,8,440,1100,640,1300,fast,,1080,2400",
    "e2,tap,0.5,0.5,norm,,,,,,,,,540,1200",
    "e1,swipe,,,px,1.6,,,,,,,540 2000;540 1500;540 800,1080,2400",
    "e1,back,,,,2.1,,,,,,,,1080,2400",
]


def test_csv(tmp_path):
    p = write_csv_text(tmp_path, GOOD_ROWS)
    e1, e2 = read_log(p)
    assert e1.episode_id == "e1" and e1.screen_px == (1080, 2400) and e1.format == \
        "l2m-touchlog-csv"
    assert [e.kind for e in e1.events] == ["home", "tap", "swipe", "back"]
    tap = e1.events[1]
    assert tap.touch_px == (540, 1200) and tap.target_size_mm == 8 and tap.style == "fast"
    assert tap.ui_box_px == (440, 1100, 640, 1300) and tap.t == 0.8
    assert e1.events[2].path_px == ((540, 2000), (540, 1500), (540, 800))
    assert e2.screen_px == (540, 1200) and e2.events[0].touch_px == (270, 600)
    # round trip through write_csv
    q = tmp_path / "again.csv"
    write_csv(q, [e1, e2])
    f1, f2 = read_csv(q)
    assert [(e.kind, e.touch_px, e.path_px, e.t, e.ui_box_px, e.target_size_mm, e.style)
            for e in f1.events + f2.events] == \
        [(e.kind, e.touch_px, e.path_px, e.t, e.ui_box_px, e.target_size_mm, e.style)
         for e in e1.events + e2.events]


def test_csv_minimal_columns(tmp_path):
    p = write_csv_text(tmp_path, ["a,tap,10,20,100,200", "a,home,,,100,200"],
                       head="episode,type,x,y,screen_w_px,screen_h_px\n")
    (ep,) = read_log(p)
    assert [e.kind for e in ep.events] == ["tap", "home"]



def test_csv_as_a_spreadsheet_writes_it(tmp_path):
    """UTF-8 with a byte-order mark and CRLF line ends reads as the plain file does."""
    plain = read_log(write_csv_text(tmp_path, GOOD_ROWS))
    p = tmp_path / "excel.csv"
    p.write_bytes(b"\xef\xbb\xbf" + (CSV_HEAD + "".join(r + "\n" for r in GOOD_ROWS))
                  .replace("\n", "\r\n").encode())
    sheet = read_log(p)
    assert [(e.kind, e.touch_px, e.path_px, e.t) for ep in sheet for e in ep.events] == \
        [(e.kind, e.touch_px, e.path_px, e.t) for ep in plain for e in ep.events]


@pytest.mark.parametrize("row,line_msg", [
    ("e1,tapp,1,1,,,,,,,,,,1080,2400", "unknown event type 'tapp'"),
    ("e1,tap,nan,1,,,,,,,,,,1080,2400", "'x' is NaN"),
    ("e1,tap,1,inf,,,,,,,,,,1080,2400", "'y' is infinite"),
    ("e1,tap,abc,1,,,,,,,,,,1080,2400", "column 'x': 'abc' is not a number"),
    ("e1,tap,2000,1,,,,,,,,,,1080,2400", re.escape("off-screen tap (x, y) = (2000, 1) px")),
    ("e1,swipe,,,,,,,,,,,10 10,1080,2400", "swipe path with 1 point"),
    ("e1,swipe,,,,,,,,,,,10 10;10 nan,1080,2400", r"'path\[1\].y' is NaN"),
    ("e1,swipe,,,,,,,,,,,10 10;10,1080,2400", "column 'path': point 1 '10' must be 'x y'"),
    ("e1,tap,1,1,,,,1,1,,,,,1080,2400", "box columns partly empty"),
])
def test_csv_row_errors(tmp_path, row, line_msg):
    p = write_csv_text(tmp_path, ["e1,home,,,,,,,,,,,,1080,2400", row])
    with pytest.raises(LogError, match=at(p, "line 3", "episode 'e1'", "event 1") + line_msg):
        read_log(p)


def test_csv_file_errors(tmp_path):
    p = write_csv_text(tmp_path, ["e1,tap,1,1"], head="episode,type,x,y\n")
    with pytest.raises(LogError, match=at(p, "line 1") + "missing screen size: missing required "
                       "column\\(s\\) 'screen_w_px', 'screen_h_px'"):
        read_log(p)
    p = write_csv_text(tmp_path, ["e1,tap,1,1,,,,,,,,,,1080,2400",
                                  "e1,tap,1,1,,,,,,,,,,1080,2000"])
    with pytest.raises(LogError, match=at(p, "line 3", "episode 'e1'")
                       + "screen size 1080 x 2000 px differs from 1080 x 2400 px on line 2"):
        read_log(p)
    p = write_csv_text(tmp_path, ["e1,tap,1,1,,,,,,,,,,,2400"])
    with pytest.raises(LogError, match=at(p, "line 2", "episode 'e1'")
                       + "missing screen size 'screen_w_px'"):
        read_log(p)
    p = write_csv_text(tmp_path, ["e1,tap,1,1,,,,,,,,,,1080"])
    with pytest.raises(LogError, match=at(p, "line 2") + "14 fields, the header has 15"):
        read_log(p)
    p = write_csv_text(tmp_path, [])
    with pytest.raises(LogError, match=at(p) + "no events"):
        read_log(p)
    p = write_csv_text(tmp_path, ["e1,tap,1,1,1,100,100"],
                       head="episode,type,x,y,size,screen_w_px,screen_h_px\n")
    with pytest.raises(LogError, match=at(p, "line 1") + "unknown column\\(s\\) 'size'"):
        read_log(p)
    p = write_csv_text(tmp_path, [",tap,1,1,,,,,,,,,,1080,2400"])
    with pytest.raises(LogError, match=at(p, "line 2") + "empty 'episode'"):
        read_log(p)
    # a spreadsheet's semicolon export is named as such, not as five missing columns
    p = write_csv_text(tmp_path, ["e1;tap;1;1;1080;2400"],
                       head="episode;type;x;y;screen_w_px;screen_h_px\n")
    with pytest.raises(LogError, match=at(p, "line 1") + "the header is one column separated "
                       "by ';': this reader takes comma-separated values"):
        read_log(p)


# ------------------------------------------------------------------------------ read_log

def test_read_log_directory(tmp_path):
    d = tmp_path / "logs"
    d.mkdir()
    write_aitw(d / "a.tfrecord.gz", good_steps())
    write_doc(d, touchlog(), name="b.json")
    write_csv_text(d, GOOD_ROWS[2:3], name="c.csv")
    (d / ".DS_Store").write_bytes(b"\0")
    eps = read_log(d)
    assert [e.episode_id for e in eps] == ["A", "B", "e1", "e2"]
    assert [e.format for e in eps] == ["aitw", "aitw", "l2m-touchlog", "l2m-touchlog-csv"]
    shutil.copy(EXAMPLES / "sample_episode_clock.json", d / "d.txt")
    with pytest.raises(LogError, match=at(d / "d.txt") + "unsupported log file type '.txt'"):
        read_log(d)
    (d / "d.txt").unlink()
    write_csv_text(d, ["e1,home,,,,,,,,,,,,1080,2400"], name="e.csv")
    with pytest.raises(LogError, match=at(d / "e.csv", "episode 'e1'") + "episode id also in"):
        read_log(d)
    (d / "e.csv").unlink()
    (d / "sub").mkdir()
    with pytest.raises(LogError, match=at(d) + "sub-directories are not read"):
        read_log(d)
    (d / "sub").rmdir()
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(LogError, match=at(empty) + "empty directory"):
        read_log(empty)


def test_read_log_unsupported(tmp_path):
    p = tmp_path / "log.xml"
    p.write_text("<log/>")
    with pytest.raises(LogError, match=at(p) + "unsupported log file type '.xml'"):
        read_log(p)
    with pytest.raises(LogError, match=at(tmp_path / "nope.json") + "no such file"):
        read_log(tmp_path / "nope.json")


def test_log_error_is_value_error():
    e = LogError("bad", file="f.json", episode="e", step=3)
    assert isinstance(e, ValueError) and str(e) == "f.json, episode 'e', step 3: bad"
    assert (e.file, e.episode, e.step, e.problem) == ("f.json", "e", 3, "bad")
    import pickle
    assert str(pickle.loads(pickle.dumps(e))) == str(e)


def test_logs_do_not_import_jax_or_mujoco():
    code = ("import sys, l2m_jax.logs; from l2m_jax.logs import tfrecord, aitw, touchlog; "
            "bad = [m for m in ('jax', 'mujoco') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
