#!/usr/bin/env bash
# Several training legs at once on one GPU (docs/gpu.md):
#   tools/gpu_legs.sh MINUTES "NAME ARGS..." ["NAME ARGS..." ...]
# Each leg is a tools/gpu_train.sh call in the background with an equal share of the card's
# memory; the script waits for every leg by its PID (a `pgrep -f` loop would match the text of
# the device call's own command line and never end) and prints each leg's last lines. Each leg
# leaves two files in $OUT (NAME.log, NAME.tar.gz): the device brings back at most 8 files, so
# at most four legs a call.
set -u
minutes=$1; shift
[ $# -ge 1 ] && [ $# -le 4 ] || { echo "gpu_legs.sh: 1 to 4 legs, not $#" >&2; exit 2; }
. tools/device_setup.sh || exit 1      # install once, before the legs race to do it
export XLA_PYTHON_CLIENT_MEM_FRACTION=$(python3 -c "print(round(0.9 / $#, 2))")
pids=()
set -f                                 # options such as focus_box_mm=[...] are not globs
for leg in "$@"; do
  name=${leg%% *}; opts=${leg#"$name"}
  # shellcheck disable=SC2086  # the options are split on spaces
  bash tools/gpu_train.sh "$name" "$minutes" $opts >/dev/null 2>&1 &
  pids+=($!)
done
rc=0
for i in "${!pids[@]}"; do
  wait "${pids[$i]}" || rc=1
done
for leg in "$@"; do
  name=${leg%% *}
  echo "== $name"
  grep "^\[" "$OUT/$name.log" | tail -2
  tail -1 "$OUT/$name.log"
done
exit $rc
