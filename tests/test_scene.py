"""The scene: composition from myo-sim, the two compiled forms, contacts, postures."""

import mujoco
import numpy as np
import pytest

from l2m_jax import scene, touch


@pytest.fixture(scope="module")
def flat():
    cfg = scene.SceneConfig()
    return cfg, scene.cpu_model(cfg), scene.mjx_model(cfg)


def test_arm_from_myo_sim(flat):
    _, cpu, mjxm = flat
    assert (cpu.nq, cpu.nv, cpu.nu) == (38, 38, 63)
    assert cpu.ntendon == 67
    assert cpu.neq == 11                      # 38 joints - 11 coupled = 27 DoF
    assert cpu.actuator(30).name == "PT" and cpu.actuator(31).name == "PQ"


def test_mjx_model_strips_visuals_keeps_dynamics(flat):
    cfg, cpu, mjxm = flat
    assert cpu.nmesh > 0 and mjxm.nmesh == 0 and mjxm.ntex == 0
    np.testing.assert_array_equal(cpu.body_mass, mjxm.body_mass)
    np.testing.assert_allclose(cpu.body_inertia, mjxm.body_inertia, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cpu.body_ipos, mjxm.body_ipos, rtol=0, atol=1e-12)
    # the same joints, actuators and tendons, in the same order
    assert [cpu.joint(i).name for i in range(cpu.njnt)] == [mjxm.joint(i).name for i in range(mjxm.njnt)]
    np.testing.assert_array_equal(cpu.actuator_gainprm, mjxm.actuator_gainprm)


def test_naive_strip_would_change_inertia():
    """Why the inertias are copied first: dropping the meshes alone changes two wrist bones."""
    spec = scene.build_spec(scene.SceneConfig())
    scene._strip_visuals(spec)
    with scene._quiet():
        naive = spec.compile()
    cpu = scene.cpu_model(scene.SceneConfig())
    changed = [cpu.body(i).name for i in range(cpu.nbody)
               if not np.allclose(cpu.body_inertia[i], naive.body_inertia[i])
               or cpu.body_mass[i] != naive.body_mass[i]]
    assert changed, "stripping meshes no longer changes any inertia: the explicit copy is moot"


def test_only_fingertip_contacts(flat):
    _, cpu, mjxm = flat
    for m in (cpu, mjxm):
        assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
        pairs = {(m.geom(m.pair_geom1[i]).name, m.geom(m.pair_geom2[i]).name) for i in range(m.npair)}
        assert pairs == {("fingertip", "screen"), ("fingertip", "table_top")}
        for i in range(m.npair):   # sphere-box only: supported by MJX
            assert m.geom_type[m.pair_geom1[i]] == mujoco.mjtGeom.mjGEOM_SPHERE
            assert m.geom_type[m.pair_geom2[i]] == mujoco.mjtGeom.mjGEOM_BOX


def test_screen_geometry_and_grid(flat):
    _, cpu, _ = flat
    idx = scene.scene_index(cpu)
    g = cpu.geom("screen")
    # the collision slab: screen-sized, reaching screen_depth_mm below the surface
    np.testing.assert_allclose(g.size, [0.0333, 0.074, scene.SceneConfig().screen_depth_mm / 2000])
    np.testing.assert_allclose(idx.phone_pos, [0.0, -0.25, 1.056], atol=1e-9)
    assert scene.Phone().grid_shape == (54, 119)
    # flat: screen normal is world up, screen "up" points away from the user (-y)
    np.testing.assert_allclose(idx.phone_rot[:, 2], [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(idx.phone_rot[:, 1], [0, -1, 0], atol=1e-9)
    np.testing.assert_allclose(idx.phone_rot[:, 0], [-1, 0, 0], atol=1e-9)


def test_handheld_is_tilted_33_degrees():
    cfg = scene.SceneConfig(posture="handheld")
    m = scene.mjx_model(cfg)
    idx = scene.scene_index(m)
    normal = idx.phone_rot[:, 2]
    tilt = np.degrees(np.arccos(normal[2]))
    assert tilt == pytest.approx(32.96, abs=0.05)
    assert normal[1] > 0                      # the screen faces the user
    names = {m.geom(m.pair_geom2[i]).name for i in range(m.npair)}
    assert "wall" in names


def test_phone_size_is_a_parameter():
    phone = scene.Phone(screen_w_mm=70.0, screen_h_mm=150.0)
    m = scene.mjx_model(scene.SceneConfig(phone=phone))
    np.testing.assert_allclose(m.geom("screen").size[:2], [0.035, 0.075])


def test_start_pose_puts_fingertip_above_the_phone(flat):
    _, cpu, _ = flat
    idx = scene.scene_index(cpu)
    d = mujoco.MjData(cpu)
    d.qpos[:] = idx.start_qpos
    mujoco.mj_forward(cpu, d)
    screen = touch.Screen.from_scene(idx, scene.Phone())
    p = touch.to_phone(d.site_xpos[idx.fingertip_site], screen)
    assert abs(p[0]) < 0.0333 and abs(p[1]) < 0.074     # over the screen
    assert 0.05 < p[2] < 0.15                            # 5-15 cm above it


def test_locked_hand_variant_keeps_the_pointing_hand(flat):
    _, cpu, _ = flat
    locked = scene.mjx_model(scene.SceneConfig(hand="locked"))
    assert locked.nq == 18 and locked.nv == 18
    assert not set(scene.MASKED_MUSCLES_LOW + scene.MASKED_MUSCLES_HIGH) & {
        locked.actuator(i).name for i in range(locked.nu)}
    # the fingertip is where the full model puts it in the start pose
    tips = []
    for m in (cpu, locked):
        d = mujoco.MjData(m)
        d.qpos[:] = scene.start_qpos(m)
        mujoco.mj_kinematics(m, d)
        tips.append(d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, scene.FINGERTIP_SITE)].copy())
    np.testing.assert_allclose(tips[0], tips[1], atol=1e-6)
    np.testing.assert_allclose(cpu.body_mass.sum(), locked.body_mass.sum(), rtol=1e-12)


def test_unknown_posture_is_an_error():
    with pytest.raises(ValueError, match="unknown posture 'sofa'"):
        scene.build_spec(scene.SceneConfig(posture="sofa"))


def _press(cfg, newtons, steps=400):
    """Heights (m) of the fingertip sphere's centre over the screen while a force pushes the
    distal phalanx into the screen from the start pose, muscles slack."""
    model = scene.cpu_model(cfg)
    idx = scene.scene_index(model)
    screen = touch.Screen.from_scene(idx, cfg.phone)
    data = mujoco.MjData(model)
    data.qpos[:] = idx.start_qpos
    mujoco.mj_forward(model, data)
    push = -np.asarray(screen.rot)[:, 2] * newtons
    heights = []
    for _ in range(steps):
        data.xfrc_applied[idx.fingertip_body, :3] = push
        mujoco.mj_step(model, data)
        heights.append(touch.to_phone(data.site_xpos[idx.fingertip_site], screen)[2])
    return np.array(heights)


@pytest.mark.parametrize("newtons", [20.0, 80.0])
def test_fingertip_pressed_hard_stays_on_the_screen(newtons):
    """Pressed into the screen, the fingertip is held within 2.5 mm of it and never goes through
    (MuJoCo's default contact softness and a 2 mm slab let 80 N push it through the phone)."""
    from l2m_jax import config
    cfg = scene.SceneConfig(hand="locked")
    h = _press(cfg, newtons)
    r = cfg.fingertip_radius
    assert np.all(np.isfinite(h))
    assert h.min() < r                                   # it reached the screen
    assert h[-100:].mean() > r - 2.5e-3                  # held, at most 2.5 mm deep
    assert h.min() > -r                                  # never through
    if newtons == 80.0:                                  # the settings before 2026-12-13
        legacy = _press(scene.SceneConfig(hand="locked", **config.LEGACY_SCENE), newtons)
        assert legacy.min() < -r


def test_policies_from_before_the_contact_settings_keep_their_physics():
    from l2m_jax import config
    from l2m_jax.runner import env_config_of
    old = env_config_of({"scene": {"hand": "locked"}})
    assert tuple(old.scene.contact_solref) == config.LEGACY_SCENE["contact_solref"]
    assert old.scene.screen_depth_mm == config.LEGACY_SCENE["screen_depth_mm"]
    new = env_config_of(config.default_config().to_dict())
    assert tuple(new.scene.contact_solref) == scene.SceneConfig().contact_solref
