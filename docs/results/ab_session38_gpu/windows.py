"""Session 38: the swipe's fall at level 6, leg by leg, at equal env steps since each leg began
(from the committed 60.9 M swipe_jlpast state, the shipped swipe). Prints, per window of steps,
the success, timeout and limit-end rates over the episodes finished in it and the mean
joint-limit term (minus the posture's mean nearness to its joints' bounds). A leg's first
window holds the short episodes only (every leg restarts its environments): compare the
windows after it.
    python docs/results/ab_session38_gpu/windows.py
"""
import csv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
T, HERE = ROOT / "docs/training", Path(__file__).parent
RESUMED = 61_030_400                  # the committed state's last logged row
LEGS = {   # name: (metrics.csv, the env step the leg counts from[, the step it ends at])
    "control (s37, MJX, lr on schedule)": (T / "swipe_jlpast_mjx37_metrics.csv", RESUMED),
    "lr 1e-4 (s37 anneal, MJX)": (T / "swipe_jlpast_anneal37_metrics.csv", RESUMED),
    "normaliser kept (s38, MJX)": (T / "swipe_normfix38_metrics.csv", RESUMED),
    "end_at_limit off (s38, --init, MJX)": (T / "swipe_noend38_metrics.csv", 0),
    "end_at_limit off, past-range rule kept (s38, --init, MJX)":
        (T / "swipe_pastonly38_metrics.csv", 0),
    "frozen, lr 0 (s37, MJX)": (ROOT / "docs/results/ab_session37_gpu/frozen/swipe_mjx0_metrics.csv",
                                RESUMED),
    "frozen, lr 0 (s38, host physics, 2 cores)": (HERE / "frozen_host_metrics.csv", RESUMED),
}
EDGES = [1.5e6, 3e6, 4.5e6, 6e6, 9e6, 14e6, 19e6, 24e6, 34e6]


def report(legs):
    """Print every leg's windows. ``legs``: name -> (metrics.csv, the env step the leg counts
    from[, the step it ends at]); a missing file is named as missing."""
    for name, (path, start, *end) in legs.items():
        if not path.exists():
            print(f"{name}: {path.relative_to(ROOT)} missing")
            continue
        stop = end[0] if end else float("inf")
        rows = [r for r in csv.DictReader(open(path)) if start < int(r["env_steps"]) <= stop]
        print(name)
        lo = 0.0
        for hi in EDGES:
            sel = [r for r in rows if lo < int(r["env_steps"]) - start <= hi]
            n = sum(int(r["episodes"]) for r in sel)
            if n:
                mean = lambda k: sum(int(r["episodes"]) * float(r[k] or 0.0) for r in sel) / n
                print(f"  +{lo / 1e6:4.1f}-{hi / 1e6:4.1f} M steps  success "
                      f"{mean('success_rate'):.3f}  timeouts {mean('timeout_rate'):.3f}  "
                      f"limit ends {mean('limit_end_rate'):.3f}  "
                      f"joint-limit term {mean('term/joint_limit'):.3f}  ({n} episodes)")
            lo = hi


if __name__ == "__main__":
    report(LEGS)
