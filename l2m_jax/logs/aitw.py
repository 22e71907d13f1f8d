"""Android-in-the-Wild (AitW) reader: TFRecord files of ``tf.train.Example``, one a step.

Records are grouped by ``episode_id`` (they need not be contiguous) and ordered by ``step_id``;
step ids must be ``0 .. n-1`` with ``n == episode_length``. Each ``DUAL_POINT`` becomes a tap
(``|touch - lift| <= 0.04`` in normalised coordinates) or a two-point swipe, ``PRESS_HOME`` and
``PRESS_BACK`` become ``home``/``back`` events (positioned by the planner), and ``TYPE``,
``PRESS_ENTER`` and the ``STATUS_*`` markers are kept in ``Episode.unsupported`` with a reason.
Unknown action types, malformed features and inconsistent episodes raise :class:`LogError`.
See ``docs/logs.md``.
"""

from __future__ import annotations

import math
import os
from typing import Any, Optional, Sequence

import numpy as np

from .model import Box, Episode, Event, LogError, Step, where
from .tfrecord import Feature, iter_examples

ACTION_TYPES = {3: "TYPE", 4: "DUAL_POINT", 5: "PRESS_BACK", 6: "PRESS_HOME", 7: "PRESS_ENTER",
                10: "STATUS_TASK_COMPLETE", 11: "STATUS_TASK_IMPOSSIBLE"}
ACTION_IDS = {v: k for k, v in ACTION_TYPES.items()}
TAP_THRESHOLD = 0.04   # normalised distance touch-lift at or below which a DUAL_POINT is a tap
TAP_TOLERANCE = 1e-6   # float32 rounding: a logged distance of "0.04" is a tap
NAV_EVENTS = {"PRESS_HOME": "home", "PRESS_BACK": "back"}
NOT_MOTOR = {
    "TYPE": "text entry (results/type_action) is sent to the emulator as text; no keyboard "
            "taps are synthesised for it",
    "PRESS_ENTER": "an ADB enter-key press, not a touch on the screen",
    "STATUS_TASK_COMPLETE": "an episode status marker (task complete), not a touch",
    "STATUS_TASK_IMPOSSIBLE": "an episode status marker (task impossible), not a touch",
}

FEATURES = ("episode_id", "step_id", "episode_length", "goal_info", "results/action_type",
            "results/yx_touch", "results/yx_lift", "results/type_action", "image/height",
            "image/width", "image/channels", "image/encoded", "image/ui_annotations_positions",
            "image/ui_annotations_text", "image/ui_annotations_ui_types", "current_activity",
            "device_type", "android_api_level")


# ------------------------------------------------------------------------- shared helpers

def smallest_box_containing(point: Sequence[float], boxes: Sequence[Box]) -> Optional[Box]:
    """The smallest-area box ``(x0, y0, x1, y1)`` that contains ``point`` (edges included),
    or ``None``. Ties go to the first box."""
    x, y = float(point[0]), float(point[1])
    best, best_area = None, math.inf
    for b in boxes:
        x0, y0, x1, y1 = b
        if x0 <= x <= x1 and y0 <= y <= y1:
            area = (x1 - x0) * (y1 - y0)
            if area < best_area:
                best, best_area = tuple(float(v) for v in b), area
    return best


def check_yx(name: str, yx: Any, ctx: dict) -> tuple[float, float]:
    """A DUAL_POINT coordinate: two finite values in [0, 1]."""
    if yx is None:
        raise LogError(f"DUAL_POINT without {name}", **ctx)
    vals = [float(v) for v in np.asarray(yx, dtype=np.float64).ravel()]
    if len(vals) != 2:
        raise LogError(f"{name} must hold 2 values (y, x), found {len(vals)}", **ctx)
    if not all(math.isfinite(v) for v in vals):
        raise LogError(f"{name} is not finite: {vals}", **ctx)
    if not all(0.0 <= v <= 1.0 for v in vals):
        raise LogError(f"{name} (y, x) = ({vals[0]:g}, {vals[1]:g}) lies outside [0, 1]: "
                       "off the screen", **ctx)
    return vals[0], vals[1]


def dual_point_event(yx_touch: Any, yx_lift: Any, screen_px: tuple[int, int], *, step: int,
                     where_: str, ctx: dict, ui_boxes: Sequence[Box] = (),
                     style: Optional[str] = None,
                     names: tuple[str, str] = ("results/yx_touch", "results/yx_lift")) -> Event:
    """A DUAL_POINT as a tap (``|touch - lift| <= TAP_THRESHOLD``) or a two-point swipe.

    ``yx_*`` are normalised (y, x), y from the top; the event is in pixels of ``screen_px``.
    (``TAP_TOLERANCE`` absorbs float32 rounding at the threshold.)
    A tap's ``ui_box_px`` is the smallest of ``ui_boxes`` containing the touch point; errors name
    the coordinates as ``names`` (the TFRecord's features, or a JSON log's keys).
    """
    ty, tx = check_yx(names[0], yx_touch, ctx)
    ly, lx = check_yx(names[1], yx_lift, ctx)
    w, h = screen_px
    touch = (tx * w, ty * h)
    lift = (lx * w, ly * h)
    if math.hypot(tx - lx, ty - ly) <= TAP_THRESHOLD + TAP_TOLERANCE:
        return Event("tap", step, touch_px=touch, lift_px=lift, style=style,
                     ui_box_px=smallest_box_containing(touch, ui_boxes), where=where_)
    return Event("swipe", step, touch_px=touch, lift_px=lift, path_px=(touch, lift),
                 style=style, where=where_)


# ---------------------------------------------------------------------- feature accessors

def _feat(feats: dict, name: str, kind: str, ctx: dict, required: bool) -> Optional[Feature]:
    f = feats.get(name)
    if f is None:
        if required:
            raise LogError(f"missing feature {name!r}", **ctx)
        return None
    if f.kind is not None and f.kind != kind:
        raise LogError(f"feature {name!r} must be a {kind} list, found a {f.kind} list", **ctx)
    return f


def _int(feats, name, ctx, required=True) -> Optional[int]:
    f = _feat(feats, name, "int64", ctx, required)
    if f is None:
        return None
    if len(f.values) != 1:
        if not required and len(f.values) == 0:
            return None
        raise LogError(f"feature {name!r} must hold exactly one int64, found {len(f.values)}",
                       **ctx)
    return int(f.values[0])


def _floats(feats, name, ctx, required=False) -> Optional[np.ndarray]:
    f = _feat(feats, name, "float", ctx, required)
    if f is None:
        return None
    return np.asarray(f.values, np.float64)


def _strings(feats, name, ctx, required=False) -> Optional[list[str]]:
    f = _feat(feats, name, "bytes", ctx, required)
    if f is None:
        return None
    out = []
    for v in f.values:
        try:
            out.append(v.decode("utf-8"))
        except UnicodeDecodeError as e:
            raise LogError(f"feature {name!r} is not UTF-8 text: {e}", **ctx) from None
    return out


def _string(feats, name, ctx, required=False) -> Optional[str]:
    vals = _strings(feats, name, ctx, required)
    if vals is None or (not required and len(vals) == 0):
        return None
    if len(vals) != 1:
        raise LogError(f"feature {name!r} must hold exactly one string, found {len(vals)}",
                       **ctx)
    return vals[0]


# --------------------------------------------------------------------------------- reader

def _parse_record(path: str, index: int, offset: int, feats: dict) -> dict:
    ctx: dict = dict(file=path, record=index, offset=offset)
    ep = _string(feats, "episode_id", ctx, required=True)
    if not ep:
        raise LogError("empty 'episode_id'", **ctx)
    ctx["episode"] = ep
    step_id = _int(feats, "step_id", ctx)
    ctx["step"] = step_id
    r: dict = dict(record=index, offset=offset, episode_id=ep, step_id=step_id, ctx=ctx)
    r["episode_length"] = _int(feats, "episode_length", ctx)
    r["action_id"] = _int(feats, "results/action_type", ctx)
    r["yx_touch"] = _floats(feats, "results/yx_touch", ctx)
    r["yx_lift"] = _floats(feats, "results/yx_lift", ctx)
    r["type_text"] = _string(feats, "results/type_action", ctx)
    r["goal"] = _string(feats, "goal_info", ctx)
    r["activity"] = _string(feats, "current_activity", ctx)
    r["device"] = _string(feats, "device_type", ctx)
    r["api"] = _int(feats, "android_api_level", ctx, required=False)
    h = _int(feats, "image/height", ctx, required=False)
    w = _int(feats, "image/width", ctx, required=False)
    if h is None or w is None:
        raise LogError("missing 'image/width' or 'image/height': the screen size is unknown",
                       **ctx)
    if h <= 0 or w <= 0:
        raise LogError(f"invalid screen size image/width x image/height = {w} x {h}", **ctx)
    r["screen"] = (w, h)
    c = _int(feats, "image/channels", ctx, required=False)
    enc = _feat(feats, "image/encoded", "bytes", ctx, required=False)
    image = None
    if enc is not None and len(enc.values) and len(enc.values[0]):
        if len(enc.values) != 1:
            raise LogError(f"'image/encoded' must hold one image, found {len(enc.values)}",
                           **ctx)
        if c is None or c <= 0:
            raise LogError("'image/encoded' present but 'image/channels' missing or invalid",
                           **ctx)
        raw = enc.values[0]
        if len(raw) != h * w * c:
            hint = (" (it looks PNG-encoded; AitW stores raw uint8 pixels)"
                    if raw[:4] == b"\x89PNG" else "")
            raise LogError(f"'image/encoded' holds {len(raw)} bytes, expected raw uint8 "
                           f"H x W x C = {h} x {w} x {c} = {h * w * c}{hint}", **ctx)
        image = np.frombuffer(raw, np.uint8).reshape(h, w, c)
    r["image"] = image
    pos = _floats(feats, "image/ui_annotations_positions", ctx)
    boxes: list[Box] = []
    if pos is not None and len(pos):
        if len(pos) % 4:
            raise LogError(f"'image/ui_annotations_positions' holds {len(pos)} values, not a "
                           "multiple of 4 (y, x, h, w)", **ctx)
        if not np.all(np.isfinite(pos)):
            raise LogError("'image/ui_annotations_positions' holds NaN or inf", **ctx)
        for i, (by, bx, bh, bw) in enumerate(pos.reshape(-1, 4)):
            if bh < 0 or bw < 0:
                raise LogError(f"UI annotation {i} has a negative size (h, w) = "
                               f"({bh:g}, {bw:g})", **ctx)
            boxes.append((float(bx * w), float(by * h), float((bx + bw) * w),
                          float((by + bh) * h)))
    texts = _strings(feats, "image/ui_annotations_text", ctx) or []
    types = _strings(feats, "image/ui_annotations_ui_types", ctx) or []
    for name, lst in (("image/ui_annotations_text", texts),
                      ("image/ui_annotations_ui_types", types)):
        if lst and len(lst) != len(boxes):
            raise LogError(f"{name!r} holds {len(lst)} entries for {len(boxes)} UI annotation "
                           "boxes", **ctx)
    r["boxes"], r["texts"], r["types"] = tuple(boxes), tuple(texts), tuple(types)
    return r


def _same(recs: list[dict], key: str, what: str) -> Any:
    first = recs[0][key]
    for r in recs[1:]:
        if r[key] != first:
            raise LogError(f"inconsistent {what} within the episode: {r[key]!r} here, "
                           f"{first!r} at step {recs[0]['step_id']}", **r["ctx"])
    return first


def _build_episode(path: str, ep: str, recs: list[dict]) -> Episode:
    ctx0 = dict(file=path, episode=ep)
    recs = sorted(recs, key=lambda r: (r["step_id"], r["record"]))
    seen: dict[int, dict] = {}
    for r in recs:
        if r["step_id"] in seen:
            raise LogError(f"duplicate step_id {r['step_id']} (records {seen[r['step_id']]['record']}"
                           f" and {r['record']})", **r["ctx"])
        seen[r["step_id"]] = r
    length = _same(recs, "episode_length", "episode_length")
    if length <= 0:
        raise LogError(f"empty episode: episode_length = {length}", **ctx0)
    ids = [r["step_id"] for r in recs]
    expected = set(range(length))
    bad = sorted(set(ids) - expected)
    if bad:
        raise LogError(f"step ids {bad} outside 0..{length - 1} (episode_length {length})",
                       **ctx0)
    missing = sorted(expected - set(ids))
    if missing:
        raise LogError(f"missing step ids {missing}: {len(ids)} steps logged, episode_length "
                       f"says {length}", **ctx0)
    screen = _same(recs, "screen", "screen size (image/width, image/height)")
    goal = _same(recs, "goal", "goal_info")
    device = _same(recs, "device", "device_type")
    api = _same(recs, "api", "android_api_level")

    events: list[Event] = []
    steps: list[Step] = []
    unsupported: list[dict] = []
    for r in recs:
        sid, ctx = r["step_id"], r["ctx"]
        aid = r["action_id"]
        if aid not in ACTION_TYPES:
            raise LogError(f"unknown results/action_type {aid} (known: "
                           + ", ".join(f"{k} {v}" for k, v in ACTION_TYPES.items()) + ")", **ctx)
        name = ACTION_TYPES[aid]
        yx_t = None if r["yx_touch"] is None else tuple(float(v) for v in r["yx_touch"])
        yx_l = None if r["yx_lift"] is None else tuple(float(v) for v in r["yx_lift"])
        steps.append(Step(step_id=sid, action_type=name, image=r["image"],
                          ui_boxes_px=r["boxes"], ui_texts=r["texts"], ui_types=r["types"],
                          activity=r["activity"], yx_touch=yx_t, yx_lift=yx_l,
                          type_text=r["type_text"]))
        loc = where(path, ep, sid)
        if name == "DUAL_POINT":
            events.append(dual_point_event(r["yx_touch"], r["yx_lift"], screen, step=sid,
                                           where_=loc, ctx=ctx, ui_boxes=r["boxes"]))
        elif name in NAV_EVENTS:
            events.append(Event(NAV_EVENTS[name], sid, where=loc))
        else:
            entry = {"step": sid, "action_type": name, "reason": NOT_MOTOR[name]}
            if name == "TYPE":
                entry["text"] = r["type_text"]
            unsupported.append(entry)
    meta = {"android_api_level": api} if api is not None else {}
    return Episode(episode_id=ep, source=path, screen_px=screen, device=device, posture=None,
                   goal=goal, events=events, steps=steps, unsupported=unsupported,
                   format="aitw", meta=meta)


def read_aitw(path: str | os.PathLike) -> list[Episode]:
    """Read an AitW TFRecord file (GZIP or plain) into episodes, in order of first appearance."""
    path = os.fspath(path)
    groups: dict[str, list[dict]] = {}
    for index, offset, feats in iter_examples(path):
        r = _parse_record(path, index, offset, feats)
        groups.setdefault(r["episode_id"], []).append(r)
    return [_build_episode(path, ep, recs) for ep, recs in groups.items()]


__all__ = ["read_aitw", "dual_point_event", "smallest_box_containing", "ACTION_TYPES",
           "ACTION_IDS", "TAP_THRESHOLD", "NOT_MOTOR", "NAV_EVENTS", "FEATURES"]
