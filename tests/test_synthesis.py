"""End-to-end synthesis on the CPU runner: outputs, determinism, errors that write nothing."""

import json

import numpy as np
import pandas as pd
import pytest

from l2m_jax import cli, synthesis
from policies import write_policy

LOG = {
    "format": "l2m-touchlog", "version": 1,
    "screen": {"width_px": 1080, "height_px": 2400},
    "episodes": [{"id": "two", "events": [
        {"type": "tap", "x": 540, "y": 1800, "target_mm": 12},
        {"type": "swipe", "path": [[540, 1500], [540, 900]]},
    ]}],
}


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory):
    d = tmp_path_factory.mktemp("checkpoints")
    write_policy(d / "tap_normal.npz", hand="locked", seed=1)
    write_policy(d / "swipe.npz", hand="locked", operator="swipe", seed=2)
    return d


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    p = tmp_path_factory.mktemp("log") / "two.json"
    p.write_text(json.dumps(LOG))
    return p


def _run(log, out, ckpts, seed=0, runs=3):
    opts = synthesis.Options(runs=runs, seed=seed, workers=1, checkpoints=ckpts, keep_joint_runs=2)
    return synthesis.synthesize(log, out, opts, progress=False, echo=lambda s: None)


def test_outputs(log, ckpts, tmp_path):
    _run(log, tmp_path / "o", ckpts)
    out = tmp_path / "o"
    for f in ("events.parquet", "runs.parquet", "trajectories.npz", "summary.json",
              "paths_3d.png", "contacts_heatmap.png", "speed_profiles.png", "distributions.png"):
        assert (out / f).exists(), f
    ev = pd.read_parquet(out / "events.parquet")
    assert len(ev) == 2 * 3 and set(ev["operator"]) == {"tap", "swipe"}
    for col in ("movement_time_s", "contact_time_s", "contact_x_mm", "hit", "path_length_mm",
                "peak_speed_mps", "effort_total", "effort_peak", "range_excess_deg"):
        assert col in ev
    assert np.all(ev["effort_total"] >= 0) and np.all(ev["path_length_mm"] > 0)
    assert np.all(ev["range_excess_deg"] >= 0)
    assert all((d > 0) == bool(j) for d, j in zip(ev["range_excess_deg"], ev["range_excess_joint"]))
    runs = pd.read_parquet(out / "runs.parquet")
    assert len(runs) == 3 and {"duration_s", "misses", "effort_total"} <= set(runs)
    z = np.load(out / "trajectories.npz")
    assert z["fingertip_world_m"].shape[1] == 3 and float(z["rate_hz"]) == 100.0
    assert len(z["run_offsets"]) == 4 and list(z["joint_runs"]) == [0, 1]
    assert z["qpos"].shape[1] == 18                     # locked hand: 18 joints
    s = json.loads((out / "summary.json").read_text())
    assert s["runs"] == 3 and len(s["events"]) == 2 and s["solver"] == "trained"
    assert 0.0 <= s["events"][0]["error_probability"] <= 1.0
    assert s["events"][0]["width_mm"] == 12.0 and s["events"][0]["target_source"] == "log"
    # the tap is in the lower half of the screen: phone-frame y < 0
    assert s["events"][0]["target_mm"][1] < 0 and abs(s["events"][0]["target_mm"][0]) < 1e-6
    # range excess per event: its distribution and the share of runs past the flag
    from l2m_jax.measures import PAST_RANGE_DEG
    for k, e in enumerate(s["events"]):
        x = ev.loc[ev["event"] == k, "range_excess_deg"].to_numpy()
        assert e["range_excess_deg"]["n"] == 3
        assert e["range_excess_deg"]["max"] == pytest.approx(x.max())
        assert e["past_range"] == pytest.approx(np.mean(x > PAST_RANGE_DEG))
        assert sum(e["past_range_joints"].values()) == int(np.sum(x > PAST_RANGE_DEG))
    past_runs = ev.assign(p=ev["range_excess_deg"] > PAST_RANGE_DEG).groupby("run")["p"].any()
    assert s["episodes"][0]["runs_past_range"] == pytest.approx(past_runs.mean())


def test_same_seed_same_outputs(log, ckpts, tmp_path):
    _run(log, tmp_path / "a", ckpts, seed=7)
    _run(log, tmp_path / "b", ckpts, seed=7)
    _run(log, tmp_path / "c", ckpts, seed=8)
    a, b, c = (pd.read_parquet(tmp_path / k / "events.parquet") for k in "abc")
    pd.testing.assert_frame_equal(a, b)
    ta = np.load(tmp_path / "a" / "trajectories.npz")["fingertip_world_m"]
    tb = np.load(tmp_path / "b" / "trajectories.npz")["fingertip_world_m"]
    np.testing.assert_array_equal(ta, tb)
    tc = np.load(tmp_path / "c" / "trajectories.npz")["fingertip_world_m"]
    assert ta.shape != tc.shape or not np.array_equal(ta, tc)


def test_workers_do_not_change_results(log, ckpts, tmp_path):
    opts = synthesis.Options(runs=4, seed=3, workers=2, checkpoints=ckpts)
    synthesis.synthesize(log, tmp_path / "p", opts, progress=False, echo=lambda s: None)
    opts.workers = 1
    synthesis.synthesize(log, tmp_path / "s", opts, progress=False, echo=lambda s: None)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "p" / "events.parquet"),
                                  pd.read_parquet(tmp_path / "s" / "events.parquet"))


def test_missing_checkpoint_writes_nothing(log, tmp_path):
    only_tap = tmp_path / "ck"
    only_tap.mkdir()
    write_policy(only_tap / "tap_normal.npz", hand="locked")
    with pytest.raises(synthesis.SynthesisError, match="missing checkpoint .*swipe.npz"):
        _run(log, tmp_path / "o", only_tap)
    assert not (tmp_path / "o").exists()


def test_bad_log_writes_nothing_and_exits_non_zero(tmp_path, ckpts, capsys):
    bad = tmp_path / "bad.json"
    doc = json.loads(json.dumps(LOG))
    doc["episodes"][0]["events"][0]["x"] = 5000
    bad.write_text(json.dumps(doc))
    rc = cli.main(["synthesize", str(bad), "--runs", "2", "--out", str(tmp_path / "o"),
                   "--checkpoints", str(ckpts), "--quiet"])
    assert rc != 0
    err = capsys.readouterr().err
    assert "bad.json" in err and "two" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("content", [None, "{"])
def test_bad_prototype_file_is_an_error_not_a_traceback(tmp_path, ckpts, capsys, content):
    log = tmp_path / "log.json"
    log.write_text(json.dumps(LOG))
    proto = tmp_path / "proto.json"
    if content is not None:
        proto.write_text(content)
    rc = cli.main(["synthesize", str(log), "--runs", "2", "--out", str(tmp_path / "o"),
                   "--checkpoints", str(ckpts), "--quiet", "--emulator", f"prototype:{proto}"])
    assert rc == 1
    err = capsys.readouterr().err
    assert err.startswith(f"error: --emulator prototype:{proto}: {proto}"), err
    assert ("malformed JSON" if content else "cannot read") in err
    assert not (tmp_path / "o").exists()


def test_cli_help_explains_every_option(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["synthesize", "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for opt in ("--runs", "--style", "--seed", "--posture", "--out", "LOG"):
        assert opt in text


def test_summary_table_shows_episode_ids_whole_up_to_its_width():
    from l2m_jax import outputs

    def event(eid, past=0.0):
        return {"episode": eid, "event": 0, "kind": "tap", "target_mm": [1.0, 2.0],
                "width_mm": 10.0, "error_probability": 0.25, "error_probability_ci95": [0.1, 0.5],
                "movement_time_s": {"median": 0.2}, "effort_total": {"median": 1.5},
                "past_range": past, "past_range_joints": {"deviation": 3} if past else {}}

    ids = ["1320957716593864201", "1320957716593864202", "x" * 30 + "end"]
    summary = {"workers": 1, "runs": 4, "episodes": [], "log": "l.json", "wall_time_s": 1.0,
               "solver": "trained", "events": [event(i) for i in ids]}
    table = outputs.summary_table(summary)
    body = [ln for ln in table.splitlines() if " 1.500 " in ln]
    w = outputs.ID_WIDTH
    assert [ln.split()[0] for ln in body] == ids[:2] + ["..." + ids[2][-(w - 3):]]
    header = next(ln for ln in table.splitlines() if "P(error)" in ln and "95% CI" in ln)
    assert {len(ln) for ln in body} == {len(header)}                 # columns line up
    assert "warning" not in table
    # an event with runs past a joint's range: its share in the table, and a warning naming it
    summary["events"][1] = event(ids[1], past=0.75)
    table = outputs.summary_table(summary)
    assert next(ln for ln in table.splitlines() if ids[1] in ln).endswith(" 0.75")
    warning = next(ln for ln in table.splitlines() if ln.startswith("warning"))
    assert "1 of 3 events" in warning and "(deviation)" in warning and "'trained'" in warning


def test_converged_solver_replay_and_an_unknown_solver(log, ckpts, tmp_path):
    """``--solver mujoco`` replays at MuJoCo's converged solver, on either backend, and says so
    in summary.json; an unknown name is an error that writes nothing."""
    rc = cli.main(["synthesize", str(log), "--runs", "1", "--workers", "1", "--quiet",
                   "--checkpoints", str(ckpts), "--solver", "mujoco", "--out", str(tmp_path / "m")])
    assert rc == 0
    assert json.loads((tmp_path / "m" / "summary.json").read_text())["solver"] == "mujoco"
    opts = synthesis.Options(runs=1, workers=1, checkpoints=ckpts, solver="exact")
    with pytest.raises(synthesis.SynthesisError, match="unknown solver 'exact'"):
        synthesis.synthesize(log, tmp_path / "x", opts, progress=False, echo=lambda s: None)
    assert not (tmp_path / "x").exists()
