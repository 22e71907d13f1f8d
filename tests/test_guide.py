"""The posture guide (l2m_jax.guide) and its reward term: the blend of the table's postures, the
shipped table's geometry (each posture puts the fingertip over its point, the bottom band in the
other shoulder configuration), the term in the environment (chained episodes only, the mean
joint distance over the scale), and bad tables refused by name."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from l2m_jax import config as config_lib
from l2m_jax import guide, measures, reward, scene, task, touch


@pytest.fixture(scope="module")
def model():
    return scene.cpu_model(config_lib.scene_config(config_lib.default_config()))


def _table(model, tmp_path, points=((-20.0, 40.0), (20.0, -50.0)), **change):
    """A guide table for the default scene: the start pose with the elbow 20 deg more flexed at
    the first point and the shoulder's elevation plane 30 deg lower at the second."""
    idx = scene.scene_index(model)
    jid = {n: model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]
           for n in ("elbow_flexion_r", "elv_angle_r")}
    qpos = np.tile(idx.start_qpos, (2, 1))
    qpos[0, jid["elbow_flexion_r"]] += np.radians(20.0)
    qpos[1, jid["elv_angle_r"]] -= np.radians(30.0)
    from l2m_jax import control, rest
    act = np.tile(control.control_map(rest.rest_u(
        config_lib.scene_config(config_lib.default_config()), "hold")), (2, 1))
    arrays = {"qpos": qpos, "act": act, "points_mm": np.asarray(points), **change}
    arrays = {k: v for k, v in arrays.items() if v is not None}
    path = tmp_path / "guide.npz"
    np.savez(path, **arrays)
    return path, qpos


def test_the_guide_posture_is_the_nearest_points_far_from_the_others_and_a_blend_between():
    points = np.array([[0.0, 0.0], [60.0, 0.0]])
    q = np.array([[0.0, 1.0], [1.0, -1.0]])
    np.testing.assert_allclose(guide.posture_for(np.array([0.0, 0.0]), points, q, 10.0), q[0],
                               atol=1e-7)
    np.testing.assert_allclose(guide.posture_for(np.array([55.0, 3.0]), points, q, 10.0), q[1],
                               atol=1e-4)
    mid = guide.posture_for(np.array([30.0, 0.0]), points, q, 10.0)
    np.testing.assert_allclose(mid, q.mean(0), atol=1e-9)
    # Gaussian weights: 20 mm from the first point, 40 from the second
    w = np.exp(-np.array([20.0, 40.0]) ** 2 / 200.0)
    np.testing.assert_allclose(guide.posture_for(np.array([20.0, 0.0]), points, q, 10.0),
                               w @ q / w.sum(), rtol=1e-9)
    # far outside every point: still finite (no 0 / 0), the nearest point's posture
    far = guide.posture_for(jnp.asarray([5000.0, 0.0]), jnp.asarray(points), jnp.asarray(q),
                            10.0, xp=jnp)
    np.testing.assert_allclose(np.asarray(far), q[1], atol=1e-6)
    assert float(guide.deviation(np.array([0.1, 0.8]), q[0])) == pytest.approx(0.15)


def test_the_shipped_table_puts_the_fingertip_over_each_point_with_the_joints_in_range():
    """mjcf/guide_postures/flat_locked.npz (experiments.start_postures --grid 4 8 --above-mm 3):
    a posture for every point of the 4 x 8 grid over the screen, the fingertip 3 mm over it,
    the chosen joints >= 10 deg inside their ranges, and the bottom band in the configuration
    the shipped policies do not use (elevation plane far below the rest pose's)."""
    cfg = config_lib.default_config()
    cfg.scene.hand = "locked"
    sc = config_lib.scene_config(cfg)
    m = scene.cpu_model(sc)
    points, q = guide.load(guide.default_path("flat", "locked"), m)
    assert points.shape == (32, 2) and len(np.unique(points[:, 0])) == 4
    with np.load(guide.default_path("flat", "locked")) as f:
        qpos = f["qpos"]
    idx = scene.scene_index(m)
    screen = touch.Screen.from_scene(idx, sc.phone)
    d = mujoco.MjData(m)
    for p, row in zip(points, qpos):
        d.qpos[:] = row
        mujoco.mj_kinematics(m, d)
        goal = task.phone_mm_to_world(p, screen) + screen.rot[:, 2] * (0.006 + 0.003)
        assert np.linalg.norm(d.site_xpos[idx.fingertip_site] - goal) * 1000 < 0.5
    adr, lo, hi, names = measures.posture_joints(m)
    assert np.degrees(np.minimum(q - lo, hi - q)).min() > 9.9
    elv = np.degrees(q[:, names.index("elv_angle_r")])
    rest_elv = np.degrees(idx.start_qpos[adr][names.index("elv_angle_r")])
    bottom = points[:, 1] < -34.0
    assert bottom.sum() == 8 and elv[bottom].max() < rest_elv - 20.0


def test_bad_tables_are_refused_by_name(model, tmp_path):
    with pytest.raises(FileNotFoundError, match="guide postures .*not found.*start_postures"):
        guide.load(tmp_path / "none.npz", model)
    path, _ = _table(model, tmp_path, points_mm=None)
    with pytest.raises(ValueError, match="no points_mm"):
        guide.load(path, model)
    path, _ = _table(model, tmp_path, points=((0.0, 0.0),))
    with pytest.raises(ValueError, match=r"points_mm has shape \(1, 2\)"):
        guide.load(path, model)
    path, _ = _table(model, tmp_path, points=((0.0, np.nan), (1.0, 1.0)))
    with pytest.raises(ValueError, match="not finite"):
        guide.load(path, model)


def test_the_term_counts_in_chained_episodes_only_as_the_mean_joint_distance(model, tmp_path):
    from l2m_jax import env as env_lib
    path, qpos = _table(model, tmp_path)
    cfg = env_lib.default_config()
    assert env_lib.TouchEnv(cfg)._guide is None            # weight 0: no table read
    cfg.reward.w_posture_guide = 2.0
    cfg.reward.guide_postures = str(tmp_path / "missing.npz")
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        env_lib.TouchEnv(cfg)
    cfg.reward.guide_postures = str(path)
    env = env_lib.TouchEnv(cfg)
    state = env.reset(jax.random.PRNGKey(0))
    assert not bool(state.info["chained"])
    adr = measures.posture_joints(model)[0]
    info = {**state.info, "target_mm": jnp.asarray([-20.0, 40.0])}
    q_now = np.asarray(state.data.qpos)
    assert float(env._guide_deviation(state.data.qpos, info, jnp.int32(0))) == 0.0   # from rest
    info["chained"] = jnp.bool_(True)
    dev = float(env._guide_deviation(state.data.qpos, info, jnp.int32(0)))
    # the second point is 98 mm from the target (weight ~1e-21): the first point's posture
    assert dev == pytest.approx(np.abs(q_now[adr] - qpos[0][adr]).mean(), rel=1e-4)
    assert dev > np.radians(20.0) / 7 * 0.5
    at_guide = jnp.asarray(q_now).at[adr].set(jnp.asarray(qpos[0][adr]))
    assert float(env._guide_deviation(at_guide, info, jnp.int32(0))) < 1e-6
    # a swipe's goal during contact is its end point
    info["end_mm"] = jnp.asarray([20.0, -50.0])
    dev_end = float(env._guide_deviation(state.data.qpos, info, jnp.int32(1)))
    assert dev_end == pytest.approx(np.abs(q_now[adr] - qpos[1][adr]).mean(), rel=1e-4)
    # the raw term: minus the distance over the scale, capped at 1; weighted from stage 1
    raw = reward.terms(jnp.float32(0.0), jnp.zeros(4), jnp.bool_(False), jnp.zeros(3),
                       cfg.reward, None, jnp.float32(dev))
    assert float(raw["posture_guide"]) == pytest.approx(-dev / np.radians(30.0), rel=1e-5)
    capped = reward.terms(jnp.float32(0.0), jnp.zeros(4), jnp.bool_(False), jnp.zeros(3),
                          cfg.reward, None, jnp.float32(2.0))
    assert float(capped["posture_guide"]) == -1.0
    w = reward.weights(cfg.reward, "tap")
    assert w["posture_guide"] == 2.0
    _, weighted, _ = reward.combine(raw, jnp.int32(1), w, 1.0)
    assert float(weighted["posture_guide"]) == pytest.approx(2.0 * float(raw["posture_guide"]))
    # off for the episodes from rest too when guide_chained_only is false
    cfg.reward.guide_chained_only = False
    env_all = env_lib.TouchEnv(cfg)
    info["chained"] = jnp.bool_(False)
    assert float(env_all._guide_deviation(state.data.qpos, info, jnp.int32(0))) == \
        pytest.approx(dev, rel=1e-6)


def test_a_chained_restart_marks_the_episode_chained(tap_env):
    """``info["chained"]``: False after a reset, True after a success continued in place, False
    after a success restarted from rest."""
    state = tap_env.reset(jax.random.PRNGKey(3))
    done, success = jnp.bool_(True), jnp.bool_(True)
    prob = tap_env.config.chain_prob
    seen = set()
    for k in range(12):
        s = tap_env._maybe_restart(state, done, success, jax.random.PRNGKey(10 + k),
                                   jax.random.PRNGKey(100 + k))
        chained = bool(s.info["chained"])
        expect = float(jax.random.uniform(jax.random.PRNGKey(100 + k))) < prob
        assert chained == expect
        seen.add(chained)
    assert seen == {True, False}
