"""Scorecard: every quality bar of the shipped operators against the evaluation results
(l2m_jax/scorecard.py says which bars and where each is read). It reruns nothing: it reads the
studies' JSON under ``--results`` and the shipped checkpoints' training records, prints the
table, and writes ``scorecard.md`` and ``scorecard.json`` (the checks, their counts, and any
study that ran a checkpoint other than the one that ships).

    python -m experiments.scorecard [--results docs/results] [--checkpoints checkpoints]
        [--out out/scorecard]
"""

import argparse
import sys
from pathlib import Path

from experiments import _common as C
from l2m_jax import policy as policy_lib
from l2m_jax import scorecard as S
from l2m_jax.synthesis import PACKAGE_CHECKPOINTS

RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results"


def shipped_steps(folder: Path) -> dict[str, int | None]:
    """Training steps (``record.env_steps``) of each checkpoint in ``folder``, by file name."""
    return {p.name: policy_lib.load(p).meta.get("record", {}).get("env_steps")
            for p in sorted(Path(folder).glob("*.npz"))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.scorecard",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--results", type=Path, default=RESULTS, help="folder of the studies' JSON")
    p.add_argument("--checkpoints", type=Path, default=PACKAGE_CHECKPOINTS)
    p.add_argument("--out", type=Path, default=Path("out") / "scorecard")
    args = p.parse_args(argv)
    if not args.results.is_dir():
        p.error(f"--results {args.results}: no such folder")
    results = S.load_results(args.results)
    if not results:
        p.error(f"--results {args.results}: none of the studies is there "
                f"({', '.join(S.STUDIES.values())})")
    checks = S.scorecard(results)
    stale = S.stale(results, shipped_steps(args.checkpoints))
    table = S.to_markdown(checks)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "scorecard.md").write_text(table)
    path = C.write(args.out, "scorecard", S.to_json(checks, stale, S.study_checkpoints(results)))
    print(table, end="")
    missing = sorted(set(S.STUDIES) - set(results))
    if missing:
        print(f"studies not found under {args.results}: {', '.join(missing)}")
    for line in stale:
        print(f"stale: {line}", file=sys.stderr)
    print(f"wrote {args.out / 'scorecard.md'} and {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
