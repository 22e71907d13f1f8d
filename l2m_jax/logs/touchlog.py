"""Our own touch-log formats (JSON ``l2m-touchlog`` v1 and CSV) and the reference
implementation's sample-episode JSON (AitW-style ``steps``).

The schemas are documented in ``docs/logs.md``. Readers are strict: unknown fields, wrong
types, NaN/inf, off-screen coordinates, too-short swipe paths, empty episodes, duplicate
episode ids and decreasing timestamps raise :class:`LogError` naming the file, the episode,
the event index (0-based) and, for CSV, the line.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any, Iterable, Optional, Sequence

from .aitw import ACTION_IDS, ACTION_TYPES, NAV_EVENTS, NOT_MOTOR, dual_point_event
from .model import EVENT_KINDS, POSTURES, STYLES, Episode, Event, LogError, Step, where

FORMAT = "l2m-touchlog"
VERSION = 1
UNITS = ("px", "norm")

TOP_KEYS = {"format", "version", "screen", "device", "posture", "style", "episodes", "source",
            "meta"}
SCREEN_KEYS = {"width_px", "height_px"}
EPISODE_KEYS = {"id", "goal", "events", "meta"}
EVENT_KEYS = {"type", "x", "y", "path", "units", "t", "target_mm", "box", "style"}

SAMPLE_KEYS = {"source", "screen_px", "steps", "goal", "episode_id", "device", "posture"}
SAMPLE_STEP_KEYS = {"action_type", "yx_touch", "yx_lift", "type_action", "step_id"}

CSV_REQUIRED = ("episode", "type", "screen_w_px", "screen_h_px")
CSV_OPTIONAL = ("x", "y", "units", "t", "target_mm", "box_x0", "box_y0", "box_x1", "box_y1",
                "style", "path", "goal", "device", "posture")
CSV_COLUMNS = ("episode", "type", "x", "y", "units", "t", "target_mm", "box_x0", "box_y0",
               "box_x1", "box_y1", "style", "path", "screen_w_px", "screen_h_px")


# --------------------------------------------------------------------------- value checks

def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _num(v: Any, name: str, ctx: dict) -> float:
    if not _is_num(v):
        raise LogError(f"{name!r} must be a number, found {v!r}", **ctx)
    v = float(v)
    if math.isnan(v):
        raise LogError(f"{name!r} is NaN", **ctx)
    if math.isinf(v):
        raise LogError(f"{name!r} is infinite", **ctx)
    return v


def _str(v: Any, name: str, ctx: dict, choices: Optional[Sequence[str]] = None) -> str:
    if not isinstance(v, str):
        raise LogError(f"{name!r} must be a string, found {v!r}", **ctx)
    if choices is not None and v not in choices:
        raise LogError(f"{name!r} must be one of {', '.join(choices)}; found {v!r}", **ctx)
    return v


def _screen_size(w: Any, h: Any, ctx: dict, names=("width_px", "height_px")) -> tuple[int, int]:
    out = []
    for v, n in zip((w, h), names):
        if v is None:
            raise LogError(f"missing screen size {n!r}", **ctx)
        if not _is_num(v) or not math.isfinite(v) or v != int(v) or v <= 0:
            raise LogError(f"screen size {n!r} must be a positive integer, found {v!r}", **ctx)
        out.append(int(v))
    return out[0], out[1]


def _unknown(d: dict, allowed: set, what: str, ctx: dict) -> None:
    extra = sorted(set(d) - allowed)
    if extra:
        raise LogError(f"unknown {what} field(s) {', '.join(map(repr, extra))}; allowed: "
                       f"{', '.join(sorted(allowed))}", **ctx)


def _point_px(x: float, y: float, units: str, screen: tuple[int, int], name: str,
              ctx: dict) -> tuple[float, float]:
    w, h = screen
    if units == "norm":
        if not (0.0 <= x <= 1.0 and 0.0 <= y <= 1.0):
            raise LogError(f"off-screen {name} (x, y) = ({x:g}, {y:g}) norm: outside [0, 1]",
                           **ctx)
        return x * w, y * h
    if not (0.0 <= x <= w and 0.0 <= y <= h):
        raise LogError(f"off-screen {name} (x, y) = ({x:g}, {y:g}) px: outside the "
                       f"{w} x {h} px screen (x in [0, {w}], y in [0, {h}])", **ctx)
    return x, y


def make_event(kind: Any, *, step: int, screen: tuple[int, int], ctx: dict, loc: str,
               x: Any = None, y: Any = None, path: Any = None, units: Any = None,
               t: Any = None, target_mm: Any = None, box: Any = None,
               style: Any = None) -> Event:
    """Validate one logged event (JSON or CSV values) and convert it to pixels."""
    if not isinstance(kind, str) or kind not in EVENT_KINDS:
        raise LogError(f"unknown event type {kind!r}; expected one of "
                       f"{', '.join(EVENT_KINDS)}", **ctx)
    units = "px" if units is None else _str(units, "units", ctx, UNITS)
    has_xy = x is not None or y is not None
    if has_xy and (x is None or y is None):
        raise LogError(f"{'y' if y is None else 'x'!r} missing: give both x and y", **ctx)
    touch = lift = None
    path_px = None
    if kind == "tap":
        if not has_xy:
            raise LogError("tap without coordinates 'x', 'y'", **ctx)
        if path is not None:
            raise LogError("a tap has no 'path' (only swipes do)", **ctx)
        touch = lift = _point_px(_num(x, "x", ctx), _num(y, "y", ctx), units, screen, "tap",
                                 ctx)
    elif kind == "swipe":
        if path is None:
            raise LogError("swipe without 'path' (a list of >= 2 [x, y] points)", **ctx)
        if not isinstance(path, (list, tuple)):
            raise LogError(f"swipe 'path' must be a list of [x, y] points, found {path!r}",
                           **ctx)
        if len(path) < 2:
            raise LogError(f"swipe path with {len(path)} point(s): a swipe needs >= 2", **ctx)
        pts = []
        for j, p in enumerate(path):
            if not isinstance(p, (list, tuple)) or len(p) != 2:
                raise LogError(f"swipe path point {j} must be [x, y], found {p!r}", **ctx)
            pts.append(_point_px(_num(p[0], f"path[{j}].x", ctx), _num(p[1], f"path[{j}].y", ctx),
                                 units, screen, f"swipe path point {j}", ctx))
        path_px = tuple(pts)
        if has_xy:
            sx = _point_px(_num(x, "x", ctx), _num(y, "y", ctx), units, screen, "swipe start",
                           ctx)
            if math.hypot(sx[0] - pts[0][0], sx[1] - pts[0][1]) > 1e-6 * max(screen):
                raise LogError(f"swipe 'x', 'y' ({x:g}, {y:g}) differ from the first path "
                               f"point {list(path[0])}: the path starts at the touch-down",
                               **ctx)
        touch, lift = pts[0], pts[-1]
    else:
        if has_xy or path is not None:
            raise LogError(f"a {kind!r} event takes no coordinates: the planner places it on "
                           "the navigation bar", **ctx)
    t_val = None
    if t is not None:
        t_val = _num(t, "t", ctx)
        if t_val < 0:
            raise LogError(f"negative time 't' = {t_val:g} s", **ctx)
    size = None
    if target_mm is not None:
        size = _num(target_mm, "target_mm", ctx)
        if size <= 0:
            raise LogError(f"'target_mm' must be > 0, found {size:g}", **ctx)
    box_px = None
    if box is not None:
        if not isinstance(box, (list, tuple)) or len(box) != 4:
            raise LogError(f"'box' must be [x0, y0, x1, y1], found {box!r}", **ctx)
        b = [_num(v, f"box[{j}]", ctx) for j, v in enumerate(box)]
        if not (b[0] < b[2] and b[1] < b[3]):
            raise LogError(f"'box' {b} must have x0 < x1 and y0 < y1", **ctx)
        p0 = _point_px(b[0], b[1], units, screen, "box corner (x0, y0)", ctx)
        p1 = _point_px(b[2], b[3], units, screen, "box corner (x1, y1)", ctx)
        box_px = (p0[0], p0[1], p1[0], p1[1])
    if style is not None:
        style = _str(style, "style", ctx, STYLES)
    return Event(kind, step, touch_px=touch, lift_px=lift, path_px=path_px, t=t_val,
                 target_size_mm=size, ui_box_px=box_px, style=style, where=loc)


def _check_times(events: list[Event], ctxs: list[dict]) -> None:
    last, last_i = None, None
    for i, e in enumerate(events):
        if e.t is None:
            continue
        if last is not None and e.t < last:
            raise LogError(f"time 't' = {e.t:g} s runs backwards (event {last_i} has "
                           f"{last:g} s)", **ctxs[i])
        last, last_i = e.t, i


# -------------------------------------------------------------------------------- JSON

def _no_duplicates(pairs):
    d = {}
    for k, v in pairs:
        if k in d:
            raise ValueError(f"duplicate key {k!r}")
        d[k] = v
    return d


def load_json_text(text: str, path: str) -> Any:
    if not text.strip():
        raise LogError("empty file", file=path)
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as e:
        raise LogError(f"malformed JSON: {e.msg} (line {e.lineno}, column {e.colno})",
                       file=path) from None
    except ValueError as e:   # duplicate key
        raise LogError(f"malformed JSON: {e}", file=path) from None


def read_json(path: str | os.PathLike, text: Optional[str] = None) -> list[Episode]:
    """Read an ``l2m-touchlog`` JSON file or a reference sample episode (``steps``)."""
    path = os.fspath(path)
    if text is None:
        text = _read_text(path)
    doc = load_json_text(text, path)
    if not isinstance(doc, dict):
        raise LogError(f"the top level must be a JSON object, found {type(doc).__name__}",
                       file=path)
    if "format" not in doc and "steps" in doc:
        return [_sample_episode(doc, path)]
    return _touchlog_episodes(doc, path)


def _touchlog_episodes(doc: dict, path: str) -> list[Episode]:
    ctx: dict = dict(file=path)
    if "format" not in doc:
        raise LogError(f"missing 'format': expected \"format\": \"{FORMAT}\" (or a reference "
                       "sample episode with 'screen_px' and 'steps')", **ctx)
    if doc["format"] != FORMAT:
        raise LogError(f"wrong format {doc['format']!r}: expected {FORMAT!r}", **ctx)
    if "version" not in doc:
        raise LogError(f"missing 'version' (this reader knows version {VERSION})", **ctx)
    if doc["version"] != VERSION or isinstance(doc["version"], bool):
        raise LogError(f"unsupported version {doc['version']!r}: this reader knows version "
                       f"{VERSION}", **ctx)
    _unknown(doc, TOP_KEYS, "top-level", ctx)
    scr = doc.get("screen")
    if not isinstance(scr, dict):
        raise LogError("missing screen size: 'screen': {\"width_px\": ..., \"height_px\": ...} "
                       "is required", **ctx)
    _unknown(scr, SCREEN_KEYS, "'screen'", ctx)
    screen = _screen_size(scr.get("width_px"), scr.get("height_px"), ctx)
    device = None if doc.get("device") is None else _str(doc["device"], "device", ctx)
    posture = (None if doc.get("posture") is None
               else _str(doc["posture"], "posture", ctx, POSTURES))
    style = None if doc.get("style") is None else _str(doc["style"], "style", ctx, STYLES)
    meta_top = doc.get("meta", {})
    if not isinstance(meta_top, dict):
        raise LogError("'meta' must be an object", **ctx)
    if "source" in doc:
        meta_top = {**meta_top, "source": doc["source"]}
    eps = doc.get("episodes")
    if not isinstance(eps, list) or not eps:
        raise LogError("'episodes' must be a non-empty list", **ctx)
    out: list[Episode] = []
    seen: dict[str, int] = {}
    for k, ep in enumerate(eps):
        ectx: dict = dict(file=path, episode=f"#{k}")
        if not isinstance(ep, dict):
            raise LogError("an episode must be a JSON object", **ectx)
        if "id" not in ep:
            raise LogError("episode without 'id'", **ectx)
        eid = ep["id"]
        if isinstance(eid, bool) or not isinstance(eid, (str, int)) or eid == "":
            raise LogError(f"episode 'id' must be a non-empty string or an integer, found "
                           f"{eid!r}", **ectx)
        eid = str(eid)
        ectx["episode"] = eid
        if eid in seen:
            raise LogError(f"duplicate episode id (also episode #{seen[eid]})", **ectx)
        seen[eid] = k
        _unknown(ep, EPISODE_KEYS, "episode", ectx)
        goal = None if ep.get("goal") is None else _str(ep["goal"], "goal", ectx)
        meta = ep.get("meta", {})
        if not isinstance(meta, dict):
            raise LogError("episode 'meta' must be an object", **ectx)
        evs = ep.get("events")
        if evs is None:
            raise LogError("episode without 'events'", **ectx)
        if not isinstance(evs, list):
            raise LogError("'events' must be a list", **ectx)
        if not evs:
            raise LogError("empty episode: 'events' is empty", **ectx)
        events, ctxs = [], []
        for i, ev in enumerate(evs):
            vctx = dict(ectx, event=i)
            if not isinstance(ev, dict):
                raise LogError(f"an event must be a JSON object, found {ev!r}", **vctx)
            if "type" not in ev:
                raise LogError("event without 'type'", **vctx)
            _unknown(ev, EVENT_KEYS, "event", vctx)
            events.append(make_event(
                ev["type"], step=i, screen=screen, ctx=vctx, loc=where(path, eid, i),
                x=ev.get("x"), y=ev.get("y"), path=ev.get("path"), units=ev.get("units"),
                t=ev.get("t"), target_mm=ev.get("target_mm"), box=ev.get("box"),
                style=ev.get("style", style)))
            ctxs.append(vctx)
        _check_times(events, ctxs)
        out.append(Episode(episode_id=eid, source=path, screen_px=screen, device=device,
                           posture=posture, goal=goal, events=events, steps=[], unsupported=[],
                           format="l2m-touchlog", meta={**meta_top, **meta}))
    return out


def _sample_episode(doc: dict, path: str) -> Episode:
    """The reference implementation's sample episode: AitW-style steps with action names."""
    eid = doc.get("episode_id", Path(path).name.split(".")[0])
    ctx: dict = dict(file=path, episode=str(eid))
    _unknown(doc, SAMPLE_KEYS, "sample-episode", ctx)
    scr = doc.get("screen_px")
    if not isinstance(scr, dict):
        raise LogError("missing screen size: 'screen_px': {\"width\": ..., \"height\": ...} "
                       "is required", **ctx)
    _unknown(scr, {"width", "height"}, "'screen_px'", ctx)
    screen = _screen_size(scr.get("width"), scr.get("height"), ctx, ("width", "height"))
    steps_doc = doc.get("steps")
    if not isinstance(steps_doc, list):
        raise LogError("'steps' must be a list", **ctx)
    if not steps_doc:
        raise LogError("empty episode: 'steps' is empty", **ctx)
    events, steps, unsupported = [], [], []
    for i, st in enumerate(steps_doc):
        sctx = dict(ctx, step=i)
        if not isinstance(st, dict):
            raise LogError("a step must be a JSON object", **sctx)
        _unknown(st, SAMPLE_STEP_KEYS, "step", sctx)
        if "step_id" in st and st["step_id"] != i:
            raise LogError(f"step_id {st['step_id']!r} out of order (expected {i})", **sctx)
        at = st.get("action_type")
        if isinstance(at, int) and not isinstance(at, bool) and at in ACTION_TYPES:
            at = ACTION_TYPES[at]
        if not isinstance(at, str) or at not in ACTION_IDS:
            raise LogError(f"unknown action_type {at!r}; known: {', '.join(ACTION_IDS)}", **sctx)
        yx_t, yx_l = st.get("yx_touch"), st.get("yx_lift")
        for name, v in (("yx_touch", yx_t), ("yx_lift", yx_l)):
            if v is not None and (not isinstance(v, list) or len(v) != 2
                                  or not all(_is_num(c) for c in v)):
                raise LogError(f"{name!r} must be [y, x] numbers, found {v!r}", **sctx)
        text = st.get("type_action")
        steps.append(Step(step_id=i, action_type=at,
                          yx_touch=None if yx_t is None else tuple(map(float, yx_t)),
                          yx_lift=None if yx_l is None else tuple(map(float, yx_l)),
                          type_text=text))
        loc = where(path, eid, i)
        if at == "DUAL_POINT":
            events.append(dual_point_event(yx_t, yx_l, screen, step=i, where_=loc, ctx=sctx,
                                           names=("yx_touch", "yx_lift")))
        elif at in NAV_EVENTS:
            events.append(Event(NAV_EVENTS[at], i, where=loc))
        else:
            entry = {"step": i, "action_type": at, "reason": NOT_MOTOR[at]}
            if at == "TYPE":
                entry["text"] = text
            unsupported.append(entry)
    posture = (None if doc.get("posture") is None
               else _str(doc["posture"], "posture", ctx, POSTURES))
    meta = {"source": doc["source"]} if "source" in doc else {}
    return Episode(episode_id=str(eid), source=path, screen_px=screen, device=doc.get("device"),
                   posture=posture, goal=doc.get("goal"), events=events, steps=steps,
                   unsupported=unsupported, format="reference-sample", meta=meta)


# --------------------------------------------------------------------------------- CSV

def _cell_num(row: dict, col: str, ctx: dict) -> Optional[float]:
    s = row.get(col, "")
    s = "" if s is None else s.strip()
    if s == "":
        return None
    try:
        v = float(s)
    except ValueError:
        raise LogError(f"column {col!r}: {s!r} is not a number", **ctx) from None
    return _num(v, col, ctx)


def _cell_str(row: dict, col: str) -> Optional[str]:
    s = row.get(col, "")
    s = "" if s is None else s.strip()
    return s or None


def _parse_path(s: str, ctx: dict) -> list[list[float]]:
    pts = []
    for j, chunk in enumerate(s.split(";")):
        chunk = chunk.strip()
        if not chunk:
            if j == len(s.split(";")) - 1 and pts:
                continue   # trailing ';'
            raise LogError(f"column 'path': empty point {j} in {s!r}", **ctx)
        parts = chunk.split()
        if len(parts) != 2:
            raise LogError(f"column 'path': point {j} {chunk!r} must be 'x y'", **ctx)
        try:
            pts.append([float(parts[0]), float(parts[1])])
        except ValueError:
            raise LogError(f"column 'path': point {j} {chunk!r} is not two numbers",
                           **ctx) from None
    return pts


def read_csv(path: str | os.PathLike, text: Optional[str] = None) -> list[Episode]:
    """Read a CSV touch log: one row per event (see ``docs/logs.md``)."""
    path = os.fspath(path)
    if text is None:
        text = _read_text(path)
    if not text.strip():
        raise LogError("empty file", file=path)
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader)
    except csv.Error as e:
        raise LogError(f"malformed CSV: {e}", file=path, line=1) from None
    header = [h.strip() for h in header]
    hctx = dict(file=path, line=1)
    other = [d for d in (";", "\t", "|") if len(header) == 1 and d in header[0]]
    if other:
        raise LogError(f"the header is one column separated by {other[0]!r}: this reader takes "
                       f"comma-separated values (header: {header[0]})", **hctx)
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise LogError(f"duplicate column(s) {', '.join(map(repr, dup))}", **hctx)
    missing = [c for c in CSV_REQUIRED if c not in header]
    if missing:
        what = ("missing screen size: " if any(c.startswith("screen_") for c in missing)
                else "")
        raise LogError(f"{what}missing required column(s) {', '.join(map(repr, missing))} "
                       f"(header: {','.join(header)})", **hctx)
    unknown = [c for c in header if c not in CSV_REQUIRED + CSV_OPTIONAL]
    if unknown:
        raise LogError(f"unknown column(s) {', '.join(map(repr, unknown))}; allowed: "
                       f"{', '.join(CSV_REQUIRED + CSV_OPTIONAL)}", **hctx)
    box_cols = [c for c in ("box_x0", "box_y0", "box_x1", "box_y1") if c in header]
    if box_cols and len(box_cols) != 4:
        raise LogError(f"give all four box columns box_x0, box_y0, box_x1, box_y1 or none "
                       f"(found {', '.join(box_cols)})", **hctx)

    eps: dict[str, dict] = {}
    while True:
        try:
            cells = next(reader)
        except StopIteration:
            break
        except csv.Error as e:
            raise LogError(f"malformed CSV: {e}", file=path, line=reader.line_num) from None
        line = reader.line_num
        if not cells or all(not c.strip() for c in cells):
            continue
        ctx: dict = dict(file=path, line=line)
        if len(cells) != len(header):
            raise LogError(f"{len(cells)} fields, the header has {len(header)}", **ctx)
        row = dict(zip(header, cells))
        eid = _cell_str(row, "episode")
        if eid is None:
            raise LogError("empty 'episode'", **ctx)
        ctx["episode"] = eid
        screen = _screen_size(_cell_num(row, "screen_w_px", ctx),
                              _cell_num(row, "screen_h_px", ctx), ctx,
                              ("screen_w_px", "screen_h_px"))
        ep = eps.setdefault(eid, dict(screen=screen, line=line, events=[], ctxs=[],
                                      goal=_cell_str(row, "goal"),
                                      device=_cell_str(row, "device"),
                                      posture=_cell_str(row, "posture")))
        if ep["screen"] != screen:
            raise LogError(f"screen size {screen[0]} x {screen[1]} px differs from "
                           f"{ep['screen'][0]} x {ep['screen'][1]} px on line {ep['line']} of "
                           "the same episode", **ctx)
        for col in ("goal", "device", "posture"):
            v = _cell_str(row, col)
            if v is not None and v != ep[col]:
                raise LogError(f"column {col!r} = {v!r} differs from {ep[col]!r} on line "
                               f"{ep['line']} (it must be the same on every row of an "
                               "episode)", **ctx)
        i = len(ep["events"])
        ctx["event"] = i
        x, y = _cell_num(row, "x", ctx), _cell_num(row, "y", ctx)
        path_s = _cell_str(row, "path")
        pts = None if path_s is None else _parse_path(path_s, ctx)
        box = None
        if box_cols:
            vals = [_cell_num(row, c, ctx) for c in ("box_x0", "box_y0", "box_x1", "box_y1")]
            if any(v is not None for v in vals):
                if any(v is None for v in vals):
                    raise LogError("box columns partly empty: give all four or none", **ctx)
                box = vals
        ep["events"].append(make_event(
            _cell_str(row, "type"), step=i, screen=screen, ctx=ctx, loc=where(path, eid, i),
            x=x, y=y, path=pts, units=_cell_str(row, "units"), t=_cell_num(row, "t", ctx),
            target_mm=_cell_num(row, "target_mm", ctx), box=box,
            style=_cell_str(row, "style")))
        ep["ctxs"].append(ctx)
    if not eps:
        raise LogError("no events: the CSV file has a header but no rows", file=path)
    out = []
    for eid, ep in eps.items():
        _check_times(ep["events"], ep["ctxs"])
        if ep["posture"] is not None and ep["posture"] not in POSTURES:
            raise LogError(f"'posture' must be one of {', '.join(POSTURES)}; found "
                           f"{ep['posture']!r}", file=path, line=ep["line"], episode=eid)
        out.append(Episode(episode_id=eid, source=path, screen_px=ep["screen"],
                           device=ep["device"], posture=ep["posture"], goal=ep["goal"],
                           events=ep["events"], steps=[], unsupported=[],
                           format="l2m-touchlog-csv"))
    return out


# ------------------------------------------------------------------------------ writing

def _r(v: float) -> float:
    return round(float(v), 6)


def event_to_json(e: Event) -> dict:
    """One event in the l2m-touchlog JSON schema (pixels)."""
    d: dict = {"type": e.kind}
    if e.kind == "tap":
        d["x"], d["y"] = _r(e.touch_px[0]), _r(e.touch_px[1])
    elif e.kind == "swipe":
        d["x"], d["y"] = _r(e.path_px[0][0]), _r(e.path_px[0][1])
        d["path"] = [[_r(px), _r(py)] for px, py in e.path_px]
    if e.kind in ("tap", "swipe"):
        d["units"] = "px"
    if e.t is not None:
        d["t"] = e.t
    if e.target_size_mm is not None:
        d["target_mm"] = e.target_size_mm
    if e.ui_box_px is not None:
        d["box"] = [_r(v) for v in e.ui_box_px]
    if e.style is not None:
        d["style"] = e.style
    return d


def episodes_to_json(episodes: Sequence[Episode], *, device: Optional[str] = None,
                     posture: Optional[str] = None, style: Optional[str] = None,
                     source: Optional[str] = None) -> dict:
    """Episodes as an l2m-touchlog v1 document. All episodes must share one screen size.

    What the schema has no field for is kept in each episode's ``meta``: the logged actions
    that are not motor events (``meta.unsupported``) and where the episode came from.
    A tap's lift-off point is not kept when it differs from its touch-down (AitW taps may
    move by up to 0.04 of the screen); the planner uses the touch-down only.
    """
    if not episodes:
        raise ValueError("no episodes to write")
    screens = {e.screen_px for e in episodes}
    if len(screens) != 1:
        raise ValueError(f"episodes have different screen sizes {sorted(screens)}: the "
                         "l2m-touchlog schema has one screen per file")
    (w, h), = screens
    doc: dict = {"format": FORMAT, "version": VERSION, "screen": {"width_px": w, "height_px": h}}
    device = device if device is not None else episodes[0].device
    posture = posture if posture is not None else episodes[0].posture
    if device is not None:
        doc["device"] = device
    if posture is not None:
        doc["posture"] = posture
    if style is not None:
        doc["style"] = style
    if source is not None:
        doc["source"] = source
    doc["episodes"] = []
    for ep in episodes:
        d: dict = {"id": ep.episode_id}
        if ep.goal is not None:
            d["goal"] = ep.goal
        meta = dict(ep.meta)
        meta["converted_from"] = {"file": ep.source, "format": ep.format}
        if ep.unsupported:
            meta["unsupported"] = [dict(u) for u in ep.unsupported]
        d["meta"] = meta
        d["events"] = [event_to_json(e) for e in ep.events]
        doc["episodes"].append(d)
    return doc


def write_json(path: str | os.PathLike, episodes: Sequence[Episode], **kw) -> None:
    """Write episodes as an l2m-touchlog v1 JSON file (see :func:`episodes_to_json`)."""
    with open(path, "w", encoding="utf-8") as f:
        json.dump(episodes_to_json(episodes, **kw), f, indent=1, ensure_ascii=False)
        f.write("\n")


def write_csv(path: str | os.PathLike, episodes: Iterable[Episode]) -> None:
    """Write episodes as a CSV touch log (pixels), one row per event."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for ep in episodes:
            sw, sh = ep.screen_px
            for e in ep.events:
                d = event_to_json(e)
                box = d.get("box", ["", "", "", ""])
                path_s = (";".join(f"{px!r} {py!r}" for px, py in d["path"])
                          if "path" in d else "")
                w.writerow([ep.episode_id, e.kind, d.get("x", ""), d.get("y", ""),
                            d.get("units", ""), d.get("t", ""), d.get("target_mm", ""),
                            *box, d.get("style", ""), path_s, sw, sh])


def _read_text(path: str) -> str:
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise LogError("no such file", file=path) from None
    return decode_text(raw, path)


def decode_text(raw: bytes, path: str) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise LogError(f"not UTF-8 text: {e}", file=path) from None


__all__ = ["read_json", "read_csv", "write_json", "write_csv", "episodes_to_json",
           "event_to_json", "make_event", "FORMAT", "VERSION", "CSV_COLUMNS"]
