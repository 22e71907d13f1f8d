"""Session 37: a policy's success on its own training distribution under MJX and under host
(CPU MuJoCo) physics, with the learning rate at 0, from the metrics.csv of the four frozen legs.
Prints, per leg, the cumulative success and timeout rate over the episodes finished since the
resume, row by row (the first rows after a resume hold the short episodes only: compare legs at
equal steps since the resume).
    python docs/results/ab_session37_gpu/frozen.py
"""
import csv
from pathlib import Path

HERE = Path(__file__).parent / "frozen"
START = {"tap": 74_383_360, "swipe": 61_030_400}     # env steps of the committed states

for name in ("tap_mjx0", "tap_host0", "swipe_mjx0", "swipe_host0"):
    start = START[name.split("_")[0]]
    episodes = successes = timeouts = 0.0
    print(name)
    for row in csv.DictReader(open(HERE / f"{name}_metrics.csv")):
        steps = int(row["env_steps"])
        if steps <= start:
            continue
        n = int(row["episodes"])
        episodes += n
        successes += n * float(row["success_rate"])
        timeouts += n * float(row["timeout_rate"])
        print(f"  +{(steps - start) / 1e6:5.2f} M steps  episodes {int(episodes):6d}  "
              f"success {successes / episodes:.3f}  timeouts {timeouts / episodes:.3f}")
