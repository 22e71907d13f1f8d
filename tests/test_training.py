"""Training: the curriculum rule, no retracing on stage switches, PPO learning an easy task,
exact resumption after a kill, and the exported policy."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from l2m_jax import curriculum, policy as policy_lib, reward
from l2m_jax.train import checkpoint as ckpt, ppo
from l2m_jax.train.run import apply_overrides

# An easy configuration: locked hand, no motor noise, one big target level.
EASY = ["env.scene.hand=\"locked\"", "env.target.width_mm=40", "env.noise.enabled=false",
        "env.curriculum.levels=[[1,25,40,40,40],[2,20,40,40,40]]", "env.curriculum.min_episodes=8",
        "ppo.num_envs=32", "ppo.batch_size=32", "ppo.num_minibatches=4", "ppo.unroll_length=8",
        "ppo.num_updates_per_batch=2", "ppo.learning_rate=0.001", "ppo.init_noise_std=0.3",
        "ppo.policy_hidden=[64,64]", "ppo.value_hidden=[64,64]", "ppo.log_every_s=0",
        "ppo.curriculum_window=64"]


def easy_configs(extra=()):
    from l2m_jax import env as env_lib
    e, p = env_lib.default_config(), ppo.default_config()
    apply_overrides(e, p, [x for x in EASY] + list(extra))
    return e, p


@pytest.fixture(scope="module")
def easy():
    from l2m_jax import env as env_lib
    e, p = easy_configs()
    env = env_lib.TouchEnv(e)
    return env, p, ppo.Trainer(env, p)


def test_switch_rule():
    lvl, moved = curriculum.advance(2, 95, 100, 5, threshold=0.92, min_episodes=50)
    assert int(lvl) == 3 and bool(moved)
    lvl, moved = curriculum.advance(2, 91, 100, 5, threshold=0.92, min_episodes=50)
    assert int(lvl) == 2 and not bool(moved)
    lvl, moved = curriculum.advance(2, 40, 40, 5, threshold=0.92, min_episodes=50)  # too few
    assert int(lvl) == 2 and not bool(moved)
    lvl, moved = curriculum.advance(4, 100, 100, 5, threshold=0.92, min_episodes=50)  # last level
    assert int(lvl) == 4 and not bool(moved)


def test_window_moves_exactly_when_the_rule_says():
    c = ppo.Curriculum(level=0, n_levels=3, threshold=0.9, min_episodes=100, window=200)
    assert not c.update(60, 60)            # 60 episodes: below min_episodes
    assert not c.update(30, 60)            # 90/120 = 0.75
    assert not c.update(60, 60)            # 150/180 = 0.83
    # the window (>= 200 episodes) now drops the two oldest iterations: 200/200 -> moves
    assert c.update(140, 140)
    assert c.level == 1 and c.history == []


def test_window_waits_after_a_reset_and_after_each_move():
    """The switch rule counts nothing for ``settle_steps`` per-environment steps after a reset
    and again after each move: the episodes ended by then are the quick ones."""
    c = ppo.Curriculum(level=0, n_levels=3, threshold=0.9, min_episodes=100, window=200,
                       settle_steps=100)
    c.restart()
    assert not c.update(100, 100, steps=60) and c.history == []      # 60 of 100 steps
    assert not c.update(100, 100, steps=60) and c.history == []      # 120: straddles the end
    assert c.update(100, 100, steps=60) and c.level == 1             # counted, and moves
    assert c.wait == 100 and c.history == []                         # waits again
    assert not c.update(100, 100, steps=60) and c.level == 1


def test_settling_keeps_quick_successes_from_moving_the_level():
    """Why the wait: episodes begun together at a reset, 80 % of them successes that end early,
    the rest timeouts at the limit. Counted from the reset, the window reads well above 0.8
    until the limit (and moves a 0.9 threshold); after two limits it reads the true rate."""
    rng = np.random.default_rng(0)
    n_envs, limit, per_update = 512, 250, 20

    def episode(n):
        success = rng.random(n) < 0.8
        return success, np.where(success, rng.integers(10, 60, n), limit)

    ok, end = episode(n_envs)
    reads = {}
    for settle in (0, 2 * limit):
        c = ppo.Curriculum(level=0, n_levels=2, threshold=0.9, min_episodes=256,
                           window=2048, settle_steps=settle)
        c.restart()
        ok_, end_ = ok.copy(), end.copy()
        moved_at = None
        for t in range(per_update, 6 * limit, per_update):
            s = n = 0
            while np.any(done := end_ <= t):
                s, n = s + int(ok_[done].sum()), n + int(done.sum())
                ok_[done], more = episode(int(done.sum()))
                end_[done] += more
            if c.update(s, n, steps=per_update) and moved_at is None:
                moved_at = t
            reads[settle, t] = c.rate()
        reads[settle] = moved_at
    assert reads[0] is not None and reads[0] < limit        # moved on the quick successes
    assert reads[2 * limit] is None                         # the settled rule did not
    assert abs(reads[2 * limit, 6 * limit - per_update] - 0.8) < 0.03


def test_difficulty_is_data(easy):
    env, _, _ = easy
    d0 = curriculum.difficulty(env.levels, 0)
    d1 = curriculum.difficulty(env.levels, 1)
    assert int(d0.stage) == 1 and int(d1.stage) == 2
    assert float(curriculum.difficulty(env.levels, 99).stage) == 2   # clipped


def test_stage_switch_does_not_retrace(easy):
    env, cfg, trainer = easy
    ts = trainer.init_state(0)
    state = trainer.reset_envs(jax.random.PRNGKey(0), 0)
    inputs = ppo.schedule_inputs(cfg)
    ts, state, m = trainer.train_fn(ts, state, inputs)
    assert trainer.trace_count == 1
    state = ppo.set_level(state, 1)
    # episodes under way keep the difficulty they were drawn at; new ones get the new level
    assert np.all(np.asarray(state.info["task_level"]) == 0)
    ts, state, m = trainer.train_fn(ts, state, inputs)
    assert trainer.trace_count == 1                      # new level, same program
    assert np.all(np.asarray(state.info["level"]) == 1)
    assert set(np.unique(np.asarray(state.info["task_level"]))) <= {0, 1}
    # the switch rule counts only episodes drawn at the current level
    assert 0 <= float(m["level_episodes"]) <= float(m["episodes"])
    assert float(m["level_successes"]) <= float(m["successes"])


def test_exported_policy_matches_jax(easy, tmp_path):
    env, cfg, trainer = easy
    ts = trainer.init_state(3)
    # give the normaliser non-trivial statistics
    from brax.training.acme import running_statistics
    obs = jax.random.normal(jax.random.PRNGKey(1), (256, env.observation_size)) * 3 + 1
    ts = ts.replace(normalizer=running_statistics.update(ts.normalizer, obs))
    path = policy_lib.export(tmp_path / "p.npz", ts.normalizer, ts.params.policy,
                             env.config.to_dict(), env._layout, {"note": "test"})
    pol = policy_lib.load(path)
    jax_policy = trainer.make_policy((ts.normalizer, ts.params.policy), deterministic=True)
    x = np.asarray(jax.random.normal(jax.random.PRNGKey(2), (64, env.observation_size)) * 2)
    a_jax, _ = jax_policy(jnp.asarray(x), jax.random.PRNGKey(0))
    np.testing.assert_allclose(pol(x), np.asarray(a_jax), atol=2e-5)
    assert pol.meta["env_config"]["scene"]["hand"] == "locked"


def test_policy_file_errors(tmp_path):
    with pytest.raises(policy_lib.PolicyError, match="not found"):
        policy_lib.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(policy_lib.PolicyError, match="not a readable policy file"):
        policy_lib.load(bad)
    old = tmp_path / "old.npz"
    np.savez(old, meta=np.array(json.dumps({"format": "l2m-policy", "version": 0})))
    with pytest.raises(policy_lib.PolicyError, match="version 0"):
        policy_lib.load(old)


def test_ppo_raises_the_return_of_an_easy_task(easy, tmp_path):
    """80 iterations (on 2 cores in 2026-12: the return -1,000 for the first ~20, then rising
    past 0 by ~40 and to -300...+800 by 80; 200 iterations reach 0.8 success)."""
    env, cfg, trainer = easy
    cfg = cfg.copy_and_resolve_references()
    cfg.total_steps = 80 * ppo.steps_per_iteration(cfg)
    rows = []
    out = ppo.train(env, cfg, tmp_path / "run", progress=rows.append, trainer=trainer)
    ret = np.array([r["mean_return"] for r in rows if np.isfinite(r["mean_return"])])
    succ = np.array([r["success_rate"] for r in rows if np.isfinite(r["success_rate"])])
    k = max(len(ret) // 5, 1)
    assert out["iterations"] >= 80
    assert ret[-k:].mean() > ret[:k].mean() + 300, (ret[:k].mean(), ret[-k:].mean())
    assert succ[-k:].mean() > succ[:k].mean()
    assert (tmp_path / "run" / "metrics.csv").exists()
    for r in rows:                     # joints past their ranges, logged with every line
        assert r["range_excess_deg"] >= 0.0 and 0.0 <= r["past_range"] <= 1.0
    # every reward term, raw and weighted, with every line: weighted = scale x weight x raw for
    # a term that counts from stage 1 (these levels' stages are 1 and 2)
    for r in rows:
        for k in reward.TERMS:
            assert -1.0 - 1e-6 <= r[f"term/{k}"] <= 1e-6, k
        assert r["term/distance"] < 0.0 and r["term/joint_limit"] < 0.0
        assert r["reward/distance"] == pytest.approx(
            env.scale * env.weights["distance"] * r["term/distance"], rel=1e-4)
        assert r["reward/joint_limit"] == 0.0                 # weight 0 by default
        assert r["reward/activation"] == 0.0                  # stage 3 only
    header = (tmp_path / "run" / "metrics.csv").read_text().splitlines()[0].split(",")
    assert {f"term/{k}" for k in reward.TERMS} <= set(header)


def test_metrics_log_widens_for_new_columns(tmp_path):
    """A resumed run whose code logs a column the earlier legs did not: the file gains it
    (empty in the earlier rows); nothing is dropped."""
    log = ckpt.MetricsLog(tmp_path)
    log.write({"env_steps": 1, "success_rate": 0.5})
    log.close()
    log = ckpt.MetricsLog(tmp_path)                # resumed: the header is read back
    log.write({"env_steps": 2, "success_rate": 0.6, "past_range": 0.25, "note": "text"})
    log.write({"env_steps": 3, "success_rate": 0.7})
    log.close()
    lines = (tmp_path / "metrics.csv").read_text().splitlines()
    assert lines == ["env_steps,success_rate,past_range", "1,0.5,", "2,0.6,0.25", "3,0.7,"]


def test_metrics_log_of_a_resumed_run_drops_the_rows_after_its_checkpoint(tmp_path, capsys):
    """A leg stopped between checkpoints (or another machine's branch of the run) logged rows
    past the checkpoint the run resumes from; the resume trains those steps again, so the rows
    go, with a note, and each step count appears once, in order."""
    log = ckpt.MetricsLog(tmp_path)
    for steps, rate in [(10, 0.1), (20, 0.2), (30, 0.3), (40, 0.4)]:
        log.write({"env_steps": steps, "success_rate": rate})
    log.close()
    log = ckpt.MetricsLog(tmp_path, resume_from=20)
    assert log.dropped == 2 and "removed 2 row(s)" in capsys.readouterr().out
    log.write({"env_steps": 30, "success_rate": 0.35})
    log.close()
    lines = (tmp_path / "metrics.csv").read_text().splitlines()
    assert lines == ["env_steps,success_rate", "10,0.1", "20,0.2", "30,0.35"]
    log = ckpt.MetricsLog(tmp_path, resume_from=30)          # nothing past it: nothing goes
    assert log.dropped == 0 and capsys.readouterr().out == ""
    assert ckpt.MetricsLog(tmp_path).dropped == 0            # a fresh leg's reader keeps all


def test_one_compiled_iteration_fresh_resumed_and_fine_tuned(easy, tmp_path):
    """A fresh state, a restored one (committed arrays, a Python float in the normaliser) and an
    ``--init`` one all run the iteration's single compiled program: on the GPU each extra
    compile of the iteration cost ~50 s of a resumed leg before this was fixed. So do legs
    with another --total-steps, learning rate or normaliser switch (ppo.DATA_KEYS)."""
    env, cfg, trainer = easy
    p = cfg.copy_and_resolve_references()
    p.checkpoint_every_s = 0
    p.total_steps = 3 * ppo.steps_per_iteration(p)
    run = tmp_path / "run"
    fresh = ppo.train(env, p, run, trainer=trainer)
    assert fresh["iterations"] == 3 and trainer.train_fn._cache_size() == 1
    p.total_steps = 6 * ppo.steps_per_iteration(p)
    p.learning_rate, p.lr_decay_begin = 5e-4, 3 * ppo.updates_per_iteration(p)
    resumed = ppo.train(env, p, run, resume=True, trainer=trainer)
    assert resumed["iterations"] == 6 and trainer.train_fn._cache_size() == 1
    ts = resumed["train_state"]
    p.update_normalizer = False
    tuned = ppo.train(env, p, tmp_path / "tuned", level=1, trainer=trainer,
                      init_params=(ts.normalizer, ts.params.policy, ts.params.value))
    assert tuned["iterations"] == 6 and trainer.train_fn._cache_size() == 1
    # a trainer of another program, or of another environment, is refused before it trains
    other = p.copy_and_resolve_references()
    other.num_minibatches = 8
    with pytest.raises(ValueError, match="another program .num_minibatches: 4 -> 8"):
        ppo.train(env, other, tmp_path / "other", trainer=trainer)
    from l2m_jax import env as env_lib
    with pytest.raises(ValueError, match="another environment"):
        ppo.train(env_lib.TouchEnv(env.config), p, tmp_path / "other", trainer=trainer)
    with pytest.raises(ValueError, match="devices=2, but the trainer trains on 1"):
        ppo.train(env, p, tmp_path / "other", trainer=trainer, devices=2)


def test_a_fine_tune_can_keep_its_parents_normaliser(easy, tmp_path):
    """``ppo.update_normalizer=false``: the observation statistics stay exactly as the parent
    left them while the networks train on; by default they move with every iteration."""
    env, cfg, trainer = easy
    p = cfg.copy_and_resolve_references()
    p.checkpoint_every_s = 0
    p.total_steps = 2 * ppo.steps_per_iteration(p)
    # the trainer donates its state's buffers: keep copies (the normaliser's count, a brax
    # UInt64, holds jax arrays even after device_get)
    copy = lambda tree: jax.tree_util.tree_map(lambda x: jnp.array(np.asarray(x)), tree)
    parent = copy(ppo.train(env, p, tmp_path / "parent", trainer=trainer)["train_state"])
    assert parent.normalizer.count.to_numpy() == 2 * ppo.steps_per_iteration(p)  # by default
    q = p.copy_and_resolve_references()
    q.update_normalizer = False
    init = copy((parent.normalizer, parent.params.policy, parent.params.value))
    kept = copy(ppo.train(env, q, tmp_path / "kept", init_params=init,
                          trainer=trainer)["train_state"])
    flat = lambda tree: np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(tree)])
    np.testing.assert_array_equal(flat(kept.normalizer), flat(parent.normalizer))
    assert not np.array_equal(flat(kept.params.policy), flat(parent.params.policy))


def _cli(run_dir, extra):
    args = [sys.executable, "-m", "experiments.train_tap", "--run-dir", str(run_dir),
            "--total-steps", "200000"]
    for s in EASY + ["ppo.checkpoint_every_s=0"]:
        args += ["--set", s]
    return args + extra


def test_kill_and_resume_continues_the_run(tmp_path):
    run = tmp_path / "run"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(_cli(run, []), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env=env, cwd=Path(__file__).resolve().parent.parent, text=True)
    ckpts = run / "checkpoints"
    deadline = time.time() + 600
    while time.time() < deadline:
        steps = [int(p.name) for p in ckpts.iterdir() if p.name.isdigit()] if ckpts.exists() else []
        if steps and max(steps) >= 3:
            break
        assert proc.poll() is None, proc.stdout.read()
        time.sleep(0.5)
    time.sleep(1.0)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    from l2m_jax.train import checkpoint as ckpt
    from l2m_jax import env as env_lib
    e, p = easy_configs(["ppo.checkpoint_every_s=0"])
    p.total_steps = 200000
    env_ = env_lib.TouchEnv(e)
    like = ppo.Trainer(env_, p).init_state(0)
    saved, meta = ckpt.restore(ckpt.manager(ckpts), like)
    it_saved = int(meta["iterations"])
    assert it_saved >= 3 and int(saved.iteration) == it_saved
    # resume for a few more iterations in a fresh process
    more = (it_saved + 4) * ppo.steps_per_iteration(p)
    args = _cli(run, ["--resume", "--lr-from-here"])
    args[args.index("--total-steps") + 1] = str(more)
    res = subprocess.run(args, capture_output=True, text=True, env=env, timeout=600,
                         cwd=Path(__file__).resolve().parent.parent)
    assert res.returncode == 0, res.stdout + res.stderr
    # its learning rate went on from where the first leg's schedule had got to
    done = it_saved * ppo.updates_per_iteration(p)
    leg2 = json.loads((run / "config.json").read_text())["ppo"]
    assert leg2["lr_decay_begin"] == done and "note: the learning rate goes on" in res.stdout
    assert leg2["learning_rate"] == pytest.approx(float(ppo.learning_rate_schedule(p)(done)))
    resumed, meta2 = ckpt.restore(ckpt.manager(ckpts), like)
    assert int(meta2["iterations"]) == it_saved + 4
    assert float(meta2["wall_time"]) > float(meta["wall_time"])
    # the resumed run started from the saved parameters (not from a fresh init)
    fresh = like.params.policy["params"]["hidden_0"]["kernel"]
    before = saved.params.policy["params"]["hidden_0"]["kernel"]
    after = resumed.params.policy["params"]["hidden_0"]["kernel"]
    assert np.abs(np.asarray(after) - np.asarray(before)).max() < \
        np.abs(np.asarray(after) - np.asarray(fresh)).max()
    assert (run / "policy.npz").exists()
    # the killed leg's rows past its checkpoint went: each step count once, in order
    logged = [float(r.split(",")[0]) for r in (run / "metrics.csv").read_text().splitlines()[1:]]
    assert logged == sorted(set(logged)) and logged[-1] == meta2["env_steps"]
    # the run's config keeps every leg's command; a leg that would train another policy under
    # the same run (here: another tap style) is refused before anything is built
    legs = json.loads((run / "config.json").read_text())["legs"]
    assert len(legs) == 2 and "--resume" in legs[1] and "--resume" not in legs[0]
    # and the exported policy carries them: how it was made travels with it
    from l2m_jax import policy as policy_lib
    made = policy_lib.load(run / "policy.npz").meta["record"]["lineage"]
    assert [leg["command"] for leg in made] == [leg[1:] for leg in legs]
    assert made[-1]["until_steps"] == policy_lib.load(run / "policy.npz").meta["record"]["env_steps"]
    res = subprocess.run(_cli(run, ["--resume", "--style", "accurate"]), capture_output=True,
                         text=True, env=env, timeout=300,
                         cwd=Path(__file__).resolve().parent.parent)
    assert res.returncode == 2 and "reward.style: 'normal' -> 'accurate'" in res.stderr, res.stderr


def test_lineage_lists_the_init_runs_legs_first_up_to_where_they_were_taken(tmp_path):
    import json

    from l2m_jax.train import run as run_lib
    base, tuned = tmp_path / "base", tmp_path / "tuned"
    base.mkdir()
    (base / "config.json").write_text(json.dumps(
        {"legs": [["train", "--style", "normal"], ["train", "--resume", "--total-steps", "3e8"]]}))
    tuned.mkdir()
    (tuned / "config.json").write_text(json.dumps(
        {"legs": [["train", "--init", str(base), "--style", "fast"]],
         "init_lineage": run_lib.lineage(base, until_steps=267_000_000)}))
    made = run_lib.lineage(tuned, until_steps=74_000_000)
    assert [(m["run"], m["command"][0], m.get("until_steps")) for m in made] == [
        (str(base), "--style", None), (str(base), "--resume", 267_000_000),
        (str(tuned), "--init", 74_000_000)]
    assert run_lib.lineage(tmp_path / "gone") == [
        {"run": str(tmp_path / "gone"), "command": None, "until_steps": None}]


def test_init_from_a_run_with_other_network_sizes_names_them(tmp_path):
    """--init from a run with 256-unit networks into a leg with 64-unit ones (e.g. --cpu-small)
    stops before the restore, naming both sizes, instead of an orbax shape error."""
    import json

    import pytest

    from l2m_jax.train import ppo, run as run_lib
    cfg = ppo.default_config()
    (tmp_path / "config.json").write_text(json.dumps(
        {"ppo": {"policy_hidden": [256, 256], "value_hidden": list(cfg.value_hidden)}}))
    cfg.policy_hidden = (64, 64)
    with pytest.raises(SystemExit, match=r"ppo.policy_hidden: \[256, 256\] there, \[64, 64\] here"):
        run_lib.init_networks_match(tmp_path, cfg)
    cfg.policy_hidden = (256, 256)
    run_lib.init_networks_match(tmp_path, cfg)          # same sizes: no complaint


def test_widened_networks_start_out_as_the_run_they_come_from():
    """--init from a run that observed less (e.g. without ``obs_goal_offset``): the first layers
    get zero weights for the appended inputs, so policy and value give the old run's outputs
    whatever the new inputs are; a layout that is not an append is refused, naming both."""
    from brax.training.acme import running_statistics, specs

    from l2m_jax import task
    from l2m_jax.train import run as run_lib
    cfg = ppo.default_config()
    cfg.policy_hidden, cfg.value_hidden = (32, 32), (32,)
    there = task.obs_layout(10, True, True)
    here = task.obs_layout(10, True, True, with_goal_offset=True)
    n_old, n_new, act = sum(there.values()), sum(here.values()), 4
    assert n_new == n_old + 3 and list(here)[-1] == "goal_offset"
    old = ppo.make_networks(n_old, act, cfg)
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(3), 3)
    pol, val = old.policy_network.init(k1), old.value_network.init(k2)
    norm = running_statistics.init_state(specs.Array((n_old,), jnp.dtype("float32")))
    norm = running_statistics.update(norm, 2.0 + 3.0 * jax.random.normal(k3, (500, n_old)))
    norm2, pol2, val2 = run_lib.widen_observation((norm, pol, val), there, here)
    obs = jax.random.normal(jax.random.PRNGKey(4), (7, n_old))
    extra = jnp.concatenate([obs, jax.random.uniform(jax.random.PRNGKey(5), (7, 3), minval=-1)], 1)
    new = ppo.make_networks(n_new, act, cfg)
    np.testing.assert_allclose(new.policy_network.apply(norm2, pol2, extra),
                               old.policy_network.apply(norm, pol, obs), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(new.value_network.apply(norm2, val2, extra),
                               old.value_network.apply(norm, val, obs), rtol=1e-5, atol=1e-5)
    # the normaliser goes on learning the new inputs' statistics with the old ones' count
    upd = running_statistics.update(norm2, jnp.concatenate(
        [jnp.zeros((500, n_old)), jnp.full((500, 3), 0.5)], 1))
    assert np.all(np.asarray(upd.mean[-3:]) > 0.2) and np.all(np.asarray(upd.mean[-3:]) < 0.3)
    with pytest.raises(SystemExit, match="only entries appended"):
        run_lib.widen_observation((norm, pol, val), here, there)


def test_a_run_saved_before_an_entry_existed_resumes_without_it_only():
    from l2m_jax.train import run as run_lib
    old = {"operator": "tap", "obs_time": True}          # a config saved before the entry existed
    assert run_lib.resume_changes(old, {**old, "obs_goal_offset": False}) == []
    with pytest.raises(ValueError, match="obs_goal_offset: False -> True"):
        run_lib.resume_changes(old, {**old, "obs_goal_offset": True})
    old = {"operator": "tap", "reward": {"style": "accurate"}}   # saved before end_on_wrong_touch
    new = {"operator": "tap", "reward": {"style": "accurate", "end_on_wrong_touch": False}}
    assert run_lib.resume_changes(old, new) == []
    new["reward"]["end_on_wrong_touch"] = True
    with pytest.raises(ValueError, match="reward.end_on_wrong_touch: False -> True"):
        run_lib.resume_changes(old, new)
    # saved before the joint-limit cost: resumes at its default (weight 0), not with a weight
    new = {"operator": "tap", "reward": {"style": "accurate", "w_joint_limit": 0.0,
                                         "limit_margin_deg": 5.0, "end_at_limit": None}}
    assert run_lib.resume_changes(old, new) == []
    new["reward"]["w_joint_limit"] = 2.0
    with pytest.raises(ValueError, match="reward.w_joint_limit: 0.0 -> 2.0"):
        run_lib.resume_changes(old, new)
    new["reward"].update(w_joint_limit=0.0, end_at_limit=0.35)
    with pytest.raises(ValueError, match="reward.end_at_limit: None -> 0.35"):
        run_lib.resume_changes(old, new)
    new["reward"].update(end_at_limit=None, end_past_range_deg=None)   # saved before it
    assert run_lib.resume_changes(old, new) == []
    new["reward"]["end_past_range_deg"] = 5.0
    with pytest.raises(ValueError, match="reward.end_past_range_deg: None -> 5.0"):
        run_lib.resume_changes(old, new)
    new["reward"].update(end_past_range_deg=None, w_posture_guide=0.0, guide_scale_deg=30.0,
                         guide_postures=None, guide_sigma_mm=10.0, guide_chained_only=True)
    assert run_lib.resume_changes(old, new) == []                    # saved before the guide
    new["reward"]["w_posture_guide"] = 2.0
    with pytest.raises(ValueError, match="reward.w_posture_guide: 0.0 -> 2.0"):
        run_lib.resume_changes(old, new)


def test_every_committed_training_state_resumes_under_todays_defaults():
    """Each state in checkpoints/training/ (saved by older code) resumes with this code's
    config: every entry added since is at what the run trained with (ABSENT_MEANS)."""
    import tarfile
    from l2m_jax import env as env_lib
    from l2m_jax.train import run as run_lib

    def merged(default, old):           # today's config with the run's own entries
        return {k: (merged(v, old.get(k, {})) if isinstance(v, dict) else old.get(k, v))
                for k, v in default.items()}

    states = sorted((Path(__file__).parent.parent / "checkpoints" / "training").glob("*.tar.gz"))
    assert states
    today = env_lib.default_config().to_dict()
    for path in states:
        with tarfile.open(path) as tar:
            name = next(m.name for m in tar.getmembers() if m.name.endswith("/config.json"))
            saved = json.load(tar.extractfile(name))["env"]
        run_lib.resume_changes(saved, merged(today, saved))     # raises on an identity change


def test_learning_rate_schedule_with_and_without_a_late_start():
    """The whole run's decay: learning_rate at update 0, min_learning_rate at the last update of
    total_steps; with ``lr_decay_begin`` the rate holds until then and reaches the minimum at the
    same last update."""
    p = ppo.default_config()
    p.total_steps = 10 * ppo.steps_per_iteration(p)
    last = ppo.total_updates(p)
    assert last == 10 * ppo.updates_per_iteration(p) == 320
    lr = ppo.learning_rate_schedule(p)
    assert float(lr(0)) == pytest.approx(3e-4) and float(lr(last)) == pytest.approx(3e-5)
    assert float(lr(last // 2)) == pytest.approx(1.65e-4)
    p.learning_rate, p.lr_decay_begin = 1e-4, 240
    lr = ppo.learning_rate_schedule(p)
    assert float(lr(0)) == float(lr(240)) == pytest.approx(1e-4)
    assert float(lr(280)) == pytest.approx(6.5e-5) and float(lr(last)) == pytest.approx(3e-5)
    # the compiled iteration takes the schedule as data (ppo.schedule_inputs); its rates are
    # optax.linear_schedule's to the bit (the schedule of the runs trained before 2026-12-23)
    long = ppo.default_config()
    long.total_steps, long.lr_decay_begin = 400_000_000, 1000
    for q in (p, long):
        n, begin = ppo.total_updates(q), int(q.lr_decay_begin)
        ref = optax.linear_schedule(q.learning_rate, q.min_learning_rate, max(n - begin, 1),
                                    transition_begin=begin)
        counts = jnp.asarray([0, 1, begin, begin + 1, n // 3, n - 1, n, n + 5], jnp.int32)
        ours = jax.jit(ppo.learning_rate_schedule(q))(counts)
        np.testing.assert_array_equal(np.asarray(ours), np.asarray(jax.jit(ref)(counts)))


def test_lr_from_here_goes_on_where_the_last_leg_was(tmp_path):
    """A resumed leg that raises --total-steps: with --lr-from-here its rate starts where the
    last leg's schedule had got to (or at a given rate) and decays over the rest; what stands in
    the way (no --resume, other batch settings, nothing left to do) is named."""
    from l2m_jax.train import checkpoint as ckpt_lib
    from l2m_jax.train import run as run_lib
    first = ppo.default_config()
    first.total_steps = 20 * ppo.steps_per_iteration(first)
    mngr = ckpt_lib.manager(tmp_path / "checkpoints")
    ckpt_lib.save(mngr, 5, {"x": jnp.zeros(2)}, {"iterations": 5})
    mngr.wait_until_finished()
    prev = {"ppo": first.to_dict()}
    leg = ppo.default_config()
    leg.total_steps = 100 * ppo.steps_per_iteration(leg)
    done = 5 * ppo.updates_per_iteration(leg)
    begin, lr = run_lib.lr_from_here(tmp_path, prev, leg, "last", resume=True)
    reached = float(ppo.learning_rate_schedule(first)(done))   # a quarter of the first leg
    assert begin == done and lr == pytest.approx(reached) and reached == pytest.approx(2.325e-4)
    sched = ppo.learning_rate_schedule(leg)
    assert float(sched(done)) == pytest.approx(reached)
    assert float(sched(ppo.total_updates(leg))) == pytest.approx(leg.min_learning_rate)
    # without the option the raised total would have restarted it higher
    plain = ppo.default_config()
    plain.total_steps = leg.total_steps
    assert float(ppo.learning_rate_schedule(plain)(done)) > reached + 4e-5
    # a leg after this one goes on from this one's schedule (lr_decay_begin is kept)
    later = ppo.default_config()
    mngr = ckpt_lib.manager(tmp_path / "checkpoints")
    ckpt_lib.save(mngr, 50, {"x": jnp.zeros(2)}, {"iterations": 50})
    mngr.wait_until_finished()
    later.total_steps = 200 * ppo.steps_per_iteration(later)
    _, lr2 = run_lib.lr_from_here(tmp_path, {"ppo": leg.to_dict()}, later, "last", resume=True)
    assert lr2 == pytest.approx(float(sched(50 * ppo.updates_per_iteration(leg))))
    # a given rate
    given = ppo.default_config()
    given.total_steps = leg.total_steps
    assert run_lib.lr_from_here(tmp_path, prev, given, "1e-4", resume=True)[1] == 1e-4
    with pytest.raises(ValueError, match="with --resume"):
        run_lib.lr_from_here(tmp_path, prev, ppo.default_config(), "last", resume=False)
    with pytest.raises(ValueError, match="not a learning rate"):
        run_lib.lr_from_here(tmp_path, prev, given, "fast", resume=True)
    other = ppo.default_config()
    other.total_steps, other.num_envs = leg.total_steps, 2048
    with pytest.raises(ValueError, match="num_envs: 4096 -> 2048"):
        run_lib.lr_from_here(tmp_path, prev, other, "last", resume=True)
    short = ppo.default_config()
    short.total_steps = 30 * ppo.steps_per_iteration(short)
    with pytest.raises(ValueError, match="raise --total-steps"):
        run_lib.lr_from_here(tmp_path, prev, short, "last", resume=True)


def test_plot_training_compares_runs_at_equal_steps_and_names_bad_input(tmp_path):
    """`experiments.plot_training --compare` draws a committed run's curve beside another run's
    (cut to the other's range), and a malformed option or file is named."""
    import pandas as pd

    from experiments import plot_training

    ref = Path(__file__).parent.parent / "docs" / "training" / "tap_normal_metrics.csv"
    short = pd.read_csv(ref).head(8)
    assert short["env_steps"].max() < pd.read_csv(ref)["env_steps"].max()
    short.to_csv(tmp_path / "metrics.csv", index=False)
    out = tmp_path / "curve.png"
    assert plot_training.main([str(tmp_path / "metrics.csv"), "--out", str(out),
                               "--compare", f"{ref}=GPU"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for bad, says in ((f"{ref}", "expected METRICS=LABEL"), ("nope.csv=x", "no file nope.csv")):
        with pytest.raises(SystemExit, match=says):
            plot_training.main([str(tmp_path / "metrics.csv"), "--out", str(out), "--compare", bad])
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    with pytest.raises(SystemExit, match="other.csv: not a training metrics.csv"):
        plot_training.main([str(tmp_path / "metrics.csv"), "--out", str(out),
                            "--compare", f"{tmp_path / 'other.csv'}=x"])
