#!/usr/bin/env bash
# Strict swipes of a packed run's policy on the GPU host's CPU cores, beside a training leg
# (docs/gpu.md):   tools/host_eval_swipe.sh RUN.tar.gz LABEL
# The three draws that rank swipe states (200 runs of experiments.success's default seed 0,
# 400 each of seeds 1 and 2: 1000 in all) run at once on CPU JAX, so the card stays the leg's.
# Their texts and JSON come back as one $OUT/LABEL_eval.tar.gz (one file of the 8 the device
# brings back), and the summary lines are printed.
set -u
tarball=$1; label=$2
name=$(tar -tzf "$tarball" | head -1 | cut -d/ -f1)
dir=/tmp/eval_$label
mkdir -p "$dir/policy"
tar -xzOf "$tarball" "$name/policy.npz" > "$dir/policy/swipe.npz" \
  || { echo "host_eval_swipe.sh: no $name/policy.npz in $tarball" >&2; exit 1; }
export JAX_PLATFORMS=cpu
pids=()
for d in "200 0" "400 1" "400 2"; do
  set -- $d
  python3 -m experiments.success --runs "$1" --seed "$2" --checkpoints "$dir/policy" \
    --out "$dir/seed$2" > "$dir/seed$2.txt" 2>&1 &
  pids+=($!)
done
rc=0
for p in "${pids[@]}"; do wait "$p" || rc=1; done
tar -czf "$OUT/${label}_eval.tar.gz" --exclude policy -C /tmp "eval_$label"
for s in 0 1 2; do echo "== $label seed $s"; grep "^swipe from" "$dir/seed$s.txt" || tail -3 "$dir/seed$s.txt"; done
exit $rc
