"""Group-level summaries of Consumed Endurance results (the CE itself is :mod:`l2m_jax.effort`).

The paper's effort claim (200 taps on a 10 mm button): peak accurate < normal < fast and total
accurate > normal > fast. :func:`effort_table` summarises the per-movement ``total`` (%) and
``peak`` (%/s) of :func:`l2m_jax.effort.consumed_endurance` per group (policy, task), and
:func:`effort_ordering` checks those orderings on the group means (or medians).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import pandas as pd

from l2m_jax.analysis.stats import is_ordered, mean_ci, summarise

MEASURES = ("total", "peak")


def effort_table(
    results_by_group: Mapping[str, Sequence[Mapping]], level: float = 0.95
) -> pd.DataFrame:
    """One row per (group, measure) with :func:`summarise` columns plus the t-interval of the mean.

    ``results_by_group``: {group: [consumed_endurance(...) dicts, one per movement]} (only the
    ``total`` and ``peak`` keys are read). Columns: ``group, measure, n, mean, ci_lo, ci_hi, sd,
    median, q25, q75, min, max``.
    """
    rows = []
    for g, results in results_by_group.items():
        for m in MEASURES:
            vals = [float(r[m]) for r in results]
            s = summarise(vals)
            ci = mean_ci(vals, level)
            rows.append({"group": g, "measure": m, "n": s["n"], "mean": s["mean"],
                         "ci_lo": ci.lo, "ci_hi": ci.hi, "sd": s["sd"], "median": s["median"],
                         "q25": s["q25"], "q75": s["q75"], "min": s["min"], "max": s["max"]})
    return pd.DataFrame(rows)


def effort_ordering(table: pd.DataFrame, order: Sequence[str] = ("accurate", "normal", "fast"),
                    stat: str = "mean") -> dict:
    """The paper's orderings on an :func:`effort_table`.

    Returns ``{"peak_increasing": bool, "total_decreasing": bool}``: whether ``stat`` of the peak
    strictly increases along ``order`` and that of the total strictly decreases.
    """
    by = table.set_index(["measure", "group"])[stat]
    return {
        "peak_increasing": is_ordered(by["peak"].to_dict(), order, increasing=True),
        "total_decreasing": is_ordered(by["total"].to_dict(), order, increasing=False),
    }
