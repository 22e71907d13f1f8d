"""Shared plumbing of the evaluation experiments: options, runners per style, outputs."""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from l2m_jax import policy as policy_lib
from l2m_jax.runner import REPLAY_SOLVERS, Runner, Task
from l2m_jax.synthesis import PACKAGE_CHECKPOINTS, SynthesisError, find_checkpoint

STYLES = ("accurate", "normal", "fast")
ROOT = Path(__file__).resolve().parent.parent

# The single-tap studies (endpoints, velocity, effort, dtw): tap a start button, then a 10 mm
# target 50 mm further down the screen (phone frame, mm).
START_MM = (0.0, 35.0)
TARGET_MM = (0.0, -15.0)


def parser(name: str, doc: str, styles=STYLES, runs=200) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"python -m experiments.{name}", description=doc)
    p.add_argument("--styles", nargs="+", default=list(styles), choices=STYLES,
                   help="tap styles to evaluate (missing checkpoints are reported and skipped)")
    if runs is not None:    # None: the experiment repeats nothing (experiments.reach)
        p.add_argument("--runs", type=int, default=runs, help=f"repetitions per condition ({runs})")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--posture", choices=("flat", "handheld"), default="flat")
    p.add_argument("--checkpoints", type=Path, default=PACKAGE_CHECKPOINTS)
    p.add_argument("--out", type=Path, default=Path("out") / name, help="output folder")
    p.add_argument("--actions", choices=("deterministic", "sampled"), default="deterministic",
                   help="deterministic (the default, as synthesis acts) or sampled: each action "
                        "drawn from the policy's tanh-Gaussian as in training, a diagnostic of "
                        "how the exploring policy differs from the one evaluated")
    p.add_argument("--solver", choices=tuple(REPLAY_SOLVERS), default="trained",
                   help="constraint solver of the CPU replay: trained (each operator at the "
                        "setting its policy was trained with, e.g. 4 / 8 Newton / line-search "
                        "iterations) or mujoco (MuJoCo's converged default, 100 / 50, for all; "
                        "docs/results.md item 10)")
    return p


def make_runner(args, pols: dict) -> Runner:
    """A CPU runner of ``pols`` (operator -> policy) with the replay solver ``--solver`` asks."""
    return Runner(pols, solver=REPLAY_SOLVERS[getattr(args, "solver", "trained")])


def runners(args, operators=("tap",), required=True) -> tuple[dict, dict]:
    """Runner per available style, and a note per style that could not be loaded. With
    ``required``, no loadable style at all is an error (exit 1, nothing written): a study of
    nothing is not a result."""
    out, missing = {}, {}
    for style in args.styles:
        try:
            pols = {"tap": policy_lib.load(find_checkpoint("tap", style, args.posture,
                                                           args.checkpoints))}
            if "swipe" in operators:
                pols["swipe"] = policy_lib.load(find_checkpoint("swipe", None, args.posture,
                                                                args.checkpoints))
        except (SynthesisError, policy_lib.PolicyError) as e:
            missing[style] = str(e)
            print(f"skipping style {style}: {e}", file=sys.stderr)
            continue
        out[style] = make_runner(args, {op: acting(args, pol, STYLES.index(style), i)
                                        for i, (op, pol) in enumerate(pols.items())})
    if required and not out:
        raise SystemExit(nothing_to_evaluate(missing.values()))
    return out, missing


def nothing_to_evaluate(reasons) -> str:
    return "error: no checkpoint to evaluate: " + "; ".join(reasons)


def acting(args, pol: policy_lib.Policy, *stream: int) -> policy_lib.Policy:
    """The policy as ``--actions`` asks: itself, or sampling with its own seeded stream."""
    if getattr(args, "actions", "deterministic") == "sampled":
        return pol.sampling([args.seed, *stream])
    return pol


def tap_from(runner: Runner, rng, start_mm, target_mm, width_mm, start_width_mm=14.0,
             box_mm=None, noise_on=None):
    """Tap a start button, then the target from where that ended (lift-off -> contact).
    ``noise_on``: motor noise in both taps (default: as the policy was trained).

    Returns None if the start tap failed, else a dict with the movement time (first touch-up
    after the start to the first touch-down), the contact point, hit, and the trajectory of the
    second movement."""
    traj0, state, out0 = runner.run(Task("tap", tuple(start_mm), start_width_mm), rng=rng,
                                    noise_on=noise_on)
    if not out0.success:
        return None
    traj, end, out = runner.run(Task("tap", tuple(target_mm), width_mm, box_mm=box_mm), state,
                                rng=rng, noise_on=noise_on)
    ups = np.flatnonzero(traj.touch_up)
    lift = int(ups[0]) if ups.size else None
    downs = np.flatnonzero(traj.touch_down)
    down = next((int(d) for d in downs if lift is not None and d > lift), None)
    res = {"success": bool(out.success), "errors": int(out.errors), "traj": traj,
           "movement_time_s": np.nan, "contact_mm": (np.nan, np.nan), "hit": False,
           "liftoff_step": lift, "contact_step": down}
    if lift is not None and down is not None:
        p = traj.point_mm[down]
        res["movement_time_s"] = (down - lift) * runner.config.ctrl_dt
        res["contact_mm"] = (float(p[0]), float(p[1]))
        if box_mm is not None:
            x0, y0, x1, y1 = box_mm
            res["hit"] = bool(x0 <= p[0] <= x1 and y0 <= p[1] <= y1)
        else:
            res["hit"] = bool(np.hypot(*(np.asarray(p) - target_mm)) <= width_mm / 2)
    return res


# What a study's figures are computed from: a tracked change here marks them "-dirty". Outputs
# (docs/results/, which the studies write one after another) and prose are not in it.
SOURCE_PATHS = ("l2m_jax", "experiments", "mjcf", "checkpoints", "tools", "pyproject.toml")


def git_commit(root: Path = ROOT) -> str:
    """The commit checked out at ``root`` (short hash), with "-dirty" when a tracked file the
    figures are computed from (:data:`SOURCE_PATHS`: code, scene, checkpoints) differs from it,
    as ``git describe --dirty`` marks a tree: figures made from uncommitted code say so.
    "unknown" outside a git checkout (an installed package)."""
    def git(*args):
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True,
                              cwd=root).stdout.strip()
    try:
        commit = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", *SOURCE_PATHS)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("-dirty" if dirty else "")


def environment() -> dict:
    """What a study's figures depend on besides the code and the checkpoints: the versions of
    the packages that compute them and the machine. Until session 36 the same commit and
    checkpoints gave other runs on another machine (the rest state's solve and numpy's BLAS and
    vector code: docs/results.md item 10, session 36); the replay's arithmetic is now the same
    on every x86-64 machine with FMA (l2m_jax.numerics), the packages' versions still count."""
    from importlib import metadata
    versions = {}
    for name in ("mujoco", "numpy", "jax", "jaxlib"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    cpu, flags = platform.processor() or "unknown", []
    try:
        info = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        info = []
    for line in info:
        key, _, value = line.partition(":")
        if key.strip() == "model name" and cpu in ("unknown", platform.machine()):
            cpu = value.strip()
        elif key.strip() == "flags":
            flags = [f for f in ("fma", "avx2", "avx512f") if f in value.split()]
            break
    return {"python": platform.python_version(), **versions, "machine": platform.machine(),
            "cpu": cpu, "cpu_flags": flags, "cores": os.cpu_count()}


def record() -> dict:
    """What every result file names: the commit (:func:`git_commit`), the date (UTC) and the
    environment (:func:`environment`)."""
    return {"commit": git_commit(), "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "environment": environment()}


def provenance(runners_: dict) -> dict:
    """:func:`record`, and the checkpoint (path, training record) behind each runner: its tap
    policy, or its only policy (e.g. a swipe runner)."""
    return {**record(),
            "checkpoints": {s: {"path": _main_policy(r).path,
                                "actions": _main_policy(r).actions,
                                "solver": r.solvers[_main_operator(r)],
                                "record": _main_policy(r).meta.get("record", {})}
                            for s, r in runners_.items()}}


def _main_operator(runner: Runner) -> str:
    return "tap" if "tap" in runner.policies else next(iter(runner.policies))


def _main_policy(runner: Runner):
    return runner.policies[_main_operator(runner)]


def write(out: Path, name: str, doc: dict) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
    path.write_text(json.dumps(doc, indent=1, default=_default))
    return path


def _default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return None if np.isnan(o) else float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as p
    return p
