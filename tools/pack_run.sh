#!/usr/bin/env bash
# Pack a run directory for the next machine or for checkpoints/training/ (docs/gpu.md):
#   tools/pack_run.sh RUN_DIR OUT.tar.gz
# Keeps the latest orbax checkpoint only (resuming needs only it), config.json, policy.npz and
# metrics.csv without the rows logged after that checkpoint (a leg stopped between checkpoints
# logs a few; the next leg trains those steps again), and leaves tensorboard/ out. The tarball
# holds NAME/..., NAME the run directory's name, as gpu_train.sh and ingest_run.sh expect.
set -eu
run=${1%/}; out=$2
name=$(basename "$run")
latest=$(ls "$run/checkpoints" 2>/dev/null | grep -E '^[0-9]+$' | sort -n | tail -1)
[ -n "$latest" ] || { echo "pack_run.sh: no checkpoint in $run/checkpoints" >&2; exit 1; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/$name/checkpoints"
cp -r "$run/checkpoints/$latest" "$tmp/$name/checkpoints/"
for f in config.json policy.npz; do
  [ -f "$run/$f" ] && cp "$run/$f" "$tmp/$name/"
done
python3 - "$run" "$tmp/$name" "$latest" <<'PY'
import csv, json, sys
from pathlib import Path
run, dst, latest = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
steps = json.loads((run / "checkpoints" / latest / "meta" / "metadata").read_text())["env_steps"]
if (run / "metrics.csv").is_file():
    with open(run / "metrics.csv", newline="") as f:
        rows = list(csv.reader(f))
    col = rows[0].index("env_steps")
    keep = [rows[0]] + [r for r in rows[1:] if r and float(r[col]) <= steps]
    with open(dst / "metrics.csv", "w", newline="") as f:
        csv.writer(f).writerows(keep)
    dropped = len(rows) - len(keep)
    print(f"pack_run.sh: checkpoint {latest} at {steps:,} env steps"
          + (f"; {dropped} metrics row(s) after it left out" if dropped else ""))
PY
tar -czf "$out" -C "$tmp" "$name"
