"""Success of the shipped operators on the issue's bar: taps on 10 mm buttons anywhere on the
screen and swipes of 20-100 mm in the four directions, from rest and chained (each movement
from where the previous one ended), within the episode limit, with motor noise; rates with
Wilson 95 % intervals; taps also per horizontal band of the screen (`by_row_mm`, top first),
how often the first touch-down is on the button (`first_touch_on_target`: aim, not only
persistence), and, chained, per vertical travel from the previous movement's end to this one's
start (`by_move_mm`).

    python -m experiments.success [--styles accurate normal fast] [--runs 200] [--width 10]
        [--posture flat|handheld] [--no-swipe]
"""

import sys


from experiments import _common as C
from l2m_jax import evaluate
from l2m_jax import policy as policy_lib
from l2m_jax.analysis import stats
from l2m_jax.synthesis import SynthesisError, find_checkpoint


def _with_ci(d: dict) -> dict:
    ci = stats.binomial_ci(d["successes"], d["n"])
    return {**d, "ci95": [ci.lo, ci.hi]}


def _groups_with_ci(groups: dict) -> dict:
    """:func:`_with_ci` for each non-empty group of a breakdown (rows, directions, lengths)."""
    return {k: _with_ci(v) if v["n"] else v for k, v in groups.items()}


def _line(name: str, d: dict) -> str:
    return (f"{name}: {100 * d['success_rate']:.1f} % ({d['successes']}/{d['n']}, CI "
            f"{100 * d['ci95'][0]:.1f}-{100 * d['ci95'][1]:.1f})")


def _moves(d: dict) -> str:
    """A chained study's tally by the vertical travel to the movement's start (``by_move_mm``,
    with intervals added here), for its summary line; "" from rest."""
    if "by_move_mm" not in d:
        return ""
    d["by_move_mm"] = _groups_with_ci(d["by_move_mm"])
    moves = ", ".join(f"{k}: {v['successes']}/{v['n']}" for k, v in d["by_move_mm"].items()
                      if v["n"])
    return f" [travel first, y mm: {moves}]"


def main(argv=None) -> int:
    p = C.parser("success", __doc__.split("\n\n")[0])
    p.add_argument("--width", type=float, default=10.0, help="tap button diameter, mm (10)")
    p.add_argument("--no-swipe", action="store_true", help="taps only")
    args = p.parse_args(argv)
    runners, missing = C.runners(args, required=args.no_swipe)   # swipes alone are a study
    taps, lines = {}, []
    for style, runner in runners.items():
        taps[style] = {}
        for start in ("rest", "chained"):
            d = _with_ci(evaluate.tap_success(runner, args.width, args.runs, seed=args.seed,
                                              chained=start == "chained"))
            d["by_row_mm"] = _groups_with_ci(d["by_row_mm"])
            taps[style][start] = d
            rows = ", ".join(f"{k}: {v['successes']}/{v['n']}" for k, v in d["by_row_mm"].items())
            lines.append(_line(f"tap {style} {args.width:g} mm from {start}", d)
                         + f", first touch-down on the button {d['first_touch_on_target']}"
                         f"/{d['n']} [rows, y mm: {rows}]" + _moves(d))
            print(lines[-1], flush=True)
    swipe, swipe_missing = {}, None
    if not args.no_swipe:
        try:
            pol = policy_lib.load(find_checkpoint("swipe", None, args.posture, args.checkpoints))
        except (SynthesisError, policy_lib.PolicyError) as e:
            swipe_missing = str(e)
            if not runners:
                raise SystemExit(C.nothing_to_evaluate([*missing.values(), swipe_missing]))
            print(f"skipping swipes: {e}", file=sys.stderr)
        else:
            runner = C.make_runner(args, {"swipe": C.acting(args, pol, len(C.STYLES))})
            runners["swipe"] = runner
            for start in ("rest", "chained"):
                d = evaluate.swipe_success(runner, args.runs, seed=args.seed,
                                           chained=start == "chained")
                rows = d.pop("runs")
                d = _with_ci(d)
                d["by_direction"] = _groups_with_ci(d["by_direction"])
                d["by_length_mm"] = _groups_with_ci(d["by_length_mm"])
                d["runs"] = rows
                swipe[start] = d
                per = ", ".join(f"{k} {100 * v['success_rate']:.0f} %"
                                for k, v in d["by_direction"].items() if v["n"])
                lines.append(_line(f"swipe from {start}", d) + f" [{per}]" + _moves(d))
                print(lines[-1], flush=True)
    path = C.write(args.out, "success", {
        "taps": taps, "swipes": swipe, "missing_styles": missing, "missing_swipe": swipe_missing,
        "runs": args.runs, "width_mm": args.width, "posture": args.posture, "seed": args.seed,
        "summary": lines, **C.provenance(runners)})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
