"""The screen mirror and videos: the texture changes what a render shows, touches reach the
emulator at the right pixels, an MP4 with the expected frame count is written."""

import json

import mujoco
import numpy as np
import pytest

from l2m_jax import emulators, scene, touch
from l2m_jax.mirror import ScreenMirror

PROTO = "examples/prototype_settings.json"


@pytest.fixture(scope="module")
def setup():
    import copy
    from l2m_jax import video
    cfg = scene.SceneConfig(hand="locked")
    model = copy.deepcopy(scene.cpu_model(cfg))
    idx = scene.scene_index(model)
    screen = touch.Screen.from_scene(idx, cfg.phone)
    try:
        renderer = video.make_renderer(model, 200, 300)
    except video.RenderError as e:
        pytest.fail(f"no offscreen rendering on this machine: {e}")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data, screen, renderer


def _render(model, data, renderer):
    renderer.update_scene(data, camera="phone_top")
    return renderer.render().copy()


def test_texture_changes_the_render_with_the_right_orientation(setup):
    model, data, screen, renderer = setup
    emu = emulators.PrototypeEmulator(PROTO)
    mirror = ScreenMirror(model, emu, screen)
    before = _render(model, data, renderer)
    frame = np.zeros((2400, 1080, 3), np.uint8)
    frame[:1200, :540] = (255, 0, 0)        # top-left quarter of the app's screen: red
    frame[1200:, 540:] = (0, 0, 255)        # bottom-right: blue
    assert mirror.draw(frame)
    mirror.upload(renderer)
    after = _render(model, data, renderer)
    h, w = after.shape[:2]
    assert np.abs(after.astype(int) - before.astype(int)).sum() > 0
    ul = after[h // 2 - 40, w // 2 - 12]
    lr = after[h // 2 + 40, w // 2 + 12]
    assert ul[0] > 200 and ul[2] < 60, ul        # red where the screen's top-left is
    assert lr[2] > 200 and lr[0] < 60, lr
    # the emulator's own frame replaces it
    assert mirror.draw()
    mirror.upload(renderer)
    assert np.abs(_render(model, data, renderer).astype(int) - after.astype(int)).sum() > 0


def test_frames_larger_than_the_default_framebuffer(setup):
    from l2m_jax import video
    model, data, _, _ = setup
    r = video.make_renderer(model, 1280, 720)         # MuJoCo's default offscreen is 640 x 480
    r.update_scene(data, camera="overview")
    frame = r.render()
    assert frame.shape == (720, 1280, 3) and frame.std() > 0
    r.close()


def test_touches_reach_the_emulator_at_the_simulated_pixels(setup):
    model, data, screen, _ = setup
    emu = emulators.PrototypeEmulator(PROTO)
    mirror = ScreenMirror(model, emu, screen)
    # a tap near the top-left corner of the phone, then one near the bottom-right
    pts = np.array([[-30.0, 70.0], [-30.0, 70.0], [np.nan, np.nan],
                    [30.0, -70.0], [np.nan, np.nan]])
    gestures = mirror.feed(~np.isnan(pts[:, 0]), np.nan_to_num(pts))
    assert len(gestures) == 2
    x, y = gestures[0].down_px
    assert x < 0.1 * 1080 and y < 0.1 * 2400
    x, y = gestures[1].down_px
    assert x > 0.9 * 1080 and y > 0.9 * 2400
    downs = [h for h in emu.history if h.event == "down"]
    assert [round(d.x) for d in downs] == [round(gestures[0].down_px[0]), round(gestures[1].down_px[0])]


def test_video_of_a_synthesis(tmp_path):
    import imageio.v2 as imageio
    from l2m_jax import synthesis, video
    from policies import write_policy
    ck = tmp_path / "ck"
    ck.mkdir()
    # holds still (no noise, zero action) until the 2.5 s limit: 250 steps to render
    write_policy(ck / "tap_normal.npz", hand="locked", constant=0.0, noise=False)
    log = tmp_path / "log.json"
    log.write_text(json.dumps({"format": "l2m-touchlog", "version": 1,
                               "screen": {"width_px": 1080, "height_px": 2400},
                               "episodes": [{"id": "one", "events": [
                                   {"type": "tap", "x": 300, "y": 600}]}]}))
    opts = synthesis.Options(runs=1, workers=1, checkpoints=ck, emulator=f"prototype:{PROTO}")
    synthesis.synthesize(log, tmp_path / "o", opts, progress=False, echo=lambda s: None)
    z = np.load(tmp_path / "o" / "trajectories.npz")
    n_steps = len(z["qpos"])
    info = video.render_run(tmp_path / "o", tmp_path / "v.mp4", run=0, fps=10, size=(160, 120))
    expected = int(np.floor(n_steps / 100.0 * 10))
    assert n_steps == 250 and info["frames"] == expected
    reader = imageio.get_reader(str(tmp_path / "v.mp4"))
    assert reader.count_frames() == expected
    assert reader.get_data(0).shape == (120, 160, 3)
    reader.close()


def test_render_names_a_missing_or_broken_output_folder(tmp_path, capsys):
    from l2m_jax import cli
    out = tmp_path / "o"
    summary, traj = out / "summary.json", out / "trajectories.npz"

    def error():
        assert cli.main(["render", str(out)]) == 1
        return capsys.readouterr().err

    assert "no such folder" in error()
    out.mkdir()
    summary.write_text('{"episodes": [], "checkpoints": {}}')
    assert "trajectories.npz missing" in error()
    np.savez(traj, qpos=np.zeros((3, 2)))
    traj.write_bytes(traj.read_bytes()[:40])                      # a truncated archive
    assert error().startswith(f"error: {traj}: cannot read")
    summary.write_text("{")
    assert error().startswith(f"error: {summary}: not valid JSON")
    summary.write_text("{}")
    assert "not the summary of `l2m synthesize`" in error()
