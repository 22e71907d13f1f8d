#!/usr/bin/env bash
# Rerun every study the scorecard reads (l2m_jax/scorecard.py), then the scorecard itself:
#   tools/scorecard_studies.sh [CHECKPOINTS] [RESULTS] [RUNS]
# defaults: checkpoints/, docs/results/, 200 runs (~15 min on two cores). After a new checkpoint
# ships, this regenerates docs/results/{success,fitts,endpoints,velocity,effort}[_handheld]/ and
# docs/results/scorecard/; paste scorecard/scorecard.md into docs/results.md (a test checks it).
# Another folder of checkpoints (e.g. a run's policy.npz copied as tap_accurate.npz) with another
# RESULTS folder scores a candidate before it ships; styles without a checkpoint are skipped.
set -eu
ck=${1:-checkpoints}; res=${2:-docs/results}; runs=${3:-200}
styles=$(for s in accurate normal fast; do if [ -f "$ck/tap_$s.npz" ]; then echo $s; fi; done)
[ -n "$styles" ] || { echo "scorecard_studies.sh: no tap_*.npz in $ck" >&2; exit 1; }
flat="--checkpoints $ck --runs $runs --styles $styles"
hand="--checkpoints $ck --runs $runs --styles normal --posture handheld"
step() { echo "== python -m experiments.$*" >&2; python -m "experiments.$@" > /dev/null; }
step success $flat --out "$res/success"
step fitts $flat --out "$res/fitts"
for e in endpoints velocity effort; do step $e $flat --out "$res/$e"; done
if [ -f "$ck/tap_normal_handheld.npz" ]; then
  step success $hand --no-swipe --out "$res/success_handheld"
  for e in endpoints effort; do step $e $hand --out "$res/${e}_handheld"; done
fi
python -m experiments.scorecard --results "$res" --checkpoints "$ck" --out "$res/scorecard"
