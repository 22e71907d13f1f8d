"""Fitts' law: Shannon index of difficulty, the MT-vs-ID regression and throughput.

Shannon formulation (MacKenzie 1989)::

    ID = log2(D / W + 1)        bits
    MT = a + b * ID             a in s, b in s/bit

The paper (Sec. "Speed-accuracy trade-off") fits MT against ID per condition: one point per button
size, the mean movement time of its 200 runs. :func:`fit` therefore regresses the *condition
means* by ordinary least squares by default (``on="means"``); ``on="trials"`` regresses every trial
instead (same line in expectation for balanced designs, much lower R^2, since trial-to-trial
scatter stays in the residuals).

Throughput is reported two ways, because the literature uses both:

* ``throughput_mean``: the mean over conditions of ``ID_c / MT_c`` (the "mean of means" of
  Soukoreff & MacKenzie 2004 / ISO 9241-9), in bits/s. This is :attr:`FittsFit.throughput`.
* ``inverse_slope``: ``1 / b`` in bits/s (Zhai 2004), which ignores the intercept.

Effective width (Crossman 1956; MacKenzie 1992; Soukoreff & MacKenzie 2004): the width that would
contain 96 % of the endpoints if they were normal, ``We = sqrt(2 pi e) * SD = 4.133 * SD``, and
``IDe = log2(D / We + 1)``. :func:`fit_effective` computes ``SD`` per condition from the endpoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: sqrt(2 * pi * e) = 4.1327..., rounded as in the literature.
EFFECTIVE_WIDTH_FACTOR = 4.133


def shannon_id(distance, width):
    """Shannon index of difficulty ``log2(D / W + 1)`` in bits (D and W in the same unit)."""
    d = np.asarray(distance, np.float64)
    w = np.asarray(width, np.float64)
    if np.any(w <= 0) or np.any(d < 0):
        raise ValueError("shannon_id needs width > 0 and distance >= 0")
    out = np.log2(d / w + 1.0)
    return float(out) if out.ndim == 0 else out


def effective_width(endpoints_sd):
    """Effective target width ``We = 4.133 * SD`` of the endpoint distribution (same unit as SD)."""
    sd = np.asarray(endpoints_sd, np.float64)
    out = EFFECTIVE_WIDTH_FACTOR * sd
    return float(out) if out.ndim == 0 else out


def endpoint_sd(endpoints) -> float:
    """Spread of one condition's endpoints, for :func:`effective_width`.

    ``endpoints`` (N,) are signed deviations along the task axis: the sample SD (ddof = 1).
    ``endpoints`` (N, k), e.g. 2-D tap positions on the screen: the bivariate deviation of
    Wobbrock et al. (CHI 2011), ``sqrt(sum_i ||p_i - centroid||^2 / (N - 1))``.
    """
    p = np.asarray(endpoints, np.float64)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or p.shape[0] < 2:
        raise ValueError(f"endpoint_sd needs at least 2 endpoints, got shape {np.shape(endpoints)}")
    if not np.all(np.isfinite(p)):
        raise ValueError("endpoint_sd: endpoints contain NaN or inf")
    dev = p - p.mean(axis=0)
    return float(np.sqrt((dev**2).sum() / (p.shape[0] - 1)))


@dataclass(frozen=True)
class FittsFit:
    """Result of :func:`fit`.

    Attributes:
      a: intercept (s).  b: slope (s/bit).  r2: coefficient of determination of the fit.
      throughput_mean: mean over conditions of ID / mean MT (bits/s); also :attr:`throughput`.
      inverse_slope: 1 / b (bits/s; inf if b == 0).
      n: number of points regressed (conditions for ``on="means"``, trials for ``on="trials"``).
      n_trials: number of trials.
      on: ``"means"`` or ``"trials"``.
      distance, width, id, mt_mean, mt_sd, count: per-condition arrays (sorted by ID), the
        condition's distance, width, ID (bits), mean and SD (ddof = 1; NaN for 1 trial) of MT (s)
        and trial count. For :func:`fit_effective`, ``width`` is the effective width.
    """

    a: float
    b: float
    r2: float
    throughput_mean: float
    inverse_slope: float
    n: int
    n_trials: int
    on: str
    distance: np.ndarray
    width: np.ndarray
    id: np.ndarray
    mt_mean: np.ndarray
    mt_sd: np.ndarray
    count: np.ndarray

    @property
    def throughput(self) -> float:
        """Throughput in bits/s: the mean of per-condition ID / MT (see module docstring)."""
        return self.throughput_mean

    def predict(self, index_of_difficulty):
        """Predicted movement time ``a + b * ID`` (s)."""
        return self.a + self.b * np.asarray(index_of_difficulty, np.float64)


def _ols(x, y):
    """Ordinary least squares ``y = a + b x``; returns (a, b, r2)."""
    xm, ym = x.mean(), y.mean()
    sxx = ((x - xm) ** 2).sum()
    if sxx == 0:
        raise ValueError("Fitts fit needs at least two different IDs")
    b = ((x - xm) * (y - ym)).sum() / sxx
    a = ym - b * xm
    ss_res = ((y - (a + b * x)) ** 2).sum()
    ss_tot = ((y - ym) ** 2).sum()
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else (1.0 if ss_res == 0 else 0.0)
    return float(a), float(b), float(r2)


def _conditions(distance, width):
    """Condition index of each trial: the distinct (D, W) pairs."""
    _, inv = np.unique(np.stack([distance, width], axis=1), axis=0, return_inverse=True)
    return inv.reshape(-1)


def _fit(mt, distance, width, ids_trial, on, inv):
    if on not in ("means", "trials"):
        raise ValueError(f"on must be 'means' or 'trials', got {on!r}")
    nc = int(inv.max()) + 1
    count = np.bincount(inv, minlength=nc)
    mt_mean = np.bincount(inv, weights=mt, minlength=nc) / count
    mt_sd = np.array(
        [mt[inv == c].std(ddof=1) if count[c] > 1 else np.nan for c in range(nc)], np.float64
    )
    first = np.array([np.flatnonzero(inv == c)[0] for c in range(nc)])
    id_c, d_c, w_c = ids_trial[first], distance[first], width[first]
    order = np.argsort(id_c, kind="stable")
    id_c, d_c, w_c = id_c[order], d_c[order], w_c[order]
    mt_mean, mt_sd, count = mt_mean[order], mt_sd[order], count[order]
    if on == "means":
        a, b, r2 = _ols(id_c, mt_mean)
        n = nc
    else:
        a, b, r2 = _ols(ids_trial, mt)
        n = len(mt)
    return FittsFit(
        a=a,
        b=b,
        r2=r2,
        throughput_mean=float(np.mean(id_c / mt_mean)),
        inverse_slope=float(1.0 / b) if b != 0 else float("inf"),
        n=n,
        n_trials=len(mt),
        on=on,
        distance=d_c,
        width=w_c,
        id=id_c,
        mt_mean=mt_mean,
        mt_sd=mt_sd,
        count=count,
    )


def _trial_arrays(mt, distance, width):
    mt = np.asarray(mt, np.float64).reshape(-1)
    if mt.size == 0:
        raise ValueError("Fitts fit needs at least one trial")
    if not np.all(np.isfinite(mt)):
        raise ValueError("Fitts fit: movement times contain NaN or inf (drop failed trials first)")
    if np.any(mt <= 0):
        raise ValueError("Fitts fit: movement times must be > 0")
    d = np.broadcast_to(np.asarray(distance, np.float64), mt.shape).astype(np.float64)
    w = np.broadcast_to(np.asarray(width, np.float64), mt.shape).astype(np.float64)
    return mt, d, w


def fit(mt, distance, width, *, on: str = "means") -> FittsFit:
    """Fit ``MT = a + b * ID`` with the Shannon ID.

    Args:
      mt: (N,) movement time of each trial (s), all finite and > 0.
      distance: (N,) or scalar movement distance D of each trial.
      width: (N,) or scalar target width W of each trial (same unit as D).
      on: ``"means"`` (default, the paper's fit): OLS over the per-condition means, one point per
        distinct (D, W); ``"trials"``: OLS over all trials.

    Conditions are the distinct (D, W) pairs; the per-condition table is sorted by ID.
    """
    mt, d, w = _trial_arrays(mt, distance, width)
    return _fit(mt, d, w, shannon_id(d, w), on, _conditions(d, w))


def fit_effective(mt, distance, width, endpoints, *, on: str = "means") -> FittsFit:
    """Fitts fit with the effective width ``We = 4.133 SD`` of each condition's endpoints.

    Args as :func:`fit`, plus ``endpoints``: (N,) signed deviations along the task axis or (N, k)
    endpoint positions, one per trial (see :func:`endpoint_sd`). ``width`` only defines the
    conditions (with ``distance``); the returned ``width`` holds each condition's We and ``id``
    its IDe. Uses the nominal D (an "effective distance" would need start points too).
    """
    mt, d, w = _trial_arrays(mt, distance, width)
    p = np.asarray(endpoints, np.float64)
    if p.shape[0] != mt.shape[0]:
        raise ValueError(f"endpoints has {p.shape[0]} rows for {mt.shape[0]} trials")
    inv = _conditions(d, w)
    we = np.empty_like(mt)
    for c in range(int(inv.max()) + 1):
        sel = inv == c
        we[sel] = effective_width(endpoint_sd(p[sel]))
    if np.any(we <= 0):
        raise ValueError("fit_effective: a condition has zero endpoint spread (We = 0)")
    return _fit(mt, d, we, shannon_id(d, we), on, inv)
