"""The ``l2m`` command line.

    l2m synthesize LOG [--runs N] [--style fast|normal|accurate] [--seed K]
                       [--posture flat|handheld] [--out DIR]
    l2m render RUN_DIR [--out FILE]
    l2m checkpoints
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _synthesize_parser(sub):
    p = sub.add_parser(
        "synthesize", help="synthesise the motion behind a touch log",
        description="Synthesise the motion that could have produced a touch log: the shipped "
                    "motor operators perform every tap and swipe of every episode, N times with "
                    "motor noise, on the CPU MuJoCo replay. Writes events.parquet, runs.parquet, "
                    "trajectories.npz, summary.json and figures to --out.")
    p.add_argument("log", type=Path, metavar="LOG",
                   help="an Android-in-the-Wild TFRecord (gzip or not), a JSON or CSV touch log "
                        "(docs/logs.md), or a directory of them")
    p.add_argument("--runs", type=int, default=200,
                   help="noisy repetitions per episode (default 200, as in the paper)")
    p.add_argument("--style", choices=("fast", "normal", "accurate"), default=None,
                   help="tap style for events that do not name one (default normal)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the motor noise; the same seed gives the same outputs (with "
                        "--backend cpu, on any machine)")
    p.add_argument("--posture", choices=("flat", "handheld"), default=None,
                   help="phone flat on the table or handheld (default: the log's, else flat)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default out/<log name>)")
    p.add_argument("--episode", action="append", default=None, metavar="ID",
                   help="synthesise only this episode (repeatable; default: all)")
    p.add_argument("--rest", action="store_true",
                   help="add the reference implementation's rest movement between actions")
    p.add_argument("--backend", choices=("cpu", "mjx"), default="cpu",
                   help="cpu: the CPU MuJoCo runner, one run at a time in worker processes "
                        "(default); mjx: all runs batched on MJX, split over every local "
                        "device -- for GPUs")
    p.add_argument("--devices", type=int, default=None,
                   help="--backend mjx: local devices to use (default all)")
    p.add_argument("--per-episode", action="store_true",
                   help="write each episode to its own folder OUT/<episode id>/ as soon as it is "
                        "done; a rerun skips episodes whose summary.json exists (resumable "
                        "corpus-scale runs)")
    p.add_argument("--shard", default=None, metavar="K/N",
                   help="with --per-episode: only every N-th episode starting at K (0-based), "
                        "to split a corpus over processes or hosts (docs/scaling.md)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: one per core, at most 8)")
    p.add_argument("--checkpoints", type=Path, default=None,
                   help="folder of policy files (default: the shipped checkpoints/)")
    p.add_argument("--emulator", default=None, metavar="aitw|prototype:FILE",
                   help="drive an app with the simulated touches: 'aitw' replays an Android-in-"
                        "the-Wild episode's own screens (errors against its UI boxes); "
                        "'prototype:FILE' a prototype UI (docs/emulators.md)")
    p.add_argument("--on-miss", choices=("retry", "end"), default="retry",
                   help="AitW replay: after a touch off the logged element, stay on the screen "
                        "(the operator tries again) or end the run")
    # the names of runner.REPLAY_SOLVERS (spelt out: --help does not import the runner)
    p.add_argument("--solver", choices=("trained", "mujoco"), default="trained",
                   help="constraint solver of the replay: trained (each operator at its "
                        "policy's own setting, e.g. 4 / 8 Newton / line-search iterations; "
                        "default) or mujoco (MuJoCo's "
                        "converged default, 100 / 50: joint limits hold; the shipped policies "
                        "then miss the bottom of the screen, docs/results.md item 10)")
    p.add_argument("--video", action="store_true",
                   help="also render run 0 of each episode as MP4 (needs EGL or OSMesa)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def cmd_synthesize(args) -> int:
    from l2m_jax import synthesis
    from l2m_jax.logs import LogError
    from l2m_jax.policy import PolicyError

    if args.runs < 1:
        print("error: --runs must be at least 1", file=sys.stderr)
        return 2
    out = args.out or Path("out") / args.log.name.split(".")[0]
    opts = synthesis.Options(runs=args.runs, style=args.style, seed=args.seed,
                             posture=args.posture, rest=args.rest, workers=args.workers,
                             emulator=args.emulator, on_miss=args.on_miss,
                             episodes=tuple(args.episode) if args.episode else None,
                             backend=args.backend, devices=args.devices, solver=args.solver)
    if args.checkpoints is not None:
        opts.checkpoints = args.checkpoints
    if args.shard and not args.per_episode:
        print("error: --shard needs --per-episode", file=sys.stderr)
        return 2
    try:
        if args.per_episode:
            return _per_episode(args, out, opts)
        summary = synthesis.synthesize(args.log, out, opts, progress=not args.quiet)
    except (LogError, synthesis.SynthesisError, PolicyError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if args.video:
        from l2m_jax import video
        runs_by_episode = _first_runs(out, len(summary["episodes"]))
        for ei, run in runs_by_episode:
            try:
                info = video.render_run(out, out / f"video_episode{ei}.mp4", run=run)
            except video.RenderError as e:
                print(f"error: {e}", file=sys.stderr)
                return 1
            print(f"wrote {info['file']} ({info['frames']} frames, {info['render_fps']:.1f} "
                  f"frames/s with {info['gl']})")
    print(f"\noutputs in {out}/")
    return 0


def _per_episode(args, out, opts) -> int:
    """Stream a corpus: one output folder per episode, skipping finished ones."""
    import dataclasses
    from l2m_jax import synthesis
    from l2m_jax.logs import read_log

    k, n = 0, 1
    if args.shard:
        try:
            k, n = (int(v) for v in args.shard.split("/"))
            assert 0 <= k < n
        except (ValueError, AssertionError):
            print(f"error: --shard {args.shard!r}: expected K/N with 0 <= K < N", file=sys.stderr)
            return 2
    ids = [e.episode_id for e in read_log(args.log)]
    if opts.episodes:
        ids = [i for i in ids if i in opts.episodes]
    mine = ids[k::n]
    done = skipped = 0
    for i, eid in enumerate(mine):
        folder = out / _safe(eid)
        if (folder / "summary.json").exists():
            skipped += 1
            continue
        synthesis.synthesize(args.log, folder, dataclasses.replace(opts, episodes=(eid,)),
                             progress=not args.quiet, echo=print)
        done += 1
        print(f"[{i + 1}/{len(mine)}] episode {eid} -> {folder}/", flush=True)
    print(f"\n{done} episode(s) synthesised, {skipped} already done, shard {k}/{n} of "
          f"{len(ids)} episode(s); outputs in {out}/")
    return 0


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in str(name)) or "episode"


def _first_runs(out, n_episodes):
    import numpy as np
    z = np.load(out / "trajectories.npz")
    ep = z["run_episode_index"]
    return [(e, int(np.flatnonzero(ep == e)[0])) for e in range(n_episodes)]


def cmd_checkpoints(args) -> int:
    from l2m_jax import policy, synthesis
    d = synthesis.PACKAGE_CHECKPOINTS
    files = sorted(d.glob("*.npz"))
    if not files:
        print(f"no checkpoints in {d}")
        return 1
    for f in files:
        try:
            p = policy.load(f)
        except policy.PolicyError as e:
            print(f"{f.name}: INVALID ({e})")
            continue
        rec = p.meta.get("record", {})
        cfg = p.env_config
        print(f"{f.name}: {cfg['operator']} style {cfg['reward']['style']}, posture "
              f"{cfg['scene']['posture']}, hand {cfg['scene']['hand']}, "
              f"{rec.get('env_steps', '?')} env steps on {rec.get('device', '?')}, "
              f"success {rec.get('success_rate', float('nan')):.3f} at level {rec.get('level', '?')}"
              + (f", {len(rec['lineage'])} training leg(s) on record" if "lineage" in rec else ""))
    return 0


def cmd_render(args) -> int:
    from l2m_jax import video
    return video.render_cli(args)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="l2m", description="l2m-jax: biomechanical motion "
                                     "synthesis from touch logs (Log2Motion on JAX/MJX)")
    sub = parser.add_subparsers(dest="command", required=True)
    _synthesize_parser(sub)
    r = sub.add_parser("render", help="render a saved synthesis as MP4")
    r.add_argument("run_dir", type=Path, help="an output folder of `l2m synthesize`")
    r.add_argument("--out", type=Path, default=None, help="MP4 file (default RUN_DIR/video.mp4)")
    r.add_argument("--run", type=int, default=0,
                   help="which saved run to render (index in trajectories.npz; default 0)")
    r.add_argument("--fps", type=int, default=30)
    r.add_argument("--size", default="640x480", help="WIDTHxHEIGHT")
    sub.add_parser("checkpoints", help="list the shipped policies")
    args = parser.parse_args(argv)
    if args.command == "synthesize":
        return cmd_synthesize(args)
    if args.command == "render":
        return cmd_render(args)
    return cmd_checkpoints(args)


if __name__ == "__main__":
    sys.exit(main())
