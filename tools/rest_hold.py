"""Solve and store the rest activations (``l2m_jax.rest``) of the shipped policies' scenes.

    python tools/rest_hold.py [--checkpoints checkpoints] [--out mjcf/rest_hold.json]

For each policy in CHECKPOINTS, its training scene and that scene with the other posture and with
MuJoCo's converged solver (``--posture``, ``--solver mujoco``). The solve's result depends on the
machine's BLAS kernels (``l2m_jax.rest``); storing it makes every machine start from the same rest
state. Entries already in OUT are kept as they are (their values are what the committed results
were made with); ``--resolve`` solves them again.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from l2m_jax import rest, runner  # noqa: E402
from l2m_jax.policy import load  # noqa: E402


def scenes(checkpoints: Path) -> list:
    out = []
    for path in sorted(checkpoints.glob("*.npz")):
        out += [sc for sc in runner.replay_scenes(load(path)) if sc not in out]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoints", type=Path, default=REPO / "checkpoints")
    ap.add_argument("--out", type=Path, default=rest.HOLD_FILE)
    ap.add_argument("--resolve", action="store_true", help="solve stored scenes again")
    args = ap.parse_args()
    old = []
    if args.out.exists() and not args.resolve:
        old = list(json.loads(args.out.read_text())["holds"])
    holds = list(old)
    for sc in scenes(args.checkpoints):
        key = rest.scene_key(sc)
        if any(e["scene"] == key for e in holds):
            continue
        act = rest.solve_hold(sc)
        holds.append({"scene": key, "act": [float(v) for v in act]})
        print(f"solved {sc.posture} {sc.hand} {sc.iterations}/{sc.ls_iterations}: "
              f"{len(act)} activations, mean {act.mean():.4f}")
    if holds == old:
        print(f"{args.out}: all {len(holds)} scenes stored already; unchanged")
        return
    doc = {"format": "l2m-rest-hold", "version": 1,
           "about": "activations that hold the start pose still, per scene (l2m_jax.rest); "
                    "written by tools/rest_hold.py",
           "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
           "holds": holds}
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"{args.out}: {len(holds)} scenes ({len(holds) - len(old)} new)")


if __name__ == "__main__":
    main()
