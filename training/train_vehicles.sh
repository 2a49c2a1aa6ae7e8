#!/usr/bin/env bash
# The vehicle default, from the repository root:  training/train_vehicles.sh [NUSCENES_MINI_DIR]
# 1. simulated urban + highway traffic (training/make_urban_data.py, seeded; ~1 min),
# 2. weights/vehicles.safetensors: EM with the recipe of mfp_train/recipe.py and the scene_flow prior
#    (h 1 m, beta 1, kappa 0.25, speed power 0.75: each window's causal memory of its scene's
#    vehicles, turning toward and slowing or speeding with what moved there) on the simulated windows
#    plus the nuScenes mini TRAIN scenes (x20), model selection on the nuScenes VAL scenes
#    (the TEST scenes are read only by evaluate.py), its time correlation fitted on the same training
#    windows and shrunk by 0.02 (fit_time_correlation.py; the shrinkage chosen by replay on nuScenes
#    VAL, weights/README.md), copied to weights/default.safetensors,
# 3. samples/urban_sample.mcap from a held-out simulator seed (3000, 20 s, vehicles + pedestrians).
# PYTHON: an environment with training/requirements.txt (default python3). RUN_DIR: data and
# checkpoints (default ../runs/urban beside the repository).
set -euo pipefail
PY=${PYTHON:-python3}
RUN_DIR=${RUN_DIR:-../runs/urban}
REAL=${1:-../shared/data/nuscenes_mini}
mkdir -p "$RUN_DIR"
"$PY" training/make_urban_data.py --out "$RUN_DIR/data.pkl"
"$PY" training/train_vehicles.py --data "$RUN_DIR/data.pkl" --real-data "$REAL" --ckpt-dir "$RUN_DIR" \
  --out weights/vehicles.safetensors --int-epochs 7 --real-train-repeat 20 --wta 20 --scene-flow 1,1,0.25 \
  --scene-flow-speed 0.75
"$PY" training/fit_time_correlation.py weights/vehicles.safetensors --vehicles --data "$RUN_DIR/data.pkl" \
  --real-data "$REAL" --shrink 0.02 --out weights/vehicles.safetensors
cp weights/vehicles.safetensors weights/default.safetensors
"$PY" training/make_urban_data.py --csv-seed 3000 --csv "$RUN_DIR/urban_3000.csv" --csv-seconds 20
cargo run --release -p mfp-cli -- convert --format argoverse "$RUN_DIR/urban_3000.csv" --out samples/urban_sample.mcap
