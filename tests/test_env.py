"""The MJX environment: batching, masking, finiteness, rewards, episode ends, NaN recovery."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from l2m_jax import control, reward, touch
from conftest import BATCH


def _tree_close(a, b, atol):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb):
        x, y = np.asarray(x), np.asarray(y)
        if x.dtype.kind in "fc":
            np.testing.assert_allclose(x, y, atol=atol, rtol=0)
        else:
            np.testing.assert_array_equal(x, y)


def test_vmap_equals_one_at_a_time(tap_env, batched, single_step):
    reset, step = batched
    keys = jax.random.split(jax.random.PRNGKey(3), BATCH)
    state = reset(keys)
    actions = jax.random.uniform(jax.random.PRNGKey(4), (BATCH, tap_env.action_size),
                                 minval=-0.5, maxval=0.5)
    for _ in range(3):
        nxt = step(state, actions)
        for i in range(BATCH):
            one = jax.tree_util.tree_map(lambda x: x[i], state)
            out = single_step(one, actions[i])
            _tree_close(out.obs, nxt.obs[i], 1e-4)
            _tree_close(out.data.qpos, nxt.data.qpos[i], 1e-5)
            assert float(out.reward) == pytest.approx(float(nxt.reward[i]), abs=1e-3)
        state = nxt


def test_random_rollout_is_finite(random_rollout):
    for s in random_rollout:
        assert np.all(np.isfinite(s.obs)) and np.all(np.isfinite(s.reward))
        assert np.all(np.isfinite(s.data.qpos)) and np.all(np.isfinite(s.data.act))
    assert sum(float(s.metrics["nonfinite"].sum()) for s in random_rollout) == 0


def test_masked_muscles_stay_at_their_values(tap_env, random_rollout):
    idx = tap_env.index
    for s in random_rollout[5:]:
        np.testing.assert_allclose(s.info["u"][:, idx.masked], np.broadcast_to(
            idx.mask_u[idx.masked], (BATCH, idx.masked.sum())), atol=1e-6)
        np.testing.assert_allclose(s.data.act[:, idx.masked], np.broadcast_to(
            control.control_map(idx.mask_u[idx.masked]), (BATCH, idx.masked.sum())), atol=2e-3)
    # ... while the driven ones move
    u = np.stack([s.info["u"][:, idx.free_actuators] for s in random_rollout])
    assert u.std(axis=0).mean() > 0.1


def test_reward_terms_bounded(random_rollout):
    for s in random_rollout:
        for k in reward.TERMS:
            v = s.metrics[f"term/{k}"]
            assert np.all(v <= 1e-6) and np.all(v >= -1 - 1e-6), k


def test_range_excess_is_the_cpu_replays_measure(tap_env, random_rollout):
    """``info["range_excess_deg"]`` (the trainer's ``range_excess_deg`` / ``past_range``) is
    :func:`l2m_jax.measures.range_excess` of the stepped joint angles: along the random
    rollout (worlds not restarted on that step) and for a joint set past its range by hand."""
    from l2m_jax import measures
    ranges = measures.joint_ranges(tap_env.mj_model)
    for s in random_rollout:
        for w in np.flatnonzero(np.asarray(s.done) == 0):
            want, _ = measures.range_excess(np.asarray(s.data.qpos[w])[None], ranges)
            assert float(s.info["range_excess_deg"][w]) == pytest.approx(want, abs=1e-3)
            assert float(s.metrics["range_excess_deg"][w]) == float(s.info["range_excess_deg"][w])
    adr, lo, hi, names = ranges
    q = np.asarray(tap_env._rest.qpos).copy()
    j = names.index("deviation_r")
    q[adr[j]] = hi[j] + np.radians(12.5)
    q[adr[0]] = lo[0] - np.radians(3.0)
    assert float(tap_env._range_excess(jnp.asarray(q))) == pytest.approx(12.5, abs=1e-3)
    assert measures.range_excess(q[None], ranges) == (pytest.approx(12.5), "deviation_r")


def test_joint_limit_term_is_the_postures_nearness_to_its_bounds(tap_env, random_rollout):
    """``term/joint_limit`` is minus the mean nearness (:func:`l2m_jax.measures.near_limit`) of
    the seven joints a posture chooses to their bounds; at weight 0 (the default) it costs
    nothing, and a weight puts it in the shaping from stage 1 within the same budget."""
    from l2m_jax import env as env_lib, measures
    adr, lo, hi, names = measures.posture_joints(tap_env.mj_model)
    assert names == ("elv_angle_r", "shoulder_elv_r", "shoulder_rot_r", "elbow_flexion_r",
                     "pro_sup_r", "deviation_r", "flexion_r")
    m = np.radians(5.0)
    q = np.array([lo[0] + 2 * m, lo[1] + m / 2, hi[2], hi[3] + 0.3, lo[4] - 0.1,
                  0.5 * (lo[5] + hi[5]), hi[6] - m / 4])
    np.testing.assert_allclose(measures.near_limit(q, lo, hi, m), [0, 0.5, 1, 1, 1, 0, 0.75],
                               atol=1e-9)
    # the rest pose: the wrist's flexion on its bound, its deviation 3.8 deg from it
    rest = measures.near_limit(np.asarray(tap_env._rest.qpos)[adr], lo, hi, m)
    assert rest[names.index("flexion_r")] == pytest.approx(1.0, abs=1e-3)
    assert 0.1 < rest[names.index("deviation_r")] < 0.4
    for s in random_rollout:
        for w in np.flatnonzero(np.asarray(s.done) == 0):
            near = measures.near_limit(np.asarray(s.data.qpos[w])[adr], lo, hi, m)
            assert float(s.metrics["term/joint_limit"][w]) == pytest.approx(-near.mean(), abs=1e-5)
        assert np.all(np.asarray(s.metrics["reward/joint_limit"]) == 0.0)
    cfg = env_lib.default_config().reward
    cfg.w_joint_limit = 2.0
    w = reward.weights(cfg, "tap")
    scale = reward.shaping_scale(cfg, "tap", tap_env.n_steps)
    assert scale * sum(w.values()) * tap_env.n_steps == pytest.approx(cfg.shaping_budget)
    raw = reward.terms(jnp.float32(0.0), jnp.zeros(4), jnp.bool_(False), jnp.zeros(3), cfg,
                       jnp.asarray([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    total, weighted, worst = reward.combine(raw, jnp.int32(1), w, scale)
    assert float(weighted["joint_limit"]) == pytest.approx(-scale * 2.0 / 7, rel=1e-5)
    assert float(total) == pytest.approx(-scale * 2.0 / 7, rel=1e-5)
    assert float(worst) == pytest.approx(scale * 3.0, rel=1e-5)   # distance + joint limit


def test_leaning_on_the_bounds_ends_an_episode_only_when_asked(tap_env, random_rollout):
    """``end_at_limit`` (training variant): a step whose posture's mean nearness to its bounds
    reaches the threshold fails the episode, unless it succeeds; ``end_past_range_deg``: a step
    with a joint further past its range than that fails it, whatever the mean. Off (the
    default) nothing ends for either, and every episode's ``ep_limit_end`` stays 0."""
    import types
    from l2m_jax import env as env_lib
    for s in random_rollout:
        assert np.all(np.asarray(s.info["ep_limit_end"]) == 0.0)
    ev = {"success": jnp.bool_(False), "failure": jnp.bool_(False)}
    rest_like = jnp.asarray([0.0, 0.0, 0.0, 0.0, 0.0, 0.2, 1.0])       # mean 0.17
    trap_like = jnp.asarray([0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0])       # mean 0.43
    cases = (  # end_at_limit, end_past_range_deg, nearness, excess (deg), success -> fails
        (None, None, trap_like, 9.0, False, False), (0.35, None, rest_like, 9.0, False, False),
        (0.35, None, trap_like, 0.0, False, True), (0.35, None, trap_like, 0.0, True, False),
        # one joint 9 deg past with the rest clear: the mean rule misses it, the excess rule not
        (None, 5.0, rest_like, 9.0, False, True), (None, 5.0, rest_like, 4.9, False, False),
        (None, 5.0, rest_like, 9.0, True, False), (0.35, 5.0, rest_like, 9.0, False, True),
        (0.35, 5.0, trap_like, 0.0, False, True), (0.35, 5.0, rest_like, 0.0, False, False))
    for end, past, near, excess, success, fails in cases:
        env_like = types.SimpleNamespace(_end_at_limit=end, _end_past_range=past)
        out = env_lib.TouchEnv._end_leaning(env_like, {**ev, "success": jnp.bool_(success)},
                                            near, jnp.float32(excess))
        assert bool(out["failure"]) == fails and bool(out["limit_end"]) == fails, (end, past,
                                                                                   excess, success)
    cfg = env_lib.default_config()
    for bad in (0.0, 1.5, -0.2):
        cfg.reward.end_at_limit = bad
        with pytest.raises(ValueError, match="end_at_limit must be in"):
            env_lib.TouchEnv(cfg)
    cfg = env_lib.default_config()
    for bad in (0.0, -3.0):
        cfg.reward.end_past_range_deg = bad
        with pytest.raises(ValueError, match="end_past_range_deg must be > 0"):
            env_lib.TouchEnv(cfg)


def test_terminal_dominates_any_shaping_sum(tap_env):
    """The worst possible shaping of a whole episode (every term at -1 every step, plus the
    early-failure charge) stays below the terminal reward for every style and stage."""
    from l2m_jax import env as env_lib
    for style in ("fast", "normal", "accurate"):
        cfg = env_lib.default_config().reward
        cfg.style = style
        w = reward.weights(cfg, "tap")
        scale = reward.shaping_scale(cfg, "tap", tap_env.n_steps)
        worst_episode = scale * sum(w.values()) * tap_env.n_steps
        assert worst_episode == pytest.approx(cfg.shaping_budget)
        assert worst_episode < cfg.terminal


def test_unscaled_shaping_uses_the_papers_weights():
    """shaping_budget=None: a step of wrong contact costs the style's weight itself (paper)."""
    from l2m_jax import env as env_lib
    cfg = env_lib.default_config().reward
    cfg.shaping_budget = None
    assert reward.shaping_scale(cfg, "tap", 250) == 1.0
    raw = reward.terms(jnp.float32(0.0), jnp.zeros(4), jnp.bool_(True), jnp.zeros(3), cfg)
    total, weighted, worst = reward.combine(raw, jnp.int32(2), reward.weights(cfg, "tap"), 1.0)
    assert float(weighted["wrong_contact"]) == pytest.approx(-20.0)
    assert float(total) == pytest.approx(-20.0)
    assert float(worst) == pytest.approx(21.0)          # stage 2: distance + wrong contact


def test_episode_returns_never_exceed_terminal_bounds(random_rollout):
    ret = np.stack([s.info["ep_return"] for s in random_rollout])
    done = np.stack([s.info["ep_done"] for s in random_rollout]) > 0
    assert done.any()
    assert np.all(np.abs(ret[done]) <= 1000 + 900 + 1e-3)


def test_nonfinite_world_is_ended_and_reset(tap_env, batched):
    reset, step = batched
    state = reset(jax.random.split(jax.random.PRNGKey(5), BATCH))
    qvel = state.data.qvel.at[1].set(jnp.nan)
    state = state.replace(data=state.data.replace(qvel=qvel))
    out = step(state, jnp.zeros((BATCH, tap_env.action_size)))
    assert float(out.metrics["nonfinite"][1]) == 1.0 and float(out.done[1]) == 1.0
    assert float(out.reward[1]) <= -1000
    assert np.all(np.isfinite(np.asarray(out.data.qvel))) and np.all(np.isfinite(np.asarray(out.obs)))
    assert float(out.metrics["nonfinite"][0]) == 0.0 and float(out.done[0]) == 0.0
    np.testing.assert_allclose(np.asarray(out.data.qpos[1]), np.asarray(tap_env._rest.qpos), atol=1e-6)


def test_out_of_bounds_ends_with_failure(tap_env, batched):
    """The event logic on a fingertip 50 cm to the side of the phone."""
    from l2m_jax import env as env_lib
    reset, _ = batched
    state = reset(jax.random.split(jax.random.PRNGKey(6), BATCH))
    far = jnp.asarray(touch.to_world(np.array([0.5, 0.0, 0.1]), tap_env.screen), jnp.float32)
    info = jax.tree_util.tree_map(lambda x: x[0], state.info)
    t = touch.sense(far, 0.006, tap_env.screen, False, info["target_mm"], 5.0, xp=jnp)
    ev = env_lib.task_events("tap", t, info, touch.to_phone(far, tap_env.screen, jnp), 0.0,
                             tap_env.n_steps, tap_env.config.bounds, xp=jnp)
    assert bool(ev["oob"]) and bool(ev["failure"]) and not bool(ev["success"])


def test_wrong_touch_down_ends_a_tap_only_when_asked(tap_env, batched):
    """``end_on_wrong_touch`` (training variant): a touch-down off the target fails the tap; a
    touch-down on it still succeeds; without the option the wrong one is counted, not ended."""
    from l2m_jax import env as env_lib
    reset, _ = batched
    state = reset(jax.random.split(jax.random.PRNGKey(8), BATCH))
    info = jax.tree_util.tree_map(lambda x: x[0], state.info)
    info = {**info, "target_mm": jnp.array([-20.0, 0.0]), "width_mm": jnp.float32(10.0),
            "contact": jnp.bool_(False)}

    def sensed_at(x_mm):
        # the fingertip's underside 0.2 mm above the screen at (x_mm, 0): within the threshold
        tip = jnp.asarray(touch.to_world(np.array([x_mm / 1000, 0.0, 0.0062]), tap_env.screen),
                          jnp.float32)
        t = touch.sense(tip, 0.006, tap_env.screen, info["contact"], info["target_mm"], 5.0,
                        xp=jnp)
        assert bool(t.down)
        return tip, t

    def touch_down_at(x_mm, end):
        tip, t = sensed_at(x_mm)
        return env_lib.task_events("tap", t, info, touch.to_phone(tip, tap_env.screen, jnp), 0.0,
                                   tap_env.n_steps, tap_env.config.bounds, xp=jnp,
                                   end_on_wrong_down=end)

    wrong = touch_down_at(20.0, False)
    assert bool(wrong["wrong_down"]) and not bool(wrong["failure"]) and int(wrong["errors"]) == 1
    wrong = touch_down_at(20.0, jnp.bool_(True))
    assert bool(wrong["failure"]) and not bool(wrong["success"]) and not bool(wrong["timeout"])
    right = touch_down_at(-20.0, jnp.bool_(True))
    assert bool(right["success"]) and not bool(right["failure"])

    # the environment applies it from curriculum stage 2 on, and only when configured
    import types
    tip, t = sensed_at(20.0)
    for on, stage, fails in ((True, 1, False), (True, 2, True), (True, 3, True), (False, 3, False)):
        cfg = env_lib.default_config()
        cfg.reward.end_on_wrong_touch = on
        env_like = types.SimpleNamespace(operator="tap", config=cfg, screen=tap_env.screen,
                                         n_steps=tap_env.n_steps)
        ev = env_lib.TouchEnv._events(env_like, t, info, tip, 0.0, jnp.int32(stage))
        assert bool(ev["failure"]) == fails, (on, stage)


def test_observation_layout(tap_env, batched):
    reset, _ = batched
    state = reset(jax.random.split(jax.random.PRNGKey(7), BATCH))
    assert state.obs.shape == (BATCH, tap_env.observation_size)
    lay = tap_env._layout
    assert lay["activation"] == 63 and list(lay)[:2] == ["activation", "tip_pos"]
    off = {}
    i = 0
    for k, n in lay.items():
        off[k] = (i, i + n)
        i += n
    a, b = off["tip_pos"]
    assert np.all(np.abs(np.asarray(state.obs[:, a:b])) <= 1.0)      # normalised position
    a, b = off["contact"]
    np.testing.assert_array_equal(np.asarray(state.obs[:, a:b]), [[1, 0, 0]] * BATCH)


def test_targets_lie_on_the_screen(tap_env, batched):
    reset, _ = batched
    for key in range(20):
        s = reset(jax.random.split(jax.random.PRNGKey(100 + key), BATCH))
        t = np.asarray(s.info["target_mm"])
        w = np.asarray(s.info["width_mm"])
        assert np.all(np.abs(t) + w[:, None] / 2 <= np.asarray(tap_env.screen.half_mm) + 1e-4)


def test_mass_matrix_choice(tap_env):
    from l2m_jax import env as env_lib
    import mujoco
    assert env_lib.mjx_jacobian("auto", "cpu") == "sparse"
    assert env_lib.mjx_jacobian("auto", "gpu") == "dense"
    assert env_lib.mjx_jacobian("dense", "cpu") == "dense"
    with pytest.raises(ValueError, match="env.jacobian"):
        env_lib.mjx_jacobian("cholesky")
    want = (mujoco.mjtJacobian.mjJAC_SPARSE if jax.default_backend() == "cpu"
            else mujoco.mjtJacobian.mjJAC_AUTO)
    assert int(tap_env.mjx_model.opt.jacobian) == int(want)
    assert int(tap_env.mj_model.opt.jacobian) == int(mujoco.mjtJacobian.mjJAC_AUTO)  # CPU copy as built


WIDE = r"""
import jax, jax.numpy as jnp, numpy as np
from l2m_jax import env as env_lib, jax_setup
jax_setup.enable_compilation_cache()
c = env_lib.default_config(); c.scene.hand = "locked"
e = env_lib.TouchEnv(c)
n = 256
s = jax.jit(jax.vmap(e.reset))(jax.random.split(jax.random.PRNGKey(0), n))
step = jax.jit(jax.vmap(e.step))
for _ in range(3):
    s = step(s, jnp.zeros((n, e.action_size)))
assert np.isfinite(np.asarray(s.obs)).all()
print("OK", s.obs.shape)
"""


def test_a_wide_batch_steps_on_cpu():
    """256 worlds at once on the CPU: with a dense mass matrix XLA:CPU deadlocked here (no error,
    no progress; 64 still ran), which is why ``env.jacobian = auto`` picks the sparse one on CPU
    backends."""
    import os
    import subprocess
    import sys
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    res = subprocess.run([sys.executable, "-c", WIDE], env=env, capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0 and "OK" in res.stdout, res.stdout[-2000:] + res.stderr[-3000:]


def test_physics_is_traced_at_full_float32(tap_env, batched):
    """On Ampere/Hopper GPUs JAX's default float32 matmul is TF32 (10-bit mantissa); the env traces
    its physics, touch geometry and observation at ``env.physics_precision = "highest"``. Every
    dot in the step must carry it (the policy network, outside the env, keeps JAX's default)."""
    import re
    from l2m_jax import env as env_lib
    reset, _ = batched
    s = jax.tree_util.tree_map(lambda x: x[0], reset(jax.random.split(jax.random.PRNGKey(0), 4)))
    txt = jax.jit(tap_env.step).lower(s, jnp.zeros(tap_env.action_size)).as_text()
    dots = re.findall(r"dot_general[^\n]*", txt)
    assert len(dots) > 50
    assert all("precision = [HIGHEST, HIGHEST]" in d for d in dots), \
        [d for d in dots if "HIGHEST" not in d][:3]
    with pytest.raises(ValueError, match="physics_precision"):
        env_lib.physics_precision("double")


def test_focus_box_draws_that_share_of_targets_from_it(tap_env):
    """target.focus_prob / focus_box_mm: that share of the targets comes from the box (clipped
    to the screen, on the level's grid); the other draws are the unfocused environment's."""
    from l2m_jax import env as env_lib
    cfg = env_lib.default_config()
    box = (-30.0, -80.0, 30.0, -45.0)            # reaches past the bottom of the screen
    cfg.target.focus_prob = 0.5
    cfg.target.focus_box_mm = box
    env = env_lib.TouchEnv(cfg)
    keys = jax.random.split(jax.random.PRNGKey(7), 512)
    level = len(env.levels) - 1
    focused, _, _ = jax.jit(jax.vmap(lambda k: env._sample_task(k, level)))(keys)
    plain, width, _ = jax.jit(jax.vmap(lambda k: tap_env._sample_task(k, level)))(keys)
    focused, plain, width = map(np.asarray, (focused, plain, width))
    moved = np.any(focused != plain, axis=1)
    assert 0.40 < moved.mean() < 0.60
    room = np.asarray(env.screen.half_mm) - width[:, None] / 2 - cfg.target.margin_mm
    f = focused[moved]
    assert np.all(f >= np.maximum(box[:2], -room[moved]) - 1e-4)
    assert np.all(f <= np.minimum(box[2:], room[moved]) + 1e-4)
    grid = float(env.levels[level, 2])
    on_grid = np.abs(f / grid - np.round(f / grid)) < 1e-3
    at_edge = np.abs(np.abs(f) - room[moved]) < 1e-4          # clipped to the screen's room
    assert np.all(on_grid | at_edge)


def test_focus_box_draws_that_share_of_swipe_ends_from_it(tap_env):
    """For swipes the focus box holds the end point: that share of the swipes end in it (to the
    level's grid), every swipe still starts and ends on the screen, and an up-swipe too long to
    end in a box at the bottom ends as low as it can."""
    from l2m_jax import env as env_lib
    plain_cfg = env_lib.default_config()
    plain_cfg.operator = "swipe"
    plain_env = env_lib.TouchEnv(plain_cfg)
    cfg = env_lib.default_config()
    cfg.operator = "swipe"
    box = (-35.0, -80.0, 35.0, -40.0)
    cfg.target.focus_prob = 0.5
    cfg.target.focus_box_mm = box
    env = env_lib.TouchEnv(cfg)
    keys = jax.random.split(jax.random.PRNGKey(3), 1024)
    level = len(env.levels) - 1
    start, _, end = map(np.asarray, jax.jit(jax.vmap(lambda k: env._sample_task(k, level)))(keys))
    start0, _, end0 = map(np.asarray,
                          jax.jit(jax.vmap(lambda k: plain_env._sample_task(k, level)))(keys))
    room = np.asarray(env.screen.half_mm) - cfg.swipe.region_radius_mm - cfg.target.margin_mm
    for p in (start, end):
        assert np.all(np.abs(p) <= room + 1e-4)
    np.testing.assert_allclose(np.linalg.norm(end - start, axis=1),
                               np.linalg.norm(end0 - start0, axis=1), atol=1e-4)   # same swipes
    moved = np.any(start != start0, axis=1)
    assert 0.40 < moved.mean() < 0.60
    half_grid = float(env.levels[level, 2]) / 2 + 1e-3
    up = (end - start)[:, 1] > 0
    low = moved & ~up                       # down, left, right: the box is always within reach
    assert low.sum() > 300
    assert np.all(end[low, 1] <= box[3] + half_grid)
    assert np.all(np.abs(end[low, 0]) <= min(box[2], room[0]) + half_grid)
    # up-swipes so long that even the lowest end they can have lies above the box
    long_up = moved & up & ((end - start)[:, 1] > room[1] + box[3] + 1.0)
    assert long_up.sum() > 20
    np.testing.assert_allclose(start[long_up, 1], -room[1], atol=half_grid)   # as low as it fits


@pytest.mark.parametrize("prob,box,message", [
    (1.5, (-10.0, -10.0, 10.0, 10.0), "must be in"),
    (0.5, None, "needs target.focus_box_mm"),
    (0.5, (10.0, -10.0, -10.0, 10.0), "x0 <= x1"),
    (0.5, (-10.0, 200.0, 10.0, 300.0), "off the"),
])
def test_focus_box_errors_name_the_setting(prob, box, message):
    from l2m_jax import env as env_lib
    cfg = env_lib.default_config()
    cfg.target.focus_prob = prob
    cfg.target.focus_box_mm = box
    with pytest.raises(ValueError, match=message):
        env_lib.TouchEnv(cfg)


def _run_script(script: str) -> dict:
    """Run ``script`` in a fresh CPU-only interpreter (a crash of MuJoCo Warp's kernels then
    fails the test, not the session) and return the JSON it prints after ``RESULT ``."""
    import json
    import os
    import subprocess
    import sys
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    res = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, timeout=1800)
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("RESULT ")), None)
    assert res.returncode == 0 and line, res.stdout[-2000:] + res.stderr[-3000:]
    return json.loads(line[len("RESULT "):])


WARP_PARITY = r"""
import json
import jax, jax.numpy as jnp, numpy as np
from l2m_jax import env as env_lib, jax_setup
jax_setup.enable_compilation_cache()
n, steps, tips = 8, 40, {}
for impl in ("jax", "warp"):
    c = env_lib.default_config(); c.scene.hand = "locked"; c.noise.enabled = False; c.impl = impl
    e = env_lib.TouchEnv(c)
    s = jax.jit(jax.vmap(e.reset))(jax.random.split(jax.random.PRNGKey(0), n))
    step = jax.jit(jax.vmap(e.step))
    a = 0.3 * jax.random.uniform(jax.random.PRNGKey(1), (n, e.action_size), minval=-1, maxval=1)
    out, ended = [], 0
    for _ in range(steps):
        s = step(s, a)
        out.append(np.asarray(s.info["tip_pos"])); ended += int(np.asarray(s.done).sum())
    tips[impl] = (np.stack(out), ended)
diff = np.abs(tips["jax"][0] - tips["warp"][0]).max()
print("RESULT", json.dumps({"max_diff_m": float(diff), "ended": [tips[i][1] for i in tips],
                            "finite": bool(np.isfinite(tips["warp"][0]).all())}))
"""


@pytest.mark.skipif(not __import__("l2m_jax._mjx", fromlist=["x"]).WARP_AVAILABLE,
                    reason="warp-lang is not installed (the `warp` extra)")
def test_warp_implementation_steps_the_env_as_jax_does():
    """``env.impl = "warp"`` on the CPU (the `warp` extra): 8 worlds, 40 control steps of random
    muscle commands, episodes ending and restarting on the way, no touch of the phone. The
    fingertip follows the jax implementation's to well under a micrometre (4e-7 m measured).
    Before the env merged states with MJX's ``Data.where`` this raised an UnexpectedTracerError,
    and data made from the dense-Jacobian model let warp write past its buffers (heap
    corruption): a subprocess, so that such a crash fails this test instead of the session.
    Steps in contact: the next test."""
    got = _run_script(WARP_PARITY)
    assert got["finite"] and got["ended"][0] == got["ended"][1] > 0, got
    assert got["max_diff_m"] < 1e-5, got


WARP_CONTACT = r"""
import json
import jax, jax.numpy as jnp, numpy as np
from l2m_jax import env as env_lib, jax_setup, policy
from l2m_jax.train import ppo
jax_setup.enable_compilation_cache()
n, steps = 8, 24
pol = policy.load("checkpoints/tap_normal.npz")

def make(impl, worlds=None, naconmax=None):
    c = env_lib.default_config(); c.scene.hand = "locked"; c.noise.enabled = False
    c.curriculum.start_level = 6; c.impl = impl; c.naconmax = naconmax
    c.scene.iterations, c.scene.ls_iterations = 20, 40     # converged contact (see docstring)
    return env_lib.TouchEnv(c, worlds=worlds)

def run(e, actions=None):
    s = jax.jit(jax.vmap(e.reset))(jax.random.split(jax.random.PRNGKey(0), n))
    step = jax.jit(jax.vmap(e.step))
    tips, acts, contact, over = [], [], 0, 0.0
    for i in range(steps):
        a = (jnp.asarray(np.stack([pol(np.asarray(o)) for o in np.asarray(s.obs)]))
             if actions is None else actions[i])
        s = step(s, a); acts.append(a)
        tips.append(np.asarray(s.info["tip_pos"])); contact += int(np.asarray(s.info["contact"]).sum())
        over = max(over, float(np.asarray(s.info["contact_overflow"]).max()))
    return np.stack(tips), acts, contact, over

ref, acts, contact_jax, over_jax = run(make("jax"))
sized = make("warp", worlds=n)
tips, _, contact_warp, over_sized = run(sized, acts)
_, _, _, over_small = run(make("warp", naconmax=1), acts)
pc = ppo.default_config(); pc.update(dict(num_envs=16, batch_size=16, num_minibatches=2))
try:
    ppo.Trainer(make("warp"), pc)
    refused = False
except ValueError as err:
    refused = "worlds=16" in str(err)
print("RESULT", json.dumps({
    "max_diff_m": float(np.abs(tips - ref).max()), "contact_steps": [contact_jax, contact_warp],
    "naconmax": sized.naconmax, "per_world": sized.contacts_per_world,
    "overflow": [over_jax, over_sized, over_small], "trainer_refused": refused}))
"""


@pytest.mark.skipif(not __import__("l2m_jax._mjx", fromlist=["x"]).WARP_AVAILABLE,
                    reason="warp-lang is not installed (the `warp` extra)")
def test_warp_in_contact_follows_jax_and_reports_contact_overflow():
    """Warp in contact with the phone, and its shared contact buffer. The shipped tap policy
    taps in 8 worlds under jax; its actions are replayed under warp. With the solver run to
    convergence (20 Newton / 40 line-search iterations: jax at 20 and at 100 agree exactly
    on this replay) warp's fingertip follows jax's to well under a millimetre, with contact in
    both. (At the training setting, 4 / 8, neither has converged in contact and the two part
    by up to 7 mm from the fingertip's impact: docs/gpu.md.) ``TouchEnv(worlds=8)`` sizes the buffer to 8 x the
    scene's 2 contacts and never overflows; a buffer of 1 slot overflows and the step says so
    in ``info["contact_overflow"]`` (the trainer stops on it); a trainer of 16 envs refuses
    an env sized for fewer."""
    got = _run_script(WARP_CONTACT)
    assert got["per_world"] == 2 and got["naconmax"] == 16, got
    assert got["contact_steps"][0] > 0 and got["contact_steps"][1] > 0, got
    assert got["max_diff_m"] < 5e-4, got
    assert got["overflow"] == [0.0, 0.0, 1.0], got
    assert got["trainer_refused"], got


def test_naconmax_is_sized_for_warp_only(tap_env):
    """The contact buffer size: MuJoCo Warp's default without ``worlds``, ``worlds`` x the
    per-world count with it, ``env.naconmax`` over both; nothing under jax (whose contact
    arrays are per world). The scene's per-world count is its two contact pairs."""
    from l2m_jax import env as env_lib
    cfg = env_lib.default_config()
    assert env_lib._naconmax(cfg, 4096, 2) is None
    cfg.impl = "warp"
    assert env_lib._naconmax(cfg, None, 2) is None
    assert env_lib._naconmax(cfg, 4096, 2) == 8192
    cfg.naconmax = 100
    assert env_lib._naconmax(cfg, 4096, 2) == 100
    cfg.naconmax = None
    with pytest.raises(ValueError, match="worlds"):
        env_lib._naconmax(cfg, 0, 2)
    assert env_lib.max_contacts(tap_env.mj_model) == tap_env.contacts_per_world == 2
    assert tap_env.naconmax is None
