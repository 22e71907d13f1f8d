"""The CPU runner: agrees with the MJX environment (same policy, same noise draws: same touch
point within a grid pitch), and reports what it did."""

import jax
import numpy as np
import pytest

from l2m_jax import noise, policy as policy_lib, touch
from l2m_jax.runner import MUJOCO_SOLVER, Runner, Task
from policies import write_policy

C = -0.1    # scripted policy: relax every driven muscle a little each step: the hand drops


@pytest.fixture(scope="module")
def scripted(tmp_path_factory):
    path = write_policy(tmp_path_factory.mktemp("p") / "tap.npz", hand="full", constant=C)
    return policy_lib.load(path)


def _env_noise(rng_key, n_steps, shape):
    """The standard-normal draws the environment makes in its first ``n_steps`` steps."""
    draws = []
    key = rng_key
    for _ in range(n_steps):
        key, k_noise, _, _ = jax.random.split(key, 4)
        z_sdn, z_cn = noise.draw(k_noise, shape)
        draws.append((np.asarray(z_sdn, np.float64), np.asarray(z_cn, np.float64)))
    return draws


def test_rest_state_matches_the_environment(tap_env, scripted):
    r = Runner({"tap": scripted})
    s = r.rest_state()
    np.testing.assert_allclose(s.qpos, np.asarray(tap_env._rest.qpos), atol=1e-6)
    np.testing.assert_allclose(s.act, np.asarray(tap_env._rest.act), atol=1e-6)
    np.testing.assert_allclose(s.u, tap_env.rest_u, atol=1e-6)


def test_runner_and_mjx_touch_the_same_point(tap_env, batched, single_step, scripted):
    """Scripted commands and the same noise draws: CPU MuJoCo and MJX touch down on the same
    step at the same sensed point. The task is the last curriculum level's (no tolerance, as on
    the CPU); a touch-down on the target is a success, which ends MJX's episode (and restarts
    it) on that step: then both must call it a success there."""
    from l2m_jax import curriculum
    last = len(tap_env.levels) - 1
    runner = Runner({"tap": scripted})
    reset, _ = batched
    a = tap_env.action_size
    found = None
    for seed in range(12):                         # a noise sequence under which the hand lands
        state = jax.tree_util.tree_map(lambda x: x[0], reset(
            jax.random.split(jax.random.PRNGKey(1000 + seed), 4)))
        state = state.replace(info={**state.info, "task_level": state.info["task_level"] * 0 + last})
        draws = _env_noise(state.info["rng"], 80, (a,))
        tol = curriculum.difficulty(tap_env.levels, state.info["task_level"]).tolerance_mm
        t = Task("tap", tuple(np.asarray(state.info["target_mm"]).tolist()),
                 float(state.info["width_mm"]), tolerance_mm=float(tol))
        traj, _, out = runner.run(t, noise_draws=lambda k: draws[k], max_steps=80,
                                  stop_on_success=False)
        # a clean landing: the fingertip does not bounce (rise > 1 mm in a step) before it
        # touches down. An impact of the hand on something else first sends float32
        # MJX and float64 MuJoCo apart by millimetres within a few steps, a step's difference
        # in the touch-down, which is not what this test compares.
        if out.first_down_step is not None and out.first_down_step < 60 and \
                np.diff(traj.tip[:out.first_down_step + 1, 2]).max() < 1e-3:
            found = (state, out)
            break
    assert found is not None, "no noise sequence made the scripted hand touch the screen"
    state, out = found
    action = jax.numpy.full((a,), C)
    for k in range(out.first_down_step + 1):
        state = single_step(state, action)
        assert float(state.done) == 0.0 or k == out.first_down_step
    if out.success_step == out.first_down_step:    # a success: MJX's episode ended there too
        assert float(state.done) == 1.0 and float(state.info["ep_success"]) == 1.0
        return
    assert bool(state.info["contact"]), "MJX did not touch down on the same step"
    # the environment's sensed point for this step
    tip = np.asarray(state.info["tip_pos"])
    t = touch.sense(tip, 0.006, tap_env.screen, False, np.zeros(2), 1.0)
    assert bool(t.in_contact)
    np.testing.assert_allclose(np.asarray(t.point_mm), out.first_down_mm, atol=tap_env.phone.grid_mm)


def test_trajectory_and_outcome(scripted):
    r = Runner({"tap": scripted})
    traj, end, out = r.run(Task("tap", (0.0, 0.0), 10.0), noise_on=False, max_steps=40,
                           stop_on_success=False)
    n = len(traj.t)
    assert n == out.steps and traj.tip.shape == (n, 3) and traj.qpos.shape == (n, r.index.nq)
    assert traj.act.shape == (n, r.index.nu) and traj.force.shape == (n, r.index.nu)
    assert out.reason in ("timeout", "out_of_bounds")
    np.testing.assert_allclose(end.u[r.index.masked], r.index.mask_u[r.index.masked])
    if out.first_down_step is not None:
        assert traj.touch_down[out.first_down_step]


def test_unknown_operator_is_an_error(scripted):
    r = Runner({"tap": scripted})
    with pytest.raises(KeyError, match="no policy for operator 'swipe'"):
        r.run(Task("swipe", (0.0, 0.0), 10.0, end_mm=(0.0, 30.0)))


def test_each_policy_observes_its_own_layout(tmp_path):
    """A tap policy trained with ``obs_goal_offset`` beside a swipe policy without it: the runner
    gives each the observation it was trained on (the layout its file records) and runs both."""
    tap = policy_lib.load(write_policy(tmp_path / "tap.npz", goal_offset=True))
    swipe = policy_lib.load(write_policy(tmp_path / "swipe.npz", operator="swipe"))
    assert tap.obs_size == swipe.obs_size + 3
    r = Runner({"tap": tap, "swipe": swipe})
    assert r.layouts["tap"] == tap.meta["obs_layout"] and list(r.layouts["tap"])[-1] == "goal_offset"
    assert r.layouts["swipe"] == swipe.meta["obs_layout"] and "goal_offset" not in r.layouts["swipe"]
    for t in (Task("tap", (0.0, 0.0), 10.0), Task("swipe", (0.0, 0.0), 10.0, end_mm=(0.0, 30.0))):
        traj, _, out = r.run(t, noise_on=False, max_steps=5, stop_on_success=False)
        assert out.steps == 5 and np.all(np.isfinite(traj.tip))


def test_each_operator_replays_at_the_solver_it_was_trained_with(tmp_path):
    """Taps trained at 4 / 8 beside a swipe trained at 8 / 16 (the shipped pair): one runner
    takes both and steps each operator at its own setting, one after the other in a chain;
    ``solver=`` puts every operator at the override; another hand model is still refused."""
    tap = policy_lib.load(write_policy(tmp_path / "tap.npz"))
    swipe = policy_lib.load(write_policy(tmp_path / "swipe.npz", operator="swipe",
                                         solver={"iterations": 8, "ls_iterations": 16}))
    r = Runner({"tap": tap, "swipe": swipe})
    assert r.solvers["tap"]["iterations"] == 4 and r.solvers["swipe"]["iterations"] == 8
    state = None
    for t, want in ((Task("tap", (0.0, 0.0), 10.0), (4, 8)),
                    (Task("swipe", (0.0, 0.0), 10.0, end_mm=(0.0, 30.0)), (8, 16)),
                    (Task("tap", (0.0, 0.0), 10.0), (4, 8))):
        traj, state, out = r.run(t, state, noise_on=False, max_steps=3, stop_on_success=False)
        assert (r.model.opt.iterations, r.model.opt.ls_iterations) == want
        assert out.steps == 3 and np.all(np.isfinite(traj.tip))
    conv = Runner({"tap": tap, "swipe": swipe}, solver=MUJOCO_SOLVER)
    assert conv.solvers["tap"] == conv.solvers["swipe"] == MUJOCO_SOLVER
    conv.run(Task("swipe", (0.0, 0.0), 10.0, end_mm=(0.0, 30.0)), noise_on=False, max_steps=1)
    assert (conv.model.opt.iterations, conv.model.opt.ls_iterations) == (100, 50)
    full = policy_lib.load(write_policy(tmp_path / "full.npz", hand="locked", operator="swipe"))
    with pytest.raises(ValueError, match="scene.hand"):
        Runner({"tap": tap, "swipe": full})


def test_solver_override_replays_with_mujocos_converged_solver(scripted):
    """``Runner(solver=MUJOCO_SOLVER)``: the CPU model gets MuJoCo's default solver (100 / 50
    iterations, 1e-8) instead of the policy's training setting (4 / 8, 1e-6); the policy's own
    config stays as it was, an unknown entry is refused by name, and on a joint pressed against
    its range the converged solver holds the limit at least as well as the training one."""
    trained = Runner({"tap": scripted})
    conv = Runner({"tap": scripted}, solver=MUJOCO_SOLVER)
    assert (trained.model.opt.iterations, trained.model.opt.ls_iterations) == (4, 8)
    assert (conv.model.opt.iterations, conv.model.opt.ls_iterations) == (100, 50)
    assert conv.model.opt.tolerance == 1e-8 and scripted.env_config["scene"]["iterations"] == 4
    with pytest.raises(ValueError, match="unknown entries.*'timestep'"):
        Runner({"tap": scripted}, solver={"timestep": 0.001})
    from l2m_jax import measures
    excess = []
    for r in (trained, conv):
        traj, _, _ = r.run(Task("tap", (0.0, 0.0), 10.0), noise_on=False, max_steps=40,
                           stop_on_success=False)
        excess.append(measures.range_excess(traj.qpos, r.joint_ranges)[0])
    assert excess[1] <= excess[0] + 0.5, excess
