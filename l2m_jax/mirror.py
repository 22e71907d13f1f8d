"""The screen mirror: the app on the simulated phone, and the simulated finger's touches back to
the app (paper Sec. 3.5). It runs in the CPU MuJoCo replay; training never needs it.

* :meth:`ScreenMirror.draw` writes the emulator's current frame into the phone display's texture
  (``display`` in ``mjcf/phone.xml``; row 0 of the texture is the top of the screen, column 0 its
  left edge, as seen from the ``phone_top`` camera: a test renders it), to be uploaded to a
  renderer with :meth:`upload` before the next render.
* :meth:`ScreenMirror.feed` sends a simulated trajectory's touches to the emulator at the
  **simulated** contact points (down, moves, up, in pixels of the emulator's screen), so that a
  miss changes what the app does next.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
from PIL import Image

from l2m_jax import touch


@dataclasses.dataclass
class FedGesture:
    start_step: int            # control step (of the fed stream) of the touch-down
    end_step: int
    down_px: tuple[float, float]
    up_px: tuple[float, float]
    hit: bool | None           # the emulator's verdict (AitW replay), else None
    changed: bool              # the screen changed in response
    element: str | None        # id of the element under the touch-down


class ScreenMirror:
    def __init__(self, model: mujoco.MjModel, emulator, screen: touch.Screen):
        self.model = model
        self.emulator = emulator
        self.screen = screen
        self.texid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXTURE, "display")
        if self.texid < 0:
            raise ValueError("the model has no 'display' texture (use scene.cpu_model)")
        self.tex_w = int(model.tex_width[self.texid])
        self.tex_h = int(model.tex_height[self.texid])
        self.tex_nc = int(model.tex_nchannel[self.texid])
        self.tex_adr = int(model.tex_adr[self.texid])
        self._shown = None
        self._down = None          # (step, px, element)
        self._last_px = None
        self.gestures: list[FedGesture] = []

    # ------------------------------------------------------------ screen -> texture
    def draw(self, frame: np.ndarray | None = None) -> bool:
        """Write ``frame`` (default: the emulator's current frame) into the display texture.
        Returns whether the texture changed (upload it then)."""
        key = self.emulator.frame_id if frame is None else id(frame)
        if key == self._shown:
            return False
        img = self.emulator.frame() if frame is None else frame
        img = Image.fromarray(np.asarray(img, np.uint8)[..., :3]).resize(
            (self.tex_w, self.tex_h), Image.BILINEAR)
        data = np.asarray(img, np.uint8)
        if self.tex_nc == 4:
            data = np.concatenate([data, np.full(data.shape[:2] + (1,), 255, np.uint8)], -1)
        self.model.tex_data[self.tex_adr:self.tex_adr + data.size] = data.reshape(-1)
        self._shown = key
        return True

    def upload(self, renderer: "mujoco.Renderer") -> None:
        mujoco.mjr_uploadTexture(self.model, renderer._mjr_context, self.texid)

    # ------------------------------------------------------------ touches -> emulator
    def to_pixels(self, point_mm) -> tuple[float, float]:
        """Phone-frame mm -> the emulator's pixels (x right, y down), clipped onto the screen."""
        w, h = self.emulator.screen_size
        sx, sy = 2 * self.screen.half_mm
        x = (point_mm[0] / sx + 0.5) * w
        y = (0.5 - point_mm[1] / sy) * h
        return float(np.clip(x, 0, w)), float(np.clip(y, 0, h))

    def feed(self, in_contact: np.ndarray, point_mm: np.ndarray, step0: int = 0) -> list[FedGesture]:
        """Send one stretch of a trajectory's touches; returns the gestures completed in it."""
        done = []
        for k, (c, p) in enumerate(zip(in_contact, point_mm)):
            step = step0 + k
            if c:
                px = self.to_pixels(p)
                if self._down is None:
                    res = self.emulator.touch_down(*px)
                    el = res.element.id if res.element is not None else None
                    self._down = (step, px, el)
                elif px != self._last_px:
                    self.emulator.touch_move(*px)
                self._last_px = px
            elif self._down is not None:
                res = self.emulator.touch_up(*self._last_px)
                s0, px0, el = self._down
                g = FedGesture(s0, step, px0, self._last_px, res.hit, res.changed, el)
                self.gestures.append(g)
                done.append(g)
                self._down = None
        return done

    def finish(self) -> list[FedGesture]:
        """Lift a finger still on the screen at the end of the run."""
        if self._down is None:
            return []
        return self.feed(np.array([False]), np.full((1, 2), np.nan),
                         step0=self._down[0] + 1)
