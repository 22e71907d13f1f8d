"""First touch-downs on the button, from the `experiments.success` JSON (session 28).

    python docs/results/ab_session28_gpu/first_touch.py SUCCESS_JSON[.gz] ...

Per style and start: successes, runs whose first touch-down is on the button (a success with no
wrong touch-down before it: `errors == 0`), the mean wrong touch-downs before a success (over the
successful runs), and the median movement time as the JSON records it. Labelled by the JSON's
folder.
"""
import gzip
import json
import sys

for f in sys.argv[1:]:
    d = json.load(gzip.open(f) if f.endswith(".gz") else open(f))
    for style, t in d["taps"].items():
        for start in ("rest", "chained"):
            s = t[start]
            first = sum(r["success"] and r["errors"] == 0 for r in s["runs"])
            before = [r["errors"] for r in s["runs"] if r["success"]]
            print(f"{f.split('/')[-2]:>22} {style:8} {start:7} success {s['successes']}/{s['n']}  "
                  f"first touch-down on the button {first}/{s['n']}  "
                  f"wrong touch-downs before a success {sum(before) / max(len(before), 1):.2f}  "
                  f"MT median {s['movement_time_s_median']:.2f} s")
