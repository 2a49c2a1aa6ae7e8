"""Ablation of the vehicle training recipe on validation data only (never a nuScenes TEST scene).

    python training/ablate_vehicles.py --data ../runs/urban/data.pkl [--jobs 2] [--only 0 3]

One short run per variant (4 epochs on the simulated training windows, the same budget for every
variant, selection on the simulated validation seeds), then the selected model is scored on the
simulated validation windows and on the nuScenes VAL scenes, next to constant velocity on the same
windows. Writes the table to `<runs>/ablation_vehicles.md` and prints it; weights/README.md quotes
it. `--data` is make_urban_data.py's output (training/train_vehicles.sh makes it).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train import em, nuscenes  # noqa: E402
from mfp_train.ablation import run_variants  # noqa: E402
from mfp_train.reference import MFPNet  # noqa: E402
from train_vehicles import load_scenes, with_neighbours  # noqa: E402

SHIPPED_BEFORE = ["--wta", "20"]
MEANS_BY_DISTANCE = ["--wta", "20", "--wta-posterior", "5", "--no-nll-means"]
# (name, what it changes, extra train_vehicles.py arguments)
VARIANTS = [
    ("previous recipe", "EM (posterior-weighted NLL + KL) with WTA 20 on the most likely mode", SHIPPED_BEFORE),
    ("+beta-NLL 1", "each step's density weighted by its detached σxσy (`--beta-nll 1`)", SHIPPED_BEFORE + ["--beta-nll", "1"]),
    ("+no NLL on means", "the NLL's gradient stops at the means (`--no-nll-means`), WTA 5 on the posterior's pick",
     MEANS_BY_DISTANCE),
    ("+WTA 200", "as above with the most likely mode's distance term ×10 (`--wta 200`)", MEANS_BY_DISTANCE + ["--wta", "200"]),
    ("spread gradient 0.05", "no NLL on means, spreads pass 5 % of their gradient to the decoder",
     MEANS_BY_DISTANCE + ["--spread-grad", "0.05"]),
    ("spread gradient 0.005", "no NLL on means, spreads pass 0.5 % of their gradient to the decoder",
     MEANS_BY_DISTANCE + ["--spread-grad", "0.005"]),
    ("spread gradient 0", "no NLL on means, spreads train their own output rows only: means and every shared "
     "layer learn from the distance terms", MEANS_BY_DISTANCE + ["--spread-grad", "0"]),
    ("+stage 2", "the row above, then 2 epochs at lr 3e-4 with the spreads' full gradient (`--init`)",
     MEANS_BY_DISTANCE + ["--init", "{runs}/v6.pth", "--int-epochs", "2", "--lr", "3e-4"]),
]


def score(ckpt: str, scenes) -> dict:
    c = torch.load(ckpt, weights_only=False)
    net = MFPNet(c["params"])
    net.load_state_dict(c["state_dict"])
    return em.evaluate(net, scenes, torch.as_tensor(c["y_mean"], dtype=torch.float32))


def cv(scenes):
    e = np.concatenate([np.linalg.norm(nuscenes.constant_velocity(s["hist"]) - s["fut"], axis=-1) for s in scenes])
    return e.mean(1).mean(), e[:, -1].mean()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=os.path.join(os.path.dirname(HERE), "..", "runs", "urban", "data.pkl"))
    ap.add_argument("--real-data", default=nuscenes.default_data_dir())
    ap.add_argument("--runs", default=os.path.join(os.path.dirname(HERE), "..", "runs", "ablation_vehicles"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--epochs", type=int, default=4)
    ap.add_argument("--only", nargs="*", default=None)
    args = ap.parse_args(argv)
    os.makedirs(args.runs, exist_ok=True)

    def command(i):
        return [sys.executable, os.path.join(HERE, "train_vehicles.py"), "--data", args.data, "--val", "sim",
                "--out", os.path.join(args.runs, f"v{i}.safetensors"), "--name", f"v{i}", "--ckpt-dir", args.runs,
                "--int-epochs", str(args.epochs)]

    run_variants(VARIANTS, command, lambda i: os.path.join(args.runs, f"v{i}.log"), args.jobs, args.only,
                 runs=args.runs)

    sim = load_scenes(args.data, "val", 30.0)
    real = with_neighbours(nuscenes.load_windows("val", args.real_data), 30.0)
    (sa, sf), (ra, rf) = cv(sim), cv(real)
    rows = ["| variant | change | sim val ML ADE / FDE | sim val minADE_3 | sim val NLL | nuScenes VAL ML ADE / FDE | nuScenes VAL NLL |",
            "|---|---|---|---|---|---|---|",
            f"| constant velocity | last displacement | {sa:.3f} / {sf:.3f} | {sa:.3f} | | {ra:.3f} / {rf:.3f} | |"]
    for i, (name, what, _) in enumerate(VARIANTS):
        ckpt = os.path.join(args.runs, f"v{i}.pth")
        if not os.path.exists(ckpt):
            continue
        s, r = score(ckpt, sim), score(ckpt, real)
        rows.append(f"| {name} | {what} | {s['mlade']:.3f} / {s['mlfde']:.3f} | {s['minade']:.3f} | {s['nll']:.1f} | "
                    f"{r['mlade']:.3f} / {r['mlfde']:.3f} | {r['nll']:.1f} |")
    table = "\n".join(rows)
    with open(os.path.join(args.runs, "ablation_vehicles.md"), "w") as f:
        f.write(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
