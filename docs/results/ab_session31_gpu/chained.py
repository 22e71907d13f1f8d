"""Where chained taps fail (session 31), from the `experiments.success` JSON.

    python docs/results/ab_session31_gpu/chained.py SUCCESS_JSON[.gz] ...

Per style, the chained runs that start where the previous movement ended (a run after a failure,
and the first, start from rest: counted apart), split by target (in the bottom band, y < -34 mm,
or elsewhere) and by start (y >= 0 or y < 0 mm, phone frame), then by the distance moved."""
import gzip
import json
import sys

import numpy as np

BINS_MM = (0, 30, 60, 90, 200)

for f in sys.argv[1:]:
    d = json.load(gzip.open(f) if f.endswith(".gz") else open(f))
    for style, t in d["taps"].items():
        runs = [r for r in t["chained"]["runs"] if r["from_mm"] is not None]
        line = [f"{style:8}"]
        for name, keep in (("to bottom band", lambda r: r["target_mm"][1] < -34),
                           ("elsewhere", lambda r: r["target_mm"][1] >= -34)):
            for label, start in (("from y>=0", lambda r: r["from_mm"][1] >= 0),
                                 ("from y<0", lambda r: r["from_mm"][1] < 0)):
                g = [r for r in runs if keep(r) and start(r)]
                line.append(f"{name} {label}: {sum(r['success'] for r in g)}/{len(g)}")
        rest = len(t["chained"]["runs"]) - len(runs)
        print("  ".join(line) + f"  (from rest, after a failure or first: {rest})")
        dist = np.array([np.hypot(*np.subtract(r["target_mm"], r["from_mm"])) for r in runs])
        ok = np.array([r["success"] for r in runs])
        bins = [(a, b, (dist >= a) & (dist < b)) for a, b in zip(BINS_MM, BINS_MM[1:])]
        cells = [f"{a}-{b} mm {ok[m].sum()}/{m.sum()}" for a, b, m in bins]
        print(f"{'':8} by distance moved: " + ", ".join(cells))
