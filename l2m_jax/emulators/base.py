"""The emulator interface: the app side of the Screen Mirror.

The physics side (the simulated phone in MuJoCo) draws :meth:`Emulator.frame` on the phone's
display and forwards the touch sensor's events as :meth:`Emulator.touch_down`,
:meth:`Emulator.touch_move` and :meth:`Emulator.touch_up`. The emulator turns each down/move/up
sequence into a gesture (a tap or a swipe in one of four directions) and lets the implementation
react to it through :meth:`Emulator.on_tap` / :meth:`Emulator.on_swipe`.

Conventions: pixels, x to the right and y down from the top-left corner of the screen, as
floats (the sensor is sub-pixel). A coordinate is on the screen when ``0 <= x <= width`` and
``0 <= y <= height``; anything else raises :class:`ValueError`. Element boxes are half-open,
``x0 <= x < x1`` and ``y0 <= y < y1``.

``frame_id`` is an integer that changes whenever the displayed frame changes (so the physics
side knows when to upload a new texture); ``state`` is an implementation-defined hashable that
names the app state (the same state shows the same frame).

No jax, no mujoco here: the emulators are plain numpy/Pillow.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import Any, Hashable, Sequence

import numpy as np

#: The default tap/swipe threshold as a fraction of the shorter screen side. AitW calls a
#: DUAL_POINT a tap when |touch - lift| <= 0.04 (normalised); 0.04 of the 1080 px side is 43 px.
TAP_THRESHOLD_FRACTION = 0.04

DIRECTIONS = ("up", "down", "left", "right")


@dataclasses.dataclass(frozen=True)
class Element:
    """A touchable (or at least hit-testable) thing on the screen."""

    id: str
    box_px: tuple[float, float, float, float]   # (x0, y0, x1, y1), half-open, pixels
    label: str = ""
    kind: str = ""

    def contains(self, x: float, y: float) -> bool:
        x0, y0, x1, y1 = self.box_px
        return x0 <= x < x1 and y0 <= y < y1

    @property
    def centre_px(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box_px
        return ((x0 + x1) / 2.0, (y0 + y1) / 2.0)


@dataclasses.dataclass(frozen=True)
class Gesture:
    """A completed down ... up sequence, recognised as a tap or a swipe."""

    kind: str                                   # "tap" | "swipe"
    start: tuple[float, float]                  # touch-down point (px)
    end: tuple[float, float]                    # touch-up point (px)
    direction: str | None                       # "up" | "down" | "left" | "right" | None (tap)
    path: tuple[tuple[float, float], ...]       # down, every move, up
    t_start: float | None = None
    t_end: float | None = None

    @property
    def displacement_px(self) -> float:
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    @property
    def duration(self) -> float | None:
        if self.t_start is None or self.t_end is None:
            return None
        return self.t_end - self.t_start


@dataclasses.dataclass(frozen=True)
class TouchRecord:
    """One raw touch event as the emulator received it (an entry of :attr:`Emulator.history`)."""

    index: int                                  # running number over the emulator's life
    event: str                                  # "down" | "move" | "up"
    x: float
    y: float
    t: float | None                             # the caller's time stamp, if it gave one
    frame_id: int                               # frame shown when the event arrived
    state: Hashable                             # app state when the event arrived


@dataclasses.dataclass
class TouchResult:
    """What one touch event did.

    ``element`` is the element under the event's point (before any transition). On the ``up``
    event ``gesture`` holds the recognised gesture and ``changed`` says whether the screen
    changed in response; ``hit`` is set by emulators that know what the touch should have hit
    (the AitW replay), else None. ``info`` carries implementation-specific details.
    """

    event: str
    x: float
    y: float
    element: Element | None
    frame_id_before: int
    frame_id: int
    state_before: Hashable
    state: Hashable
    gesture: Gesture | None = None
    hit: bool | None = None
    info: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def changed(self) -> bool:
        return self.frame_id != self.frame_id_before


def classify_gesture(start: Sequence[float], end: Sequence[float],
                     tap_threshold_px: float) -> tuple[str, str | None]:
    """(kind, direction) of a down->up displacement: a tap below the threshold, else a swipe
    whose direction is the dominant axis of ``end - start`` (y grows downwards, so a finger
    moving towards the top of the screen is an "up" swipe). Ties go to the horizontal axis."""
    dx = float(end[0]) - float(start[0])
    dy = float(end[1]) - float(start[1])
    if math.hypot(dx, dy) < tap_threshold_px:
        return "tap", None
    if abs(dx) >= abs(dy):
        return "swipe", ("right" if dx > 0 else "left")
    return "swipe", ("down" if dy > 0 else "up")


class Emulator(abc.ABC):
    """Base class: coordinate checks, the touch log and gesture recognition.

    Subclasses implement :attr:`screen_size`, :meth:`frame`, :attr:`state` and :meth:`_reset`,
    and override :meth:`on_tap` / :meth:`on_swipe` (the default does nothing), and either
    :meth:`elements` or :meth:`element_at`. Emulators that need the raw event stream (AndroidEnv)
    override :meth:`_on_down` / :meth:`_on_move` / :meth:`_on_up`. Whenever the displayed frame
    changes, the subclass calls :meth:`_mark_frame_changed`.

    Args:
      tap_threshold_px: a down->up displacement below this is a tap, else a swipe. Default:
        ``TAP_THRESHOLD_FRACTION`` times the shorter screen side.
    """

    def __init__(self, *, tap_threshold_px: float | None = None):
        if tap_threshold_px is not None and not (tap_threshold_px > 0):
            raise ValueError(f"tap_threshold_px must be > 0, got {tap_threshold_px!r}")
        self._tap_threshold_px = tap_threshold_px
        self.history: list[TouchRecord] = []
        self.gestures: list[Gesture] = []
        self._frame_id = 0
        self._path: list[tuple[float, float]] | None = None
        self._t_down: float | None = None

    # ---- what subclasses provide -------------------------------------------------------------

    @property
    @abc.abstractmethod
    def screen_size(self) -> tuple[int, int]:
        """(width_px, height_px)."""

    @abc.abstractmethod
    def frame(self) -> np.ndarray:
        """The current screen, uint8 (height, width, 3). Treat it as read-only."""

    @property
    @abc.abstractmethod
    def state(self) -> Hashable:
        """An identifier of the current app state (implementation-defined)."""

    @abc.abstractmethod
    def _reset(self) -> None:
        """Return the app to its known initial state."""

    def elements(self) -> Sequence[Element]:
        """The elements on the current screen, bottom to top (default: none)."""
        return ()

    def on_tap(self, x: float, y: float) -> dict[str, Any] | None:
        """React to a tap at (x, y). May return details for :attr:`TouchResult.info`."""
        return None

    def on_swipe(self, start: tuple[float, float], end: tuple[float, float],
                 direction: str) -> dict[str, Any] | None:
        """React to a swipe from ``start`` to ``end``. May return details for the result."""
        return None

    def _on_down(self, x: float, y: float) -> None:
        """Raw touch-down hook (before gesture recognition)."""

    def _on_move(self, x: float, y: float) -> None:
        """Raw touch-move hook."""

    def _on_up(self, x: float, y: float) -> None:
        """Raw touch-up hook, called before the gesture is dispatched."""

    # ---- the public interface ----------------------------------------------------------------

    @property
    def frame_id(self) -> int:
        """Changes whenever the displayed frame changes."""
        return self._frame_id

    @property
    def tap_threshold_px(self) -> float:
        if self._tap_threshold_px is not None:
            return float(self._tap_threshold_px)
        return TAP_THRESHOLD_FRACTION * float(min(self.screen_size))

    @property
    def touching(self) -> bool:
        """Whether a touch is down (between touch_down and touch_up)."""
        return self._path is not None

    def reset(self) -> None:
        """Back to the known initial state; clears the touch history and any touch in progress."""
        before = self.state
        self._path = None
        self._t_down = None
        self.history = []
        self.gestures = []
        self._reset()
        if self.state != before:
            self._mark_frame_changed()

    def element_at(self, x: float, y: float) -> Element | None:
        """The topmost element whose box contains (x, y), or None."""
        x, y = self._check_xy(x, y)
        for el in reversed(list(self.elements())):
            if el.contains(x, y):
                return el
        return None

    def touch_down(self, x: float, y: float, t: float | None = None) -> TouchResult:
        x, y = self._check_xy(x, y)
        if self._path is not None:
            raise RuntimeError(
                f"touch_down at ({x:g}, {y:g}) px while a touch is already down (since "
                f"{self._path[0]}); call touch_up first")
        fid, st = self._frame_id, self.state
        element = self.element_at(x, y)
        self._log("down", x, y, t)
        self._path = [(x, y)]
        self._t_down = t
        self._on_down(x, y)
        return TouchResult("down", x, y, element, fid, self._frame_id, st, self.state)

    def touch_move(self, x: float, y: float, t: float | None = None) -> TouchResult:
        x, y = self._check_xy(x, y)
        if self._path is None:
            raise RuntimeError(f"touch_move at ({x:g}, {y:g}) px without a touch_down")
        fid, st = self._frame_id, self.state
        element = self.element_at(x, y)
        self._log("move", x, y, t)
        self._path.append((x, y))
        self._on_move(x, y)
        return TouchResult("move", x, y, element, fid, self._frame_id, st, self.state)

    def touch_up(self, x: float, y: float, t: float | None = None) -> TouchResult:
        x, y = self._check_xy(x, y)
        if self._path is None:
            raise RuntimeError(f"touch_up at ({x:g}, {y:g}) px without a touch_down")
        fid, st = self._frame_id, self.state
        self._log("up", x, y, t)
        path = self._path + [(x, y)]
        start = path[0]
        element = self.element_at(*start)
        kind, direction = classify_gesture(start, (x, y), self.tap_threshold_px)
        gesture = Gesture(kind, start, (x, y), direction, tuple(path), self._t_down, t)
        self._path = None
        self._t_down = None
        self.gestures.append(gesture)
        self._on_up(x, y)
        if kind == "tap":
            info = self.on_tap(*start)
        else:
            info = self.on_swipe(start, (x, y), direction)
        info = dict(info or {})
        hit = info.pop("hit", None)
        return TouchResult("up", x, y, element, fid, self._frame_id, st, self.state,
                           gesture=gesture, hit=hit, info=info)

    # convenience for tests and scripted use
    def tap(self, x: float, y: float) -> TouchResult:
        """touch_down + touch_up at the same point."""
        self.touch_down(x, y)
        return self.touch_up(x, y)

    def swipe(self, start: Sequence[float], end: Sequence[float], steps: int = 5) -> TouchResult:
        """touch_down at ``start``, ``steps - 1`` evenly spaced moves, touch_up at ``end``."""
        (x0, y0), (x1, y1) = start, end
        self.touch_down(x0, y0)
        for i in range(1, max(int(steps), 1)):
            f = i / steps
            self.touch_move(x0 + f * (x1 - x0), y0 + f * (y1 - y0))
        return self.touch_up(x1, y1)

    # ---- helpers for subclasses --------------------------------------------------------------

    def _mark_frame_changed(self) -> None:
        self._frame_id += 1

    def _check_xy(self, x: float, y: float) -> tuple[float, float]:
        w, h = self.screen_size
        try:
            xf, yf = float(x), float(y)
        except (TypeError, ValueError):
            raise ValueError(f"touch coordinates must be numbers, got x={x!r}, y={y!r}") from None
        if not (0.0 <= xf <= w):      # also rejects NaN
            raise ValueError(f"touch x={xf:g} px is outside the screen: width is {w} px "
                             f"(screen {w}x{h} px, valid x in [0, {w}])")
        if not (0.0 <= yf <= h):
            raise ValueError(f"touch y={yf:g} px is outside the screen: height is {h} px "
                             f"(screen {w}x{h} px, valid y in [0, {h}])")
        return xf, yf

    def _log(self, event: str, x: float, y: float, t: float | None) -> None:
        index = self.history[-1].index + 1 if self.history else 0
        self.history.append(TouchRecord(index, event, x, y, t, self._frame_id, self.state))


def as_uint8_rgb(image: Any, what: str = "image") -> np.ndarray:
    """An (H, W, 3) uint8 copy of an (H, W), (H, W, 1), (H, W, 3) or (H, W, 4) image."""
    a = np.asarray(image)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4) or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"{what}: expected an (H, W, 3) image, got shape {a.shape}")
    if a.dtype != np.uint8:
        if not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"{what}: expected a uint8 image, got dtype {a.dtype}")
        a = np.clip(a, 0, 255).astype(np.uint8)
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    elif a.shape[2] == 4:
        a = a[:, :, :3]
    return np.ascontiguousarray(a)


def readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a
