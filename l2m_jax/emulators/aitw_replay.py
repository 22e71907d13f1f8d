"""Replay of a recorded episode (Android in the Wild): the logged screens, one step at a time.

Each step holds the screen as recorded (or a grey placeholder with the UI boxes outlined), its
UI annotations, and the touch the log expects there. A gesture that matches the expected touch
is a *hit* and shows the next recorded screen; anything else is a *miss*: counted, and then,
by ``on_miss``, either the run ends (``"end"``: ``finished`` and ``failed`` become True) or
the screen stays so that a corrective movement can try again (``"retry"``, the default).

What counts as a hit:

- tap with a UI box: a tap (see the base class's tap threshold) whose touch-down point lies in
  the box (half-open ``[x0, x1) x [y0, y1)``);
- tap with only a point: a tap within ``tolerance_px`` of the logged point;
- swipe: a swipe in the logged direction (dominant axis of lift - touch); if
  ``swipe_start_tolerance_px`` is set, its touch-down must also be that close to the logged one;
- home / back: a tap inside the navigation-bar zone (the bottom ``nav_bar_height_px`` rows)
  within ``nav_tolerance_px`` horizontally of the logged point, which defaults to the reference
  code's buttons, home at (0.5 w, 0.97 h) and back at (0.2 w, 0.97 h).

Steps that expect no touch (typing, enter, task-complete) are passed over automatically
(``skip_non_touch=True``) or wait for :meth:`AitwReplayEmulator.advance`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Hashable, Mapping, Sequence

import numpy as np

from .base import Element, Emulator, as_uint8_rgb, classify_gesture, readonly

ON_MISS = ("retry", "end")
HOME_YX = (0.97, 0.5)       # reference code: normalised (y, x)
BACK_YX = (0.97, 0.2)
DEFAULT_SCREEN = (1080, 2400)
_PLACEHOLDER_GREY = (128, 128, 128)

Point = tuple[float, float]
Box = tuple[float, float, float, float]


@dataclasses.dataclass(frozen=True)
class Expected:
    """The touch a step expects: ``kind`` in tap / swipe / home / back.

    tap: ``box`` (hit test) and/or ``point`` (used when there is no box); swipe: ``point`` is
    the touch-down and ``end`` the lift-off; home/back: ``point`` is the button (None: default).
    """

    kind: str
    box: Box | None = None
    point: Point | None = None
    end: Point | None = None

    @property
    def direction(self) -> str | None:
        if self.kind != "swipe" or self.point is None or self.end is None:
            return None
        return classify_gesture(self.point, self.end, 0.0)[1]


@dataclasses.dataclass
class ReplayStep:
    """One recorded step (the constructor also takes mappings or objects with these fields)."""

    image: np.ndarray | None
    ui_boxes_px: Sequence[Box] = ()
    ui_texts: Sequence[str] = ()
    expected: Expected | tuple | None = None
    ui_types: Sequence[str] = ()


@dataclasses.dataclass
class StepReport:
    """What happened on one step: hits, misses and every gesture made there."""

    step: int
    expected: Expected | None
    hits: int = 0
    misses: int = 0
    skipped: bool = False
    touches: list[dict[str, Any]] = dataclasses.field(default_factory=list)


def _point(v: Any, what: str) -> Point:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: expected an (x, y) point in pixels, got {v!r}")
    return (float(a[0]), float(a[1]))


def _box(v: Any, what: str) -> Box:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (4,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: expected an (x0, y0, x1, y1) box in pixels, got {v!r}")
    return (float(a[0]), float(a[1]), float(a[2]), float(a[3]))


def _get(obj: Any, name: str, default: Any = None) -> Any:
    if isinstance(obj, Mapping):
        return obj.get(name, default)
    return getattr(obj, name, default)


def _valid_point(v: Any) -> bool:
    if v is None:
        return False
    try:
        a = np.asarray(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return False
    return a.shape == (2,) and bool(np.all(np.isfinite(a))) and bool(np.all(a >= 0))


def _event_kind(kind: Any) -> str:
    """Normalise an event kind (string, enum or AitW action-type number) to tap / swipe /
    dual_point / home / back, or '' for a non-touch action."""
    if hasattr(kind, "name") and not isinstance(kind, str):
        kind = kind.name
    if isinstance(kind, (int, np.integer)):
        return {4: "dual_point", 5: "back", 6: "home"}.get(int(kind), "")
    k = str(kind).strip().lower()
    return {"tap": "tap", "click": "tap", "touch": "tap", "swipe": "swipe", "scroll": "swipe",
            "dual_point": "dual_point", "dualpoint": "dual_point", "back": "back",
            "press_back": "back", "home": "home", "press_home": "home"}.get(k, "")


class AitwReplayEmulator(Emulator):
    """Steps through recorded screens; advances when the logged element is touched.

    Args:
      steps: the recorded steps, each a :class:`ReplayStep`, a mapping or an object with
        ``image``, ``ui_boxes_px``, ``ui_texts``, ``expected`` (and optionally ``ui_types``).
        ``expected`` is None (no touch), an :class:`Expected`, or a tuple ``("tap", i)`` (index
        of a UI box), ``("tap", (x, y))``, ``("tap", (x0, y0, x1, y1))``,
        ``("swipe", start, end)``, ``("home",)`` / ``("home", (x, y))``, ``("back", ...)``.
      on_miss: ``"retry"`` (stay on the screen) or ``"end"`` (finish the run as failed).
      tolerance_px: hit radius around a logged tap point that has no box
        (default 0.04 * the shorter screen side).
      swipe_start_tolerance_px: if set, a swipe must start this close to the logged start.
      nav_bar_height_px: height of the navigation-bar zone (default 6 % of the screen height).
      nav_tolerance_px: horizontal reach of a home/back button (default 10 % of the width).
      screen_size: (width, height) of the touch coordinates; recorded images of another size
        are resized to it. Default: the first image's size, else 1080 x 2400.
      skip_non_touch: pass over steps that expect no touch.
      tap_threshold_px: the base class's tap/swipe threshold.

    ``state`` is the current step index (``len(steps)`` once every step was done).
    """

    def __init__(self, steps: Sequence[Any], *, on_miss: str = "retry",
                 tolerance_px: float | None = None,
                 swipe_start_tolerance_px: float | None = None,
                 nav_bar_height_px: float | None = None,
                 nav_tolerance_px: float | None = None,
                 screen_size: tuple[int, int] | None = None,
                 skip_non_touch: bool = True,
                 tap_threshold_px: float | None = None):
        super().__init__(tap_threshold_px=tap_threshold_px)
        if on_miss not in ON_MISS:
            raise ValueError(f"on_miss must be one of {ON_MISS}, got {on_miss!r}")
        steps = list(steps)
        if not steps:
            raise ValueError("AitwReplayEmulator needs at least one step")
        self.on_miss = on_miss
        self.skip_non_touch = bool(skip_non_touch)
        self._images: list[np.ndarray | None] = []
        self._boxes: list[tuple[Box, ...]] = []
        self._texts: list[tuple[str, ...]] = []
        self._types: list[tuple[str, ...]] = []
        for i, s in enumerate(steps):
            img = _get(s, "image")
            self._images.append(None if img is None else as_uint8_rgb(img, f"step {i}: image"))
            boxes = tuple(_box(b, f"step {i}: ui_boxes_px[{j}]")
                          for j, b in enumerate(_get(s, "ui_boxes_px", ()) or ()))
            self._boxes.append(boxes)
            self._texts.append(tuple(str(t) for t in (_get(s, "ui_texts", ()) or ())))
            self._types.append(tuple(str(t) for t in (_get(s, "ui_types", ()) or ())))
        if screen_size is None:
            first = next((im for im in self._images if im is not None), None)
            screen_size = (DEFAULT_SCREEN if first is None
                           else (int(first.shape[1]), int(first.shape[0])))
        w, h = int(screen_size[0]), int(screen_size[1])
        if w <= 0 or h <= 0:
            raise ValueError(f"screen_size must be positive, got {screen_size!r}")
        self._size = (w, h)
        self.expected: list[Expected | None] = [
            self._normalise_expected(_get(s, "expected"), i) for i, s in enumerate(steps)]
        short = min(w, h)
        self.tolerance_px = float(0.04 * short if tolerance_px is None else tolerance_px)
        self.swipe_start_tolerance_px = (None if swipe_start_tolerance_px is None
                                         else float(swipe_start_tolerance_px))
        self.nav_bar_height_px = float(0.06 * h if nav_bar_height_px is None
                                       else nav_bar_height_px)
        self.nav_tolerance_px = float(0.1 * w if nav_tolerance_px is None else nav_tolerance_px)
        self._frames: dict[int, np.ndarray] = {}
        self._init_run()

    @classmethod
    def from_episode(cls, episode: Any, **kwargs) -> "AitwReplayEmulator":
        """Build a replay from a log episode (duck-typed, e.g. :class:`l2m_jax.logs.model.
        Episode`): ``episode.steps`` (``image``, ``ui_boxes_px``, ``ui_texts``, optionally
        ``ui_types``, ``step_id``) and ``episode.events`` (``kind``, ``step``, ``touch_px``,
        ``lift_px``, ``ui_box_px``). ``event.step`` is matched to ``step.step_id`` where the
        steps have one, else taken as the index. Steps without an event expect no touch. An
        episode without steps (our own JSON/CSV logs) gets one placeholder step per event.
        ``episode.screen_px`` (width, height), if present, is the default ``screen_size``.
        """
        raw_steps = list(getattr(episode, "steps", None) or [])
        events = list(getattr(episode, "events", None) or [])
        if "screen_size" not in kwargs:
            sp = getattr(episode, "screen_px", None) or getattr(episode, "screen_size", None)
            if sp is not None:
                kwargs["screen_size"] = (int(sp[0]), int(sp[1]))
        w, h = kwargs.get("screen_size") or DEFAULT_SCREEN
        if not raw_steps:
            out = [ReplayStep(image=None,
                              ui_boxes_px=(() if _get(ev, "ui_box_px") is None
                                           else (_get(ev, "ui_box_px"),)),
                              expected=cls._expected_from_event(ev, (w, h), i))
                   for i, ev in enumerate(events)]
            return cls(out, **kwargs)
        index = {}
        ids = [_get(s, "step_id") for s in raw_steps]
        if all(i is not None for i in ids) and len(set(ids)) == len(ids):
            index = {int(sid): i for i, sid in enumerate(ids)}
        expected: dict[int, Expected | None] = {}
        for n, ev in enumerate(events):
            sid = int(_get(ev, "step"))
            i = index.get(sid, -1) if index else sid
            if not 0 <= i < len(raw_steps):
                raise ValueError(f"event {n}: step {sid} matches none of the episode's "
                                 f"{len(raw_steps)} steps")
            exp = cls._expected_from_event(ev, (w, h), n)
            if exp is None:
                continue
            if expected.get(i) is not None:
                raise ValueError(f"event {n}: step {sid} already has a touch event; one touch "
                                 "per step")
            expected[i] = exp
        out = [ReplayStep(image=_get(s, "image"), ui_boxes_px=_get(s, "ui_boxes_px", ()) or (),
                          ui_texts=_get(s, "ui_texts", ()) or (),
                          ui_types=_get(s, "ui_types", ()) or (), expected=expected.get(i))
               for i, s in enumerate(raw_steps)]
        return cls(out, **kwargs)

    @staticmethod
    def _expected_from_event(ev: Any, screen: tuple[int, int], n: int) -> Expected | None:
        kind = _event_kind(_get(ev, "kind"))
        touch, lift, box = _get(ev, "touch_px"), _get(ev, "lift_px"), _get(ev, "ui_box_px")
        if kind == "dual_point":      # AitW rule: |touch - lift| <= 0.04 normalised is a tap
            if not (_valid_point(touch) and _valid_point(lift)):
                raise ValueError(f"event {n}: a dual-point event needs touch_px and lift_px")
            t, l = _point(touch, "touch_px"), _point(lift, "lift_px")
            d = math.hypot((t[0] - l[0]) / screen[0], (t[1] - l[1]) / screen[1])
            kind = "tap" if d <= 0.04 else "swipe"
        if kind == "tap":
            if box is None and not _valid_point(touch):
                raise ValueError(f"event {n}: a tap needs touch_px or ui_box_px")
            return Expected("tap", box=None if box is None else _box(box, f"event {n}: ui_box_px"),
                            point=_point(touch, f"event {n}: touch_px")
                            if _valid_point(touch) else None)
        if kind == "swipe":
            if not (_valid_point(touch) and _valid_point(lift)):
                raise ValueError(f"event {n}: a swipe needs touch_px and lift_px")
            return Expected("swipe", point=_point(touch, f"event {n}: touch_px"),
                            end=_point(lift, f"event {n}: lift_px"))
        if kind in ("home", "back"):
            return Expected(kind, point=_point(touch, f"event {n}: touch_px")
                            if _valid_point(touch) else None)
        return None

    def _normalise_expected(self, exp: Any, i: int) -> Expected | None:
        if exp is None or isinstance(exp, Expected):
            if exp is not None and exp.kind not in ("tap", "swipe", "home", "back"):
                raise ValueError(f"step {i}: unknown expected kind {exp.kind!r}")
            return exp
        if not isinstance(exp, (tuple, list)) or not exp:
            raise ValueError(f"step {i}: expected must be None, an Expected or a tuple like "
                             f"('tap', box_index), got {exp!r}")
        kind, args = str(exp[0]).lower(), exp[1:]
        where = f"step {i}: expected {exp!r}"
        if kind == "tap":
            if len(args) != 1:
                raise ValueError(f"{where}: use ('tap', box_index | (x, y) | (x0, y0, x1, y1))")
            target = args[0]
            if isinstance(target, (int, np.integer)) and not isinstance(target, bool):
                boxes = self._boxes[i]
                if not 0 <= int(target) < len(boxes):
                    raise ValueError(f"{where}: box index {int(target)} out of range (the step "
                                     f"has {len(boxes)} UI boxes)")
                return Expected("tap", box=boxes[int(target)])
            n = np.asarray(target).size
            if n == 2:
                return Expected("tap", point=_point(target, where))
            if n == 4:
                return Expected("tap", box=_box(target, where))
            raise ValueError(f"{where}: the tap target must be a box index, (x, y) or a box")
        if kind == "swipe":
            if len(args) != 2:
                raise ValueError(f"{where}: use ('swipe', (x0, y0), (x1, y1))")
            return Expected("swipe", point=_point(args[0], where), end=_point(args[1], where))
        if kind in ("home", "back"):
            if len(args) > 1:
                raise ValueError(f"{where}: use ('{kind}',) or ('{kind}', (x, y))")
            return Expected(kind, point=_point(args[0], where) if args and args[0] is not None
                            else None)
        raise ValueError(f"{where}: unknown kind {kind!r} (tap, swipe, home, back)")

    # ---- run state ---------------------------------------------------------------------------

    def _init_run(self) -> None:
        self._step = 0
        self.finished = False
        self.failed = False
        self.misses = 0
        self.hits = 0
        self.step_reports = [StepReport(i, e) for i, e in enumerate(self.expected)]
        self._skip()

    def _skip(self) -> None:
        if self.skip_non_touch:
            while self._step < len(self.expected) and self.expected[self._step] is None:
                self.step_reports[self._step].skipped = True
                self._step += 1
        if self._step >= len(self.expected):
            self.finished = True

    def advance(self) -> None:
        """Move past the current step without a touch (for non-touch steps)."""
        if self.finished:
            return
        before = self._shown()
        if self.expected[self._step] is None:
            self.step_reports[self._step].skipped = True
        self._step += 1
        self._skip()
        if self._shown() != before:
            self._mark_frame_changed()

    def _shown(self) -> int:
        return min(self._step, len(self.expected) - 1)

    @property
    def step_index(self) -> int:
        return self._step

    @property
    def current_expected(self) -> Expected | None:
        return None if self.finished else self.expected[self._step]

    @property
    def num_steps(self) -> int:
        return len(self.expected)

    def report(self) -> dict[str, Any]:
        """Totals and the per-step reports (as dicts)."""
        return {"steps": len(self.expected), "finished": self.finished, "failed": self.failed,
                "hits": self.hits, "misses": self.misses, "step": self._step,
                "per_step": [dataclasses.asdict(r) for r in self.step_reports]}

    # ---- Emulator ----------------------------------------------------------------------------

    @property
    def screen_size(self) -> tuple[int, int]:
        return self._size

    @property
    def state(self) -> Hashable:
        return self._step

    def _reset(self) -> None:
        self._init_run()

    def elements(self) -> Sequence[Element]:
        i = self._shown()
        boxes, texts, types = self._boxes[i], self._texts[i], self._types[i]
        return tuple(Element(f"ui{j}", b, texts[j] if j < len(texts) else "",
                             types[j] if j < len(types) else "ui") for j, b in enumerate(boxes))

    def frame(self) -> np.ndarray:
        i = self._shown()
        if i not in self._frames:
            img = self._images[i]
            self._frames[i] = readonly(self._placeholder(i) if img is None else self._fit(img))
        return self._frames[i]

    def on_tap(self, x: float, y: float) -> dict[str, Any]:
        return self._judge("tap", (x, y), (x, y), None)

    def on_swipe(self, start, end, direction: str) -> dict[str, Any]:
        return self._judge("swipe", start, end, direction)

    # ---- judging -----------------------------------------------------------------------------

    def _nav_point(self, exp: Expected) -> Point:
        if exp.point is not None:
            return exp.point
        w, h = self._size
        y, x = HOME_YX if exp.kind == "home" else BACK_YX
        return (x * w, y * h)

    def is_hit(self, exp: Expected, kind: str, start: Point, direction: str | None) -> bool:
        """Whether a gesture (``kind`` tap/swipe, touch-down ``start``) matches ``exp``."""
        if exp.kind == "swipe":
            if kind != "swipe" or direction != exp.direction:
                return False
            tol = self.swipe_start_tolerance_px
            return tol is None or math.dist(start, exp.point) <= tol
        if kind != "tap":
            return False
        x, y = start
        if exp.kind == "tap":
            if exp.box is not None:
                x0, y0, x1, y1 = exp.box
                return x0 <= x < x1 and y0 <= y < y1
            return math.dist(start, exp.point) <= self.tolerance_px
        # home / back
        px, _ = self._nav_point(exp)
        return y >= self._size[1] - self.nav_bar_height_px and abs(x - px) <= self.nav_tolerance_px

    def _judge(self, kind: str, start, end, direction) -> dict[str, Any]:
        if self.finished:
            return {"ignored": "finished", "finished": True, "failed": self.failed}
        i = self._step
        exp = self.expected[i]
        report = self.step_reports[i]
        touch = {"gesture": kind, "start": tuple(start), "end": tuple(end),
                 "direction": direction}
        if exp is None:     # skip_non_touch=False and waiting for advance()
            touch["hit"] = None
            report.touches.append(touch)
            return {"ignored": "non-touch step", "step": i}
        hit = self.is_hit(exp, kind, tuple(start), direction)
        touch["hit"] = hit
        report.touches.append(touch)
        if hit:
            report.hits += 1
            self.hits += 1
            before = self._shown()
            self._step += 1
            self._skip()
            if self._shown() != before:
                self._mark_frame_changed()
        else:
            report.misses += 1
            self.misses += 1
            if self.on_miss == "end":
                self.finished = True
                self.failed = True
        return {"hit": hit, "step": i, "expected": exp, "finished": self.finished,
                "failed": self.failed}

    # ---- drawing -----------------------------------------------------------------------------

    def _fit(self, img: np.ndarray) -> np.ndarray:
        w, h = self._size
        if img.shape[1] == w and img.shape[0] == h:
            return img
        from PIL import Image

        return np.asarray(Image.fromarray(img).resize((w, h), Image.BILINEAR), dtype=np.uint8)

    def _placeholder(self, i: int) -> np.ndarray:
        from PIL import Image, ImageDraw

        from .prototype import _font

        w, h = self._size
        img = Image.new("RGB", (w, h), _PLACEHOLDER_GREY)
        draw = ImageDraw.Draw(img)
        font = _font(max(10, round(min(w, h) / 36)))
        lw = max(1, round(min(w, h) / 270))
        exp = self.expected[i]
        for j, (x0, y0, x1, y1) in enumerate(self._boxes[i]):
            target = exp is not None and exp.box == (x0, y0, x1, y1)
            box = (round(x0), round(y0), max(round(x0), round(x1) - 1),
                   max(round(y0), round(y1) - 1))
            draw.rectangle(box, outline=(255, 220, 0) if target else (255, 255, 255), width=lw)
            text = self._texts[i][j] if j < len(self._texts[i]) else ""
            if text:
                draw.text((box[0] + 2 * lw, box[1] + 2 * lw), text, fill=(255, 255, 255),
                          font=font)
        if exp is not None and exp.box is None and exp.point is not None:
            x, y = exp.point
            r = max(3, round(self.tolerance_px))
            draw.ellipse((round(x - r), round(y - r), round(x + r), round(y + r)),
                         outline=(255, 220, 0), width=lw)
        draw.text((2 * lw, 2 * lw), f"step {i}", fill=(255, 255, 255), font=font)
        return np.asarray(img, dtype=np.uint8).copy()
