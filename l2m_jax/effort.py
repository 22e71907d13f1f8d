"""Consumed Endurance (Hincapie-Ramos et al., CHI 2014), the paper's effort model.

Endurance time of a muscle working at ``f`` percent of its maximum force::

    E(f) = 1236.5 / (f - 15) ** 0.618 - 72.5      seconds,   E = inf for f <= 15 %

Consumed Endurance over an interval of length ``dt`` at force ``f`` is ``dt / E(f) * 100`` (%).

l2m-jax evaluates it per muscle from MuJoCo's actuator forces: ``f_i = 100 |F_i| / F_max,i`` with
``F_max,i`` the muscle's peak isometric force (``actuator_gainprm[i, 2]``, explicit for all 63
myoArm muscles). Per time step, the *effort rate* is the consumption of the most-loaded muscle in
the selection (the reference implementation takes the minimum endurance over muscles); over a
movement we report its ``total`` (%, the integral) and ``peak`` (%/s, the largest rate), and the
per-muscle totals. By default all policy-driven muscles are selected; the masked hand muscles,
held at constant excitation to keep the pointing hand, are excluded because they add the same
tonic load to every movement. ``docs/effort.md`` discusses the choice and the alternatives
(UitB's 12 shoulder/elbow muscles; the reference's strength rescaling).
"""

from __future__ import annotations

import numpy as np

THRESHOLD_PCT = 15.0


def endurance_time(f_pct):
    """Endurance time E(f) in seconds for force ``f_pct`` in % of maximum (inf at or below 15 %)."""
    f = np.asarray(f_pct, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        e = 1236.5 / np.power(np.maximum(f - THRESHOLD_PCT, 0.0), 0.618) - 72.5
    return np.where(f > THRESHOLD_PCT, e, np.inf)


def consumption_rate(force, fmax):
    """Per-muscle consumption rate in %/s from actuator forces (any shape ending in n_muscles)."""
    f_pct = 100.0 * np.abs(np.asarray(force, np.float64)) / np.asarray(fmax, np.float64)
    e = endurance_time(f_pct)
    return np.where(np.isfinite(e), 100.0 / e, 0.0)


def consumed_endurance(force, fmax, dt, select=None) -> dict:
    """Effort of a movement from its actuator-force time series.

    Args:
      force: (T, n_muscles) actuator forces (N; MuJoCo's sign convention is ignored).
      fmax: (n_muscles,) peak forces.
      dt: time step of the series (s).
      select: optional index array or boolean mask of the muscles to include.

    Returns a dict with ``rate`` (T,) %/s of the most-loaded selected muscle, ``total`` (%),
    ``peak`` (%/s) and ``per_muscle`` (n_muscles,) totals in % (0 for unselected muscles).
    """
    force = np.atleast_2d(np.asarray(force, np.float64))
    rate = consumption_rate(force, fmax)
    mask = np.zeros(force.shape[-1], bool)
    mask[select if select is not None else slice(None)] = True
    rate = np.where(mask, rate, 0.0)
    step_rate = rate.max(axis=-1) if force.shape[0] else np.zeros(0)
    return {
        "rate": step_rate,
        "total": float(step_rate.sum() * dt),
        "peak": float(step_rate.max()) if step_rate.size else 0.0,
        "per_muscle": rate.sum(axis=0) * dt,
    }
