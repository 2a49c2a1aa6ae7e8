"""Best of 20 samples on ETH/UCY validation windows (never a test scene), for ablation models.

    python training/val_best_of_20.py --split zara1 MODEL.safetensors [MODEL ...]

The ablation table's minADE_K is the best of the K mode means; the benchmark's best-of-20 draws 20
samples of the mixture (mode by its probability, then the Gaussian path), so a mode the head gives
little probability rarely contributes. This scores what the benchmark scores, on validation data,
through the PyTorch module (evaluate.py's torch backend, same metrics as its tables).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import evaluate  # noqa: E402
from mfp_train.eth_ucy import default_data_dir, split_sets  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="+")
    ap.add_argument("--split", default="zara1")
    ap.add_argument("--data", default=default_data_dir())
    ap.add_argument("--stride", type=int, default=3, help="every STRIDE-th validation window")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    train, val, _ = split_sets(args.data, args.split)
    val = evaluate.eth_pairs(val[:: args.stride])
    cv_var = evaluate.fit_cv_sigma(evaluate.eth_pairs(train))
    print("| model | agents | ML ADE / FDE | minADE_K | minADE20 / minFDE20 | NLL | CV NLL |")
    print("|---|---|---|---|---|---|---|")
    for path in args.models:
        res, cv, n = evaluate.evaluate_split(evaluate.BACKENDS["torch"](path), val, cv_var, args.seed)
        r = {k: float(np.mean(v)) for k, v in res["interactive"].items() if np.ndim(v) == 0}
        print(f"| {os.path.basename(path)} | {n} | {r['mlade']:.3f} / {r['mlfde']:.3f} | {r['minade_k']:.3f} | "
              f"{r['minade20']:.3f} / {r['minfde20']:.3f} | {r['nll']:.2f} | {float(np.mean(cv['nll'])):.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
