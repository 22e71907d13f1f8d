"""The in-memory data model of touch logs: events, steps, episodes, and the error type.

Everything is a frozen dataclass; coordinates are screen pixels of the *log's* screen
(x to the right, y down from the top-left corner), as floats. Converting them to the phone
frame (mm, origin at the screen centre, y up) is the planner's job (:mod:`l2m_jax.plan`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Optional

import numpy as np

EVENT_KINDS = ("tap", "swipe", "home", "back")
STYLES = ("fast", "normal", "accurate")
POSTURES = ("flat", "handheld")

Point = tuple[float, float]
Box = tuple[float, float, float, float]


class LogError(ValueError):
    """A touch log that cannot be read as it is.

    The message always names the file, then (where known) the record and byte offset, the CSV
    line, the episode, the step or event, and finally the problem, e.g.::

        logs/clock.csv, line 7, episode 'e1', event 3: unknown event type 'tapp' ...

    The parts are also kept as attributes (``file``, ``episode``, ``step``, ``event``,
    ``line``, ``record``, ``offset``, ``problem``) for programs that want them.
    """

    def __init__(self, problem: str, *, file: Any = None, episode: Any = None,
                 step: Optional[int] = None, event: Optional[int] = None,
                 line: Optional[int] = None, record: Optional[int] = None,
                 offset: Optional[int] = None):
        self.problem = problem
        self.file = None if file is None else str(file)
        self.episode = episode
        self.step = step
        self.event = event
        self.line = line
        self.record = record
        self.offset = offset
        parts = []
        if self.file is not None:
            parts.append(self.file)
        if record is not None:
            parts.append(f"record {record}" + (f" at byte offset {offset}" if offset is not None
                                               else ""))
        elif offset is not None:
            parts.append(f"byte offset {offset}")
        if line is not None:
            parts.append(f"line {line}")
        if episode is not None:
            parts.append(f"episode {str(episode)!r}")
        if step is not None:
            parts.append(f"step {step}")
        if event is not None:
            parts.append(f"event {event}")
        where = ", ".join(parts)
        super().__init__(f"{where}: {problem}" if where else problem)


def where(file: Any, episode: Any, step: Any) -> str:
    """The human-readable location of an event: ``"file:episode:step"``."""
    return f"{file}:{episode}:{step}"


@dataclasses.dataclass(frozen=True)
class Event:
    """One motor event of a log, in the log's screen pixels.

    ``touch_px``/``lift_px`` are the touch-down and lift-off points (``None`` for home/back,
    whose position the planner fills in); ``path_px`` is the whole swipe path (touch-down first,
    lift-off last; ``None`` for other kinds). ``step`` is the AitW step id or, for our own
    JSON/CSV logs, the event's index in its episode. ``where`` is ``"file:episode:step"``.
    """

    kind: str
    step: int
    touch_px: Optional[Point] = None
    lift_px: Optional[Point] = None
    path_px: Optional[tuple[Point, ...]] = None
    t: Optional[float] = None
    target_size_mm: Optional[float] = None
    ui_box_px: Optional[Box] = None
    style: Optional[str] = None
    where: str = ""

    def __post_init__(self):
        if self.kind not in EVENT_KINDS:
            raise LogError(f"{self.where}: unknown event kind {self.kind!r}; "
                           f"expected one of {', '.join(EVENT_KINDS)}")


@dataclasses.dataclass(frozen=True)
class Step:
    """One AitW step as logged (also the reference sample's steps), motor or not.

    ``ui_boxes_px`` are the UI annotation boxes in pixels, ``(x0, y0, x1, y1)`` with y down;
    ``ui_texts`` and ``ui_types`` run parallel to them. ``image`` is the raw screenshot
    (H x W x C uint8) or ``None``.
    """

    step_id: int
    action_type: str
    image: Optional[np.ndarray] = dataclasses.field(default=None, compare=False, repr=False)
    ui_boxes_px: tuple[Box, ...] = ()
    ui_texts: tuple[str, ...] = ()
    ui_types: tuple[str, ...] = ()
    activity: Optional[str] = None
    yx_touch: Optional[tuple[float, float]] = None
    yx_lift: Optional[tuple[float, float]] = None
    type_text: Optional[str] = None


@dataclasses.dataclass(frozen=True)
class Episode:
    """One episode of a log.

    ``screen_px`` is the log's screen size ``(width, height)`` in pixels, which may differ from
    the simulated phone's. ``steps`` is empty for our own JSON/CSV format. ``unsupported`` lists
    the logged actions that are valid but are not motor events (``{"step", "action_type",
    "reason"}``), so that nothing is dropped silently. ``source`` is the file it came from,
    ``format`` the reader that parsed it, ``meta`` whatever else the log said about the episode.
    """

    episode_id: str
    source: str
    screen_px: tuple[int, int]
    device: Optional[str] = None
    posture: Optional[str] = None
    goal: Optional[str] = None
    events: list[Event] = dataclasses.field(default_factory=list)
    steps: list[Step] = dataclasses.field(default_factory=list)
    unsupported: list[dict] = dataclasses.field(default_factory=list)
    format: str = ""
    meta: dict = dataclasses.field(default_factory=dict)
