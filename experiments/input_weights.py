"""How much each policy reads each observation entry: the mean L2 norm of the entry's rows of
first-layer weights (:func:`l2m_jax.policy.input_weight_norms`), per policy file.

    python -m experiments.input_weights [LABEL=]POLICY.npz ... [--out FILE.json]

Prints one row per entry and policy; with ``--out`` writes the figures as JSON (one object per
label, as docs/results/ab_*/input_weights.json.gz hold them).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from l2m_jax import policy as policy_lib

WHAT = ("mean over an observation entry's inputs of the L2 norm of its first-layer weight row "
        "(normalised inputs), policy network")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.input_weights", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policies", nargs="+", help="policy files, each optionally LABEL=PATH")
    p.add_argument("--out", type=Path, help="JSON file to write")
    args = p.parse_args(argv)
    norms = {}
    for item in args.policies:
        label, _, path = item.rpartition("=")
        label = label or Path(path).stem
        if label in norms:
            p.error(f"label {label!r} given twice")
        try:
            norms[label] = policy_lib.input_weight_norms(policy_lib.load(path))
        except policy_lib.PolicyError as e:
            print(f"input_weights: {e}", file=sys.stderr)
            return 1
    entries = list(dict.fromkeys(k for n in norms.values() for k in n))
    width = max(len(e) for e in entries)
    cols = [max(8, len(lab)) for lab in norms]
    print(f"{'entry':{width}}  " + "  ".join(f"{lab:>{c}}" for lab, c in zip(norms, cols)))
    for e in entries:
        cells = (f"{n[e]:{c}.3f}" if e in n else f"{'-':>{c}}" for n, c in zip(norms.values(), cols))
        print(f"{e:{width}}  " + "  ".join(cells))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({**norms, "what": WHAT}, indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
