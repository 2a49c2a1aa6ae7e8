"""Ablation of the training recipe on ETH/UCY validation data (never a test scene).

    python training/ablate_eth_ucy.py [--split zara1] [--data DIR] [--jobs 2]

Trains one short run per recipe variant on the split's training files (a fixed subsample, the same
budget for every variant) and reports the selected epoch's validation metrics (the other scenes'
`val/` files) next to constant velocity on the same windows. Writes the table to
`<runs>/ablation_<split>.md` and prints it; weights/README.md quotes it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train.ablation import run_variants  # noqa: E402
from evaluate import eth_pairs, fit_cv_sigma  # noqa: E402
from mfp_train.eth_ucy import OBS, constant_velocity, default_data_dir, split_sets  # noqa: E402

# (name, what it changes, extra train_eth_ucy.py arguments); each row adds one choice to the one above.
VARIANTS = [
    ("reference", "previous recipe: no prior, y_mean, step lr, no augmentation, select on NLL",
     ["--no-prior", "--schedule", "step", "--no-mirror-aug", "--select", "nll", "--wta", "0"]),
    ("+prior", "constant-velocity prior (last displacement), zero-initialised mean outputs",
     ["--schedule", "step", "--no-mirror-aug", "--select", "nll", "--wta", "0"]),
    ("+mirror", "mirror augmentation", ["--schedule", "step", "--select", "nll", "--wta", "0"]),
    ("+cosine", "cosine learning-rate decay", ["--select", "nll", "--wta", "0"]),
    ("+select ML", "model selection on ML ADE+FDE instead of NLL", ["--wta", "0"]),
    ("+WTA prior 0.5", "winner-takes-all distance term on the most likely mode", ["--wta", "0.5", "--wta-mode", "prior"]),
    ("+WTA posterior 0.5", "winner-takes-all distance term on the posterior's mode", ["--wta", "0.5", "--wta-mode", "posterior"]),
    ("prior fit 3", "+select ML, velocity fitted on the last 3 points", ["--prior-fit-steps", "3", "--wta", "0"]),
    ("+WTA prior 2", "+select ML, WTA on the most likely mode, weight 2", ["--wta", "2", "--wta-mode", "prior"]),
    ("+WTA prior 5 (shipped)", "+select ML, WTA on the most likely mode, weight 5", ["--wta", "5", "--wta-mode", "prior"]),
    ("+WTA prior 10", "+select ML, WTA on the most likely mode, weight 10", ["--wta", "10", "--wta-mode", "prior"]),
    ("+WTA prior 20", "+select ML, WTA on the most likely mode, weight 20", ["--wta", "20", "--wta-mode", "prior"]),
    ("+WTA prior 50", "+select ML, WTA on the most likely mode, weight 50", ["--wta", "50", "--wta-mode", "prior"]),
    ("wider", "WTA 5, encoder 64 / decoder 96 / attention 96 (≈3.5× the parameters)",
     ["--encoder-size", "64", "--decoder-size", "96", "--nbr-atten-size", "96"]),
    ("K = 3", "WTA 5, three modes instead of five", ["--modes", "3"]),
    ("lr 3e-3", "WTA 5, peak learning rate 3e-3 instead of 1e-3", ["--lr", "3e-3"]),
    ("+displacement inputs", "shipped recipe, encoder fed standardised displacements instead of positions",
     ["--history-input", "displacement"]),
    ("longer", "shipped recipe on all training windows for 12 epochs (the shipped models: 6; ≈ 10× this table's updates)",
     ["--max-train-scenes", "0", "--int-epochs", "12"]),
    ("+time reversal", "shipped recipe, every training window added once more played backwards (`--reverse-aug`)",
     ["--reverse-aug"]),
    ("+scale 1.25", "shipped recipe, each training scene scaled by a factor log-uniform in [0.8, 1.25] (`--scale-aug 1.25`)",
     ["--scale-aug", "1.25"]),
    ("means by distance", "shipped recipe, the NLL trains spreads and mode head only (`--no-nll-means --spread-grad 0`), "
     "means from WTA 5 on the most likely mode + 5 on the posterior's (`--wta-posterior 5`)",
     ["--no-nll-means", "--spread-grad", "0", "--wta-posterior", "5"]),
    ("+spread gradient 0.005", "as above, the spreads pass 0.005 of their gradient to the decoder (`--spread-grad 0.005`)",
     ["--no-nll-means", "--spread-grad", "0.005", "--wta-posterior", "5"]),
    ("+stage 2", "\"means by distance\", then 2 epochs at lr 3e-4 with the spreads' full gradient (`--init`)",
     ["--no-nll-means", "--wta-posterior", "5", "--init", "{runs}/{split}_v20.pth", "--int-epochs", "2", "--lr", "3e-4"]),
    ("+WTA posterior 5", "shipped recipe (the NLL trains the means too), plus WTA 5 on the posterior's pick (`--wta-posterior 5`)",
     ["--wta-posterior", "5"]),
    ("+spread gradient 0.05", "as above, the spreads pass 0.05 of their gradient to the decoder (`--spread-grad 0.05`)",
     ["--wta-posterior", "5", "--spread-grad", "0.05"]),
    ("K = 8", "as \"+WTA posterior 5\", eight modes instead of five", ["--wta-posterior", "5", "--modes", "8"]),
    ("stage 2 × 4", "\"means by distance\", then 4 epochs at lr 3e-4, spreads' gradient 0.05 (`--init`)",
     ["--no-nll-means", "--wta-posterior", "5", "--init", "{runs}/{split}_v20.pth", "--int-epochs", "4", "--lr", "3e-4",
      "--spread-grad", "0.05"]),
    ("WTA posterior 10", "shipped recipe plus WTA 10 on the posterior's pick (`--wta-posterior 10`)",
     ["--wta-posterior", "10"]),
    ("spread gradient 0.2", "\"+WTA posterior 5\", the spreads pass 0.2 of their gradient to the decoder",
     ["--wta-posterior", "5", "--spread-grad", "0.2"]),
    ("+E-step with R", "shipped recipe, the E-step's posterior from the correlated path density, R = the split's shipped "
     "model's time correlation (`--em-time-corr`)", ["--em-time-corr", "{weights}/eth_ucy_{split}.safetensors"]),
    ("+E and M step with R", "as above, the M-step NLL the correlated path density too (`--em-time-corr-mstep`)",
     ["--em-time-corr", "{weights}/eth_ucy_{split}.safetensors", "--em-time-corr-mstep"]),
    ("+posterior temperature", "shipped recipe, E-step posterior softmax((log pi + L) / T), T from 4 down to 1 over the "
     "first half of the updates (`--post-temp 4`)", ["--post-temp", "4"]),
    ("no neighbours", "shipped recipe, neighbour radius 1 mm instead of 5 m: the attention features are zeros "
     "(a diagnostic)", ["--radius", "0.001"]),
    ("radius 10 m", "shipped recipe, neighbours within 10 m instead of 5 m (a diagnostic)", ["--radius", "10"]),
]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--split", default="zara1")
    ap.add_argument("--data", default=default_data_dir())
    ap.add_argument("--runs", default=os.path.join(os.path.dirname(HERE), "..", "runs", "ablation"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--train-scenes", type=int, default=1200)
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--only", nargs="*", default=None)
    args = ap.parse_args(argv)
    os.makedirs(args.runs, exist_ok=True)

    def command(i):
        return [sys.executable, os.path.join(HERE, "train_eth_ucy.py"), "--split", args.split,
                "--data", args.data, "--out", os.path.join(args.runs, f"{args.split}_v{i}.safetensors"),
                "--ckpt-dir", args.runs, "--pre-epochs", "0", "--int-epochs", str(args.epochs),
                "--max-train-scenes", str(args.train_scenes)]

    run_variants(VARIANTS, command, lambda i: os.path.join(args.runs, f"{args.split}_v{i}.log"), args.jobs,
                 args.only, runs=args.runs, split=args.split, weights=os.path.join(os.path.dirname(HERE), "weights"))

    tr, va, _ = split_sets(args.data, args.split)
    d = np.concatenate([constant_velocity(w[:, :OBS]) - w[:, OBS:] for w in va])    # [N, T, 2]
    e = np.linalg.norm(d, axis=-1)
    # CV's NLL: the isotropic Gaussian of evaluate.py, its variance per horizon fitted on training windows.
    var = fit_cv_sigma(eth_pairs(tr))
    cv_nll = (np.log(2 * np.pi * var) + (d ** 2).sum(-1) / (2 * var)).sum(1).mean()
    rows = ["| variant | change | val ML ADE | val ML FDE | val minADE_K | val NLL |", "|---|---|---|---|---|---|",
            f"| constant velocity | last displacement (NLL: isotropic Gaussian, as in evaluate.py) | "
            f"{e.mean(1).mean():.3f} | {e[:, -1].mean():.3f} | {e.mean(1).mean():.3f} | {cv_nll:.2f} |"]
    for i, (name, what, _) in enumerate(VARIANTS):
        path = os.path.join(args.runs, f"{args.split}_v{i}.train.json")
        if not os.path.exists(path):
            continue
        info = json.load(open(path))
        h = info["history"]
        sel = info["args"]["select"]
        key = (lambda r: r["val_nll"]) if sel == "nll" else (lambda r: r["val_mlade"] + r["val_mlfde"])
        b = min(h, key=key)
        rows.append(f"| {name} | {what} | {b['val_mlade']:.3f} | {b['val_mlfde']:.3f} | "
                    f"{b['val_minade']:.3f} | {b['val_nll']:.2f} |")
    table = "\n".join(rows)
    with open(os.path.join(args.runs, f"ablation_{args.split}.md"), "w") as f:
        f.write(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
