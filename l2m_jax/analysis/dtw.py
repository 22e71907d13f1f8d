"""Dynamic time warping between fingertip trajectories, and the motion-capture CSV reader.

Distance (Sakoe & Chiba 1978; dtw-python, Giorgino 2009): with the Euclidean local cost
``d(i, j) = ||a_i - b_j||`` and the ``symmetric2`` step pattern (diagonal steps weigh 2,
horizontal and vertical steps 1), the cumulative cost ``g`` of the best alignment is normalised
by ``len(a) + len(b)``::

    dtw_distance(a, b) = g(N, M) / (N + M)        (dtw-python's ``normalizedDistance``)

i.e. a mean distance per aligned step, in the trajectories' own unit (metres for
:func:`read_mocap_csv`; the paper reports centimetres: multiply by 100). Both trajectories should
be at the same sampling rate (:func:`resample`), since the normalisation counts samples.

Motion-capture CSV layout (:func:`read_mocap_csv`), one row per sample, header required, extra
columns ignored::

    participant,trial,condition,t,x,y,z
    P1,1,fast,0.0000,0.1012,-0.2540,0.0311
    P1,1,fast,0.0033,0.1013,-0.2538,0.0315
    ...

``participant``, ``trial`` and ``condition`` are labels (read as strings); a trial is identified
by (participant, condition, trial), so trial numbers may restart per condition; its rows need not
be contiguous but must be in time order. ``t`` in seconds, strictly increasing within a trial;
``x, y, z`` the fingertip position in metres. No NaN allowed (gap-fill in the capture software).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

MOCAP_COLUMNS = ("participant", "trial", "condition", "t", "x", "y", "z")


def _as_traj(a, name: str) -> np.ndarray:
    x = np.asarray(a, np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 1:
        raise ValueError(f"{name} must be a (T, k) trajectory, got shape {np.shape(a)}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contains NaN or inf")
    return x


def dtw_distance(a, b) -> float:
    """Normalised DTW distance between two (T, 3) trajectories (see the module docstring).

    ``dtw.dtw(a, b, dist_method="euclidean", step_pattern=symmetric2).normalizedDistance``, in
    the trajectories' unit.
    """
    import dtw as _dtw  # dtw-python

    x, y = _as_traj(a, "a"), _as_traj(b, "b")
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"trajectories differ in dimension: {x.shape[1]} vs {y.shape[1]}")
    res = _dtw.dtw(
        x, y, dist_method="euclidean", step_pattern=_dtw.symmetric2, distance_only=True
    )
    return float(res.normalizedDistance)


def pairwise_groups(
    trajs_by_group: Mapping[str, Sequence],
    sim: Sequence | Mapping[str, Sequence] | None = None,
    *,
    within: bool = True,
    between: bool = True,
) -> pd.DataFrame:
    """DTW distances within groups, between groups, and from simulations to every group.

    Args:
      trajs_by_group: {group (e.g. participant): [(T, 3) trajectories]}.
      sim: optional simulated trajectories, a list (labelled "sim") or {label: [trajectories]}.
      within: every unordered pair of different trajectories of the same group (kind "within").
      between: every pair (i in g, j in h) for each unordered pair of groups g < h in the mapping's
        order (kind "between").

    With ``sim``, every simulated trajectory against every trajectory of every group (kind "sim",
    ``group_a`` the sim label, ``group_b`` the group). Returns a DataFrame with columns ``kind,
    group_a, group_b, index_a, index_b, distance`` (indices into the groups' lists).
    """
    rows = []
    groups = list(trajs_by_group)
    if within:
        for g in groups:
            for i, j in itertools.combinations(range(len(trajs_by_group[g])), 2):
                d = dtw_distance(trajs_by_group[g][i], trajs_by_group[g][j])
                rows.append(("within", g, g, i, j, d))
    if between:
        for g, h in itertools.combinations(groups, 2):
            for i, ta in enumerate(trajs_by_group[g]):
                for j, tb in enumerate(trajs_by_group[h]):
                    rows.append(("between", g, h, i, j, dtw_distance(ta, tb)))
    if sim is not None:
        sims = dict(sim) if isinstance(sim, Mapping) else {"sim": list(sim)}
        for label, strajs in sims.items():
            for i, ts in enumerate(strajs):
                for g in groups:
                    for j, tb in enumerate(trajs_by_group[g]):
                        rows.append(("sim", label, g, i, j, dtw_distance(ts, tb)))
    return pd.DataFrame(
        rows, columns=["kind", "group_a", "group_b", "index_a", "index_b", "distance"]
    )


def resample(traj, t, rate: float) -> np.ndarray:
    """Linearly resample a (T, k) trajectory sampled at times ``t`` (s) to ``rate`` Hz.

    The new samples are at ``t[0] + i / rate`` for ``i = 0, 1, ...`` while ``<= t[-1]`` (the last
    original sample is dropped unless it falls on the grid). ``t`` must be strictly increasing.
    """
    x = _as_traj(traj, "traj")
    tt = np.asarray(t, np.float64).reshape(-1)
    if tt.size != x.shape[0]:
        raise ValueError(f"t has {tt.size} samples for a trajectory of {x.shape[0]}")
    if rate <= 0:
        raise ValueError(f"rate must be > 0, got {rate}")
    if tt.size > 1 and not np.all(np.diff(tt) > 0):
        raise ValueError("t must be strictly increasing")
    n = int(np.floor((tt[-1] - tt[0]) * rate + 1e-9)) + 1
    tn = tt[0] + np.arange(n) / rate
    return np.stack([np.interp(tn, tt, x[:, j]) for j in range(x.shape[1])], axis=1)


@dataclass(frozen=True)
class MocapTrial:
    """One captured trial: labels, times (T,) in s and fingertip positions (T, 3) in m."""

    participant: str
    condition: str
    trial: str
    t: np.ndarray
    xyz: np.ndarray


def read_mocap_trials(path) -> list[MocapTrial]:
    """Read every trial of a mocap CSV (layout in the module docstring), in order of appearance.

    Raises ``ValueError`` naming the file and the CSV line (header = line 1) for missing columns,
    empty labels, NaN or non-numeric values, and non-increasing ``t`` within a trial.
    """
    path = str(path)
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        header = ",".join(MOCAP_COLUMNS)
        raise ValueError(f"{path}: empty file (expected header {header})") from None
    df.columns = [c.strip() for c in df.columns]
    missing = [c for c in MOCAP_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(
            f"{path}: missing column(s) {', '.join(missing)} (have {', '.join(df.columns)}; "
            f"expected {','.join(MOCAP_COLUMNS)})"
        )
    if len(df) == 0:
        raise ValueError(f"{path}: no data rows")
    line = np.arange(len(df)) + 2  # CSV line numbers: header is line 1
    for c in ("participant", "trial", "condition"):
        bad = np.flatnonzero(df[c].str.strip().to_numpy() == "")
        if bad.size:
            raise ValueError(f"{path}: line {line[bad[0]]}: empty {c!r}")
    num = {}
    for c in ("t", "x", "y", "z"):
        raw = df[c].str.strip()
        vals = pd.to_numeric(raw, errors="coerce").to_numpy(np.float64)
        bad = np.flatnonzero(~np.isfinite(vals))
        if bad.size:
            r = bad[0]
            raise ValueError(
                f"{path}: line {line[r]}: column {c!r} is NaN or not a number ({raw.iloc[r]!r})"
            )
        num[c] = vals
    labels = df[["participant", "condition", "trial"]].apply(lambda s: s.str.strip())
    keys = list(zip(labels["participant"], labels["condition"], labels["trial"]))
    rows_of: dict[tuple, list[int]] = {}
    for r, k in enumerate(keys):
        rows_of.setdefault(k, []).append(r)
    xyz_all = np.stack([num["x"], num["y"], num["z"]], axis=1)
    trials = []
    for (p, cond, tr), rows in rows_of.items():
        rows = np.asarray(rows)
        t = num["t"][rows]
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            r = rows[bad[0] + 1]
            raise ValueError(
                f"{path}: line {line[r]}: t = {t[bad[0] + 1]} does not increase (previous sample "
                f"of participant {p!r}, condition {cond!r}, trial {tr!r} at line "
                f"{line[rows[bad[0]]]} has t = {t[bad[0]]})"
            )
        trials.append(MocapTrial(p, cond, tr, t, xyz_all[rows]))
    return trials


def read_mocap_csv(path, condition: str | None = None, rate: float | None = None) -> dict:
    """Read a mocap CSV into ``{participant: [(T, 3) arrays]}`` (metres), trials in file order.

    Args:
      path: the CSV (layout in the module docstring).
      condition: keep only trials of this condition (e.g. "fast"); default all of them.
      rate: if given, resample every trial to this rate (Hz) with :func:`resample`.

    Errors as :func:`read_mocap_trials`.
    """
    out: dict[str, list[np.ndarray]] = {}
    for tr in read_mocap_trials(path):
        if condition is not None and tr.condition != condition:
            continue
        xyz = tr.xyz if rate is None else resample(tr.xyz, tr.t, rate)
        out.setdefault(tr.participant, []).append(xyz)
    return out
