"""Start postures (l2m_jax.starts): a fresh training episode begins from one of them with the
configured probability, at the stored posture, activations and control state, with MJX's
kinematics equal to CPU MuJoCo's there; bad sets are refused by name."""

import jax
import mujoco
import numpy as np
import pytest

from l2m_jax import config as config_lib
from l2m_jax import control, rest, scene, starts


@pytest.fixture(scope="module")
def model():
    return scene.cpu_model(config_lib.scene_config(config_lib.default_config()))


def _postures(model, tmp_path, name="set.npz", **change):
    """Two postures: the start pose with the elbow 10 deg more and 10 deg less flexed, held by
    the rest activations (``change`` replaces arrays before writing)."""
    idx = scene.scene_index(model)
    elbow = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                                "elbow_flexion_r")]
    qpos = np.tile(idx.start_qpos, (2, 1))
    qpos[0, elbow] += np.radians(10.0)
    qpos[1, elbow] -= np.radians(10.0)
    act = np.tile(control.control_map(rest.rest_u(
        config_lib.scene_config(config_lib.default_config()), "hold")), (2, 1))
    arrays = {"qpos": qpos, "act": act, **change}
    path = tmp_path / name
    np.savez(path, **arrays)
    return path, qpos, act


def test_fresh_episodes_start_from_the_postures_at_the_configured_share(model, tmp_path):
    from l2m_jax import env as env_lib
    path, qpos, act = _postures(model, tmp_path)
    cfg = env_lib.default_config()
    cfg.start.prob = 0.5
    cfg.start.postures = str(path)
    env = env_lib.TouchEnv(cfg)
    n = 64
    s = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), n))
    q = np.asarray(s.data.qpos)
    rest_q = env.index.start_qpos
    which = np.full(n, -2)
    for k, row in enumerate([rest_q, *qpos]):
        which[np.all(np.abs(q - row) < 1e-5, axis=1)] = k - 1     # -1: rest, 0 / 1: a posture
    assert (which > -2).all()                                   # every reset is one of the three
    from_set = which >= 0
    assert 0.3 < from_set.mean() < 0.7 and {0, 1} <= set(which[from_set].tolist())
    u = np.asarray(s.info["u"])
    want_u = rest.control_state(act, env.index.masked, env.index.mask_u)
    np.testing.assert_allclose(u[from_set], want_u[which[from_set]], atol=1e-6)
    np.testing.assert_allclose(u[~from_set], np.broadcast_to(env.rest_u, u[~from_set].shape),
                               atol=1e-6)
    np.testing.assert_allclose(np.asarray(s.data.act)[from_set], act[which[from_set]], atol=1e-6)
    assert np.all(np.asarray(s.data.qvel) == 0)
    # MJX's kinematics at a posture are CPU MuJoCo's: the fingertip (and the observed one)
    d = mujoco.MjData(model)
    for k in (0, 1):
        d.qpos[:] = qpos[k]
        mujoco.mj_forward(model, d)
        tip = d.site_xpos[env.index.fingertip_site]
        i = int(np.flatnonzero(which == k)[0])
        np.testing.assert_allclose(np.asarray(s.data.site_xpos)[i, env.index.fingertip_site],
                                   tip, atol=1e-5)
        np.testing.assert_allclose(np.asarray(s.info["tip_pos"])[i], tip, atol=1e-5)
    assert np.all(np.isfinite(np.asarray(s.obs)))


@pytest.mark.parametrize("change,message", [
    ("shape", "qpos has shape"),
    ("act", "act has shape"),
    ("nan", "posture 1 is not finite"),
    ("past", "elbow_flexion_r at 140.0 deg, outside its range"),
    ("strong", "outside what the control map reaches"),
])
def test_bad_posture_sets_are_refused_by_name(model, tmp_path, change, message):
    _, qpos, act = _postures(model, tmp_path)
    elbow = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                                "elbow_flexion_r")]
    if change == "shape":
        qpos = np.zeros((2, 3))
    elif change == "act":
        act = np.zeros((2, 5))
    elif change == "nan":
        qpos[1, 0] = np.nan
    elif change == "past":
        qpos[0, elbow] = np.radians(140.0)                     # range 0-130 deg
    elif change == "strong":
        act[0, 0] = 0.99                                       # the map tops out at 0.924
    path, _, _ = _postures(model, tmp_path, "bad.npz", qpos=qpos, act=act)
    with pytest.raises(ValueError) as err:
        starts.load(path, model)
    assert message in str(err.value) and str(path) in str(err.value)


def test_a_missing_set_says_how_to_make_it(model, tmp_path):
    with pytest.raises(FileNotFoundError, match="experiments.start_postures"):
        starts.load(tmp_path / "none.npz", model)
    path, _, _ = _postures(model, tmp_path)
    qpos, act = starts.load(path, model)
    assert qpos.shape == (2, model.nq) and act.shape == (2, model.nu)
