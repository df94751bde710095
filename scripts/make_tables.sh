#!/usr/bin/env bash
# Every table of docs/results.md from the shipped checkpoints and this code, in one folder (issue 32):
#
#   bash scripts/make_tables.sh OUT [SEED ...]      # dataset seeds; default 0 1 4
#
# Per seed S (the worlds of dataset seed S; seed 0's Val and Test-Unseen routes were not trained on):
#   OUT/seedS/val     Table II and the bench: the floors, PGT-NAV, its learned-stop variant and the expert,
#                     20 trials per task on Val and the 20-trial Test-Unseen row;
#   OUT/seedS/table3  the other learned methods (the baselines and ablations) on the same 20 Left and 20 Right
#                     trials; Table III is their rows with the Val run's (collect_tables.py pools both).
# Then on a paper-scale build of dataset seed 0 (the shipped models' training build, rebuilt):
#   OUT/table1.json, OUT/sensitivity_val.json, OUT/sensitivity_test-unseen.json.
# Last, the pages of `rivervln report`: OUT/report_seed<first>.html (that seed's whole Val run, no maps) and
# OUT/report_example.html (PGT-NAV and always-left on 2 Left and 2 Right trials, each with its map: the
# example docs/ links), and OUT/tables.md (scripts/collect_tables.py, which also measures issue 32's targets). Resumable: run it again after an interruption; a finished episode
# is reused. About 2.5 h on 2 cores (each seed's two evaluations ~30 min, the build and features ~10 min).
set -euo pipefail
OUT=${1:?usage: bash scripts/make_tables.sh OUT [SEED ...]}
shift
SEEDS=("$@")
[ ${#SEEDS[@]} -gt 0 ] || SEEDS=(0 1 4)
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1  # one thread per worker (torch's default threads spin on 2 cores)
mkdir -p "$OUT"
for S in "${SEEDS[@]}"; do
  rivervln eval closed-loop --methods straight,always-left,pgt-nav,pgt-nav-learned-stop,expert --tasks all \
    --trials 20 --split val --seed "$S" --workers 2 --out "$OUT/seed$S/val"
  rivervln eval closed-loop --methods gnm-style,vint-style,no-phase,no-temporal,no-grounding \
    --tasks left,right --trials 20 --split val --seed "$S" --workers 2 --out "$OUT/seed$S/table3"
done
if [ ! -f "$OUT/paper/dataset.json" ]; then
  rivervln dataset build --out "$OUT/paper" --scale paper --workers 2
fi
rivervln features "$OUT/paper" --backbone efficientnet-lite0-256x144-cols8 --workers 2
SHIPPED=$(python -c 'from rivervln.policies.factory import SHIPPED_CHECKPOINTS as s; print(s)')
rivervln eval offline --data "$OUT/paper" --out "$OUT/table1.json"
for split in val test-unseen; do
  rivervln eval sensitivity --data "$OUT/paper" --runs "$SHIPPED" --split "$split" --out "$OUT/sensitivity_$split.json"
done
rivervln eval closed-loop --methods always-left,pgt-nav --tasks left,right --trials 2 --videos 2 --split val \
  --seed "${SEEDS[0]}" --workers 2 --out "$OUT/example"
rm -f "$OUT/report_seed${SEEDS[0]}.html" "$OUT/report_example.html"
rivervln report "$OUT/seed${SEEDS[0]}/val" --out "$OUT/report_seed${SEEDS[0]}.html"
rivervln report "$OUT/example" --out "$OUT/report_example.html"
python "$(dirname "$0")/collect_tables.py" "$OUT"
