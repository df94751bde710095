#!/usr/bin/env bash
# The one recipe every shipped checkpoint comes from (issue 32; the model card,
# src/rivervln/checkpoints/README.md, gives each step's time on 2 cores):
#
#   bash scripts/retrain_all.sh WORK [RUN ...]     # RUN: gnm-style pgt-nav-s0 vint-style pgt-nav-s1
#                                                  #      no-grounding no-phase no-temporal (default: all)
#
# 1. the paper-scale build of dataset seed 0 and its features (EfficientNet-Lite0 at 256x144, 8 columns);
# 2. per method, one `rivervln dagger` run: round 0 trained on the build alone (3 epochs), then one round of
#    rollouts of round 0's own policy, one per train route (half the decisions the expert's), every
#    visited state labelled with the expert's intent, and round 1 warm-started on the build plus those
#    rollouts (3 epochs); every epoch is scored by closed-loop SR on the fixed Val selection set (6 episodes
#    per task, 36 in all, trial seeds the reported evaluation does not use) and `best/` is the best epoch
#    of either round. PGT-NAV runs from two training seeds; the selection SR picks the one shipped.
# 3. `python scripts/ship_checkpoints.py --dagger WORK/dg ...` copies the picks and writes the model card; its
#    ledger keeps every finished run, so the runs may be made a few at a time (about 2 h per pair on 2 cores).
#
# The runs go two at a time, side by side (each with --workers 2), in the order given.
# Resumable: run it again after an interruption and every finished step is kept (each command resumes).
# One thread per process: on a shared machine torch's default threads spin against each other (a training
# ran 20x slower beside a test run).
set -euo pipefail
WORK=${1:?usage: bash scripts/retrain_all.sh WORK [RUN ...]}
shift
RUNS=("$@")
[ ${#RUNS[@]} -gt 0 ] || RUNS=(gnm-style pgt-nav-s0 vint-style pgt-nav-s1 no-grounding no-phase no-temporal)
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
mkdir -p "$WORK"
log() { echo "$1 $2 s $(date -u +%FT%TZ)" >> "$WORK/times.txt"; }
step() {  # name, then the command
  local name=$1; shift
  [ -f "$WORK/$name.done" ] && return
  local began=$SECONDS
  "$@" > "$WORK/$name.log" 2>&1
  log "$name" $((SECONDS - began)); touch "$WORK/$name.done"
}
step build rivervln dataset build --out "$WORK/paper" --scale paper --workers 2
step features rivervln features "$WORK/paper" --backbone efficientnet-lite0-256x144-cols8 --workers 2
dagger_run() {  # a run's name: <method> or <method>-s<seed>
  local name=$1 method=$1 seed=0
  if [[ $name =~ ^(.+)-s([0-9]+)$ ]]; then method=${BASH_REMATCH[1]}; seed=${BASH_REMATCH[2]}; fi
  step "dg_$name" rivervln dagger --data "$WORK/paper" --method "$method" --rounds 1 --betas 0.5 \
    --init-epochs 3 --round-epochs 3 --selection-trials 6 --workers 2 --seed "$seed" --out "$WORK/dg/$name"
}
for ((i = 0; i < ${#RUNS[@]}; i += 2)); do
  dagger_run "${RUNS[i]}" &
  first=$!
  if [ $((i + 1)) -lt ${#RUNS[@]} ]; then dagger_run "${RUNS[i + 1]}"; fi
  wait "$first"
done
