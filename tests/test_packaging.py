"""A non-editable install (`pip install .`, a wheel) carries what the library reads from disk:
the scene pieces of mjcf/ and the shipped policies of checkpoints/, as package data under
l2m_jax/ (pyproject.toml), where l2m_jax.scene and l2m_jax.synthesis look when the checkout's
folders are not beside the package."""

import fnmatch
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SETUPTOOLS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
DATA_PACKAGES = {"l2m_jax.mjcf": "mjcf", "l2m_jax.checkpoints": "checkpoints"}


def _files(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts and not p.name.startswith("."))


def _packaged(package: str) -> list[str]:
    """The files of the package's folder that its package-data globs take into a wheel."""
    globs = SETUPTOOLS["package-data"][package]
    folder = ROOT / SETUPTOOLS["package-dir"][package]
    return [f for f in _files(folder) if any(fnmatch.fnmatchcase(f, g) for g in globs)]


def test_the_data_folders_are_packages_of_the_wheel():
    for package, folder in DATA_PACKAGES.items():
        assert package in SETUPTOOLS["packages"]
        assert SETUPTOOLS["package-dir"][package] == folder


def test_every_scene_piece_goes_into_the_wheel():
    # a new file in mjcf/ (another scene piece, a start-posture set) must match a glob
    assert _packaged("l2m_jax.mjcf") == _files(ROOT / "mjcf")


def test_the_shipped_policies_go_into_the_wheel_and_the_training_states_do_not():
    packaged = _packaged("l2m_jax.checkpoints")
    shipped = sorted(p.name for p in (ROOT / "checkpoints").glob("*.npz"))
    assert shipped and set(shipped) <= set(packaged)
    assert not [f for f in packaged if f.startswith("training/")]


def test_an_installed_layout_builds_the_scene_and_loads_the_policies(tmp_path):
    """The package laid out as a wheel installs it (package data under l2m_jax/), imported
    from outside the checkout: the scene compiles, the start postures, the posture guide's table
    and the policies are found."""
    site = tmp_path.resolve() / "site"
    shutil.copytree(ROOT / "l2m_jax", site / "l2m_jax",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for package, folder in DATA_PACKAGES.items():
        for f in _packaged(package):
            dest = site / "l2m_jax" / package.split(".")[1] / f
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(ROOT / folder / f, dest)
    code = """
import l2m_jax, l2m_jax.scene as scene, l2m_jax.starts as starts, l2m_jax.synthesis as synthesis
from l2m_jax import policy
site = {site!r}
assert l2m_jax.__file__.startswith(site), l2m_jax.__file__
assert str(scene.MJCF_DIR) == site + "/l2m_jax/mjcf", scene.MJCF_DIR
assert str(synthesis.PACKAGE_CHECKPOINTS) == site + "/l2m_jax/checkpoints", synthesis.PACKAGE_CHECKPOINTS
model = scene.cpu_model(scene.SceneConfig(hand="locked"))
qpos, act = starts.load(starts.default_path("flat", "locked"), model)
from l2m_jax import guide
points, q = guide.load(guide.default_path("flat", "locked"), model)
assert str(guide.default_path("flat", "locked")).startswith(site) and len(points) == 32
for operator, style in (("tap", "normal"), ("swipe", None)):
    policy.load(synthesis.find_checkpoint(operator, style, "flat", synthesis.PACKAGE_CHECKPOINTS))
print("ok", len(sorted(synthesis.PACKAGE_CHECKPOINTS.glob("*.npz"))))
""".format(site=str(site))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split() == ["ok", str(len(list((ROOT / "checkpoints").glob("*.npz"))))]
