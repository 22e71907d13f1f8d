"""The touch sensor: a pure function of the fingertip geometry and the screen.

Per control step it reports whether the index fingertip touches the screen, touch-down and
touch-up events, the contact point in phone coordinates (mm) as the capacitive grid senses it
(quantised to the sensor pitch, 1.25 mm by default), the same point in screen pixels, and the
contact state {none, on target, elsewhere}. The rewards, the error counts, the evaluation and the
emulators all read this one sensor.

Geometry: the fingertip is the sphere geom ``fingertip`` (centre ``tip``, radius ``radius``).
It touches when its lowest point is within ``threshold`` of the screen plane and its centre
lies over the screen. The contact point is the centre projected onto the screen.

Conventions (see :mod:`l2m_jax.scene`): phone frame x to the screen's right, y to its top,
origin at the screen centre; pixels x to the right, y down from the top-left corner.

All functions take the array namespace ``xp`` (jax.numpy or numpy): the MJX environment and the
CPU runner share this code.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from l2m_jax import numerics

NONE, ON_TARGET, ELSEWHERE = 0, 1, 2
CONTACT_STATES = ("none", "on_target", "elsewhere")


class Screen(NamedTuple):
    """What the sensor needs to know about the screen (arrays, so it can live in jitted code)."""

    centre: np.ndarray      # (3,) world position of the screen-surface centre
    rot: np.ndarray         # (3, 3) world-from-phone rotation
    half_mm: np.ndarray     # (2,) half width, half height in mm
    pitch_mm: float         # sensor grid pitch
    size_px: np.ndarray     # (2,) width, height in pixels

    @classmethod
    def from_scene(cls, index, phone) -> "Screen":
        return cls(centre=np.asarray(index.phone_pos, np.float32),
                   rot=np.asarray(index.phone_rot, np.float32),
                   half_mm=np.array([phone.screen_w_mm / 2, phone.screen_h_mm / 2], np.float32),
                   pitch_mm=float(phone.grid_mm),
                   size_px=np.array([phone.width_px, phone.height_px], np.float32))


class Touch(NamedTuple):
    in_contact: object      # bool
    down: object            # bool: touch-down this step
    up: object              # bool: touch-up this step
    point_mm: object        # (2,) sensed contact point (grid cell centre), phone frame, mm
    raw_mm: object          # (2,) unquantised projection of the fingertip, phone frame, mm
    cell: object            # (2,) int sensor cell index (x, y from the bottom-left)
    pixel: object           # (2,) sensed point in screen pixels (x right, y down)
    state: object           # int: NONE / ON_TARGET / ELSEWHERE
    height_mm: object       # lowest point of the fingertip above the screen plane, mm


def to_phone(p_world, screen: Screen, xp=np):
    """World point(s) -> phone frame (metres)."""
    if xp is np:       # the CPU replay: a product that does not depend on the BLAS kernel
        return numerics.matmul(np.asarray(p_world) - screen.centre, screen.rot)
    return (p_world - screen.centre) @ screen.rot


def to_world(p_phone, screen: Screen, xp=np):
    """Phone-frame point(s) (metres) -> world."""
    if xp is np:
        return numerics.matmul(p_phone, screen.rot.T) + screen.centre
    return p_phone @ screen.rot.T + screen.centre


def quantise(raw_mm, screen: Screen, xp=np):
    """Contact point -> (sensor cell index, cell-centre point in mm).

    Cells of ``pitch_mm`` start at the screen's bottom-left corner; the last row and column
    are cut by the screen's edge (54 x 119 cells of 1.25 mm on 66.6 x 148 mm), and their
    centres are clipped onto the screen."""
    n = xp.ceil(2 * screen.half_mm / screen.pitch_mm - 1e-6)
    cell = xp.clip(xp.floor((raw_mm + screen.half_mm) / screen.pitch_mm), 0, n - 1)
    centre = xp.clip(-screen.half_mm + (cell + 0.5) * screen.pitch_mm, -screen.half_mm,
                     screen.half_mm)
    return cell.astype(xp.int32), centre


def mm_to_pixel(point_mm, screen: Screen, xp=np):
    """Phone-frame mm -> screen pixels (x right, y down from the top-left corner)."""
    fx = (point_mm[..., 0] + screen.half_mm[0]) / (2 * screen.half_mm[0])
    fy = (screen.half_mm[1] - point_mm[..., 1]) / (2 * screen.half_mm[1])
    return xp.stack([fx * screen.size_px[0], fy * screen.size_px[1]], axis=-1)


def pixel_to_mm(pixel, screen: Screen, xp=np):
    """Screen pixels -> phone-frame mm (inverse of :func:`mm_to_pixel`)."""
    fx = pixel[..., 0] / screen.size_px[0]
    fy = pixel[..., 1] / screen.size_px[1]
    return xp.stack([(fx - 0.5) * 2 * screen.half_mm[0], (0.5 - fy) * 2 * screen.half_mm[1]],
                    axis=-1)


def sense(tip_world, radius, screen: Screen, was_in_contact, target_mm, target_radius_mm,
          threshold_mm=0.5, xp=np) -> Touch:
    """One reading of the touch sensor.

    Args:
      tip_world: (3,) fingertip sphere centre, world frame (m).
      radius: fingertip sphere radius (m).
      was_in_contact: the previous step's ``in_contact``.
      target_mm: (2,) target centre, phone frame (mm).
      target_radius_mm: radius that counts as on target (button radius + any tolerance).
      threshold_mm: how close to the surface the fingertip must come to register.
    """
    p = to_phone(tip_world, screen, xp) * 1000.0
    raw = p[..., :2]
    height = p[..., 2] - radius * 1000.0
    over = xp.all(xp.abs(raw) <= screen.half_mm, axis=-1)
    in_contact = (height <= threshold_mm) & over
    cell, point = quantise(raw, screen, xp)
    on = xp.linalg.norm(point - target_mm, axis=-1) <= target_radius_mm
    state = xp.where(in_contact, xp.where(on, ON_TARGET, ELSEWHERE), NONE)
    return Touch(in_contact=in_contact,
                 down=in_contact & ~was_in_contact,
                 up=~in_contact & was_in_contact,
                 point_mm=point, raw_mm=raw, cell=cell,
                 pixel=mm_to_pixel(point, screen, xp),
                 state=state, height_mm=height)
