"""First touch-down error rate and mean MT per button width, from `experiments.fitts`' JSON.

    python docs/results/ab_session29_gpu/fitts_widths.py FITTS_JSON[.gz]
"""
import gzip
import json
import sys

f = sys.argv[1]
d = json.load(gzip.open(f) if f.endswith(".gz") else open(f))
for style, rows in d["errors"].items():
    err = " ".join(f"{r['width_mm']}:{100 * r['error_rate']:.1f}" for r in rows)
    mt = " ".join(f"{int(c['width_mm'])}:{c['mt_mean_s']:.3f}"
                  for c in d["fits"][style]["conditions"])
    print(f"{style} first touch-down errors by width (%): {err} | MT mean by width (s): {mt}")
