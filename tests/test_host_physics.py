"""Physics on the host (``env.impl="cpu"``): a batch steps exactly as MuJoCo steps each world,
threads or not; an unstable world comes back as NaN; the environment on it follows the CPU
replay's trajectory; PPO trains through it."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from l2m_jax import host_physics, policy as policy_lib, scene
from l2m_jax.runner import Runner, Task
from policies import write_policy
from test_runner import C, _env_noise
from test_training import easy_configs

N_SUB = 5


@pytest.fixture(scope="module")
def locked():
    model = scene.cpu_model(scene.SceneConfig(hand="locked"))
    return model, scene.scene_index(model)


def _batch(model, idx, n, seed=0):
    """``n`` worlds near the start pose, moving, with random controls and warm starts."""
    rng = np.random.default_rng(seed)
    qpos = idx.start_qpos + rng.normal(0, 0.02, (n, model.nq))
    qvel = rng.normal(0, 0.2, (n, model.nv))
    act = rng.uniform(0.0, 0.3, (n, model.na))
    warm = rng.normal(0, 0.1, (n, model.nv))
    ctrl = rng.uniform(0.0, 1.0, (n, model.nu))
    return qpos, qvel, act, warm, ctrl


def _mujoco(model, idx, qpos, qvel, act, warm, ctrl):
    """The same worlds stepped one by one, each in a fresh MjData."""
    out = {k: [] for k in host_physics.OUTPUTS}
    for i in range(len(qpos)):
        d = mujoco.MjData(model)
        d.qpos[:], d.qvel[:], d.act[:], d.qacc_warmstart[:], d.ctrl[:] = (
            qpos[i], qvel[i], act[i], warm[i], ctrl[i])
        for _ in range(N_SUB):
            mujoco.mj_step(model, d)
        for k, v in zip(host_physics.OUTPUTS, (d.qpos, d.qvel, d.act, d.qacc_warmstart,
                                                d.site_xpos[idx.fingertip_site],
                                                d.actuator_force)):
            out[k].append(v.astype(np.float32))
    return [np.asarray(out[k]) for k in host_physics.OUTPUTS]


def test_a_batch_steps_as_mujoco_steps_each_world_with_or_without_threads(locked):
    model, idx = locked
    x = _batch(model, idx, 9)
    want = _mujoco(model, idx, *x)
    for threads in (1, 2, 3):
        got = host_physics.HostPhysics(model, N_SUB, idx.fingertip_site, threads=threads).step(*x)
        for k, g, w in zip(host_physics.OUTPUTS, got, want):
            np.testing.assert_array_equal(g, w, err_msg=f"{k}, {threads} threads")
    # the worlds moved: this is not a comparison of unchanged inputs
    assert np.abs(want[0] - x[0].astype(np.float32)).max() > 1e-4


def test_from_jax_under_vmap_and_jit_it_is_the_same_step(locked):
    model, idx = locked
    x = _batch(model, idx, 4, seed=1)
    host = host_physics.HostPhysics(model, N_SUB, idx.fingertip_site, threads=2)
    want = host.step(*x)
    got = jax.jit(jax.vmap(host))(*(jnp.asarray(v, jnp.float32) for v in x))
    for k, g, w in zip(host_physics.OUTPUTS, got, want):
        assert g.shape == w.shape and g.dtype == jnp.float32
        # (the float32 inputs differ from the float64 ones in their last bits)
        np.testing.assert_allclose(np.asarray(g), w, atol=2e-3, rtol=1e-3, err_msg=k)
    one = jax.jit(host)(*(jnp.asarray(v[0], jnp.float32) for v in x))
    assert one[0].shape == (model.nq,)
    np.testing.assert_array_equal(np.asarray(one[0]), np.asarray(got[0][0]))


def test_an_unstable_world_comes_back_as_nan_and_the_others_as_stepped(locked):
    model, idx = locked
    qpos, qvel, act, warm, ctrl = _batch(model, idx, 4, seed=2)
    qvel[1, 0] = 1e30                       # MuJoCo resets this world and warns
    host = host_physics.HostPhysics(model, N_SUB, idx.fingertip_site, threads=2)
    for _ in range(2):                      # the same MjData, twice: each time detected
        got = host.step(qpos, qvel, act, warm, ctrl)
        assert np.isnan(got[0][1]).all() and np.isnan(got[4][1]).all()
        assert np.isfinite(got[0][[0, 2, 3]]).all()
    want = _mujoco(model, idx, qpos[[0]], qvel[[0]], act[[0]], warm[[0]], ctrl[[0]])
    np.testing.assert_array_equal(got[0][0], want[0][0])


def test_a_wrong_shape_is_named(locked):
    model, idx = locked
    qpos, qvel, act, warm, ctrl = _batch(model, idx, 2)
    host = host_physics.HostPhysics(model, N_SUB, idx.fingertip_site, threads=1)
    with pytest.raises(ValueError, match=r"ctrl has shape \(2, 3\)"):
        host.step(qpos, qvel, act, warm, ctrl[:, :3])


def test_the_environment_on_host_physics_follows_the_cpu_replay(tmp_path):
    """Scripted commands and the environment's own noise draws: the environment stepping CPU
    MuJoCo on the host and the CPU replay run the same physics (the replay's model, double
    precision), so their joint angles agree to the float32 the state crosses JAX in, far
    closer than MJX's (tests/test_runner.py compares touch points within a grid pitch)."""
    from l2m_jax import env as env_lib
    pol = policy_lib.load(write_policy(tmp_path / "tap.npz", hand="locked", constant=C))
    runner = Runner({"tap": pol})
    cfg = env_lib.default_config()
    cfg.scene.hand = "locked"
    cfg.impl = "cpu"
    env = env_lib.TouchEnv(cfg)
    state = jax.jit(env.reset)(jax.random.PRNGKey(7))
    n = 40
    draws = _env_noise(state.info["rng"], n, (env.action_size,))
    task = Task("tap", tuple(np.asarray(state.info["target_mm"]).tolist()),
                float(state.info["width_mm"]))
    traj, _, _ = runner.run(task, noise_draws=lambda k: draws[k], max_steps=n,
                            stop_on_success=False)
    step = jax.jit(env.step)
    action = jnp.full((env.action_size,), C)
    worst = 0.0
    for k in range(len(traj.t)):
        state = step(state, action)
        if float(state.done):               # the episode ended (and restarted): stop here
            break
        worst = max(worst, float(np.abs(np.asarray(state.data.qpos) - traj.qpos[k]).max()))
        np.testing.assert_allclose(np.asarray(state.info["tip_pos"]), traj.tip[k], atol=1e-4)
    assert k >= 20, "the episode ended before the comparison said anything"
    assert worst < 1e-3, worst
    # and the hand did move: the comparison is not of a body at rest
    assert np.abs(traj.qpos[k] - traj.qpos[0]).max() > 0.01


def test_ppo_raises_the_return_of_an_easy_task_on_host_physics(tmp_path):
    from l2m_jax import env as env_lib
    from l2m_jax.train import ppo
    e, p = easy_configs(["env.impl=\"cpu\""])
    env = env_lib.TouchEnv(e)
    p.total_steps = 200 * ppo.steps_per_iteration(p)
    rows = []
    out = ppo.train(env, p, tmp_path / "run", progress=rows.append)
    ret = np.array([r["mean_return"] for r in rows if np.isfinite(r["mean_return"])])
    k = max(len(ret) // 5, 1)
    assert out["iterations"] >= 200
    assert ret[-k:].mean() > ret[:k].mean() + 40, (ret[:k].mean(), ret[-k:].mean())


def test_an_episode_leaning_on_the_bounds_ends_as_a_failure_with_the_early_charge():
    """``env.reward.end_at_limit`` in the environment's step (host physics, for a quick compile):
    below the rest pose's nearness (0.17) the first step ends the episode as a failure, charged
    the terminal and more (the skipped steps), and is counted in ``ep_limit_end``; at a
    threshold no posture of a few steps reaches, nothing ends. ``end_past_range_deg`` (5 deg,
    beside the 0.9 threshold): the rest pose runs on, the wrist's deviation put 10 deg past
    its range ends the episode at the next step, though the posture's mean nearness stays low."""
    from l2m_jax import env as env_lib, measures
    rewards = {}
    for end in (None, 0.1, 0.9):
        cfg = env_lib.default_config()
        cfg.scene.hand = "locked"
        cfg.impl = "cpu"
        cfg.reward.end_at_limit = end
        cfg.reward.end_past_range_deg = 5.0 if end == 0.9 else None
        env = env_lib.TouchEnv(cfg)
        state = jax.jit(env.reset)(jax.random.PRNGKey(3))
        step = jax.jit(env.step)
        action = jnp.zeros((env.action_size,))
        start = state
        state = step(state, action)
        rewards[end] = float(state.reward)
        if end == 0.1:
            assert float(state.done) == 1.0 and float(state.info["ep_limit_end"]) == 1.0
            assert float(state.info["ep_success"]) == 0.0
        else:
            for _ in range(4):
                assert float(state.done) == 0.0 and float(state.info["ep_limit_end"]) == 0.0
                state = step(state, action)
        if end == 0.9:
            adr, lo, hi, names = measures.posture_joints(env.mj_model)
            i = names.index("deviation_r")
            q = start.data.qpos.at[adr[i]].set(hi[i] + np.radians(10.0))
            pushed = step(start.replace(data=start.data.replace(qpos=q)), action)
            assert float(pushed.info["range_excess_deg"]) > 5.0
            assert float(pushed.done) == 1.0 and float(pushed.info["ep_limit_end"]) == 1.0
            assert float(pushed.reward) < rewards[None] - 1000.0
    assert rewards[0.9] == pytest.approx(rewards[None])
    assert rewards[0.1] < rewards[None] - 1000.0, rewards
