#!/usr/bin/env bash
# Rank one tap policy on the three draws that candidates are shipped on (docs/training.md):
#   tools/rank_draws.sh POLICY.npz STYLE [OUT]
# STYLE is accurate, normal, fast or normal_handheld. The policy (a run's policy.npz or a copy of
# it) goes alone into OUT/checkpoints as the style's checkpoint, and experiments.success runs the
# style's 10 mm taps (no swipes) on 200 runs of seed 0 and 400 each of seeds 1 and 2: 1000 from
# rest and 1000 chained, the same tasks for every candidate. Writes OUT/seed{0,1,2}/ (each
# experiment's success.json and printed summary) and OUT/ranking.json, and prints one line:
#   LABEL  steps  r0/c0  r1/c1  r2/c2   REST / CHAINED of 1000
# (a standard error of the chained count is ~7). OUT defaults to runs/rank/<policy file name>.
set -eu
[ $# -ge 2 ] && [ $# -le 3 ] || { echo "usage: tools/rank_draws.sh POLICY.npz STYLE [OUT]" >&2; exit 2; }
pol=$1; style=$2
[ -f "$pol" ] || { echo "rank_draws.sh: no policy file $pol" >&2; exit 2; }
case "$style" in
  accurate|normal|fast) posture=flat; ck=tap_$style ;;
  normal_handheld) posture=handheld; ck=tap_normal_handheld; style=normal ;;
  *) echo "rank_draws.sh: STYLE is accurate, normal, fast or normal_handheld, not '$style'" >&2; exit 2 ;;
esac
label=$(basename "$pol" .npz)
out=${3:-runs/rank/$label}
rm -rf "$out"; mkdir -p "$out/checkpoints"
cp "$pol" "$out/checkpoints/$ck.npz"
draws="0:200 1:400 2:400"             # seed:runs, the draws every candidate is ranked on
for draw in $draws; do
  set -- "${draw#*:}" "${draw%%:*}"
  python -m experiments.success --styles "$style" --posture "$posture" --no-swipe --runs "$1" \
    --seed "$2" --checkpoints "$out/checkpoints" --out "$out/seed$2" > "$out/seed$2.txt" 2>&1 \
    || { echo "rank_draws.sh: experiments.success failed on seed $2 ($out/seed$2.txt):" >&2;
         tail -5 "$out/seed$2.txt" >&2; exit 1; }
done
python - "$out" "$style" "$label" "$pol" $draws <<'PY'
import json, sys
from pathlib import Path

from l2m_jax import policy

out, style, label, pol = Path(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
draws, total = [], {"rest": 0, "chained": 0}
for seed, runs in (map(int, d.split(":")) for d in sys.argv[5:]):
    f = out / f"seed{seed}" / "success.json"
    taps = json.loads(f.read_text())["taps"][style]
    row = {"seed": seed, "runs": runs}
    for start in total:
        if taps[start]["n"] != runs:
            sys.exit(f"rank_draws.sh: {f}: {taps[start]['n']} {start} runs, expected {runs}")
        row[start] = taps[start]["successes"]
        total[start] += row[start]
    draws.append(row)
record = policy.load(pol).meta.get("record", {})
steps = record.get("env_steps")
json.dump({"policy": pol, "style": style, "env_steps": steps, "draws": draws, "of_1000": total},
          open(out / "ranking.json", "w"), indent=1)
cells = "  ".join(f"{d['rest']}/{d['chained']}" for d in draws)
at = f"{steps / 1e6:.1f} M" if steps else "? M"
print(f"{label:24s} {at:>8s}  {cells}   {total['rest']} / {total['chained']} of 1000")
PY
