"""The paper's AitW demonstrations: for each shipped example episode, N runs (200), with the
distributions of error rate, duration and effort.

    python -m experiments.aitw_demo [--runs 200] [--logs examples/sample_episode_clock.json ...]
"""

import argparse
from pathlib import Path

import pandas as pd

from experiments import _common as C
from l2m_jax import synthesis


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.aitw_demo", description=__doc__.split("\n\n")[0])
    p.add_argument("--logs", nargs="+", default=["examples/sample_episode_clock.json"])
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--style", default="normal", choices=C.STYLES)
    p.add_argument("--out", type=Path, default=Path("out") / "aitw_demo")
    p.add_argument("--checkpoints", type=Path, default=synthesis.PACKAGE_CHECKPOINTS)
    p.add_argument("--workers", type=int, default=None)
    args = p.parse_args(argv)
    doc, frames = {}, {}
    for log in args.logs:
        name = Path(log).name.split(".")[0]
        opts = synthesis.Options(runs=args.runs, seed=args.seed, style=args.style,
                                 checkpoints=args.checkpoints, workers=args.workers)
        try:
            synthesis.synthesize(log, args.out / name, opts, progress=False,
                                     echo=lambda t: None)
        except synthesis.SynthesisError as e:
            doc[name] = {"error": str(e)}
            print(f"{name}: {e}")
            continue
        runs = pd.read_parquet(args.out / name / "runs.parquet")
        frames[name] = runs
        doc[name] = {k: {"median": float(runs[k].median()), "mean": float(runs[k].mean()),
                         "q25": float(runs[k].quantile(0.25)), "q75": float(runs[k].quantile(0.75))}
                     for k in ("error_rate", "duration_s", "effort_total")}
        doc[name]["events"] = int(runs["events"].iloc[0])
    plt = C.plt()
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.2))
    for ax, k, label in zip(axes, ("error_rate", "duration_s", "effort_total"),
                            ("error rate", "duration (s)", "effort, CE total (%)")):
        if frames:
            ax.boxplot([f[k] for f in frames.values()], tick_labels=list(frames))
        ax.set_ylabel(label)
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "aitw_demo.png", dpi=120)
    path = C.write(args.out, "aitw_demo", {
        "episodes": doc, "runs": args.runs, "style": args.style, "seed": args.seed, **C.record()})
    print(f"wrote {path} and aitw_demo.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
