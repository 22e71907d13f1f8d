"""Videos of synthesised runs: an offscreen render of the arm working the app, as MP4.

Rendering needs an OpenGL backend without a display: ``MUJOCO_GL=egl`` (GPU machines) or
``MUJOCO_GL=osmesa`` (CPU; Debian package ``libosmesa6``). If ``MUJOCO_GL`` is unset when
l2m_jax is imported, it picks EGL where an NVIDIA driver is present, else OSMesa if installed. The video replays a saved run (joint angles at 100 Hz, saved for the first
runs of a synthesis) in the visual CPU model, and the screen mirror replays the run's simulated
touches into a fresh emulator, so the app's screens change as the finger taps.
"""

from __future__ import annotations

import json
import os
import time
import zipfile
from pathlib import Path

import numpy as np


class RenderError(RuntimeError):
    pass


def make_renderer(model, width: int, height: int):
    """A mujoco.Renderer on the backend in MUJOCO_GL (chosen by ``l2m_jax`` at import when unset:
    EGL with an NVIDIA driver, else OSMesa if installed)."""
    import mujoco
    # the offscreen framebuffer must hold the frame (MuJoCo's default is 640 x 480)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), int(width))
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), int(height))
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as e:  # no usable offscreen backend
        raise RenderError(
            f"cannot render offscreen with MUJOCO_GL={os.environ.get('MUJOCO_GL', '(unset)')} "
            f"({type(e).__name__}: {e}). Install EGL (GPU driver) or OSMesa (Debian: apt-get "
            "install libosmesa6), set MUJOCO_GL=egl or MUJOCO_GL=osmesa before Python starts, and "
            "make sure l2m_jax or mujoco is not imported before MUJOCO_GL is set.") from e


def render_run(run_dir: Path, out: Path, run: int = 0, fps: int = 30, size=(640, 480),
               camera: str = "overview", display_hz: float = 10.0, progress=None) -> dict:
    """Render run ``run`` of a synthesis output folder to ``out`` (MP4)."""
    import copy

    import imageio.v2 as imageio
    import mujoco
    from l2m_jax import scene, synthesis, touch
    from l2m_jax.mirror import ScreenMirror

    run_dir = Path(run_dir)
    summary, z = _saved_synthesis(run_dir)
    if "joint_runs" not in z or run not in set(z["joint_runs"].tolist()):
        raise RenderError(f"{run_dir}/trajectories.npz has joint angles for runs "
                          f"{z['joint_runs'].tolist() if 'joint_runs' in z else []}, not run {run}")
    j = int(np.flatnonzero(z["joint_runs"] == run)[0])
    qpos = z["qpos"][z["joint_offsets"][j]:z["joint_offsets"][j + 1]]
    a, b = z["run_offsets"][run], z["run_offsets"][run + 1]
    contact = z["contact_point_mm"][a:b]
    posture = summary["episodes"][int(z["run_episode_index"][run])]["posture"]
    hand = next(iter(summary["checkpoints"].values()))["hand"]
    cfg = scene.SceneConfig(posture=posture, hand=hand)
    model = copy.deepcopy(scene.cpu_model(cfg))     # the mirror writes into its texture
    data = mujoco.MjData(model)
    if qpos.shape[1] != model.nq:
        raise RenderError(f"saved joint angles have {qpos.shape[1]} values, the scene {model.nq}")
    idx = scene.scene_index(model)
    screen = touch.Screen.from_scene(idx, cfg.phone)
    emu = synthesis.emulator_from_summary(summary, int(z["run_episode_index"][run]))
    width, height = size
    renderer = make_renderer(model, width, height)
    mirror = ScreenMirror(model, emu, screen) if emu is not None else None
    rate = float(z["rate_hz"])
    n_frames = int(np.floor(len(qpos) / rate * fps))
    out = Path(out)
    t0 = time.time()
    fed = 0
    next_display = 0.0
    writer = imageio.get_writer(str(out), fps=fps, codec="libx264", quality=7,
                                macro_block_size=8)
    try:
        for f in range(n_frames):
            t = f / fps
            k = min(int(round(t * rate)), len(qpos) - 1)
            data.qpos[:] = qpos[k]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)      # camera poses are not part of kinematics
            if mirror is not None:
                if k >= fed:
                    pts = contact[fed:k + 1]
                    mirror.feed(~np.isnan(pts[:, 0]), np.nan_to_num(pts), step0=fed)
                    fed = k + 1
                if t >= next_display:
                    if mirror.draw():
                        mirror.upload(renderer)
                    next_display += 1.0 / display_hz
            renderer.update_scene(data, camera=camera)
            writer.append_data(renderer.render())
            if progress:
                progress(f + 1, n_frames)
    finally:
        writer.close()
        renderer.close()
    dt = time.time() - t0
    return {"file": str(out), "frames": n_frames, "fps": fps, "size": [width, height],
            "render_fps": n_frames / dt if dt > 0 else float("nan"),
            "gl": os.environ.get("MUJOCO_GL")}


def _saved_synthesis(run_dir: Path):
    """``summary.json`` and ``trajectories.npz`` of an ``l2m synthesize`` output folder; a missing
    or unreadable one raises :class:`RenderError` naming the file."""
    if not run_dir.is_dir():
        raise RenderError(f"{run_dir}: no such folder (expected an output folder of "
                          "`l2m synthesize`)")
    files = [run_dir / "summary.json", run_dir / "trajectories.npz"]
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise RenderError(f"{run_dir}: not a complete output folder of `l2m synthesize`: "
                          f"{' and '.join(missing)} missing")
    try:
        summary = json.loads(files[0].read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise RenderError(f"{files[0]}: not valid JSON ({e})") from e
    if not isinstance(summary, dict) or not {"episodes", "checkpoints"} <= summary.keys():
        raise RenderError(f"{files[0]}: not the summary of `l2m synthesize` (no 'episodes' and "
                          "'checkpoints')")
    try:
        z = np.load(files[1])
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise RenderError(f"{files[1]}: cannot read ({e})") from e
    return summary, z


def render_cli(args) -> int:
    import sys
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        print(f"error: --size {args.size!r}: expected WIDTHxHEIGHT, e.g. 640x480", file=sys.stderr)
        return 2
    out = args.out or Path(args.run_dir) / f"video_run{args.run}.mp4"
    try:
        info = render_run(args.run_dir, out, run=args.run, fps=args.fps, size=(w, h))
    except (RenderError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"wrote {info['file']}: {info['frames']} frames at {info['fps']} fps, "
          f"{info['size'][0]}x{info['size'][1]}, rendered at {info['render_fps']:.1f} frames/s "
          f"({info['gl']})")
    return 0
