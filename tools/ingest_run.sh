#!/usr/bin/env bash
# Bring one training leg's results from the device into the repository (docs/gpu.md):
#   tools/ingest_run.sh FILES_DIR NAME [SHIP_AS]
# FILES_DIR holds what a gpu_train.sh / gpu_legs.sh call left in $OUT (NAME.log, NAME.tar.gz).
# The packed run becomes checkpoints/training/NAME.tar.gz (the next call resumes from it), the
# leg's log is appended to docs/training/NAME.log, the run's metrics.csv (cumulative over legs)
# replaces docs/training/NAME_metrics.csv and its curve is redrawn. With SHIP_AS the run's
# policy.npz becomes checkpoints/SHIP_AS.npz (only once it passes the evaluation suite).
set -eu
src=$1; name=$2; ship=${3:-}
tarball="$src/$name.tar.gz"; log="$src/$name.log"
[ -f "$tarball" ] || { echo "ingest_run.sh: no $tarball" >&2; exit 1; }
[ -f "$log" ] || { echo "ingest_run.sh: no $log" >&2; exit 1; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
tar -xzf "$tarball" -C "$tmp"
for f in metrics.csv policy.npz config.json; do
  [ -f "$tmp/$name/$f" ] || { echo "ingest_run.sh: $tarball has no $name/$f" >&2; exit 1; }
done
ls "$tmp/$name/checkpoints" | grep -qE '^[0-9]+$' \
  || { echo "ingest_run.sh: $tarball has no checkpoint to resume from" >&2; exit 1; }
cp "$tarball" "checkpoints/training/$name.tar.gz"
{ echo "# leg ingested $(date -u +%Y-%m-%dT%H:%MZ)"; cat "$log"; } >> "docs/training/$name.log"
cp "$tmp/$name/metrics.csv" "docs/training/${name}_metrics.csv"
python -m experiments.plot_training "docs/training/${name}_metrics.csv" \
  --out "docs/training/${name}_curve.png" --title "$name"
[ -n "$ship" ] && cp "$tmp/$name/policy.npz" "checkpoints/$ship.npz"
echo "$name: $(tail -1 "$log")"
tail -1 "docs/training/${name}_metrics.csv" | cut -d, -f1,5,12
