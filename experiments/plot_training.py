"""Training curves from a run's metrics.csv: success rate vs env steps and vs wall time.

    python -m experiments.plot_training runs/tap_normal/metrics.csv --out docs/training/tap_normal_curve.png
    python -m experiments.plot_training runs/tap_normal_816/metrics.csv --out curve.png \
        --compare docs/training/tap_normal_metrics.csv="tap_normal (GPU, 4 / 8)"

`--compare` draws another run's success against env steps in the first panel (thin, with its
level changes as ticks on the top edge), to compare two runs at equal steps.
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
    p.add_argument("--compare", action="append", default=[], metavar="METRICS=LABEL",
                   help="another run's metrics.csv to draw in the first panel; repeatable")
    args = p.parse_args(argv)
    others = []
    for item in args.compare:
        path, sep, label = item.partition("=")
        if not sep or not label:
            raise SystemExit(f"--compare {item!r}: expected METRICS=LABEL, e.g. "
                             "docs/training/tap_normal_metrics.csv=GPU")
        if not Path(path).is_file():
            raise SystemExit(f"--compare {item!r}: no file {path}")
        others.append((read_metrics(Path(path)), label))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = read_metrics(args.metrics)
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
    xmax = max(df["env_steps"].max() / 1e6, 1e-3) * 1.02   # the other runs may be longer
    for other, text in others:
        other = other[other["env_steps"] / 1e6 <= xmax]
        x = other["env_steps"] / 1e6
        line, = axes[0].plot(x, other["success_rate"], lw=0.8, alpha=0.8, label=text)
        for lvl in sorted(other["level"].unique())[1:]:
            axes[0].plot(x[other["level"] >= lvl].iloc[0], 1.0, marker="v", ms=4,
                         color=line.get_color(), clip_on=False)
    if others:
        axes[0].set_xlim(0, xmax)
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


def read_metrics(path: Path) -> pd.DataFrame:
    """A run's metrics.csv without the first line of each leg: that line covers the compile
    and only the episodes that ended within one iteration (the quick ones), a spike, not a
    measurement."""
    df = pd.read_csv(path)
    missing = [c for c in ("env_steps", "steps_per_s", "success_rate", "level") if c not in df]
    if missing:
        raise SystemExit(f"{path}: not a training metrics.csv (no column {', '.join(missing)})")
    return df[df["steps_per_s"] >= 0.2 * df["steps_per_s"].median()].reset_index(drop=True)


if __name__ == "__main__":
    raise SystemExit(main())
