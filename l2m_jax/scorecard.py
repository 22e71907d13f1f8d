"""The quality bars a shipped operator must meet, checked against the evaluation results.

The evaluation experiments (``python -m experiments.success``, ``fitts``, ``endpoints``,
``velocity``, ``effort``, each with ``--posture handheld`` where it applies) write one JSON per
study; :func:`scorecard` reads them and returns one :class:`Check` per bar and operator: the
measured value, the bar, and whether it is met (``None``: the study or the operator is not
there, or the study ran fewer than the protocol's 200 runs, so nothing is claimed). The bars
are those of the project's operator issue and the paper's figures (REFERENCE.md, "Evaluation
protocol"):

* success >= 98 % on 10 mm targets anywhere on the screen, from rest and chained;
* Fitts (4-14 mm): R^2 >= 0.96 per tap style; mean MT accurate > normal > fast at every size;
  the first-touch error at 4 mm ordered the other way;
* first-touch error rates at 4 and 10 mm within 5 percentage points of the paper's;
* bell-shaped speed profiles (ours to make operational: median correlation with the
  minimum-jerk profile >= 0.8 and the speed peak at 0.35-0.65 of the movement; the
  minimum-jerk profile itself peaks at 0.5);
* effort: peak accurate < normal < fast, total accurate > normal > fast (medians);
* swipe: contact kept from the start to the end region in >= 95 % of swipes, overall and for
  each of up, down, left and right, from rest and chained;
* handheld ``normal``: success and errors as above (the paper's handheld figures), effort
  below the flat ``normal`` (the paper: "substantially reduced").

Each study records the checkpoints it ran (``checkpoints[style].record.env_steps``);
:func:`stale` compares them with the checkpoints that ship, so a table read from old results
says so.
"""

from __future__ import annotations

import gzip
import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from l2m_jax.analysis.stats import is_ordered
from l2m_jax.task import SWIPE_DIRECTIONS

MIN_RUNS = 200                  # runs per condition of the evaluation protocol
SUCCESS_BAR = 0.98
FITTS_R2_BAR = 0.96
ERROR_TOLERANCE = 0.05          # +- 5 percentage points of the paper's error rate
SWIPE_BAR = 0.95
MIN_JERK_CORR_BAR = 0.8
PEAK_FRACTION_WINDOW = (0.35, 0.65)
TAP_STYLES = ("accurate", "normal", "fast")

# First-touch error rates, paper (REFERENCE.md): width (mm) -> rate.
PAPER_ERROR = {"accurate": {4.0: 0.085, 10.0: 0.015}, "normal": {4.0: 0.125, 10.0: 0.015},
               "fast": {4.0: 0.425, 10.0: 0.02}}
PAPER_ERROR_HANDHELD = {4.0: 0.135, 10.0: 0.005}

# study name -> file under the results folder (the experiments' default --out names).
STUDIES = {
    "success": "success/success.json",
    "fitts": "fitts/fitts.json",
    "endpoints": "endpoints/endpoints.json",
    "velocity": "velocity/velocity.json",
    "effort": "effort/effort.json",
    "success_handheld": "success_handheld/success.json",
    "endpoints_handheld": "endpoints_handheld/endpoints.json",
    "effort_handheld": "effort_handheld/effort.json",
}


class ScorecardError(ValueError):
    """A results file that cannot be read as the study it should be."""


@dataclass(frozen=True)
class Check:
    operator: str       # checkpoint name, e.g. tap_accurate, swipe, tap_normal_handheld
    criterion: str
    value: str          # what was measured, as text ("n/a" when not measured)
    bar: str
    met: bool | None    # None: not judged (not measured, or fewer than MIN_RUNS runs)
    study: str          # the study it was read from


def load_results(folder) -> dict[str, dict]:
    """The studies found under ``folder`` (``NAME.json`` or ``NAME.json.gz``), by study name.
    A missing study is left out (its checks read "not measured"); one that is not valid JSON
    raises :class:`ScorecardError` naming the file."""
    folder = Path(folder)
    out = {}
    for name, rel in STUDIES.items():
        for path in (folder / rel, folder / (rel + ".gz")):
            if path.exists():
                try:
                    opener = gzip.open if path.suffix == ".gz" else open
                    with opener(path, "rt") as f:
                        out[name] = json.load(f)
                except (OSError, ValueError) as e:
                    raise ScorecardError(f"{path}: not a readable {name} study ({e})") from e
                break
    return out


def _pct(x, extra: int = 0) -> str:
    return "n/a" if x is None else f"{100 * x:.{1 + extra}f} %"


def _r2(x, extra: int = 0) -> str:
    return "n/a" if x is None else f"{x:.{3 + extra}f}"


def _shown(value, met, fmt, *bounds) -> str:
    """``fmt(value)``, with as many more digits as it takes (up to four) for a value that misses
    its bar not to read as one of the bounds (0.9596 is not 0.960)."""
    text = fmt(value)
    extra = 0
    while met is False and extra < 4 and text in {fmt(b, extra) for b in bounds}:
        extra += 1
        text = fmt(value, extra)
    return text


def _get(doc, *keys):
    """``doc[k0][k1]...`` or None where any level is missing (an operator not evaluated)."""
    for k in keys:
        if not (isinstance(doc, dict) and k in doc):
            return None
        doc = doc[k]
    return doc


def _by_width(rows, width_mm: float):
    """The row of a per-width list (``width_mm``) for one width, or None."""
    for r in rows or []:
        w = _get(r, "width_mm")
        if w is not None and abs(float(w) - width_mm) < 1e-6:
            return r
    return None


def _at_least(op, criterion, value, bar, study, fmt=_pct) -> Check:
    met = None if value is None else bool(value >= bar)
    return Check(op, criterion, _shown(value, met, fmt, bar), f">= {fmt(bar)}", met, study)


def _success_checks(res, study, styles, suffix="") -> list[Check]:
    out = []
    for s in styles:
        for cond, label in (("rest", "from rest"), ("chained", "chained")):
            v = _get(res.get(study), "taps", s, cond, "success_rate")
            out.append(_at_least(f"tap_{s}{suffix}", f"success, 10 mm, {label}", v,
                                 SUCCESS_BAR, study))
    return out


def _error_checks(res, study, paper: dict, op_of) -> list[Check]:
    out = []
    for s, by_width in paper.items():
        for w, p in sorted(by_width.items()):
            row = _by_width(_get(res.get(study), "error_rates", s), w)
            v = _get(row, "error_rate")
            lo, hi = max(p - ERROR_TOLERANCE, 0), p + ERROR_TOLERANCE
            met = None if v is None else bool(abs(v - p) <= ERROR_TOLERANCE + 1e-9)
            out.append(Check(op_of(s), f"first-touch error, {w:g} mm (paper {_pct(p)})",
                             _shown(v, met, _pct, lo, hi), f"{_pct(lo)} - {_pct(hi)}", met,
                             study))
    return out


def _ordered(values: list, increasing: bool) -> bool:
    """Whether per-style ``values`` (in TAP_STYLES order) strictly increase / decrease."""
    return is_ordered(dict(zip(TAP_STYLES, values)), TAP_STYLES, increasing=increasing)


def _fitts_checks(res) -> list[Check]:
    fitts = res.get("fitts")
    out = []
    for s in TAP_STYLES:
        v = _get(fitts, "fits", s, "r2")
        out.append(_at_least(f"tap_{s}", "Fitts R^2, 4-14 mm", v, FITTS_R2_BAR, "fitts",
                             fmt=_r2))
    mts = {s: {float(c["width_mm"]): c["mt_mean_s"]
               for c in _get(fitts, "fits", s, "conditions") or []
               if _get(c, "width_mm") is not None and _get(c, "mt_mean_s") is not None}
           for s in TAP_STYLES}
    widths = sorted(set.intersection(*(set(m) for m in mts.values()))) if all(mts.values()) else []
    ok = [w for w in widths if _ordered([mts[s][w] for s in TAP_STYLES], increasing=False)]
    out.append(Check("taps", "Fitts MT accurate > normal > fast at every size",
                     f"at {len(ok)} of {len(widths)} sizes" if widths else "n/a",
                     "every size", (len(ok) == len(widths)) if widths else None, "fitts"))
    e4 = [_by_width(_get(fitts, "errors", s), 4.0) for s in TAP_STYLES]
    e4 = [_get(r, "error_rate") for r in e4]
    e4 = None if None in e4 else e4
    out.append(Check("taps", "Fitts 4 mm error accurate < normal < fast",
                     "n/a" if e4 is None else " / ".join(_pct(x) for x in e4),
                     "increasing", None if e4 is None else _ordered(e4, increasing=True),
                     "fitts"))
    return out


def _velocity_checks(res) -> list[Check]:
    out = []
    lo, hi = PEAK_FRACTION_WINDOW
    for s in TAP_STYLES:
        corr = _get(res.get("velocity"), "styles", s, "min_jerk_corr_median")
        peak = _get(res.get("velocity"), "styles", s, "peak_time_fraction_median")
        have = corr is not None and peak is not None
        value = f"corr {corr:.2f}, peak at {peak:.2f}" if have else "n/a"
        met = bool(corr >= MIN_JERK_CORR_BAR and lo <= peak <= hi) if have else None
        out.append(Check(f"tap_{s}", "speed profile bell-shaped (minimum-jerk-like)", value,
                         f"corr >= {MIN_JERK_CORR_BAR:g}, peak at {lo:g}-{hi:g}", met,
                         "velocity"))
    return out


def _effort_medians(doc, style):
    return (_get(doc, "styles", style, "peak_pct_per_s", "median"),
            _get(doc, "styles", style, "total_pct", "median"))


def _effort_checks(res) -> list[Check]:
    med = {s: _effort_medians(res.get("effort"), s) for s in TAP_STYLES}
    have = all(None not in m for m in med.values())
    out = []
    for i, (what, increasing, sign) in enumerate((("peak", True, "<"), ("total", False, ">"))):
        vals = [med[s][i] for s in TAP_STYLES] if have else None
        unit = "%/s" if what == "peak" else "%"
        value = "n/a" if vals is None else " / ".join(f"{v:.2f}" for v in vals) + f" {unit}"
        out.append(Check("taps", f"effort ({what} CE, median) accurate {sign} normal {sign} fast",
                         value,
                         "increasing" if increasing else "decreasing",
                         None if vals is None else _ordered(vals, increasing), "effort"))
    return out


def _swipe_checks(res) -> list[Check]:
    out = []
    for cond, label in (("rest", "from rest"), ("chained", "chained")):
        sw = _get(res.get("success"), "swipes", cond)
        out.append(_at_least("swipe", f"contact kept start -> end, {label}",
                             _get(sw, "success_rate"), SWIPE_BAR, "success"))
        for d in SWIPE_DIRECTIONS:
            out.append(_at_least("swipe", f"contact kept, {d}, {label}",
                                 _get(sw, "by_direction", d, "success_rate"), SWIPE_BAR,
                                 "success"))
    return out


def _handheld_checks(res) -> list[Check]:
    out = _success_checks(res, "success_handheld", ("normal",), suffix="_handheld")
    out += _error_checks(res, "endpoints_handheld", {"normal": PAPER_ERROR_HANDHELD},
                         lambda s: f"tap_{s}_handheld")
    hand = _effort_medians(res.get("effort_handheld"), "normal")
    flat = _effort_medians(res.get("effort"), "normal")
    have = None not in hand + flat
    out.append(Check("tap_normal_handheld", "effort below flat normal (peak, total; medians)",
                     "n/a" if not have else
                     f"peak {hand[0]:.2f} vs {flat[0]:.2f} %/s, total {hand[1]:.2f} vs "
                     f"{flat[1]:.2f} %", "both lower",
                     None if not have else bool(hand[0] < flat[0] and hand[1] < flat[1]),
                     "effort_handheld"))
    return out


def scorecard(results: dict[str, dict]) -> list[Check]:
    """Every bar for every operator, from the studies in ``results`` (:func:`load_results`).
    A study of fewer than MIN_RUNS runs per condition (the protocol's 200) is not judged: its
    checks keep the value, say how many runs, and are neither met nor missed."""
    checks = (_success_checks(results, "success", TAP_STYLES)
              + _error_checks(results, "endpoints", PAPER_ERROR, lambda s: f"tap_{s}")
              + _fitts_checks(results) + _velocity_checks(results) + _effort_checks(results)
              + _swipe_checks(results) + _handheld_checks(results))
    out = []
    for c in checks:
        runs = (results.get(c.study) or {}).get("runs")
        if c.met is not None and runs is not None and runs < MIN_RUNS:
            c = replace(c, value=f"{c.value} ({runs} runs < {MIN_RUNS})", met=None)
        out.append(c)
    return out


def study_checkpoints(results: dict[str, dict]) -> dict[str, dict[str, int | None]]:
    """Per study, the training steps of each checkpoint it ran, by checkpoint file name."""
    out = {}
    for name, doc in results.items():
        out[name] = {Path(c.get("path", "?")).name: c.get("record", {}).get("env_steps")
                     for c in (doc.get("checkpoints") or {}).values()}
    return out


def stale(results: dict[str, dict], shipped: dict[str, int | None]) -> list[str]:
    """Studies that ran a checkpoint other than the one that ships (matched by file name and
    training steps), one line each; ``shipped`` maps file name -> ``record.env_steps``."""
    out = []
    for study, ckpts in study_checkpoints(results).items():
        for fname, steps in sorted(ckpts.items()):
            if fname not in shipped:
                out.append(f"{study}: ran {fname}, which does not ship")
            elif steps != shipped[fname]:
                out.append(f"{study}: ran {fname} at {steps} steps; the shipped one has "
                           f"{shipped[fname]}")
    return out


def counts(checks: list[Check]) -> dict[str, int]:
    return {"met": sum(c.met is True for c in checks),
            "not_met": sum(c.met is False for c in checks),
            "not_judged": sum(c.met is None for c in checks), "bars": len(checks)}


def to_markdown(checks: list[Check]) -> str:
    """The checks as one Markdown table (operator, criterion, value, bar, met)."""
    def mark(c):
        if c.met is None:
            return "not measured" if c.value == "n/a" else "too few runs"
        return "yes" if c.met else "no"

    lines = ["| operator | criterion | ours | bar | met? |", "| --- | --- | --- | --- | --- |"]
    lines += [f"| {c.operator} | {c.criterion} | {c.value} | {c.bar} | {mark(c)} |"
              for c in checks]
    n = counts(checks)
    lines += ["", f"{n['met']} of {n['bars']} bars met, {n['not_met']} not met, "
                  f"{n['not_judged']} not judged (not measured, or fewer than {MIN_RUNS} runs)."]
    return "\n".join(lines) + "\n"


def to_json(checks: list[Check], stale_lines: list[str], sources: dict) -> dict:
    return {"counts": counts(checks), "checks": [asdict(c) for c in checks],
            "stale": stale_lines, "studies": sources}
