"""Swipes by where they end: in the bottom band (end y < -40 mm, as for the taps) or above it,
from rest and chained, with the failures' reasons (docs/results.md item 5).

    python docs/results/ab_session33_swipe_cpu/band.py SUCCESS_JSON[.gz] [...]
"""
import collections
import gzip
import json
import sys


def load(path):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        return json.load(f)


for path in sys.argv[1:]:
    doc = load(path)
    print(path)
    for start, block in doc["swipes"].items():
        for name, inside in (("end y < -40 mm", True), ("end y >= -40 mm", False)):
            runs = [r for r in block["runs"] if (r["end_mm"][1] < -40.0) == inside]
            ok = sum(r["success"] for r in runs)
            why = collections.Counter(r["reason"] for r in runs if not r["success"])
            print(f"  {start:8s} {name}: {ok} / {len(runs)}  failures {dict(why)}")
