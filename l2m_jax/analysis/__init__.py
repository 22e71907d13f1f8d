"""Analysis functions for the evaluation suite and the synthesis reports (numpy/scipy only).

Modules: :mod:`.fitts` (Shannon ID, MT-vs-ID fit, throughput, effective width), :mod:`.stats`
(binomial and t confidence intervals, summaries), :mod:`.velocity` (speed, time normalisation,
minimum-jerk comparison, tap phases, bands), :mod:`.dtw` (normalised DTW, pairwise group
distances, mocap CSV reader, resampling), :mod:`.effort_stats` (group summaries of Consumed
Endurance; the CE model is :mod:`l2m_jax.effort`). Definitions: ``docs/analysis.md``.
"""

from l2m_jax.analysis.dtw import (
    MocapTrial,
    dtw_distance,
    pairwise_groups,
    read_mocap_csv,
    read_mocap_trials,
    resample,
)
from l2m_jax.analysis.effort_stats import effort_ordering, effort_table
from l2m_jax.analysis.fitts import (
    FittsFit,
    effective_width,
    endpoint_sd,
    fit,
    fit_effective,
    shannon_id,
)
from l2m_jax.analysis.stats import Interval, MeanCI, binomial_ci, is_ordered, mean_ci, summarise
from l2m_jax.analysis.velocity import (
    MinJerkSimilarity,
    TapPhases,
    mean_band,
    minimum_jerk_profile,
    pad,
    phases,
    similarity_to_minimum_jerk,
    speed,
    time_normalise,
)

__all__ = [
    "FittsFit", "Interval", "MeanCI", "MinJerkSimilarity", "MocapTrial", "TapPhases",
    "binomial_ci", "dtw_distance", "effective_width", "effort_ordering", "effort_table",
    "endpoint_sd", "fit", "fit_effective", "is_ordered", "mean_band", "mean_ci",
    "minimum_jerk_profile", "pad", "pairwise_groups", "phases", "read_mocap_csv",
    "read_mocap_trials", "resample", "shannon_id", "similarity_to_minimum_jerk", "speed",
    "summarise", "time_normalise",
]
