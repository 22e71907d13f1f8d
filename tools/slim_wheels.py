"""Rewrite the carried myo-sim and MJX wheels without the files we never read (docs/gpu.md).

    python tools/slim_wheels.py [OUT_DIR] [--wheel WHEEL]

The myo-sim wheel is ~16 MB, mostly meshes and scene art of models we never build; the MJX wheel
is 7.3 MB, 6.5 of them `mujoco/mjx/test_data/` (models for MJX's own tests and `testspeed`).
This script

1. builds our scene (`l2m_jax.scene.build_spec`) for both postures x both hand settings with the
   *installed* myo_sim, and collects every file it needs inside the package: the mesh, texture,
   height-field and skin files named in the composed MjSpec (MuJoCo reads those from C), plus
   every package file Python opens while building (myo-sim parses its component XMLs itself);
2. writes `myo_sim-<version>-py3-none-any.whl` into OUT_DIR (default `.whl/`, replacing the big
   one) with all Python code, all text files (xml, json, md, ...) and the dist-info, but only the
   binary model assets found in step 1; RECORD is regenerated;
3. writes the MJX wheel (`mujoco_mjx-*.whl` in OUT_DIR, if there) again without
   `mujoco/mjx/test_data/` (only MJX's tests and command-line tools read it), RECORD regenerated;
4. writes the MuJoCo wheel (`mujoco-*.whl` in OUT_DIR, if there; 27 MB) again without
   `mujoco/experimental/` (15 MB: MuJoCo Studio, its web assets and ImGui bindings, which no
   module of MuJoCo, MJX or ours imports), RECORD regenerated;
5. installs the slim wheels into /tmp/slimcheck and, in a fresh interpreter with those copies
   first on the path (MJX's ahead of the installed one inside the `mujoco` package), compiles the
   four scenes for MuJoCo and MJX and compares their sizes with the full packages'.

Needs mujoco, myo_sim (the same version as the wheel) and the project on the path, e.g.
`PYTHONPATH=. python tools/slim_wheels.py`. Rerunning it on slim wheels is harmless.
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from importlib.metadata import version
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

CHECK_DIR = Path("/tmp/slimcheck")
CONFIGS = [(posture, hand) for posture in ("flat", "handheld") for hand in ("full", "locked")]
# Files under myo_sim/models/ with these suffixes are always kept: small, and read by Python
# code (component XMLs, postures) that may take paths we did not exercise.
TEXT_SUFFIXES = {".xml", ".json", ".md", ".txt", ".yaml", ".yml", ".py"}

# Run in a subprocess (fresh interpreter, slim copy first on sys.path): the compiled sizes of
# the four scenes (`scene_sizes`), as JSON on the last line of stdout.
PROBE = r"""
import json, os, sys
sys.path.insert(0, sys.argv[2])
import mujoco
if mujoco.__file__.startswith(sys.argv[1]):
    assert not os.path.exists(os.path.join(os.path.dirname(mujoco.__file__), "experimental"))
    import mujoco.rollout, mujoco.renderer
    print("slim mujoco loaded from", mujoco.__file__)
if os.path.isdir(os.path.join(sys.argv[1], "mujoco", "mjx")):
    mujoco.__path__.insert(0, os.path.join(sys.argv[1], "mujoco"))
    import mujoco.mjx
    assert mujoco.mjx.__file__.startswith(sys.argv[1]), mujoco.mjx.__file__
    print("slim mjx loaded from", mujoco.mjx.__file__)
import myo_sim
from slim_wheels import scene_sizes
assert myo_sim.__file__.startswith(sys.argv[1]), myo_sim.__file__
print(myo_sim.__file__)
import numpy as np
from l2m_jax import host_physics, scene  # noqa: F401  (host physics imports with these copies)
m = scene.cpu_model(scene.SceneConfig())
d = mujoco.MjData(m)
mujoco.mj_step(m, d, 10)
assert d.time > 0 and np.isfinite(d.qpos).all(), "stepping failed"
print(json.dumps(scene_sizes()))
"""
MJX_UNREAD = "mujoco/mjx/test_data/"
MUJOCO_UNREAD = "mujoco/experimental/"


def scene_sizes() -> dict:
    """Compiled sizes (CPU and MJX models) of the four scenes, with whichever myo_sim imports."""
    from l2m_jax import scene
    out = {}
    for posture, hand in CONFIGS:
        cfg = scene.SceneConfig(posture=posture, hand=hand)
        m, mx = scene.cpu_model(cfg), scene.mjx_model(cfg)
        out[f"{posture}/{hand}"] = dict(nq=m.nq, nu=m.nu, nmesh=m.nmesh, nmeshvert=m.nmeshvert,
                                        ntex=m.ntex, ntexdata=m.ntexdata, mjx_nq=mx.nq,
                                        mjx_nu=mx.nu)
    return out


def spec_asset_files(spec) -> set[Path]:
    """Absolute paths of the asset files an MjSpec reads when compiled."""
    base = Path(spec.modelfiledir) if spec.modelfiledir else Path.cwd()

    def resolve(name: str, subdir: str) -> Path:
        p = Path(name)
        if not p.is_absolute():
            p = Path(subdir) / p if subdir else p
        if not p.is_absolute():
            p = base / p
        return p.resolve()

    files = set()
    for m in spec.meshes:
        if m.file:
            files.add(resolve(m.file, spec.meshdir))
    for t in spec.textures:
        for f in (t.file, *t.cubefiles):
            if f:
                files.add(resolve(f, spec.texturedir))
    for h in spec.hfields:
        if h.file:
            files.add(resolve(h.file, spec.meshdir))  # MuJoCo looks for hfields in meshdir
    for s in spec.skins:
        if s.file:
            files.add(resolve(s.file, spec.meshdir))
    return files


def needed_files(pkg_dir: Path) -> tuple[set[str], dict]:
    """Package-relative paths (as in the wheel, 'myo_sim/...') the four scenes read, and their
    compiled sizes with the full package."""
    from l2m_jax import scene

    opened: set[Path] = set()

    def hook(event, args):
        if event == "open" and isinstance(args[0], (str, os.PathLike)):
            opened.add(Path(os.fspath(args[0])).resolve())

    sys.addaudithook(hook)  # sees Python-level opens only, not MuJoCo's C-level reads
    assets: set[Path] = set()
    for posture, hand in CONFIGS:
        assets |= spec_asset_files(scene.build_spec(scene.SceneConfig(posture=posture, hand=hand)))
    sizes = scene_sizes()       # compiling the models opens the component XMLs as well
    missing = [p for p in assets if not p.is_file()]
    if missing:
        raise SystemExit(f"scene references files that do not exist: {missing}")
    site = pkg_dir.parent
    keep = set()
    for p in assets | opened:
        if p.is_file() and p.is_relative_to(pkg_dir) and "__pycache__" not in p.parts:
            keep.add(p.relative_to(site).as_posix())
    return keep, sizes


def keep_member(name: str, needed: set[str]) -> bool:
    if not name.startswith("myo_sim/models/"):
        return True                      # code, build data, dist-info
    if Path(name).suffix.lower() in TEXT_SUFFIXES:
        return True
    return name in needed


def record_line(name: str, data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{name},sha256={digest},{len(data)}"


def write_slim(src: Path, dst: Path, keep, required: set[str] = frozenset()) -> list[str]:
    """Copy the members of wheel `src` that `keep(name)` accepts into `dst` (written atomically),
    new RECORD last; every name in `required` must be in the wheel. Returns the names dropped."""
    with zipfile.ZipFile(src) as zin:
        infos = [i for i in zin.infolist() if not i.is_dir()]
        record_name = next(i.filename for i in infos if i.filename.endswith(".dist-info/RECORD"))
        absent = sorted(n for n in required if n not in {i.filename for i in infos})
        if absent:
            raise SystemExit(f"the wheel lacks files the scene needs: {absent}")
        members = [i for i in infos if i.filename != record_name]
        kept = [i for i in members if keep(i.filename)]
        dropped = [i.filename for i in members if not keep(i.filename)]
        fd, tmp = tempfile.mkstemp(dir=dst.parent, suffix=".whl.tmp")
        os.close(fd)
        try:
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as zout:
                lines = []
                for info in kept:
                    data = zin.read(info)
                    zout.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)
                    lines.append(record_line(info.filename, data))
                lines.append(f"{record_name},,")
                rec = zipfile.ZipInfo(record_name, date_time=zin.getinfo(record_name).date_time)
                rec.external_attr = zin.getinfo(record_name).external_attr
                zout.writestr(rec, "\n".join(lines) + "\n", compress_type=zipfile.ZIP_DEFLATED)
            check_record(Path(tmp))
            os.chmod(tmp, 0o644)  # mkstemp makes it owner-only
            os.replace(tmp, dst)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
    return dropped


def check_record(wheel: Path) -> None:
    """Every member is listed in RECORD with the right hash and size, and nothing else is."""
    with zipfile.ZipFile(wheel) as z:
        record_name = next(n for n in z.namelist() if n.endswith(".dist-info/RECORD"))
        rows = {}
        for line in z.read(record_name).decode().splitlines():
            name, _, _ = line.rpartition(",")[0].rpartition(",")
            rows[name] = line
        members = {n for n in z.namelist() if not n.endswith("/")}
        assert set(rows) == members, set(rows) ^ members
        for n in members - {record_name}:
            assert rows[n] == record_line(n, z.read(n)), rows[n]
        assert rows[record_name] == f"{record_name},,"


def verify(wheels: list[Path], reference: dict, mujoco_slim: bool = False) -> bool:
    """Install the slim wheels into CHECK_DIR and build the four scenes from there. The MuJoCo
    wheel is for the GPU host's Python (3.12), maybe not this one's: with `mujoco_slim`, the
    installed MuJoCo (the same version) is copied in instead, less what its slim wheel drops."""
    shutil.rmtree(CHECK_DIR, ignore_errors=True)
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-index", "--no-deps",
                    "--target", str(CHECK_DIR), *map(str, wheels)], check=True)
    if mujoco_slim:
        import mujoco
        src = Path(mujoco.__file__).resolve().parent
        unread = MUJOCO_UNREAD.removeprefix("mujoco/").rstrip("/")
        shutil.copytree(src, CHECK_DIR / "mujoco", dirs_exist_ok=True,
                        ignore=lambda d, names: [n for n in names if Path(d) == src
                                                 and n in (unread, "mjx")])
    env = dict(os.environ, PYTHONPATH=f"{CHECK_DIR}{os.pathsep}{REPO}")
    run = subprocess.run([sys.executable, "-c", PROBE, str(CHECK_DIR), str(REPO / "tools")],
                         env=env, cwd="/", capture_output=True, text=True)
    if run.returncode != 0:
        print(run.stdout, run.stderr, sep="\n")
        return False
    for line in run.stdout.splitlines():
        if line.startswith(("slim mjx", "slim mujoco")):
            print(line)
    where, result = run.stdout.strip().splitlines()[-2:]
    result = json.loads(result)
    print(f"slim myo_sim loaded from {where}")
    ok = True
    for key, want in reference.items():
        got = result.get(key)
        same = got == want
        ok &= same
        print(f"  {key:16s} {'ok ' if same else 'DIFFERENT'} "
              + " ".join(f"{k}={v}" for k, v in (got or {}).items())
              + ("" if same else f"  (full package: {want})"))
    return ok


def drop_folder(out_dir: Path, pattern: str, unread: str) -> list[Path]:
    """Rewrite in place each wheel in ``out_dir`` matching ``pattern`` (the installed version)
    without its members under ``unread``; the wheels rewritten."""
    wheels = sorted(out_dir.glob(pattern))
    for wheel in wheels:
        before = wheel.stat().st_size
        dropped = write_slim(wheel, wheel, lambda n: not n.startswith(unread))
        print(f"dropped {len(dropped)} files; {wheel.name}: {before / 1e6:.2f} MB -> "
              f"{wheel.stat().st_size / 1e6:.2f} MB")
    if not wheels:
        print(f"no {pattern} in {out_dir} (the installed version): left alone")
    return wheels


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out_dir", nargs="?", default=str(REPO / ".whl"))
    ap.add_argument("--wheel", help="the full wheel (default: OUT_DIR/myo_sim-<version>-*.whl)")
    args = ap.parse_args()

    import myo_sim
    out_dir = Path(args.out_dir)
    name = f"myo_sim-{myo_sim.__version__}-py3-none-any.whl"
    src = Path(args.wheel) if args.wheel else out_dir / name
    if not src.is_file():
        raise SystemExit(f"no wheel at {src} (installed myo_sim is {myo_sim.__version__})")
    dst = out_dir / name
    pkg_dir = Path(myo_sim.__file__).resolve().parent

    needed, reference = needed_files(pkg_dir)
    print(f"installed myo_sim {myo_sim.__version__} at {pkg_dir}")
    print(f"the scenes read {len(needed)} package files; of those, model assets:")
    for n in sorted(needed):
        if Path(n).suffix.lower() not in TEXT_SUFFIXES:
            print(f"  {n}")

    before = src.stat().st_size
    dropped = write_slim(src, dst, lambda name: keep_member(name, needed), required=needed)
    after = dst.stat().st_size
    print(f"dropped {len(dropped)} files; {src.name}: {before / 1e6:.2f} MB -> {after / 1e6:.2f} MB "
          f"(saves {(before - after) / 1e6:.2f} MB)")

    slim = [dst]
    slim += drop_folder(out_dir, f"mujoco_mjx-{version('mujoco-mjx')}-py3-none-any.whl",
                        MJX_UNREAD)
    mujoco_wheels = drop_folder(out_dir, f"mujoco-{version('mujoco')}-*.whl", MUJOCO_UNREAD)
    total = sum(p.stat().st_size for p in out_dir.glob("*.whl"))
    print(f"all wheels in {out_dir}: {total / 1e6:.2f} MB ({total / 2**20:.2f} MiB)")
    if not verify(slim, reference, mujoco_slim=bool(mujoco_wheels)):
        raise SystemExit("verification FAILED: the slim wheels do not build the same scenes")
    print("verification passed: nq/nu/nmesh (and mesh vertices, textures) match the full packages")


if __name__ == "__main__":
    main()
