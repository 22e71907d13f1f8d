"""Planning: a log's events -> motor operators on the simulated phone.

Each event becomes one :class:`Operator` (a tap or a swipe) with its target in the *phone
frame* (mm, origin at the screen centre, x to the right, y to the top of the screen). Pixel
coordinates are scaled by the log's own screen size, so a log recorded at any resolution maps
onto the phone's screen::

    x_mm = (px / W - 0.5) * screen_w_mm        y_mm = (0.5 - py / H) * screen_h_mm

``home`` and ``back`` are taps on the navigation bar at normalised (y, x) (0.97, 0.5) and
(0.97, 0.2) (reference code). Target diameter: the smaller side of the UI box containing the
touch (clamped to [2, 20] mm), else the event's ``target_size_mm``, else ``default_target_mm``;
``Operator.source`` says which. See ``docs/logs.md``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np

from .logs.model import POSTURES, STYLES, Episode, Event, LogError
from .scene import Phone
from .touch import Screen, pixel_to_mm

NAV_YX = {"home": (0.97, 0.5), "back": (0.97, 0.2)}   # normalised (y, x), y from the top
BOX_WIDTH_RANGE_MM = (2.0, 20.0)

Point = tuple[float, float]


@dataclasses.dataclass(frozen=True)
class Operator:
    """One motor operator. ``target_mm`` is the touch-down point, ``end_mm`` the lift-off point
    of a swipe (the target again for a tap), both phone frame mm; ``width_mm`` the target
    diameter; ``box_mm`` the UI box ``(x0, y0, x1, y1)`` = (left, bottom, right, top) in phone
    frame mm, or ``None``; ``source`` where ``width_mm`` came from: ``"ui_box"``, ``"log"``
    (the event's ``target_size_mm``) or ``"default"``. ``event_kind`` is the logged kind
    (``home``/``back`` become taps), ``path_mm`` the whole swipe path."""

    kind: str
    event_step: int
    target_mm: Point
    end_mm: Point
    width_mm: float
    box_mm: Optional[tuple[float, float, float, float]]
    style: str
    source: str
    event_kind: str = ""
    path_mm: Optional[tuple[Point, ...]] = None
    t: Optional[float] = None
    where: str = ""


@dataclasses.dataclass(frozen=True)
class Plan:
    """The operators of one episode, in log order, and notes on every choice the planner made
    that a reader of the log should know about."""

    episode_id: str
    operators: list[Operator]
    notes: list[str]
    posture: str
    phone: Phone
    unsupported: list[dict] = dataclasses.field(default_factory=list)


def _screen(phone: Phone, size_px: tuple[int, int]) -> Screen:
    return Screen(centre=np.zeros(3, np.float32), rot=np.eye(3, dtype=np.float32),
                  half_mm=np.array([phone.screen_w_mm / 2, phone.screen_h_mm / 2], np.float64),
                  pitch_mm=float(phone.grid_mm),
                  size_px=np.array(size_px, np.float64))


def px_to_mm(point_px, screen_px: tuple[int, int], phone: Phone = Phone()) -> Point:
    """Pixels of a ``screen_px = (W, H)`` log (x right, y down) -> phone-frame mm (y up)."""
    mm = pixel_to_mm(np.asarray(point_px, np.float64), _screen(phone, screen_px))
    return float(mm[0]), float(mm[1])


def _box_mm(box_px, screen_px, phone) -> tuple[float, float, float, float]:
    ax, ay = px_to_mm(box_px[:2], screen_px, phone)
    bx, by = px_to_mm(box_px[2:], screen_px, phone)
    return (min(ax, bx), min(ay, by), max(ax, bx), max(ay, by))


def _on_screen(p: Point, phone: Phone, tol: float = 1e-6) -> bool:
    return (abs(p[0]) <= phone.screen_w_mm / 2 + tol and abs(p[1]) <= phone.screen_h_mm / 2 + tol)


def _err(ep: Episode, e: Event, problem: str) -> LogError:
    return LogError(problem, file=ep.source, episode=ep.episode_id, step=e.step)


# Start and end regions of a swipe that neither a UI box nor the log sizes: the regions the swipe
# operator is trained on (2 x config.swipe.region_radius_mm), not the tap default.
DEFAULT_SWIPE_MM = 16.0


def plan_episode(episode: Episode, *, style: str = "normal", default_target_mm: float = 10.0,
                 posture: Optional[str] = None, phone: Phone = Phone(),
                 default_swipe_mm: float = DEFAULT_SWIPE_MM) -> Plan:
    """Turn an episode's events into motor operators.

    Args:
      style: tap style for events that do not carry their own (an event's ``style`` wins).
      default_target_mm: tap target diameter when neither a UI box nor the log gives one.
      default_swipe_mm: the same for a swipe's start and end regions (default: the regions the
        swipe operator is trained on).
      posture: ``"flat"`` or ``"handheld"``; default the episode's posture, else ``"flat"``.
      phone: the simulated phone; the log's pixels are scaled onto its screen.

    Raises :class:`LogError` for a target or swipe point off the phone's screen, an episode
    without a valid screen size, or invalid arguments in the log's events.
    """
    if style not in STYLES:
        raise ValueError(f"style must be one of {', '.join(STYLES)}, not {style!r}")
    if not (isinstance(default_target_mm, (int, float)) and math.isfinite(default_target_mm)
            and default_target_mm > 0):
        raise ValueError(f"default_target_mm must be a positive number, not {default_target_mm!r}")
    if not (isinstance(default_swipe_mm, (int, float)) and math.isfinite(default_swipe_mm)
            and default_swipe_mm > 0):
        raise ValueError(f"default_swipe_mm must be a positive number, not {default_swipe_mm!r}")
    notes: list[str] = []
    if posture is None:
        posture = episode.posture or "flat"
        if episode.posture is None:
            notes.append("posture not given by the log: using 'flat'")
    elif episode.posture is not None and posture != episode.posture:
        notes.append(f"posture {posture!r} overrides the log's {episode.posture!r}")
    if posture not in POSTURES:
        raise ValueError(f"posture must be one of {', '.join(POSTURES)}, not {posture!r}")
    try:
        w, h = (int(v) for v in episode.screen_px)
    except (TypeError, ValueError):
        raise LogError(f"invalid screen size {episode.screen_px!r}", file=episode.source,
                       episode=episode.episode_id) from None
    if w <= 0 or h <= 0:
        raise LogError(f"invalid screen size {w} x {h} px", file=episode.source,
                       episode=episode.episode_id)
    screen_px = (w, h)
    log_aspect, phone_aspect = w / h, phone.screen_w_mm / phone.screen_h_mm
    if abs(log_aspect / phone_aspect - 1) > 0.01:
        notes.append(f"the log's screen ({w} x {h} px, aspect {log_aspect:.3f}) and the phone "
                     f"({phone.screen_w_mm:g} x {phone.screen_h_mm:g} mm, aspect "
                     f"{phone_aspect:.3f}) differ in shape: x and y are scaled separately")
    if not episode.events:
        notes.append("the episode has no motor events")
    lo, hi = BOX_WIDTH_RANGE_MM
    ops: list[Operator] = []
    for e in episode.events:
        op_style = e.style or style
        if e.kind in NAV_YX:
            ny, nx = NAV_YX[e.kind]
            touch_px = (nx * w, ny * h)
            path_px = None
        elif e.kind == "tap":
            if e.touch_px is None:
                raise _err(episode, e, "tap without a touch point")
            touch_px, path_px = e.touch_px, None
        elif e.kind == "swipe":
            path_px = e.path_px or ((e.touch_px, e.lift_px) if e.touch_px and e.lift_px else None)
            if path_px is None or len(path_px) < 2:
                raise _err(episode, e, "swipe without a path of >= 2 points")
            touch_px = path_px[0]
        else:   # pragma: no cover - Event validates its kind
            raise _err(episode, e, f"unknown event kind {e.kind!r}")
        target = px_to_mm(touch_px, screen_px, phone)
        if not all(math.isfinite(v) for v in target):
            raise _err(episode, e, f"target is not finite: {target}")
        if not _on_screen(target, phone):
            raise _err(episode, e, f"{e.kind} target ({target[0]:.2f}, {target[1]:.2f}) mm from "
                       f"pixel ({touch_px[0]:g}, {touch_px[1]:g}) lies off the "
                       f"{phone.screen_w_mm:g} x {phone.screen_h_mm:g} mm screen")
        path_mm = None
        end = target
        if path_px is not None:
            path_mm = tuple(px_to_mm(p, screen_px, phone) for p in path_px)
            for j, p in enumerate(path_mm):
                if not _on_screen(p, phone):
                    raise _err(episode, e, f"swipe path point {j} ({p[0]:.2f}, {p[1]:.2f}) mm "
                               "lies off the screen")
            end = path_mm[-1]
            if len(path_mm) > 2:
                notes.append(f"step {e.step}: swipe path of {len(path_mm)} points; the "
                             "operator goes from the first to the last (all kept in path_mm)")
        box_mm = None
        width, source = float(default_swipe_mm if e.kind == "swipe" else default_target_mm), \
            "default"
        if e.ui_box_px is not None:
            box_mm = _box_mm(e.ui_box_px, screen_px, phone)
            contains = (box_mm[0] - 1e-9 <= target[0] <= box_mm[2] + 1e-9
                        and box_mm[1] - 1e-9 <= target[1] <= box_mm[3] + 1e-9)
            if contains:
                side = min(box_mm[2] - box_mm[0], box_mm[3] - box_mm[1])
                width, source = float(min(max(side, lo), hi)), "ui_box"
                if width != side:
                    notes.append(f"step {e.step}: UI box side {side:.2f} mm clamped to "
                                 f"{width:g} mm")
                if e.target_size_mm is not None:
                    notes.append(f"step {e.step}: width from the UI box ({width:.2f} mm), not "
                                 f"the logged target_mm ({e.target_size_mm:g})")
            else:
                notes.append(f"step {e.step}: the touch lies outside its logged box; the box "
                             "does not set the width")
        if source == "default" and e.target_size_mm is not None:
            if not (math.isfinite(e.target_size_mm) and e.target_size_mm > 0):
                raise _err(episode, e, f"invalid target_size_mm {e.target_size_mm!r}")
            width, source = float(e.target_size_mm), "log"
        ops.append(Operator(kind="swipe" if e.kind == "swipe" else "tap", event_step=e.step,
                            target_mm=target, end_mm=end, width_mm=width, box_mm=box_mm,
                            style=op_style, source=source, event_kind=e.kind, path_mm=path_mm,
                            t=e.t, where=e.where))
    for u in episode.unsupported:
        notes.append(f"step {u.get('step')}: {u.get('action_type')} not planned: "
                     f"{u.get('reason')}")
    return Plan(episode_id=episode.episode_id, operators=ops, notes=notes, posture=posture,
                phone=phone, unsupported=list(episode.unsupported))


__all__ = ["plan_episode", "Plan", "Operator", "px_to_mm", "NAV_YX", "BOX_WIDTH_RANGE_MM"]
