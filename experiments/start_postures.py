"""Make a set of start postures for training (l2m_jax.starts): for each point of a grid over
the screen, a posture that holds the fingertip still ``--above-mm`` over it with the joints the
shoulder's couplings do not drive at least ``--margin-deg`` inside their ranges
(experiments.reach's hold, from the inverse kinematics). Points whose posture is not held are
left out and named. Writes mjcf/start_postures/{posture}_{hand}.npz (or --dest: ``qpos``,
``act`` and ``points_mm``, the points held) and a JSON of the figures beside it. The posture
guide's table (l2m_jax.guide) is one made with ``--grid 4 8 --above-mm 3 --dest
mjcf/guide_postures/flat_locked.npz``.

    python -m experiments.start_postures [--grid 3 4] [--above-mm 20] [--margin-deg 10]
                                         [--posture flat|handheld] [--dest FILE.npz]
"""

import json
from pathlib import Path

import numpy as np

from experiments import _common as C
from experiments.reach import scene_kinematics
from experiments.screen_map import button_grid
from l2m_jax import starts


def main(argv=None) -> int:
    p = C.parser("start_postures", __doc__.split("\n\n")[0], styles=("normal",), runs=None)
    p.add_argument("--grid", type=int, nargs=2, default=[3, 4], metavar=("COLS", "ROWS"))
    p.add_argument("--above-mm", type=float, default=20.0,
                   help="fingertip height over the screen point (mm; 20)")
    p.add_argument("--margin-deg", type=float, default=10.0,
                   help="joints this far inside their ranges (deg; 10)")
    p.add_argument("--dest", type=Path, default=None,
                   help="the .npz to write (default mjcf/start_postures/{posture}_{hand}.npz)")
    args = p.parse_args(argv)
    kin, runners = scene_kinematics("start_postures", args)
    runner = kin.runner
    xs, ys = button_grid(runner.scene_config.phone, *args.grid, 10.0)
    points = [(float(x), float(y)) for y in ys for x in xs]
    qpos, act, held, cells = [], [], [], []
    for i, pt in enumerate(points):
        q, a, fig = kin.held_posture(pt, args.above_mm)
        cells.append({"x_mm": pt[0], "y_mm": pt[1], **fig})
        if fig["holdable"]:
            qpos.append(q)
            act.append(a)
            held.append(pt)
        print(f"  point {i + 1} of {len(points)} ({pt[0]:.1f}, {pt[1]:.1f}) mm: "
              f"{'held' if fig['holdable'] else 'NOT held, left out'} (joints >= "
              f"{fig['hold_margin_deg']:.1f} deg inside, drift {fig['hold_drift_mm']:.1f} mm "
              f"in 0.5 s)", flush=True)
    if not qpos:
        raise SystemExit("start_postures: no point was held; nothing written")
    sc = runner.scene_config
    dest = args.dest or starts.default_path(sc.posture, sc.hand)
    dest.parent.mkdir(parents=True, exist_ok=True)
    np.savez(dest, qpos=np.asarray(qpos), act=np.asarray(act), points_mm=np.asarray(held))
    starts.load(dest, runner.model)            # what the environment will check, checked now
    left_out = [(c["x_mm"], c["y_mm"]) for c in cells if not c["holdable"]]
    dest.with_suffix(".json").write_text(json.dumps({
        "postures": len(qpos), "points": len(points), "left_out": left_out,
        "grid": list(args.grid), "above_mm": args.above_mm, "margin_deg": args.margin_deg,
        "posture": sc.posture, "hand": sc.hand, "cells": cells, **C.provenance(runners)},
        indent=1))
    print(f"start postures: {len(qpos)} of {len(points)} points held {args.above_mm:g} mm over "
          f"the screen with the joints >= {args.margin_deg:g} deg inside their ranges"
          + (f"; left out {left_out}" if left_out else "") + f"\nwrote {dest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
