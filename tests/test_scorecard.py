"""The scorecard: bars read from the studies' JSON, boundaries, missing studies, staleness, and
the committed table in step with the committed results and checkpoints."""

import copy
import gzip
import json
from pathlib import Path

import pytest

from experiments import scorecard as experiment
from l2m_jax import scorecard as S

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results"


def _study_docs(success=0.99, chained=0.985, swipe=0.96, err4=(0.10, 0.14, 0.40),
                err10=(0.02, 0.02, 0.03), r2=0.97, steps=1000):
    """A minimal, passing set of studies (every bar met) to perturb one value at a time."""
    ck = {s: {"path": f"/x/tap_{s}.npz", "record": {"env_steps": steps}}
          for s in S.TAP_STYLES}
    taps = {s: {"rest": {"success_rate": success}, "chained": {"success_rate": chained}}
            for s in S.TAP_STYLES}
    sw = {"success_rate": swipe, "by_direction": {d: {"success_rate": swipe}
                                                  for d in S.SWIPE_DIRECTIONS}}
    errs = {s: [{"width_mm": 4.0, "error_rate": e4}, {"width_mm": 10.0, "error_rate": e10}]
            for s, e4, e10 in zip(S.TAP_STYLES, err4, err10)}
    mt = {"accurate": 0.30, "normal": 0.25, "fast": 0.20}
    fitts = {"fits": {s: {"r2": r2, "conditions": [{"width_mm": w, "mt_mean_s": mt[s] - w / 1000}
                                                   for w in (4, 6, 8)]} for s in S.TAP_STYLES},
             "errors": errs, "checkpoints": ck}
    effort = {"styles": {s: {"peak_pct_per_s": {"median": pk}, "total_pct": {"median": tt}}
                         for s, pk, tt in zip(S.TAP_STYLES, (5, 6, 7), (3, 2, 1))},
              "checkpoints": ck}
    hand_ck = {"normal": {"path": "/x/tap_normal_handheld.npz", "record": {"env_steps": steps}}}
    return {
        "success": {"taps": taps, "swipes": {"rest": sw, "chained": copy.deepcopy(sw)},
                    "checkpoints": {**ck, "swipe": {"path": "/x/swipe.npz",
                                                    "record": {"env_steps": steps}}}},
        "fitts": fitts,
        "endpoints": {"error_rates": errs, "checkpoints": ck},
        "velocity": {"styles": {s: {"min_jerk_corr_median": 0.9,
                                    "peak_time_fraction_median": 0.5} for s in S.TAP_STYLES},
                     "checkpoints": ck},
        "effort": effort,
        "success_handheld": {"taps": {"normal": taps["normal"]}, "checkpoints": hand_ck},
        "endpoints_handheld": {"error_rates": {"normal": [{"width_mm": 4.0, "error_rate": 0.1},
                                                          {"width_mm": 10.0, "error_rate": 0.0}]},
                               "checkpoints": hand_ck},
        "effort_handheld": {"styles": {"normal": {"peak_pct_per_s": {"median": 3},
                                                  "total_pct": {"median": 1}}},
                            "checkpoints": hand_ck},
    }


def _met(checks, operator, criterion_start):
    hits = [c for c in checks if c.operator == operator and c.criterion.startswith(criterion_start)]
    assert len(hits) == 1, (operator, criterion_start, hits)
    return hits[0].met


def test_every_bar_met_when_every_figure_passes():
    checks = S.scorecard(_study_docs())
    assert all(c.met is True for c in checks), [c for c in checks if c.met is not True]
    n = S.counts(checks)
    # 6 tap success, 6 errors, 3 R^2 + 2 Fitts orderings, 3 speed profiles, 2 effort orderings,
    # 10 swipe, handheld 2 success + 2 errors + 1 effort
    assert n == {"met": 37, "not_met": 0, "not_judged": 0, "bars": 37}


def test_boundaries_of_the_bars():
    assert _met(S.scorecard(_study_docs(success=0.98)), "tap_fast", "success, 10 mm, from rest")
    assert not _met(S.scorecard(_study_docs(success=0.975)), "tap_fast",
                    "success, 10 mm, from rest")
    # 5 pp either side of the paper's 8.5 % for accurate at 4 mm
    assert _met(S.scorecard(_study_docs(err4=(0.135, 0.14, 0.40))), "tap_accurate",
                "first-touch error, 4 mm")
    assert not _met(S.scorecard(_study_docs(err4=(0.14, 0.15, 0.40))), "tap_accurate",
                    "first-touch error, 4 mm")
    assert not _met(S.scorecard(_study_docs(err4=(0.03, 0.14, 0.40))), "tap_accurate",
                    "first-touch error, 4 mm")
    assert not _met(S.scorecard(_study_docs(r2=0.959)), "tap_normal", "Fitts R^2")
    # just under the bar it is not printed as the bar
    r2 = next(c for c in S.scorecard(_study_docs(r2=0.95959)) if c.operator == "tap_normal"
              and c.criterion.startswith("Fitts R^2"))
    assert r2.met is False and r2.value == "0.9596" and r2.bar == ">= 0.960"
    assert not _met(S.scorecard(_study_docs(swipe=0.94)), "swipe", "contact kept, left, chained")
    # the same for every bar read off a fraction: a swipe rate just under 95 % is not "95.0 %"
    kept = next(c for c in S.scorecard(_study_docs(swipe=0.9496)) if c.operator == "swipe"
                and c.criterion == "contact kept, left, chained")
    assert kept.met is False and kept.value == "94.96 %" and kept.bar == ">= 95.0 %"


def test_orderings_are_strict_and_per_size():
    docs = _study_docs()
    docs["fitts"]["fits"]["normal"]["conditions"][1]["mt_mean_s"] = 0.19    # quicker than fast
    checks = S.scorecard(docs)
    mt = next(c for c in checks if c.criterion.startswith("Fitts MT"))
    assert mt.met is False and mt.value == "at 2 of 3 sizes"
    docs = _study_docs(err4=(0.10, 0.10, 0.40))                             # a tie
    assert not _met(S.scorecard(docs), "taps", "Fitts 4 mm error")
    docs = _study_docs()
    docs["effort"]["styles"]["fast"]["total_pct"]["median"] = 2.5
    assert not _met(S.scorecard(docs), "taps", "effort (total")
    assert _met(S.scorecard(docs), "taps", "effort (peak")


def test_one_direction_below_the_bar_fails_that_direction_only():
    docs = _study_docs()
    docs["success"]["swipes"]["rest"]["by_direction"]["down"]["success_rate"] = 0.5
    checks = S.scorecard(docs)
    assert not _met(checks, "swipe", "contact kept, down, from rest")
    assert _met(checks, "swipe", "contact kept, down, chained")
    assert _met(checks, "swipe", "contact kept start -> end, from rest")


def test_a_missing_study_or_operator_is_not_measured_never_met():
    docs = _study_docs()
    del docs["velocity"]
    del docs["success"]["taps"]["fast"]
    checks = S.scorecard(docs)
    assert all(c.met is None and c.value == "n/a" for c in checks if c.study == "velocity")
    assert _met(checks, "tap_fast", "success, 10 mm, from rest") is None
    assert _met(checks, "tap_accurate", "success, 10 mm, from rest") is True
    assert S.counts(checks)["not_judged"] == 3 + 2
    del docs["endpoints"]["error_rates"]["normal"][0]["error_rate"]       # a row without its rate
    assert _met(S.scorecard(docs), "tap_normal", "first-touch error, 4 mm") is None
    docs = _study_docs()
    del docs["velocity"]["styles"]["fast"]["peak_time_fraction_median"]
    assert _met(S.scorecard(docs), "tap_fast", "speed profile") is None
    assert "not measured" in S.to_markdown(checks)


def test_a_study_of_fewer_runs_than_the_protocol_is_not_judged():
    docs = _study_docs()
    docs["fitts"]["runs"] = 20
    docs["success"]["runs"] = 200
    checks = S.scorecard(docs)
    fitts = [c for c in checks if c.study == "fitts"]
    assert fitts and all(c.met is None and c.value.endswith("(20 runs < 200)") for c in fitts)
    assert _met(checks, "tap_fast", "success, 10 mm, from rest") is True
    assert "| too few runs |" in S.to_markdown(checks)


def test_stale_names_each_study_that_ran_another_checkpoint():
    docs = _study_docs(steps=1000)
    shipped = {f"tap_{s}.npz": 1000 for s in S.TAP_STYLES}
    shipped.update({"swipe.npz": 1000, "tap_normal_handheld.npz": 1000})
    assert S.stale(docs, shipped) == []
    shipped["tap_fast.npz"] = 2000
    lines = S.stale(docs, shipped)
    assert lines and all("tap_fast.npz at 1000 steps; the shipped one has 2000" in x
                         for x in lines)
    assert {x.split(":")[0] for x in lines} == {"success", "fitts", "endpoints", "velocity",
                                                "effort"}
    del shipped["swipe.npz"]
    assert "success: ran swipe.npz, which does not ship" in S.stale(docs, shipped)


def test_load_results_reads_plain_and_gzipped_and_names_a_broken_file(tmp_path):
    docs = _study_docs()
    (tmp_path / "fitts").mkdir()
    (tmp_path / "fitts" / "fitts.json").write_text(json.dumps(docs["fitts"]))
    (tmp_path / "effort").mkdir()
    with gzip.open(tmp_path / "effort" / "effort.json.gz", "wt") as f:
        json.dump(docs["effort"], f)
    got = S.load_results(tmp_path)
    assert set(got) == {"fitts", "effort"} and got["effort"] == docs["effort"]
    (tmp_path / "velocity").mkdir()
    (tmp_path / "velocity" / "velocity.json").write_text('{"styles": {')      # truncated
    with pytest.raises(S.ScorecardError, match=r"velocity\.json: not a readable velocity"):
        S.load_results(tmp_path)


def test_experiment_writes_the_table_and_refuses_an_empty_folder(tmp_path, capsys):
    res = tmp_path / "results"
    for name, rel in S.STUDIES.items():
        (res / rel).parent.mkdir(parents=True, exist_ok=True)
        (res / rel).write_text(json.dumps(_study_docs()[name]))
    out = tmp_path / "out"
    assert experiment.main(["--results", str(res), "--checkpoints", str(ROOT / "checkpoints"),
                            "--out", str(out)]) == 0
    md = (out / "scorecard.md").read_text()
    assert "37 of 37 bars met" in md
    doc = json.loads((out / "scorecard.json").read_text())
    assert doc["counts"]["met"] == 37
    assert doc["stale"], "the synthetic studies ran 1000-step checkpoints, not the shipped ones"
    assert "stale: success: ran tap_accurate.npz at 1000 steps" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit):
        experiment.main(["--results", str(tmp_path / "empty"), "--out", str(out)])
    assert "none of the studies is there" in capsys.readouterr().err


def test_committed_scorecard_is_that_of_the_committed_results_and_shipped_checkpoints():
    """docs/results/scorecard/ and the table in docs/results.md are regenerated from the
    committed studies, and those studies ran the checkpoints that ship."""
    results = S.load_results(RESULTS)
    assert set(results) == set(S.STUDIES)
    table = S.to_markdown(S.scorecard(results))
    assert (RESULTS / "scorecard" / "scorecard.md").read_text() == table, \
        "run: python -m experiments.scorecard --out docs/results/scorecard"
    assert table in (ROOT / "docs" / "results.md").read_text(), \
        "paste docs/results/scorecard/scorecard.md into docs/results.md"
    assert S.stale(results, experiment.shipped_steps(ROOT / "checkpoints")) == []
