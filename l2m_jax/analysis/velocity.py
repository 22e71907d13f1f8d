"""Fingertip velocity profiles: speed, time normalisation, minimum-jerk comparison, tap phases.

Minimum-jerk point-to-point movement (Flash & Hogan 1985) of amplitude ``D`` and duration ``T``,
with normalised time ``tau = t / T``::

    x(tau) = D (10 tau^3 - 15 tau^4 + 6 tau^5)
    v(tau) = 30 D / T (tau^2 - 2 tau^3 + tau^4)        peak 1.875 D / T at tau = 0.5

Conventions: profiles are sampled at a fixed step ``dt`` and sample ``i`` is at time ``i * dt``,
so a profile of ``T`` samples lasts ``(T - 1) dt``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence
import warnings

import numpy as np

MIN_JERK_PEAK = 1.875  # peak speed of the minimum-jerk profile in units of D / T


def speed(positions, dt: float) -> np.ndarray:
    """Speed (T,) of a (T, 3) (or (T, k)) trajectory, by central differences.

    Interior samples use ``(p[i+1] - p[i-1]) / 2 dt``, the two end samples one-sided differences
    (``numpy.gradient``, ``edge_order=1``). Units: trajectory units per second.
    """
    p = np.asarray(positions, np.float64)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or p.shape[0] < 2:
        raise ValueError(
            f"speed needs a (T, k) trajectory with T >= 2, got shape {np.shape(positions)}"
        )
    if dt <= 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    v = np.gradient(p, dt, axis=0)
    return np.linalg.norm(v, axis=1)


def path_length(positions) -> float:
    """Length of a (T, k) polyline (sum of its segment lengths; trajectory units); 0 for T < 2."""
    p = np.asarray(positions, np.float64)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) >= 2 else 0.0


def time_normalise(profile, n: int = 101) -> np.ndarray:
    """Resample a (T,) or (T, k) profile onto ``n`` points of normalised time 0..1 (linear).

    Sample ``i`` of the input is taken at normalised time ``i / (T - 1)``; the output's first and
    last samples equal the input's.
    """
    y = np.asarray(profile, np.float64)
    if y.shape[0] < 2 or n < 2:
        raise ValueError("time_normalise needs at least 2 input samples and n >= 2")
    src = np.linspace(0.0, 1.0, y.shape[0])
    dst = np.linspace(0.0, 1.0, n)
    if y.ndim == 1:
        return np.interp(dst, src, y)
    flat = y.reshape(y.shape[0], -1)
    out = np.stack([np.interp(dst, src, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return out.reshape((n,) + y.shape[1:])


def minimum_jerk_profile(distance: float, duration: float, n: int) -> np.ndarray:
    """Minimum-jerk speed ``30 D/T (tau^2 - 2 tau^3 + tau^4)`` at the times ``linspace(0, T, n)``.

    ``distance`` D (any length unit), ``duration`` T (s); returns (n,) speeds in D-units per s.
    """
    if duration <= 0 or n < 2:
        raise ValueError("minimum_jerk_profile needs duration > 0 and n >= 2")
    tau = np.linspace(0.0, 1.0, n)
    return 30.0 * distance / duration * (tau**2 - 2.0 * tau**3 + tau**4)


@dataclass(frozen=True)
class MinJerkSimilarity:
    """Comparison of a speed profile with the minimum-jerk profile of the same D and T.

    Attributes:
      corr: Pearson correlation between the profiles (1 for a minimum-jerk movement).
      nrmse: RMSE between the profiles divided by the minimum-jerk peak 1.875 D / T (0 for one).
      peak_time_fraction: time of the measured peak as a fraction of T (0.5 for minimum jerk).
      peak_ratio: measured peak / minimum-jerk peak (1 for minimum jerk).
      peak_to_mean: measured peak / mean speed D / T (1.875 for minimum jerk).
      amplitude: D, the path length (integral of the speed, trapezoidal rule).
      duration: T = (len - 1) * dt.
    """

    corr: float
    nrmse: float
    peak_time_fraction: float
    peak_ratio: float
    peak_to_mean: float
    amplitude: float
    duration: float


def similarity_to_minimum_jerk(speed_profile, dt: float) -> MinJerkSimilarity:
    """Compare a measured speed profile with the minimum-jerk profile of the same amplitude.

    The reference has the measured movement's path length ``D = trapz(speed) dt`` as amplitude
    and its duration ``T = (len - 1) dt``, sampled at the same times. Pass the profile of the
    movement only (onset to contact; e.g. ``speed[p.onset : p.contact + 1]`` from :func:`phases`),
    or the idle samples count as part of the movement.
    """
    v = np.asarray(speed_profile, np.float64).reshape(-1)
    if v.size < 3:
        raise ValueError("similarity_to_minimum_jerk needs at least 3 samples")
    if not np.all(np.isfinite(v)):
        raise ValueError("similarity_to_minimum_jerk: profile contains NaN or inf")
    duration = (v.size - 1) * dt
    amplitude = float(np.trapezoid(v, dx=dt))
    if amplitude <= 0:
        raise ValueError("similarity_to_minimum_jerk: the profile has zero path length")
    ref = minimum_jerk_profile(amplitude, duration, v.size)
    ref_peak = MIN_JERK_PEAK * amplitude / duration
    corr = float(np.corrcoef(v, ref)[0, 1]) if v.std() > 0 else float("nan")
    nrmse = float(np.sqrt(np.mean((v - ref) ** 2)) / ref_peak)
    i_peak = int(np.argmax(v))
    return MinJerkSimilarity(
        corr=corr,
        nrmse=nrmse,
        peak_time_fraction=i_peak / (v.size - 1),
        peak_ratio=float(v[i_peak] / ref_peak),
        peak_to_mean=float(v[i_peak] / (amplitude / duration)),
        amplitude=amplitude,
        duration=duration,
    )


@dataclass(frozen=True)
class TapPhases:
    """The phases of one tap (sample indices into the input arrays; times in s).

    ``onset <= apex <= slow <= contact``:

    * lift-off: ``[onset, apex)``: from movement onset until the fingertip stops rising, i.e.
      until its highest point in the movement (``apex`` = argmax of height over onset..contact);
    * pointing: ``[apex, slow)``: the transport towards the target, until the speed first falls
      below ``threshold * peak`` after the speed peak (``peak`` over onset..contact);
    * touch-down: ``[slow, contact]``: the final slow approach until contact. Empty
      (``slow == contact``) when the finger hits the screen above the threshold speed.

    ``durations`` and ``peak_speeds`` / ``mean_speeds`` are keyed by "lift_off", "pointing",
    "touch_down" (NaN speeds for an empty phase). ``movement_time`` = (contact - onset) dt.
    """

    onset: int
    apex: int
    slow: int
    contact: int
    peak_index: int
    peak_speed: float
    durations: dict
    peak_speeds: dict
    mean_speeds: dict
    movement_time: float


def phases(
    speed,
    height,
    dt: float,
    touch_down_index: int | None = None,
    liftoff_index: int | None = None,
    threshold: float = 0.1,
) -> TapPhases:
    """Split one tap into lift-off, pointing and touch-down phases (see :class:`TapPhases`).

    Args:
      speed: (T,) fingertip speed (e.g. :func:`speed`).
      height: (T,) fingertip height above the screen (any offset; only its shape is used).
      dt: sample step (s).
      touch_down_index: sample of screen contact (the touch sensor's first contact); default the
        last sample.
      liftoff_index: sample at which the finger leaves the start (the paper's MT starts at
        lift-off); default: movement onset detected as the first sample whose speed reaches
        ``threshold * peak``.
      threshold: fraction of the peak speed used for the end of the pointing phase (and onset
        detection). Default 0.1 (10 %).
    """
    v = np.asarray(speed, np.float64).reshape(-1)
    h = np.asarray(height, np.float64).reshape(-1)
    if v.shape != h.shape:
        raise ValueError(f"speed {v.shape} and height {h.shape} differ in length")
    if not 0 < threshold < 1:
        raise ValueError(f"threshold must be in (0, 1), got {threshold}")
    contact = v.size - 1 if touch_down_index is None else int(touch_down_index)
    if not 0 < contact < v.size:
        raise ValueError(f"touch_down_index {touch_down_index} outside 1..{v.size - 1}")
    if liftoff_index is None:
        vmax = v[: contact + 1].max()
        onset = int(np.flatnonzero(v[: contact + 1] >= threshold * vmax)[0])
    else:
        onset = int(liftoff_index)
    if not 0 <= onset < contact:
        raise ValueError(f"liftoff_index {onset} must be in 0..touch_down_index-1 ({contact - 1})")
    win_v, win_h = v[onset : contact + 1], h[onset : contact + 1]
    apex = onset + int(np.argmax(win_h))
    peak_index = onset + int(np.argmax(win_v))
    peak = float(v[peak_index])
    below = np.flatnonzero(v[peak_index : contact + 1] < threshold * peak)
    slow = contact if below.size == 0 else peak_index + int(below[0])
    slow = min(max(slow, apex), contact)

    spans = {"lift_off": (onset, apex), "pointing": (apex, slow), "touch_down": (slow, contact)}
    durations = {k: (b - a) * dt for k, (a, b) in spans.items()}

    def stat(fn, a, b, last=False):
        seg = v[a : b + 1] if last else v[a:b]
        return float(fn(seg)) if seg.size and b > a else float("nan")

    peak_speeds = {k: stat(np.max, a, b, k == "touch_down") for k, (a, b) in spans.items()}
    mean_speeds = {k: stat(np.mean, a, b, k == "touch_down") for k, (a, b) in spans.items()}
    return TapPhases(
        onset=onset,
        apex=apex,
        slow=slow,
        contact=contact,
        peak_index=peak_index,
        peak_speed=peak,
        durations=durations,
        peak_speeds=peak_speeds,
        mean_speeds=mean_speeds,
        movement_time=(contact - onset) * dt,
    )


def pad(profiles: Sequence, fill: float = np.nan) -> np.ndarray:
    """Stack profiles of different lengths into (N, max_len), padding the ends with ``fill``.

    For bands over absolute time (all profiles starting at t = 0); :func:`mean_band` ignores NaN.
    """
    rows = [np.asarray(p, np.float64).reshape(-1) for p in profiles]
    if not rows:
        raise ValueError("pad needs at least one profile")
    out = np.full((len(rows), max(r.size for r in rows)), fill, np.float64)
    for i, r in enumerate(rows):
        out[i, : r.size] = r
    return out


def mean_band(profiles, method: str = "percentile", level: float = 0.95):
    """Mean profile with a band, over N profiles of the same length: ``(mean, lo, hi)``.

    ``profiles``: (N, n) array or a sequence of equal-length profiles (use :func:`time_normalise`
    or :func:`pad` first). NaN entries (from :func:`pad`) are ignored per time point.

    ``method="percentile"`` (default): ``lo, hi`` are the ``(1 - level)/2`` and ``(1 + level)/2``
    percentiles across profiles (2.5 / 97.5 % for level 0.95), a band holding ``level`` of the
    profiles. ``method="sd"``: ``mean -/+ 1 SD`` (ddof = 1; ``level`` is ignored).
    """
    if isinstance(profiles, np.ndarray):
        y = np.asarray(profiles, np.float64)
    else:
        rows = [np.asarray(p, np.float64).reshape(-1) for p in profiles]
        if len({r.size for r in rows}) > 1:
            raise ValueError(
                "mean_band: profiles differ in length; time_normalise or pad them first"
            )
        y = np.stack(rows) if rows else np.zeros((0, 0))
    if y.ndim != 2 or y.shape[0] == 0:
        raise ValueError(f"mean_band needs (N, n) profiles with N >= 1, got shape {y.shape}")
    if method not in ("percentile", "sd"):
        raise ValueError(f"method must be 'percentile' or 'sd', got {method!r}")
    with warnings.catch_warnings():  # all-NaN columns (beyond every padded profile) give NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(y, axis=0)
        if method == "percentile":
            q = 100.0 * (1.0 - level) / 2.0
            lo, hi = np.nanpercentile(y, [q, 100.0 - q], axis=0)
        else:
            sd = np.nanstd(y, axis=0, ddof=1)
            lo, hi = mean - sd, mean + sd
    return mean, lo, hi
