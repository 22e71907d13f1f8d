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
    p.add_argument("log", type=Path,
                   help="an Android-in-the-Wild TFRecord (gzip or not), a JSON or CSV touch log "
                        "(docs/logs.md), or a directory of them")
    p.add_argument("--runs", type=int, default=200,
                   help="noisy repetitions per episode (default 200, as in the paper)")
    p.add_argument("--style", choices=("fast", "normal", "accurate"), default=None,
                   help="tap style for events that do not name one (default normal)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the motor noise; the same seed gives the same outputs")
    p.add_argument("--posture", choices=("flat", "handheld"), default=None,
                   help="phone flat on the table or handheld (default: the log's, else flat)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default out/<log name>)")
    p.add_argument("--rest", action="store_true",
                   help="add the reference implementation's rest movement between actions")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: one per core, at most 8)")
    p.add_argument("--checkpoints", type=Path, default=None,
                   help="folder of policy files (default: the shipped checkpoints/)")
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
                             posture=args.posture, rest=args.rest, workers=args.workers)
    if args.checkpoints is not None:
        opts.checkpoints = args.checkpoints
    try:
        synthesis.synthesize(args.log, out, opts, progress=not args.quiet)
    except (LogError, synthesis.SynthesisError, PolicyError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print(f"\noutputs in {out}/")
    return 0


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
              f"success {rec.get('success_rate', float('nan')):.3f} at level {rec.get('level', '?')}")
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
    r.add_argument("--run", type=int, default=0, help="which repetition to render")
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
