"""Where on the screen an operator succeeds: a grid of buttons over the whole screen, each tapped
``--runs`` times (from rest, or after a tap on a random other button), with success rate, clean
rate (success with no wrong touch-down) and median time to success per button, as heat maps.

    python -m experiments.screen_map [--styles normal] [--grid 4 8] [--width 10] [--runs 8]
        [--start rest|chained]
"""

import numpy as np

from experiments import _common as C
from l2m_jax.evaluate import button_room
from l2m_jax.runner import Task


def button_grid(phone, cols: int, rows: int, width_mm: float, margin_mm: float = 1.0):
    """Centres (mm, phone frame) of a cols x rows grid of buttons, each wholly on the screen;
    rows run from the top of the screen (+y) down."""
    if cols < 1 or rows < 1:
        raise ValueError(f"--grid {cols} {rows}: needs at least one column and one row")
    half = button_room(phone, width_mm, margin_mm)
    if np.any(half < 0):
        raise ValueError(f"a {width_mm:g} mm button does not fit on the "
                         f"{phone.screen_w_mm:g} x {phone.screen_h_mm:g} mm screen")
    xs = np.linspace(-half[0], half[0], cols) if cols > 1 else np.zeros(1)
    ys = np.linspace(half[1], -half[1], rows) if rows > 1 else np.zeros(1)
    return xs, ys


def tap_cell(runner, rng, target, width_mm, start, phone):
    """One tap on ``target``: from rest, or ("chained") from the end of a tap on a random
    14 mm button elsewhere. Returns None when that first tap failed."""
    state = None
    if start == "chained":
        half = button_room(phone, 14.0)
        first = tuple(float(v) for v in rng.uniform(-half, half))
        _, state, out0 = runner.run(Task("tap", first, 14.0), rng=rng)
        if not out0.success:
            return None
    _, _, out = runner.run(Task("tap", tuple(float(v) for v in target), width_mm), state,
                           rng=rng)
    mt = (out.success_step + 1) * runner.config.ctrl_dt if out.success else np.nan
    return bool(out.success), bool(out.success and out.errors == 0), mt, out.reason


def _mean(grid):
    """Mean over the buttons that were tapped (None if no start tap succeeded anywhere)."""
    return float(np.nanmean(grid)) if np.isfinite(grid).any() else None


def _fmt(v):
    return "n/a" if v is None or not np.isfinite(v) else f"{v:.3f}"


def main(argv=None) -> int:
    p = C.parser("screen_map", __doc__.split("\n\n")[0], styles=("normal",), runs=8)
    p.add_argument("--grid", type=int, nargs=2, default=[4, 8], metavar=("COLS", "ROWS"))
    p.add_argument("--width", type=float, default=10.0, help="button diameter, mm (10)")
    p.add_argument("--start", choices=("rest", "chained"), default="rest")
    args = p.parse_args(argv)
    runners, missing = C.runners(args)
    out, maps = {}, {}
    for style, runner in runners.items():
        phone = runner.scene_config.phone
        xs, ys = button_grid(phone, *args.grid, args.width)
        rng = np.random.default_rng([args.seed, C.STYLES.index(style)])
        succ = np.full((len(ys), len(xs)), np.nan)
        clean, mt_med = succ.copy(), succ.copy()
        cells = []
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                res = [tap_cell(runner, rng, (x, y), args.width, args.start, phone)
                       for _ in range(args.runs)]
                done = [r for r in res if r is not None]
                reasons = {}
                for r in done:
                    reasons[r[3]] = reasons.get(r[3], 0) + 1
                if done:
                    succ[i, j] = np.mean([r[0] for r in done])
                    clean[i, j] = np.mean([r[1] for r in done])
                    mts = [r[2] for r in done if r[0]]
                    mt_med[i, j] = np.median(mts) if mts else np.nan
                cells.append({"x_mm": float(x), "y_mm": float(y), "n": len(done),
                              "start_failures": len(res) - len(done),
                              "success_rate": succ[i, j], "clean_rate": clean[i, j],
                              "time_to_success_median_s": mt_med[i, j], "reasons": reasons})
        out[style] = {"cells": cells, "success_rate": _mean(succ), "clean_rate": _mean(clean),
                      "worst_cell": min(cells, key=lambda c: (np.nan_to_num(c["success_rate"]),
                                                              np.nan_to_num(c["clean_rate"])))}
        maps[style] = (xs, ys, succ, clean, mt_med, phone)

    plt = C.plt()
    styles = list(maps)
    fig, axes = plt.subplots(max(len(styles), 1), 3, figsize=(9.0, 4.2 * max(len(styles), 1)),
                             squeeze=False)
    for row, style in zip(axes, styles):
        xs, ys, succ, clean, mt_med, phone = maps[style]
        w, h = phone.screen_w_mm, phone.screen_h_mm
        for ax, grid, title, cmap, lims in (
                (row[0], succ, "success", "viridis", (0, 1)),
                (row[1], clean, "success, no wrong touch", "viridis", (0, 1)),
                (row[2], mt_med, "median time to success (s)", "magma_r", (None, None))):
            im = ax.imshow(grid, extent=(-w / 2, w / 2, -h / 2, h / 2), origin="upper",
                           cmap=cmap, vmin=lims[0], vmax=lims[1], aspect="equal")
            for i, y in enumerate(ys):
                for j, x in enumerate(xs):
                    if np.isfinite(grid[i, j]):
                        r, g, b, _ = im.cmap(im.norm(grid[i, j]))
                        light = 0.299 * r + 0.587 * g + 0.114 * b > 0.5
                        ax.text(x, y, f"{grid[i, j]:.2f}", ha="center", va="center",
                                fontsize=6, color="black" if light else "white")
            ax.set_title(f"{style}: {title}", fontsize=8)
            ax.set_xlabel("x (mm)")
            fig.colorbar(im, ax=ax, fraction=0.05)
        row[0].set_ylabel(f"y (mm); {args.width:g} mm buttons, from {args.start}")
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "screen_map.png", dpi=120)
    path = C.write(args.out, "screen_map", {
        "styles": out, "missing_styles": missing, "runs": args.runs, "grid": list(args.grid),
        "width_mm": args.width, "start": args.start, **C.provenance(runners)})
    for style, d in out.items():
        wc = d["worst_cell"]
        print(f"{style}: success {_fmt(d['success_rate'])}, clean {_fmt(d['clean_rate'])} over "
              f"{len(d['cells'])} buttons; worst at ({wc['x_mm']:.1f}, {wc['y_mm']:.1f}) mm: "
              f"success {_fmt(wc['success_rate'])}, clean {_fmt(wc['clean_rate'])}")
    print(f"wrote {path} and screen_map.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
