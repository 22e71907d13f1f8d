"""A designer's prototype: screens, elements and transitions described in a JSON or YAML file.

File format (``format: l2m-prototype``, ``version: 1``)::

    {"format": "l2m-prototype", "version": 1, "size": [1080, 2400], "start": "home",
     "screens": {
       "home": {"background": "#FFFFFF",
                "elements": [{"id": "ok", "box": [x0, y0, x1, y1], "label": "OK",
                              "kind": "button", "color": "#1A73E8", "on_tap": "next"}],
                "on_swipe": {"up": "other"}},
       ...}}

Boxes are pixels (x right, y down from the top-left), half-open ``[x0, x1) x [y0, y1)``, inside
the screen. A tap on an element with ``on_tap`` shows that screen; a swipe whose direction has an
entry in the screen's ``on_swipe`` shows that one. Elements without ``on_tap`` are drawn but do
not take touches (a tap falls through to a tappable element below, if any). Frames are drawn with
Pillow, deterministically, once per screen.

Optional keys: top level ``name``, ``description``; screen ``description``; element ``label``
(default ""), ``kind`` (default "button"; ``button``, ``icon``, ``list_item``, ``text``,
``switch``, ``image`` get distinct default looks, other kinds the plain look), ``color``,
``text_color``, ``description``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Hashable, Mapping, Sequence

import numpy as np

from .base import DIRECTIONS, Element, Emulator, readonly

FORMAT = "l2m-prototype"
VERSION = 1

_TOP_KEYS = {"format", "version", "size", "start", "screens", "name", "description"}
_SCREEN_KEYS = {"background", "elements", "on_swipe", "description"}
_ELEMENT_KEYS = {"id", "box", "label", "kind", "color", "text_color", "on_tap", "description"}

# kind -> (fill, outline); None = not drawn
_KIND_STYLE = {
    "button": ("#1A73E8", None),
    "icon": ("#34A853", None),
    "list_item": ("#FFFFFF", "#DADCE0"),
    "text": (None, None),
    "switch": ("#E8EAED", "#5F6368"),
    "image": ("#BDC1C6", None),
}
_DEFAULT_STYLE = ("#DADCE0", "#9AA0A6")


class PrototypeError(ValueError):
    """A malformed prototype file; the message names the file and the offending item."""


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)


def _parse_color(value: Any, where: str) -> tuple[int, int, int]:
    if not (isinstance(value, str) and len(value) == 7 and value[0] == "#"):
        raise PrototypeError(f"{where}: colour must be '#RRGGBB', got {value!r}")
    try:
        return tuple(int(value[i:i + 2], 16) for i in (1, 3, 5))  # type: ignore[return-value]
    except ValueError:
        raise PrototypeError(f"{where}: colour must be '#RRGGBB', got {value!r}") from None


def load_prototype_spec(source: str | os.PathLike | Mapping[str, Any]) -> tuple[dict, str]:
    """Read a prototype file (JSON, or YAML for .yaml/.yml) or take a dict; returns
    (validated spec, source name)."""
    if isinstance(source, Mapping):
        spec, name = dict(source), "<prototype dict>"
    else:
        path = Path(source)
        name = str(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as e:
            raise PrototypeError(f"{name}: cannot read the prototype file ({e})") from e
        if path.suffix.lower() in (".yaml", ".yml"):
            import yaml
            try:
                spec = yaml.safe_load(text)
            except yaml.YAMLError as e:
                raise PrototypeError(f"{name}: malformed YAML: {e}") from e
        else:
            try:
                spec = json.loads(text)
            except json.JSONDecodeError as e:
                raise PrototypeError(
                    f"{name}: malformed JSON at line {e.lineno}, column {e.colno}: {e.msg}") from e
    validate_prototype_spec(spec, name)
    return spec, name


def validate_prototype_spec(spec: Any, name: str = "<prototype>") -> None:
    """Raise :class:`PrototypeError` (naming ``name`` and the item) if ``spec`` is not a valid
    version-1 prototype."""
    if not isinstance(spec, Mapping):
        raise PrototypeError(f"{name}: the top level must be an object/mapping, "
                             f"got {type(spec).__name__}")
    unknown = set(spec) - _TOP_KEYS
    if unknown:
        raise PrototypeError(f"{name}: unknown top-level key(s) {sorted(unknown)}; "
                             f"allowed: {sorted(_TOP_KEYS)}")
    if spec.get("format") != FORMAT:
        raise PrototypeError(f"{name}: 'format' must be {FORMAT!r}, got {spec.get('format')!r}")
    if spec.get("version") != VERSION:
        raise PrototypeError(f"{name}: unsupported 'version' {spec.get('version')!r} "
                             f"(this reader knows version {VERSION})")
    size = spec.get("size")
    if not (isinstance(size, Sequence) and not isinstance(size, str) and len(size) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
        raise PrototypeError(f"{name}: 'size' must be [width, height] in positive integer "
                             f"pixels, got {size!r}")
    w, h = size
    screens = spec.get("screens")
    if not isinstance(screens, Mapping) or not screens:
        raise PrototypeError(f"{name}: 'screens' must be a non-empty mapping of screen id -> "
                             f"screen, got {screens!r}")
    start = spec.get("start")
    if start is None:
        raise PrototypeError(f"{name}: missing 'start' (the id of the first screen)")
    if start not in screens:
        raise PrototypeError(f"{name}: start screen {start!r} is not among the screens "
                             f"{sorted(map(str, screens))}")
    for sid, screen in screens.items():
        where = f"{name}: screen {sid!r}"
        if not isinstance(sid, str) or not sid:
            raise PrototypeError(f"{name}: screen ids must be non-empty strings, got {sid!r}")
        if not isinstance(screen, Mapping):
            raise PrototypeError(f"{where}: must be a mapping, got {type(screen).__name__}")
        unknown = set(screen) - _SCREEN_KEYS
        if unknown:
            raise PrototypeError(f"{where}: unknown key(s) {sorted(unknown)}; "
                                 f"allowed: {sorted(_SCREEN_KEYS)}")
        _parse_color(screen.get("background", "#FFFFFF"), f"{where}, background")
        swipes = screen.get("on_swipe", {})
        if not isinstance(swipes, Mapping):
            raise PrototypeError(f"{where}: 'on_swipe' must map a direction to a screen id")
        for direction, target in swipes.items():
            if direction not in DIRECTIONS:
                raise PrototypeError(f"{where}: on_swipe direction {direction!r} is not one of "
                                     f"{list(DIRECTIONS)}")
            if target not in screens:
                raise PrototypeError(f"{where}: on_swipe {direction!r} goes to unknown screen "
                                     f"{target!r} (screens: {sorted(map(str, screens))})")
        elements = screen.get("elements", [])
        if not isinstance(elements, Sequence) or isinstance(elements, str):
            raise PrototypeError(f"{where}: 'elements' must be a list")
        seen: set[str] = set()
        for i, el in enumerate(elements):
            if not isinstance(el, Mapping):
                raise PrototypeError(f"{where}, element #{i}: must be a mapping")
            eid = el.get("id")
            ewhere = f"{where}, element #{i} ({eid!r})"
            if not isinstance(eid, str) or not eid:
                raise PrototypeError(f"{ewhere}: 'id' must be a non-empty string")
            if eid in seen:
                raise PrototypeError(f"{ewhere}: duplicate element id on this screen")
            seen.add(eid)
            unknown = set(el) - _ELEMENT_KEYS
            if unknown:
                raise PrototypeError(f"{ewhere}: unknown key(s) {sorted(unknown)}; "
                                     f"allowed: {sorted(_ELEMENT_KEYS)}")
            box = el.get("box")
            if not (isinstance(box, Sequence) and not isinstance(box, str) and len(box) == 4
                    and all(_is_num(v) for v in box)):
                raise PrototypeError(f"{ewhere}: 'box' must be [x0, y0, x1, y1] in pixels, "
                                     f"got {box!r}")
            x0, y0, x1, y1 = box
            if not (x0 < x1 and y0 < y1):
                raise PrototypeError(f"{ewhere}: box {list(box)} is empty (need x0 < x1 and "
                                     f"y0 < y1)")
            if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
                raise PrototypeError(f"{ewhere}: box {list(box)} extends outside the "
                                     f"{w}x{h} px screen")
            for key in ("label", "kind", "description"):
                if key in el and not isinstance(el[key], str):
                    raise PrototypeError(f"{ewhere}: {key!r} must be a string")
            for key in ("color", "text_color"):
                if key in el:
                    _parse_color(el[key], f"{ewhere}, {key}")
            if "on_tap" in el and el["on_tap"] not in screens:
                raise PrototypeError(f"{ewhere}: on_tap goes to unknown screen "
                                     f"{el['on_tap']!r} (screens: {sorted(map(str, screens))})")


class PrototypeEmulator(Emulator):
    """Runs a prototype file: shows one screen at a time, transitions on tap and swipe.

    Args:
      spec: path to a JSON/YAML prototype file, or the already-parsed mapping.
      tap_threshold_px: see :class:`~l2m_jax.emulators.base.Emulator`.

    ``state`` is the current screen id; ``transitions`` lists (from, to, gesture, element id).
    """

    def __init__(self, spec: str | os.PathLike | Mapping[str, Any], *,
                 tap_threshold_px: float | None = None):
        super().__init__(tap_threshold_px=tap_threshold_px)
        self.spec, self.source = load_prototype_spec(spec)
        w, h = self.spec["size"]
        self._size = (int(w), int(h))
        self.start = self.spec["start"]
        self._screen = self.start
        self._elements: dict[str, tuple[Element, ...]] = {}
        self._targets: dict[str, dict[str, str]] = {}
        for sid, screen in self.spec["screens"].items():
            els, targets = [], {}
            for el in screen.get("elements", []):
                els.append(Element(el["id"], tuple(float(v) for v in el["box"]),
                                   el.get("label", ""), el.get("kind", "button")))
                if "on_tap" in el:
                    targets[el["id"]] = el["on_tap"]
            self._elements[sid] = tuple(els)
            self._targets[sid] = targets
        self._frames: dict[str, np.ndarray] = {}
        self.transitions: list[tuple[str, str, str, str | None]] = []

    @classmethod
    def from_file(cls, path: str | os.PathLike, **kwargs) -> "PrototypeEmulator":
        return cls(path, **kwargs)

    # ---- Emulator ----------------------------------------------------------------------------

    @property
    def screen_size(self) -> tuple[int, int]:
        return self._size

    @property
    def state(self) -> Hashable:
        return self._screen

    @property
    def screen(self) -> str:
        """The current screen id (same as ``state``)."""
        return self._screen

    @property
    def screen_ids(self) -> list[str]:
        return list(self.spec["screens"])

    def elements(self) -> Sequence[Element]:
        return self._elements[self._screen]

    def frame(self) -> np.ndarray:
        return self.render(self._screen)

    def _reset(self) -> None:
        self._screen = self.start
        self.transitions = []

    def on_tap(self, x: float, y: float) -> dict[str, Any]:
        targets = self._targets[self._screen]
        for el in reversed(self._elements[self._screen]):
            if el.contains(x, y) and el.id in targets:
                return self._go(targets[el.id], "tap", el.id)
        return {"transition": None}

    def on_swipe(self, start, end, direction: str) -> dict[str, Any]:
        target = self.spec["screens"][self._screen].get("on_swipe", {}).get(direction)
        if target is None:
            return {"transition": None}
        return self._go(target, f"swipe_{direction}", None)

    # ---- drawing -----------------------------------------------------------------------------

    def render(self, screen_id: str) -> np.ndarray:
        """The frame of a screen (drawn once, then cached; read-only)."""
        if screen_id not in self._frames:
            if screen_id not in self.spec["screens"]:
                raise KeyError(f"{self.source}: no screen {screen_id!r}")
            self._frames[screen_id] = readonly(self._draw(screen_id))
        return self._frames[screen_id]

    def _go(self, target: str, how: str, element_id: str | None) -> dict[str, Any]:
        before = self._screen
        self._screen = target
        self.transitions.append((before, target, how, element_id))
        if target != before:
            self._mark_frame_changed()
        return {"transition": (before, target), "element_id": element_id}

    def _draw(self, screen_id: str) -> np.ndarray:
        from PIL import Image, ImageDraw

        w, h = self._size
        screen = self.spec["screens"][screen_id]
        bg = _parse_color(screen.get("background", "#FFFFFF"), "background")
        img = Image.new("RGB", (w, h), bg)
        draw = ImageDraw.Draw(img)
        font = _font(max(10, round(min(w, h) / 27)))
        for el_spec, el in zip(screen.get("elements", []), self._elements[screen_id]):
            fill, outline = _KIND_STYLE.get(el.kind, _DEFAULT_STYLE)
            if "color" in el_spec:
                fill = el_spec["color"]
            x0, y0, x1, y1 = el.box_px
            # PIL boxes are inclusive: the half-open [x0, x1) covers pixels x0 .. x1 - 1
            box = (round(x0), round(y0), max(round(x0), round(x1) - 1),
                   max(round(y0), round(y1) - 1))
            radius = round(min(x1 - x0, y1 - y0) * (0.5 if el.kind == "switch" else 0.18))
            if el.kind == "list_item":
                radius = 0
            if fill is not None or outline is not None:
                draw.rounded_rectangle(box, radius=radius, fill=fill, outline=outline,
                                       width=max(1, round(min(w, h) / 360)))
            if el.label:
                if "text_color" in el_spec:
                    colour = el_spec["text_color"]
                else:
                    under = _parse_color(fill, "") if fill is not None else bg
                    colour = "#202124" if _luminance(under) > 140 else "#FFFFFF"
                # position from textbbox rather than anchors (bitmap fonts have no anchors)
                tx0, ty0, tx1, ty1 = draw.textbbox((0, 0), el.label, font=font)
                cy = (box[1] + box[3]) / 2 - (ty0 + ty1) / 2
                if el.kind == "list_item":
                    cx = box[0] + max(4, round(min(w, h) / 27)) - tx0
                else:
                    cx = (box[0] + box[2]) / 2 - (tx0 + tx1) / 2
                draw.text((round(cx), round(cy)), el.label, fill=colour, font=font)
        return np.asarray(img, dtype=np.uint8).copy()


_FONTS: dict[int, Any] = {}


def _font(size: int):
    from PIL import ImageFont

    if size not in _FONTS:
        try:
            _FONTS[size] = ImageFont.load_default(size=size)   # FreeType build of Pillow
        except (TypeError, ImportError, OSError):
            _FONTS[size] = ImageFont.load_default()            # bitmap fallback
    return _FONTS[size]


def _luminance(rgb: tuple[int, int, int]) -> float:
    r, g, b = rgb
    return 0.299 * r + 0.587 * g + 0.114 * b
