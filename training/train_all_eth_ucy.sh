#!/usr/bin/env bash
# Train the five leave-one-scene-out ETH/UCY models and the pedestrian default (every scene's
# train/ files, selected on every val/ file) into weights/, two jobs at a time with 1 thread each,
# fit each one's time correlation, then evaluate them through the engine. Run from the repository root:
#   training/train_all_eth_ucy.sh [DATA_DIR]
# Extra train_eth_ucy.py arguments for every job: TRAIN_ARGS="--seed 1 ...". The recipe defaults
# (constant-velocity prior, mirror augmentation, cosine decay, selection on validation ML ADE+FDE)
# are in training/mfp_train/recipe.py; the ablation behind them: training/ablate_eth_ucy.py.
# Logs: $LOG_DIR/<split>.log (default ../runs/eth_ucy beside the repository). PYTHON defaults to
# the python3 on PATH (it needs torch, see training/requirements.txt).
# Every pedestrian job scales its training scenes by a factor log-uniform in [1/2, 2] (--scale-aug 2;
# weights/README.md, "The speed range of the training scenes") and adds its training files resampled
# to steps of 4/3 and 5/3 x 0.4 s (--time-aug; "The time scale of the training scenes"): the recipe
# defaults leave both off, the vehicle trainer uses neither.
# Every pedestrian job uses the scene_flow prior (--scene-flow 2,0.2: the means are deviations from
# each agent's path turned toward the flow of what its recording showed moving there in the last
# 30 s; weights/README.md, "The place's own past motion"), its speed following the ratio of the
# speeds seen there (--scene-flow-speed 0.5; "Following the place's speed").
# The univ split trains on a third as many agent windows (its held-out files are the biggest), so
# it gets three times the epochs for a comparable number of updates.
set -euo pipefail
export DATA=${1:-../shared/data/eth_ucy}
export PY=${PYTHON:-python3}
export LOG_DIR=${LOG_DIR:-../runs/eth_ucy}
export TRAIN_ARGS=${TRAIN_ARGS:-}
export EPOCHS=${EPOCHS:-6}
mkdir -p "$LOG_DIR" weights
printf '%s\n' "eth eth_ucy_eth" "univ eth_ucy_univ --int-epochs $((3 * EPOCHS))" "hotel eth_ucy_hotel" \
  "zara2 eth_ucy_zara2" "zara1 eth_ucy_zara1" "all pedestrian" | xargs -P 2 -I{} sh -c \
  'set -- {}; s=$1; out=$2; shift 2; "$PY" training/train_eth_ucy.py --split $s --name $out --data "$DATA" --out weights/$out.safetensors --ckpt-dir "$LOG_DIR" --pre-epochs 0 --int-epochs $EPOCHS --scale-aug 2 --time-aug 1.333 1.667 --scene-flow 2,0.2 --scene-flow-speed 0.5 "$@" $TRAIN_ARGS > "$LOG_DIR/$s.log" 2>&1'
# Each model's correlation of its errors across the horizon, fitted on its own training windows
# (weights/README.md, "Steps that move together"); needs the engine's Python package.
printf '%s\n' "eth eth_ucy_eth" "univ eth_ucy_univ" "hotel eth_ucy_hotel" "zara2 eth_ucy_zara2" \
  "zara1 eth_ucy_zara1" "all pedestrian" | while read -r s out; do
  "$PY" training/fit_time_correlation.py weights/$out.safetensors --split $s --data "$DATA" --out weights/$out.safetensors
done
"$PY" training/evaluate.py --data "$DATA"
