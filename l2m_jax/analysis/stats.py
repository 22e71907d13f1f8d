"""Confidence intervals and summaries for the evaluation's outputs (error rates, MT, effort).

* :func:`binomial_ci`: interval for a proportion ``k / n`` (error rates): Wilson score interval
  (Wilson 1927; recommended by Brown, Cai & DasGupta 2001) or the exact Clopper-Pearson interval
  (Clopper & Pearson 1934). Both agree with ``scipy.stats.binomtest(k, n).proportion_ci``.
* :func:`mean_ci`: Student-t interval for a mean.
* :func:`summarise`: the distribution summary used in tables and box plots.

Inputs must be finite: drop failed trials (NaN) before calling, so that the ``n`` reported is the
``n`` actually used.
"""

from __future__ import annotations

from typing import Mapping, NamedTuple, Sequence

import numpy as np
from scipy import stats as _st


class Interval(NamedTuple):
    """A confidence interval ``(lo, hi)``."""

    lo: float
    hi: float


class MeanCI(NamedTuple):
    """Mean with its t-interval; ``sd`` is the sample SD (ddof = 1)."""

    mean: float
    lo: float
    hi: float
    sd: float
    n: int


def binomial_ci(k: int, n: int, level: float = 0.95, method: str = "wilson") -> Interval:
    """Confidence interval for a binomial proportion ``k / n``.

    ``method="wilson"``: score interval without continuity correction, with ``z`` the two-sided
    normal quantile, ``p = k / n``::

        centre = (p + z^2 / 2n) / (1 + z^2 / n)
        half   = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / 4n^2)

    ``method="exact"``: Clopper-Pearson, ``lo = Beta^-1(alpha/2; k, n-k+1)`` (0 for k = 0) and
    ``hi = Beta^-1(1-alpha/2; k+1, n-k)`` (1 for k = n).
    """
    k, n = int(k), int(n)
    if n <= 0 or k < 0 or k > n:
        raise ValueError(f"binomial_ci needs 0 <= k <= n and n > 0, got k={k}, n={n}")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    alpha = 1.0 - level
    if method == "wilson":
        z = _st.norm.ppf(1.0 - alpha / 2.0)
        p = k / n
        denom = 1.0 + z * z / n
        centre = (p + z * z / (2 * n)) / denom
        half = z / denom * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        lo = 0.0 if k == 0 else max(0.0, centre - half)
        hi = 1.0 if k == n else min(1.0, centre + half)
        return Interval(float(lo), float(hi))
    if method == "exact":
        lo = 0.0 if k == 0 else _st.beta.ppf(alpha / 2.0, k, n - k + 1)
        hi = 1.0 if k == n else _st.beta.ppf(1.0 - alpha / 2.0, k + 1, n - k)
        return Interval(float(lo), float(hi))
    raise ValueError(f"method must be 'wilson' or 'exact', got {method!r}")


def _finite_1d(x, name: str) -> np.ndarray:
    a = np.asarray(x, np.float64).reshape(-1)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: input contains NaN or inf (drop failed trials first)")
    return a


def mean_ci(x, level: float = 0.95) -> MeanCI:
    """Mean of ``x`` with its Student-t interval ``mean +- t_{n-1} sd / sqrt(n)``.

    For ``n = 1`` the SD and the interval are NaN; for ``n = 0`` everything but ``n`` is NaN.
    """
    a = _finite_1d(x, "mean_ci")
    n = a.size
    if n == 0:
        return MeanCI(np.nan, np.nan, np.nan, np.nan, 0)
    m = float(a.mean())
    if n == 1:
        return MeanCI(m, np.nan, np.nan, np.nan, 1)
    sd = float(a.std(ddof=1))
    half = float(_st.t.ppf(0.5 + level / 2.0, n - 1) * sd / np.sqrt(n))
    return MeanCI(m, m - half, m + half, sd, n)


def summarise(x) -> dict:
    """Summary of a distribution: mean, sd (ddof = 1), median, q25, q75, min, max, n.

    Quartiles use numpy's default (linear) interpolation. Empty input gives NaNs and n = 0.
    """
    a = _finite_1d(x, "summarise")
    if a.size == 0:
        keys = ("mean", "sd", "median", "q25", "q75", "min", "max")
        return {**{k: float("nan") for k in keys}, "n": 0}
    q25, med, q75 = np.percentile(a, [25, 50, 75])
    return {
        "mean": float(a.mean()),
        "sd": float(a.std(ddof=1)) if a.size > 1 else float("nan"),
        "median": float(med),
        "q25": float(q25),
        "q75": float(q75),
        "min": float(a.min()),
        "max": float(a.max()),
        "n": int(a.size),
    }


def is_ordered(values: Mapping[str, float], order: Sequence[str], increasing: bool = True) -> bool:
    """Whether ``values[order[0]] < values[order[1]] < ...`` (strictly; ``>`` if not increasing).

    E.g. the paper's effort claim "peak accurate < normal < fast":
    ``is_ordered(peaks, ["accurate", "normal", "fast"])``.
    """
    v = [float(values[k]) for k in order]
    pairs = zip(v[:-1], v[1:])
    return all(a < b for a, b in pairs) if increasing else all(a > b for a, b in pairs)
