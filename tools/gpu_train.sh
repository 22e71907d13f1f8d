#!/usr/bin/env bash
# One training leg on the GPU host, resumable across machines (docs/gpu.md):
#   tools/gpu_train.sh NAME MINUTES [train_tap args...]
# If runs/NAME.tar.gz was carried along (or checkpoints/training/NAME.tar.gz is committed), the
# run continues from it (--resume); at the end the
# run directory is packed into $OUT/NAME.tar.gz (tools/pack_run.sh: latest checkpoint, metrics.csv,
# policy.npz).
set -u
name=$1; minutes=$2; shift 2
. tools/device_setup.sh || exit 1
mkdir -p /tmp/runs
resume=""
packed=""
for f in "runs/$name.tar.gz" "checkpoints/training/$name.tar.gz"; do
  [ -f "$f" ] && { packed=$f; break; }
done
if [ -n "$packed" ] && [ ! -d "/tmp/runs/$name" ]; then
  tar -xzf "$packed" -C /tmp/runs && resume="--resume"
elif [ -d "/tmp/runs/$name/checkpoints" ]; then
  resume="--resume"
fi
module=experiments.train_tap
case "$name" in swipe*) module=experiments.train_swipe ;; esac
python3 -m $module --run-dir /tmp/runs/$name --max-minutes "$minutes" $resume "$@" 2>&1 \
  | grep --line-buffered -v "^Failed to import" | tee "$OUT/$name.log"
rc=${PIPESTATUS[0]}
bash tools/pack_run.sh "/tmp/runs/$name" "$OUT/$name.tar.gz" || rc=1
exit $rc
