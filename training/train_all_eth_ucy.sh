#!/usr/bin/env bash
# Train the five leave-one-scene-out ETH/UCY models into weights/ (two at a time, 1 thread each),
# then evaluate them through the engine. Run from the repository root:
#   training/train_all_eth_ucy.sh [DATA_DIR]
# Extra train_eth_ucy.py arguments for every split: TRAIN_ARGS="--seed 1 ...".
# Logs: $LOG_DIR/<split>.log (default /work/runs/eth_ucy). PYTHON defaults to /work/venv/bin/python.
# The univ split trains on a third as many agent windows (its held-out files are the biggest), so
# it gets more epochs (10 + 25 instead of 5 + 10) for a comparable number of updates.
set -euo pipefail
export DATA=${1:-../shared/data/eth_ucy}
export PY=${PYTHON:-/work/venv/bin/python}
export LOG_DIR=${LOG_DIR:-/work/runs/eth_ucy}
export TRAIN_ARGS=${TRAIN_ARGS:-}
mkdir -p "$LOG_DIR" weights
printf '%s\n' "eth" "hotel" "univ --pre-epochs 10 --int-epochs 25" "zara1" "zara2" | xargs -P 2 -I{} sh -c \
  'set -- {}; s=$1; shift; "$PY" training/train_eth_ucy.py --split $s --data "$DATA" --out weights/eth_ucy_$s.safetensors --ckpt-dir "$LOG_DIR" "$@" $TRAIN_ARGS > "$LOG_DIR/$s.log" 2>&1'
"$PY" training/evaluate.py --data "$DATA"
