"""Training curves from a run's metrics.csv: success rate vs env steps and vs wall time.

    python -m experiments.plot_training runs/tap_normal/metrics.csv --out docs/training/tap_normal_curve.png
"""

import argparse
from pathlib import Path

import pandas as pd


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("metrics", type=Path)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--title", default=None)
    p.add_argument("--mark", action="append", default=[], metavar="STEPS=LABEL",
                   help="a red line where the run changed (e.g. 8.9e7=stiffer contacts); repeatable")
    args = p.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = pd.read_csv(args.metrics)
    # The first line of each leg covers the compile and only the episodes that ended within one
    # iteration (the quick ones): a spike, not a measurement. Drop those lines.
    df = df[df["steps_per_s"] >= 0.2 * df["steps_per_s"].median()].reset_index(drop=True)
    marks = []
    for item in args.mark:
        steps, sep, label = item.partition("=")
        try:
            if not sep:
                raise ValueError
            marks.append((float(steps), label))
        except ValueError:
            raise SystemExit(f"--mark {item!r}: expected STEPS=LABEL, e.g. 8.9e7=new physics")
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
    for ax, x, label in ((axes[0], df["env_steps"] / 1e6, "env steps (millions)"),
                         (axes[1], df["wall_time"] / 60, "wall time (min)")):
        ax.plot(x, df["success_rate"], label="success (training distribution)")
        ax.plot(x, df["window_success"], ls="--", label="curriculum window")
        for lvl in sorted(df["level"].unique())[1:]:
            ax.axvline(x[df["level"] >= lvl].iloc[0], color="grey", lw=0.6)
        for steps, text in marks:
            after = x[df["env_steps"] >= steps]
            if len(after):
                ax.axvline(after.iloc[0], color="red", lw=0.8, ls=":")
                ax.annotate(text, (after.iloc[0], 0.03), color="red", fontsize=7, rotation=90,
                            ha="right", va="bottom")
        ax.set_xlabel(label)
        ax.set_ylabel("success rate")
        ax.set_ylim(0, 1)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[2].plot(df["env_steps"] / 1e6, df["errors_per_success"], label="errors per success")
    axes[2].plot(df["env_steps"] / 1e6, df["movement_time_s"], label="movement time (s)")
    axes[2].set_xlabel("env steps (millions)")
    axes[2].legend(fontsize=8)
    fig.suptitle(args.title or f"{args.metrics.parent.name}: levels marked by grey lines")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
