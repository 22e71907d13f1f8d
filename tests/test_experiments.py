"""Each evaluation experiment runs end-to-end at tiny size and writes its JSON and figure."""

import json

import numpy as np
import pytest

from policies import write_policy


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory):
    d = tmp_path_factory.mktemp("ck")
    write_policy(d / "tap_normal.npz", hand="locked", seed=5)
    write_policy(d / "tap_fast.npz", hand="locked", seed=6, style="fast")
    write_policy(d / "swipe.npz", hand="locked", seed=7, operator="swipe")
    return d


@pytest.mark.parametrize("name,extra,figure", [
    ("fitts", ["--sizes", "6", "12"], "fitts.png"),
    ("ffitts_1d", ["--amplitudes", "20", "--widths", "4.8", "7.2"], "ffitts_1d.png"),
    ("endpoints", [], "endpoints.png"),
    ("velocity", [], "velocity.png"),
    ("effort", [], "effort.png"),
    ("dtw", [], None),
    ("screen_map", ["--grid", "2", "2", "--runs", "1"], "screen_map.png"),
    ("success", [], None),
])
def test_experiment_runs(name, extra, figure, ckpts, tmp_path, capsys):
    import importlib
    mod = importlib.import_module(f"experiments.{name}")
    styles = ["fast"] if name == "ffitts_1d" else ["normal", "accurate"]
    rc = mod.main(["--runs", "2", "--styles", *styles, "--checkpoints", str(ckpts),
                   "--out", str(tmp_path), *extra])
    assert rc == 0
    doc = json.loads((tmp_path / f"{name}.json").read_text())
    assert doc["runs"] == (1 if name == "screen_map" else 2) and "commit" in doc
    if name != "ffitts_1d":
        assert "accurate" in doc["missing_styles"]          # no tap_accurate checkpoint here
    if figure:
        assert (tmp_path / figure).stat().st_size > 1000
    if name == "fitts":                                  # the per-width figures, printed
        out = capsys.readouterr().out
        assert "normal: " in out and "first touch-down off the button by width (%): 6 mm " in out


@pytest.mark.parametrize("name,extra", [("fitts", []), ("success", ["--no-swipe"]),
                                        ("success", [])])
def test_a_study_of_no_checkpoint_is_an_error_and_writes_nothing(name, extra, tmp_path, capsys):
    import importlib
    mod = importlib.import_module(f"experiments.{name}")
    empty = tmp_path / "none"
    empty.mkdir()
    with pytest.raises(SystemExit) as e:
        mod.main(["--runs", "2", "--checkpoints", str(empty), "--out", str(tmp_path / "o"),
                  *extra])
    assert str(e.value).startswith("error: no checkpoint to evaluate: missing checkpoint")
    assert ("swipe.npz" in str(e.value)) == (name == "success" and not extra)
    assert not (tmp_path / "o").exists()


def test_success_reports_taps_and_swipes_with_intervals(ckpts, tmp_path):
    from experiments import success
    rc = success.main(["--runs", "4", "--styles", "normal", "--checkpoints", str(ckpts),
                       "--out", str(tmp_path), "--solver", "mujoco"])
    assert rc == 0
    doc = json.loads((tmp_path / "success.json").read_text())
    # the environment the figures came from is on record beside the commit
    import mujoco
    env = doc["environment"]
    assert env["mujoco"] == mujoco.__version__ and env["numpy"] == np.__version__
    assert env["cores"] >= 1 and isinstance(env["cpu"], str) and isinstance(env["cpu_flags"], list)
    # --solver mujoco: both runners replayed at MuJoCo's converged solver, on record
    assert {k: v["solver"]["iterations"] for k, v in doc["checkpoints"].items()} == {
        "normal": 100, "swipe": 100}
    for d in [*doc["taps"]["normal"].values(), *doc["swipes"].values()]:
        assert d["n"] == 4 and d["successes"] == round(d["success_rate"] * 4)
        assert d["ci95"][0] <= d["success_rate"] <= d["ci95"][1]
        assert sum(d["reasons"].values()) == 4
    for d in doc["taps"]["normal"].values():         # aim: first touch-down on the button
        ok = [r for r in d["runs"] if r["success"]]
        assert d["first_touch_on_target"] == sum(r["errors"] == 0 for r in ok)
        assert d["first_touch_on_target"] <= d["successes"]
        assert (d["wrong_downs_before_success"] is None) == (not ok)
        if ok:
            assert d["wrong_downs_before_success"] == pytest.approx(
                sum(r["errors"] for r in ok) / len(ok))
    rest = doc["swipes"]["rest"]
    assert [r["direction"] for r in rest["runs"]] == ["up", "down", "left", "right"]
    assert all(v["n"] == 1 for v in rest["by_direction"].values())
    assert sum(v["n"] for v in rest["by_length_mm"].values()) == 4
    assert doc["swipes"]["chained"]["chained"] and doc["missing_swipe"] is None
    # taps per band of the screen: four adjoining bands, top first, each tap counted once
    for d in doc["taps"]["normal"].values():
        bands = [(float(k.split(" to ")[0]), float(k.split(" to ")[1]), v)
                 for k, v in d["by_row_mm"].items()]
        assert len(bands) == 4 and all(hi > lo for hi, lo, _ in bands)
        assert all(a[1] == b[0] for a, b in zip(bands, bands[1:]))
        assert sum(v["n"] for *_, v in bands) == 4
        assert sum(v["successes"] for *_, v in bands) == d["successes"]
    # every run is on record: target, and where a chained one started (after a success only)
    taps = doc["taps"]["normal"]
    assert all(len(r["target_mm"]) == 2 and r["from_mm"] is None for r in taps["rest"]["runs"])
    for runs in (taps["chained"]["runs"], doc["swipes"]["chained"]["runs"]):
        assert len(runs) == 4 and runs[0]["from_mm"] is None
        assert all((b["from_mm"] is not None) == a["success"] for a, b in zip(runs, runs[1:]))
    # chained, per vertical travel to the start: every run once, those from rest apart
    for d in (taps["chained"], doc["swipes"]["chained"]):
        moves = d["by_move_mm"]
        assert sum(v["n"] for v in moves.values()) == 4
        assert sum(v["successes"] for v in moves.values()) == d["successes"]
        assert moves["from rest"]["n"] == sum(r["from_mm"] is None for r in d["runs"])
    assert "by_move_mm" not in taps["rest"] and "by_move_mm" not in doc["swipes"]["rest"]


def test_aitw_demo_runs(ckpts, tmp_path):
    from experiments import aitw_demo
    rc = aitw_demo.main(["--runs", "2", "--checkpoints", str(ckpts), "--out", str(tmp_path),
                         "--workers", "1"])
    assert rc == 0
    doc = json.loads((tmp_path / "aitw_demo.json").read_text())
    ep = doc["episodes"]["sample_episode_clock"]
    assert ep["events"] == 8 and 0.0 <= ep["error_rate"]["mean"] <= 1.0
    assert doc["commit"] and doc["seed"] == 0 and doc["environment"]["mujoco"]


def test_nonfinite_count_runs(ckpts, tmp_path):
    from experiments import nonfinite
    out = tmp_path / "nf.json"
    rc = nonfinite.main(["--checkpoint", str(ckpts / "tap_normal.npz"), "--worlds", "4",
                         "--steps", "40", "--level", "0", "--precisions", "highest",
                         "--out", str(out)])
    assert rc == 0
    doc = json.loads(out.read_text())
    (row,) = doc["rows"]
    assert row["precision"] == "highest" and row["jacobian"] in ("dense", "sparse")
    assert 0 <= row["nonfinite_episodes"] <= row["episodes"] and row["successes"] <= row["episodes"]
    assert len(row["events"]) == min(row["nonfinite_episodes"], 200)
    with pytest.raises(SystemExit):
        nonfinite.main(["--checkpoint", str(ckpts / "tap_normal.npz"), "--level", "99"])


def test_screen_map_grid_covers_the_screen_and_chains(ckpts, tmp_path):
    from experiments import screen_map
    from l2m_jax import config
    from l2m_jax import env as env_lib
    phone = config.scene_config(env_lib.default_config()).phone
    xs, ys = screen_map.button_grid(phone, 3, 5, 10.0)
    # buttons wholly on the screen (1 mm margin), corners reached, rows from the top down
    assert xs[0] == -xs[-1] and abs(xs[-1] + 5 + 1 - phone.screen_w_mm / 2) < 1e-9
    assert ys[0] > ys[-1] and abs(ys[0] + 5 + 1 - phone.screen_h_mm / 2) < 1e-9
    with pytest.raises(ValueError, match="does not fit"):
        screen_map.button_grid(phone, 2, 2, phone.screen_w_mm)
    rc = screen_map.main(["--runs", "1", "--grid", "1", "2", "--start", "chained",
                          "--checkpoints", str(ckpts), "--out", str(tmp_path)])
    assert rc == 0
    doc = json.loads((tmp_path / "screen_map.json").read_text())
    cells = doc["styles"]["normal"]["cells"]
    assert doc["start"] == "chained" and len(cells) == 2
    assert all(c["n"] + c["start_failures"] == 1 for c in cells)


def test_reach_finds_screen_points_and_refuses_points_out_of_reach(ckpts, tmp_path):
    from experiments import reach
    from l2m_jax import policy as policy_lib
    from l2m_jax.runner import Runner
    kin = reach.Kinematics(Runner({"tap": policy_lib.load(ckpts / "tap_normal.npz")}))
    assert len(kin.joints) > 10 and kin.eqs        # the arm's joints, the shoulder's couplings
    centre = kin.solve((0.0, 0.0), starts=2)
    assert centre["reachable"] and centre["tip_error_mm"] < reach.TOL_MM
    assert centre["constraint_violation_rad"] < reach.TOL_EQ_RAD
    far = kin.solve((0.0, 600.0), starts=2)           # 60 cm beyond the top of the screen
    assert not far["reachable"] and far["tip_error_mm"] > 100.0
    # holding: optimised activations hold the arm still over the screen centre, within the
    # control map's range and at the point; without muscle the rest pose falls
    held = kin.hold((0.0, 0.0))
    assert held["holdable"] and held["hold_max_qacc"] <= reach.TOL_HOLD_QACC
    assert held["hold_tip_error_mm"] < reach.TOL_MM
    assert 0.0 < held["hold_mean_activation"] <= held["hold_max_activation"] <= 0.92
    # released there, still, with the activations fixed, it stays within a few mm for 0.5 s;
    # the rest pose with its own activations drifts as little (~7 mm: 0.2 rad/s^2 at rest),
    # without them it falls away
    assert held["hold_drift_mm"] < 5.0
    q0 = kin.q_rest[kin.qadr]
    tip0 = kin.runner.rest_state().tip_pos
    rest_drift = kin.drift(q0, kin.act_rest, tip0)
    assert rest_drift < 15.0 and kin.drift(q0, 0.0 * kin.act_rest, tip0) > 4 * rest_drift
    weak = kin.qacc(kin.q_rest[kin.qadr], 0.0 * kin.act_rest)   # no muscle at all: it falls
    assert np.abs(weak).max() > 10 * reach.TOL_HOLD_QACC
    rc = reach.main(["--grid", "1", "2", "--starts", "1", "--no-hold",
                     "--checkpoints", str(ckpts), "--out", str(tmp_path)])
    doc = json.loads((tmp_path / "reach.json").read_text())
    assert rc == 0 and doc["points"] == 2 and len(doc["cells"]) == 2 and "commit" in doc
    assert doc["holdable"] is None and "holdable" not in doc["cells"][0]
    assert doc["margin_deg"] == 0.0 and "deviation_r" in doc["margin_joints"]


def test_reach_keeps_a_margin_inside_the_joint_ranges(ckpts):
    """--margin-deg: the chosen joints' bounds shrink (the couplings' driven joints keep
    theirs), the postures found keep the margin, and a margin wider than a range is refused
    by name."""
    from experiments import reach
    from l2m_jax import policy as policy_lib
    from l2m_jax.runner import Runner
    runner = Runner({"tap": policy_lib.load(ckpts / "tap_normal.npz")})
    plain, inside = reach.Kinematics(runner), reach.Kinematics(runner, margin_deg=10.0)
    free = inside.free
    assert free.sum() == 7 and not free.all()                     # shoulder 3, elbow, forearm, wrist 2
    np.testing.assert_allclose(inside.lo[free] - plain.lo[free], np.radians(10.0))
    np.testing.assert_allclose(inside.hi[~free], plain.hi[~free])
    gap, joint = plain.margin(plain.range_lo + 1e-9)             # every joint at its lower bound
    assert abs(gap) < 1e-6 and joint in plain.names
    corner = inside.solve((27.3, -68.0), starts=2)                # the bottom-right button
    assert corner["reachable"] and corner["margin_deg"] >= 10.0 - 1e-6
    with pytest.raises(ValueError, match="deviation_r"):          # its range is 35 deg wide
        reach.Kinematics(runner, margin_deg=20.0)


def test_start_postures_are_held_in_range_and_load_in_the_scene(ckpts, tmp_path):
    """experiments.start_postures on one screen point: the posture written holds the fingertip
    20 mm over it with the chosen joints >= 10 deg inside their ranges, and loads (l2m_jax.starts
    checks it against the scene)."""
    import mujoco
    from experiments import start_postures
    from l2m_jax import policy as policy_lib
    from l2m_jax import starts
    from l2m_jax import task as task_lib
    from l2m_jax.runner import Runner
    dest = tmp_path / "flat_locked.npz"
    rc = start_postures.main(["--grid", "1", "1", "--checkpoints", str(ckpts), "--dest", str(dest)])
    doc = json.loads(dest.with_suffix(".json").read_text())
    assert rc == 0 and doc["postures"] == 1 and doc["left_out"] == []
    cell = doc["cells"][0]
    assert cell["holdable"] and cell["hold_margin_deg"] >= 10.0 - 1e-6
    runner = Runner({"tap": policy_lib.load(ckpts / "tap_normal.npz")})
    qpos, act = starts.load(dest, runner.model)
    runner.data.qpos[:] = qpos[0]
    mujoco.mj_kinematics(runner.model, runner.data)
    tip = runner.data.site_xpos[runner.index.fingertip_site]
    goal = task_lib.phone_mm_to_world(np.array([cell["x_mm"], cell["y_mm"]]), runner.screen)
    height_mm = (tip - goal) @ runner.screen.rot[:, 2] * 1000.0
    assert abs(height_mm - 20.0 - 1000.0 * runner.config.scene.fingertip_radius) < 0.5


def test_aim_separates_the_policy_aim_from_the_motor_noise(tmp_path):
    """experiments.aim on the shipped accurate policy: pairs are on the screen, the sensor grid
    and apart; with the noise switched off the 'noisy' taps repeat the noise-free one exactly
    (same errors, no scatter, nothing for the noise alone); with it on they scatter."""
    from experiments import aim
    from l2m_jax import policy as policy_lib
    from l2m_jax.evaluate import button_room
    from l2m_jax.runner import Runner
    from l2m_jax.synthesis import PACKAGE_CHECKPOINTS

    runner = Runner({"tap": policy_lib.load(PACKAGE_CHECKPOINTS / "tap_accurate.npz")})
    phone = runner.scene_config.phone
    pairs = aim.random_pairs(np.random.default_rng(3), 40, phone)
    s, t = (np.array([p[i] for p in pairs]) for i in (0, 1))
    assert np.all(np.hypot(*(t - s).T) >= aim.MIN_DISTANCE_MM)
    assert np.all(np.abs(s) <= button_room(phone, 14.0) + 1e-9)
    assert np.all(np.abs(t) <= button_room(phone, 10.0) + 1e-9)
    assert np.allclose(np.round(t / phone.grid_mm) * phone.grid_mm, t)
    assert np.allclose(np.round(s / phone.grid_mm) * phone.grid_mm, s)
    pairs = [((0.0, 35.0), (0.0, -15.0)), ((-20.0, 10.0), (20.0, 10.0))]
    runner.config.noise.enabled = False
    quiet = aim.aim_study(runner, pairs, 4.0, 2, np.random.default_rng(0))
    assert quiet["no_aim"] == 0 and quiet["noisy"]["n"] == 4
    assert quiet["noisy"]["error_rate"] == quiet["noise_free"]["error_rate"]
    assert quiet["noise_alone"]["errors"] == 0
    assert all(r["noisy_sd_mm"] == [0.0, 0.0] for r in quiet["runs"])
    assert np.allclose([r["noisy_mean_offset_mm"] for r in quiet["runs"]],
                       [r["aim_offset_mm"] for r in quiet["runs"]])
    for r in quiet["runs"]:          # a correction exactly for the misses that still succeed
        fix = r["noise_free_correction"]
        assert (fix is not None) == (r["aim_hit"] is False and r["noise_free_success"])
        assert fix is None or (fix["steps"] >= 1 and fix["touchdowns"] >= 2)
    assert quiet["corrections"] == sum(r["noise_free_correction"] is not None
                                       for r in quiet["runs"])
    runner.config.noise.enabled = True
    noisy = aim.aim_study(runner, pairs[:1], 4.0, 6, np.random.default_rng(0))
    assert noisy["runs"][0]["aim_offset_mm"] == quiet["runs"][0]["aim_offset_mm"]
    assert max(noisy["runs"][0]["noisy_sd_mm"]) > 0.1
    rc = aim.main(["--pairs", "1", "--repeats", "1", "--sizes", "10", "--styles", "accurate",
                   "--out", str(tmp_path)])
    doc = json.loads((tmp_path / "aim.json").read_text())
    assert rc == 0 and (tmp_path / "aim.png").exists() and len(doc["studies"]["accurate"]) == 1
    assert "normal" not in doc["studies"] or doc["studies"]["normal"][0]["pairs"] == 1


def test_aim_correction_measures_the_way_from_a_missed_touch_down_to_the_successful_one():
    from types import SimpleNamespace

    from experiments import aim
    r = 0.006                                         # fingertip radius (m)
    # steps: 0 air, 1 down (miss), 2 slide 3 mm, 3-4 lift 4 mm, 5 down, 6 up, 7 down (success)
    lift_mm = np.array([5.0, 0.0, 0.0, 2.0, 4.0, 0.0, 1.0, 0.0])
    tip = np.zeros((8, 3))
    tip[:, 2] = r + lift_mm / 1000
    pts = np.full((8, 2), np.nan)
    pts[[1, 2, 5, 7]] = [[0, 0], [0, 3], [0, 5], [0, 6]]
    down = np.zeros(8, bool)
    down[[1, 5, 7]] = True
    traj = SimpleNamespace(touch_down=down, tip_phone=tip, point_mm=pts)
    fix = aim.correction(traj, 1, r)
    assert fix["steps"] == 6 and fix["touchdowns"] == 3
    assert fix["max_lift_mm"] == pytest.approx(4.0)
    assert fix["slide_mm"] == pytest.approx(3.0)      # only steps in contact on both ends
    down[[5, 7]] = False
    assert aim.correction(traj, 1, r) is None         # no later touch-down


def test_aim_movement_frame_measures_along_and_across_the_movement():
    from experiments import aim
    rows = [{"start_mm": (0.0, 35.0), "target_mm": (0.0, -15.0), "aim_offset_mm": [1.0, 2.0]},
            {"start_mm": (-20.0, 0.0), "target_mm": (20.0, 0.0), "aim_offset_mm": [3.0, -1.0]}]
    # moving down the screen, 2 mm above the target is 2 mm short, +x is to the mover's left
    assert np.allclose(aim.movement_frame(rows), [[-1.0, -2.0], [1.0, 3.0]])
    from l2m_jax import touch
    n, on, off = touch.NONE, touch.ON_TARGET, touch.ELSEWHERE
    assert aim.wrong_contact_bouts([n, off, off, n, off, on, off]) == [2, 1, 1]
    assert aim.wrong_contact_bouts([n, on, n]) == []


def test_results_name_the_commit_and_say_when_the_tree_was_dirty(tmp_path, monkeypatch):
    """`git_commit`: the short hash, "-dirty" once a tracked source file differs from it
    (untracked files and outputs such as docs/results/ do not count), "unknown" outside a
    checkout."""
    import subprocess
    from experiments._common import git_commit

    def git(*a):
        return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *a],
                              cwd=tmp_path, check=True, capture_output=True, text=True).stdout
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))  # no repo above it
    assert git_commit(tmp_path) == "unknown"
    git("init", "-q")
    code, out = tmp_path / "l2m_jax" / "a.py", tmp_path / "docs" / "results" / "r.json"
    for f in (code, out):
        f.parent.mkdir(parents=True)
        f.write_text("1")
    git("add", ".")
    git("commit", "-q", "-m", "one")
    head = git("rev-parse", "--short", "HEAD").strip()
    (tmp_path / "l2m_jax" / "new.py").write_text("untracked")
    out.write_text("2")                      # a study's output, rewritten by the next study
    assert git_commit(tmp_path) == head
    code.write_text("2")
    assert git_commit(tmp_path) == head + "-dirty"


def test_bench_replay_times_the_runner_and_puts_mujoco_back(ckpts, tmp_path, capsys):
    import mujoco
    from experiments import bench_replay
    step = mujoco.mj_step
    out = tmp_path / "bench.json"
    assert bench_replay.main(["--moves", "2", "--steps", "5", "--repeats", "2",
                              "--checkpoint", str(ckpts / "tap_normal.npz"), "--out", str(out)]) == 0
    assert mujoco.mj_step is step
    doc = json.loads(out.read_text())
    assert len(doc["passes"]) == 2 and doc["substeps"] == 5
    for p in doc["passes"]:
        assert p["control_steps"] == 10 and p["ms_per_control_step"] > 0
        assert 0 < p["mj_step_share"] < 1
    assert doc["best_ms_per_control_step"] == min(p["ms_per_control_step"] for p in doc["passes"])
    assert "ms a control step" in capsys.readouterr().out
