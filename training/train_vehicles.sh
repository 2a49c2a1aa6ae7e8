#!/usr/bin/env bash
# Vehicle pipeline, from the repository root:
#   training/train_vehicles.sh
# 1. highway-env data (highway, merge, roundabout, intersection; train seeds 0-4, val 1000, test 2000)
# 2. weights/vehicles.safetensors (+ copy to weights/default.safetensors, the CLI's embedded default)
# 3. the NLL-vs-K sweep models on intersection only (weights/intersection_k/, for the K table)
# 4. samples/highway_sample.mcap from a held-out seed (3000)
# Needs `pip install highway-env mcap`. RUN_DIR defaults to /work/runs/highway (outside the repo).
set -euo pipefail
PY=${PYTHON:-/work/venv/bin/python}
RUN_DIR=${RUN_DIR:-/work/runs/highway}
mkdir -p "$RUN_DIR" weights/intersection_k samples
[ -f "$RUN_DIR/data.pkl" ] || "$PY" -W ignore training/make_highway_data.py --out "$RUN_DIR/data.pkl" --train 5 --val 1 --test 1
"$PY" training/train_vehicles.py --data "$RUN_DIR/data.pkl" --out weights/vehicles.safetensors --ckpt-dir "$RUN_DIR" --pre-epochs 8 --int-epochs 32
cp weights/vehicles.safetensors weights/default.safetensors
for k in 1 2 3 4 5; do
  "$PY" training/train_vehicles.py --data "$RUN_DIR/data.pkl" --scenarios intersection --modes $k --pre-epochs 6 --int-epochs 14 \
    --out "weights/intersection_k/intersection_k$k.safetensors" --ckpt-dir "$RUN_DIR"
done
"$PY" -W ignore training/make_sample_log.py --out samples/highway_sample.mcap
