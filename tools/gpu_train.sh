#!/usr/bin/env bash
# One training leg on the GPU host, resumable across machines (docs/gpu.md):
#   tools/gpu_train.sh NAME MINUTES [train_tap args...]
# If runs/NAME.tar.gz was carried along or checkpoints/training/NAME.tar.gz is committed, the
# run continues (--resume) from the one further along (more env steps in its metrics.csv: a
# stale runs/ state left from an earlier session loses to a newer committed one); at the end the
# run directory is packed into $OUT/NAME.tar.gz (tools/pack_run.sh: latest checkpoint, metrics.csv,
# policy.npz).
set -u
name=$1; minutes=$2; shift 2
. tools/device_setup.sh || exit 1
mkdir -p /tmp/runs
: > "$OUT/$name.log"
say() { echo "gpu_train.sh: $*" | tee -a "$OUT/$name.log"; }
resume=""
packed=""; best=-1
for f in "runs/$name.tar.gz" "checkpoints/training/$name.tar.gz"; do
  [ -f "$f" ] || continue
  steps=$(tar -xzOf "$f" "$name/metrics.csv" 2>/dev/null | tail -1 | cut -d, -f1)
  case "$steps" in ''|*[!0-9]*) say "$f has no readable $name/metrics.csv"; exit 1 ;; esac
  say "$f is at $steps env steps"
  [ "$steps" -gt "$best" ] && { packed=$f; best=$steps; }
done
if [ -d "/tmp/runs/$name/checkpoints" ]; then
  say "resuming from /tmp/runs/$name (left by an earlier call on this machine)"
  resume="--resume"
elif [ -n "$packed" ]; then
  say "resuming from $packed"
  tar -xzf "$packed" -C /tmp/runs && resume="--resume"
fi
module=experiments.train_tap
case "$name" in swipe*) module=experiments.train_swipe ;; esac
python3 -m $module --run-dir /tmp/runs/$name --max-minutes "$minutes" $resume "$@" 2>&1 \
  | grep --line-buffered -v "^Failed to import" | tee -a "$OUT/$name.log"
rc=${PIPESTATUS[0]}
bash tools/pack_run.sh "/tmp/runs/$name" "$OUT/$name.tar.gz" || rc=1
exit $rc
