"""Synthesis: a touch log in, the motion that could have produced it out (the main job).

For every episode of the log: plan the events as motor operators (:mod:`l2m_jax.plan`), then
perform them ``runs`` times with motor noise on the CPU MuJoCo replay (:mod:`l2m_jax.runner`),
chaining each operator from the body state the previous one ended in (joint positions and
velocities, muscle activations, control state). Optionally a rest movement toward the posture's
rest position follows each action (reference implementation). Every run is seeded from
``(seed, episode, run)``, so outputs do not depend on the number of worker processes.

Outputs (one folder): ``events.parquet`` (one row per event and run), ``runs.parquet`` (one row
per run), ``trajectories.npz``, ``summary.json`` and PNG figures (:mod:`l2m_jax.plots`).
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import time
from pathlib import Path

import numpy as np

from l2m_jax import plan as plan_lib
from l2m_jax.logs import Episode, LogError, read_log
from l2m_jax.policy import PolicyError, load as load_policy

PACKAGE_CHECKPOINTS = Path(__file__).resolve().parent.parent / "checkpoints"
if not PACKAGE_CHECKPOINTS.exists():  # installed non-editable: the policies ship as package data
    PACKAGE_CHECKPOINTS = Path(__file__).resolve().parent / "checkpoints"
STYLES = ("fast", "normal", "accurate")


class SynthesisError(RuntimeError):
    """Synthesis cannot run as asked (missing checkpoint, incompatible policies, ...)."""


def checkpoint_name(operator: str, style: str | None, posture: str) -> str:
    base = "swipe" if operator == "swipe" else f"tap_{style}"
    return base + ("" if posture == "flat" else f"_{posture}") + ".npz"


def find_checkpoint(operator: str, style: str | None, posture: str, directory: Path) -> Path:
    path = Path(directory) / checkpoint_name(operator, style, posture)
    if path.exists():
        return path
    have = sorted(p.name for p in Path(directory).glob("*.npz")) if Path(directory).exists() else []
    raise SynthesisError(
        f"missing checkpoint {path} (needed for {operator}"
        + (f", style {style}" if operator == "tap" else "") + f", posture {posture}); "
        f"available in {directory}: {', '.join(have) or 'none'}")


@dataclasses.dataclass
class Options:
    runs: int = 200
    style: str | None = None          # default style for events without their own
    seed: int = 0
    posture: str | None = None        # default: the log's, else flat
    rest: bool = False                # rest movement between actions
    rest_seconds: float = 0.4
    keep_joint_runs: int = 20         # runs whose joint angles / activations are saved
    workers: int | None = None
    checkpoints: Path = PACKAGE_CHECKPOINTS
    default_target_mm: float = 10.0
    episodes: tuple[str, ...] | None = None   # synthesise only these episode ids
    backend: str = "cpu"              # cpu: CPU runner, one run at a time | mjx: batched on MJX
    devices: int | None = None        # mjx: local devices to split the runs over (default all)
    emulator: str | None = None       # None | "aitw" | "prototype:PATH"
    on_miss: str = "retry"            # AitW replay: a miss keeps the screen ("retry") or ends
    solver: str = "trained"           # CPU replay's constraint solver: trained | mujoco (converged)


# ---------------------------------------------------------------------- one run
_WORKER: dict = {}


def _runner_for(style: str, posture: str, opts: Options, need_swipe: bool, backend="cpu"):
    """The runner (CPU, or batched on MJX) for a style and posture, cached per process and keyed
    by the checkpoint files themselves (path and modification time), so that a batched runner is
    compiled once for all episodes that use it."""
    paths = {"tap": find_checkpoint("tap", style, posture, opts.checkpoints)}
    if need_swipe:
        paths["swipe"] = find_checkpoint("swipe", None, posture, opts.checkpoints)
    key = (backend, opts.devices if backend == "mjx" else None, opts.solver,
           tuple((op, str(p.resolve()), p.stat().st_mtime_ns) for op, p in paths.items()))
    if key not in _WORKER:
        pols = {op: load_policy(p) for op, p in paths.items()}
        from l2m_jax.runner import REPLAY_SOLVERS, Runner
        if backend == "mjx":
            from l2m_jax.batched import BatchedRunner
            _WORKER[key] = BatchedRunner(pols, devices=opts.devices,
                                         solver=REPLAY_SOLVERS[opts.solver])
        else:
            _WORKER[key] = Runner(pols, solver=REPLAY_SOLVERS[opts.solver])
    return _WORKER[key]


def _task(op):
    from l2m_jax.runner import Task
    return Task(operator=op.kind, target_mm=tuple(op.target_mm), width_mm=float(op.width_mm),
                end_mm=tuple(op.end_mm), box_mm=op.box_mm)


def make_emulator(kind: str | None, episode: Episode | None, on_miss: str = "retry"):
    """The emulator a synthesis drives: None, ``"aitw"`` (replay of the episode's own recorded
    screens and UI boxes) or ``"prototype:PATH"`` (a prototype UI file, docs/emulators.md)."""
    if kind is None:
        return None
    from l2m_jax import emulators
    if kind == "aitw":
        if episode is None or not episode.steps:
            raise SynthesisError("--emulator aitw needs an Android-in-the-Wild log (recorded "
                                 "screens and UI annotations); this log has none")
        return emulators.AitwReplayEmulator.from_episode(episode, on_miss=on_miss)
    if kind.startswith("prototype:"):
        try:
            return emulators.PrototypeEmulator(kind.split(":", 1)[1])
        except emulators.PrototypeError as e:
            raise SynthesisError(f"--emulator {kind}: {e}") from e
    raise SynthesisError(f"unknown emulator {kind!r}: use aitw or prototype:PATH")


def emulator_from_summary(summary: dict, episode_index: int):
    """Rebuild the emulator of a saved synthesis (for replaying its touches, e.g. in videos)."""
    spec = summary.get("emulator")
    if not spec:
        return None
    episode = None
    if spec["kind"] == "aitw":
        episode = read_log(summary["log"])[episode_index]
    return make_emulator(spec["kind"], episode, spec.get("on_miss", "retry"))


def run_once(plan, episode_index: int, run: int, opts: Options, posture: str) -> dict:
    """One noisy repetition of a planned episode; returns rows and trajectories."""
    from l2m_jax import measures, scene
    from l2m_jax.mirror import ScreenMirror
    from l2m_jax.runner import Task
    need_swipe = any(op.kind == "swipe" for op in plan.operators)
    rng = np.random.default_rng([opts.seed, episode_index, run])
    rows, tips, joints, acts, bounds, contacts = [], [], [], [], [], []
    state = None
    t0 = 0
    per_muscle = None
    mirror = None
    episodes = _WORKER.get("episodes")
    emu = make_emulator(opts.emulator, episodes[episode_index] if episodes else None, opts.on_miss)

    def record(traj, t0):
        """Append one movement's records (and send its touches to the emulator)."""
        if mirror is not None:
            mirror.feed(traj.in_contact, traj.point_mm, step0=t0)
        tips.append(traj.tip)
        contacts.append(traj.point_mm)
        if run < opts.keep_joint_runs:
            joints.append(traj.qpos)
            acts.append(traj.act)
        return t0 + len(traj.t)
    for k, op in enumerate(plan.operators):
        runner = _runner_for(op.style, posture, opts, need_swipe)
        if emu is not None and mirror is None:
            emu.reset()
            mirror = ScreenMirror(runner.model, emu, runner.screen)
        if state is None:
            state = runner.rest_state()
        started_in_contact = bool(state.in_contact)
        task = _task(op)
        traj, state, outcome = runner.run(task, state, rng=rng)
        if outcome.reason in ("out_of_bounds", "nonfinite"):
            state = runner.rest_state()       # the next operator starts from rest
        free = runner.index.free_actuators
        row, pm = measures.event_measures(traj, outcome, task, runner.screen, runner.config.ctrl_dt,
                                          runner.index.fmax, free, started_in_contact,
                                          runner.joint_ranges)
        per_muscle = pm if per_muscle is None else per_muscle + pm
        row.update({"episode": plan.episode_id, "run": run, "event": k, "step": op.event_step,
                    "event_kind": op.event_kind or op.kind, "style": op.style,
                    "target_source": op.source, "start_s": t0 * runner.config.ctrl_dt})
        rows.append(row)
        bounds.append((t0, t0 + len(traj.t)))
        t0 = record(traj, t0)
        if opts.rest and k < len(plan.operators) - 1:
            rest_mm = scene.rest_point_mm(posture, k)
            rtraj, state, _ = runner.run(Task("tap", rest_mm, 10.0), state, rng=rng,
                                         max_steps=int(round(opts.rest_seconds / runner.config.ctrl_dt)),
                                         stop_on_success=False)
            t0 = record(rtraj, t0)
    if mirror is not None:
        mirror.finish()
        for row, (a, b) in zip(rows, bounds):
            g = next((g for g in mirror.gestures if a <= g.start_step < b), None)
            row["emulator_hit"] = None if g is None else g.hit
            row["emulator_changed"] = None if g is None else bool(g.changed)
            row["emulator_element"] = None if g is None else g.element
    return {"rows": rows, "tip": np.concatenate(tips), "bounds": bounds,
            "contact": np.concatenate(contacts),
            "qpos": np.concatenate(joints) if joints else None,
            "act": np.concatenate(acts) if acts else None, "per_muscle": per_muscle,
            "episode_index": episode_index, "run": run}


def _work(args):
    plan, ei, r, opts, posture = args
    return run_once(plan, ei, r, opts, posture)


# ---------------------------------------------------------------------- the job
def plan_log(episodes: list[Episode], opts: Options):
    plans = []
    for ep in episodes:
        posture = opts.posture or ep.posture or "flat"
        style = opts.style or "normal"
        p = plan_lib.plan_episode(ep, style=style, default_target_mm=opts.default_target_mm,
                                  posture=posture)
        if not p.operators:
            raise LogError("no tap or swipe to synthesise", file=ep.source, episode=ep.episode_id)
        plans.append((p, posture))
    return plans


def check_checkpoints(plans, opts: Options) -> dict:
    """Resolve and load every checkpoint the plans need, before any work starts."""
    used = {}
    for p, posture in plans:
        for op in p.operators:
            key = ("tap", op.style, posture) if op.kind == "tap" else ("swipe", None, posture)
            if key not in used:
                path = find_checkpoint(key[0], key[1], posture, opts.checkpoints)
                try:
                    pol = load_policy(path)
                except PolicyError as e:
                    raise SynthesisError(str(e)) from e
                used[key] = (path, pol)
    return used


def synthesize(log: str | Path, out: str | Path, opts: Options, *, progress: bool = True,
               echo=print) -> dict:
    """The main job: read, plan, roll out, measure, write. Returns the summary dict."""
    from l2m_jax import outputs

    t_start = time.time()
    from l2m_jax.runner import REPLAY_SOLVERS
    if opts.solver not in REPLAY_SOLVERS:
        raise SynthesisError(f"unknown solver {opts.solver!r}: {' or '.join(REPLAY_SOLVERS)}")
    log = Path(log)
    episodes = read_log(log)
    if opts.episodes:
        have = [e.episode_id for e in episodes]
        missing = [e for e in opts.episodes if e not in have]
        if missing:
            raise LogError(f"no episode {', '.join(map(repr, missing))}; the log has "
                           f"{', '.join(map(repr, have))}", file=str(log))
        episodes = [e for e in episodes if e.episode_id in opts.episodes]
    plans = plan_log(episodes, opts)
    used = check_checkpoints(plans, opts)
    for ep in episodes:                      # fail early on a bad emulator option
        make_emulator(opts.emulator, ep, opts.on_miss)
    _WORKER["episodes"] = episodes           # inherited by forked workers
    out = Path(out)
    if opts.backend == "mjx":
        if opts.emulator or opts.rest:
            raise SynthesisError("--backend mjx does not drive emulators or rest movements "
                                 "yet; use --backend cpu")
        out.mkdir(parents=True, exist_ok=True)
        results = synthesize_batched(plans, opts, progress)
        where = f"mjx backend, {opts.devices or 'all local'} device(s)"
        summary = outputs.write_all(out, log, episodes, plans, results, used, opts,
                                    time.time() - t_start, where)
        echo(outputs.summary_table(summary))
        return summary
    if opts.backend != "cpu":
        raise SynthesisError(f"unknown backend {opts.backend!r}: cpu or mjx")
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(p, ei, r, opts, posture) for ei, (p, posture) in enumerate(plans)
            for r in range(opts.runs)]
    workers = opts.workers or min(os.cpu_count() or 1, max(1, len(jobs) // 4), 8)
    results = []
    bar = _progress(len(jobs), progress)
    if workers > 1:
        ctx = mp.get_context("fork")
        with ctx.Pool(workers) as pool:
            for res in pool.imap_unordered(_work, jobs, chunksize=max(1, len(jobs) // (8 * workers))):
                results.append(res)
                bar.update(1)
    else:
        for job in jobs:
            results.append(_work(job))
            bar.update(1)
    bar.close()
    results.sort(key=lambda r: (r["episode_index"], r["run"]))
    elapsed = time.time() - t_start
    summary = outputs.write_all(out, log, episodes, plans, results, used, opts, elapsed,
                                workers)
    echo(outputs.summary_table(summary))
    return summary


def synthesize_batched(plans, opts: Options, progress: bool) -> list[dict]:
    """All runs of each episode at once on MJX (:mod:`l2m_jax.batched`), same result layout as
    :func:`run_once`."""
    import jax
    from l2m_jax import measures

    results = []
    bar = _progress(sum(len(p.operators) for p, _ in plans), progress)
    for ei, (plan, posture) in enumerate(plans):
        styles = {op.style for op in plan.operators if op.kind == "tap"} or {opts.style or "normal"}
        need_swipe = any(op.kind == "swipe" for op in plan.operators)
        runners = {style: _runner_for(style, posture, opts, need_swipe, backend="mjx")
                   for style in styles}
        r0 = next(iter(runners.values()))
        keys = jax.vmap(lambda r: jax.random.fold_in(jax.random.fold_in(
            jax.random.PRNGKey(opts.seed), ei), r))(jax.numpy.arange(opts.runs))
        state = r0.rest_states(keys)
        per_run = [{"rows": [], "tip": [], "bounds": [], "contact": [], "qpos": [], "act": [],
                    "per_muscle": None, "episode_index": ei, "run": r} for r in range(opts.runs)]
        t0 = np.zeros(opts.runs, int)
        in_contact = np.zeros(opts.runs, bool)
        for k, op in enumerate(plan.operators):
            br = runners.get(op.style, r0)
            task = _task(op)
            state, trajs, outs = br.run(task, state)
            reset = np.array([o.reason in ("out_of_bounds", "nonfinite") for o in outs])
            if reset.any():
                state = br.reset_where(state, jax.numpy.asarray(reset))
            for r, (traj, o) in enumerate(zip(trajs, outs)):
                row, pm = measures.event_measures(traj, o, task, br.screen, br.config.ctrl_dt,
                                                  br.index.fmax, br.index.free_actuators,
                                                  bool(in_contact[r]), br.joint_ranges)
                row.update({"episode": plan.episode_id, "run": r, "event": k, "step": op.event_step,
                            "event_kind": op.event_kind or op.kind, "style": op.style,
                            "target_source": op.source, "start_s": t0[r] * br.config.ctrl_dt})
                res = per_run[r]
                res["rows"].append(row)
                res["per_muscle"] = pm if res["per_muscle"] is None else res["per_muscle"] + pm
                res["bounds"].append((int(t0[r]), int(t0[r]) + len(traj.t)))
                t0[r] += len(traj.t)
                res["tip"].append(traj.tip)
                res["contact"].append(traj.point_mm)
                if r < opts.keep_joint_runs:
                    res["qpos"].append(traj.qpos)
                    res["act"].append(traj.act)
                in_contact[r] = bool(traj.in_contact[-1]) if len(traj.in_contact) and not reset[r] else False
            bar.update(1)
        for res in per_run:
            res["tip"] = np.concatenate(res["tip"])
            res["contact"] = np.concatenate(res["contact"])
            res["qpos"] = np.concatenate(res["qpos"]) if res["qpos"] else None
            res["act"] = np.concatenate(res["act"]) if res["act"] else None
        results.extend(per_run)
    bar.close()
    return results


def _progress(total: int, enabled: bool):
    try:
        from tqdm import tqdm
        return tqdm(total=total, desc="synthesising runs", unit="run", disable=not enabled)
    except ImportError:  # pragma: no cover
        class _Null:
            def update(self, n): pass
            def close(self): pass
        return _Null()
