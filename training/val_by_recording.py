"""Most likely mode against constant velocity on each validation recording (never a test scene).

    python training/val_by_recording.py --split zara1 MODEL.safetensors [MODEL ...]
    python training/val_by_recording.py --weights weights            # every split's LOO model

The training logs' validation score pools all agents, so the two students recordings (about 70 % of
them) decide it, while the benchmark averages its scenes. This prints, per validation recording,
(ML ADE + FDE) / (CV ADE + FDE) of each model, and M: their mean over the split's recordings, each
recording counted once (the rule of the ninth session, weights/README.md). ``--by-speed REC``
splits one recording's agents by their last observed speed instead: ML and CV ADE, and the mean
speed over the 4.8 s future of the most likely mode, of constant velocity and of the truth.
Engine backend (the `mfp` package), interactive rollouts.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train.eth_ucy import DT, OBS, SPLITS, constant_velocity, default_data_dir, load_windows, training_scenes  # noqa: E402
from mfp_train.metrics import ade_fde  # noqa: E402


def most_likely(model, hist: np.ndarray) -> np.ndarray:
    """The most likely mode's mean path of every agent, [N, T, 2] (interactive rollout)."""
    p = model.predict(hist, rollout="interactive")
    return np.asarray(p.means, np.float64)[np.arange(len(hist)), np.asarray(p.mode_probs).argmax(1)]


def ratios(model, data_dir: str, split: str) -> dict:
    """per_recording {recording: (ML ADE+FDE) / (CV ADE+FDE) on its val file}, M (their mean) and
    pooled (ML ADE+FDE over all the split's validation agents, the training log's score)."""
    out, pooled = {}, np.zeros(2)
    for rec in training_scenes(split):
        ml, cv = np.zeros(2), np.zeros(2)
        for w in load_windows(data_dir, "val", [rec]):
            hist, fut = w[:, :OBS], w[:, OBS:]
            a, f = ade_fde(most_likely(model, hist), fut)
            ca, cf = ade_fde(constant_velocity(hist, fut.shape[1]), fut)
            ml += [a.sum() + f.sum(), len(hist)]
            cv += [ca.sum() + cf.sum(), len(hist)]
        if ml[1]:
            out[rec] = ml[0] / cv[0]
            pooled += [ml[0], ml[1]]
    return {"per_recording": out, "M": float(np.mean(list(out.values()))), "pooled": pooled[0] / pooled[1]}


SPEED_BINS = [(0.0, 0.2), (0.2, 0.6), (0.6, 1.0), (1.0, 1.4), (1.4, 1.8), (1.8, float("inf"))]


def by_speed(model, data_dir: str, rec: str) -> None:
    """Print one recording's val agents by last observed speed (m/s): where the model gains or loses."""
    rows = []
    for w in load_windows(data_dir, "val", [rec]):
        hist, fut = w[:, :OBS], w[:, OBS:]
        ml = most_likely(model, hist)
        cv = constant_velocity(hist, fut.shape[1])
        horizon = DT * fut.shape[1]
        rows.append(np.stack([np.linalg.norm(hist[:, -1] - hist[:, -2], axis=-1) / DT,
                              ade_fde(ml, fut)[0], ade_fde(cv, fut)[0],
                              *(np.linalg.norm(x[:, -1] - hist[:, -1], axis=-1) / horizon for x in (ml, cv, fut))], 1))
    r = np.concatenate(rows)
    print(f"{rec}: {len(r)} agents; by last observed speed: agents, ML ADE, CV ADE, mean future speed of ML / CV / truth")
    for lo, hi in SPEED_BINS:
        s = r[(r[:, 0] >= lo) & (r[:, 0] < hi)]
        if len(s):
            print(f"  {lo:.1f}-{hi:.1f} m/s  {len(s):5d}  {s[:, 1].mean():.3f}  {s[:, 2].mean():.3f}  "
                  f"{s[:, 3].mean():.2f} / {s[:, 4].mean():.2f} / {s[:, 5].mean():.2f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="*")
    ap.add_argument("--split", default="zara1", choices=list(SPLITS))
    ap.add_argument("--weights", default=None, help="a directory with eth_ucy_SPLIT.safetensors for every split")
    ap.add_argument("--by-speed", metavar="REC", default=None,
                    help="one validation recording (e.g. biwi_hotel) by last observed speed, for each MODEL")
    ap.add_argument("--data", default=default_data_dir())
    args = ap.parse_args(argv)
    try:
        import mfp
    except ImportError:
        sys.exit("the engine's Python package is missing: pip install ./crates/mfp-py")
    jobs = ([(s, os.path.join(args.weights, f"eth_ucy_{s}.safetensors")) for s in SPLITS] if args.weights
            else [(args.split, m) for m in args.models])
    if not jobs:
        sys.exit("give MODEL files or --weights DIR")
    if args.by_speed:
        if args.weights:
            sys.exit("--by-speed takes MODEL files and --split, not --weights")
        if args.by_speed not in training_scenes(args.split):
            sys.exit(f"--by-speed {args.by_speed}: not a validation recording of split {args.split}")
        for _, path in jobs:
            print(path)
            by_speed(mfp.Model.load(path), args.data, args.by_speed)
        return
    total = 0.0
    for split, path in jobs:
        r = ratios(mfp.Model.load(path), args.data, split)
        total += r["M"]
        cells = "  ".join(f"{rec} {v:.4f}" for rec, v in r["per_recording"].items())
        print(f"{split:6s} {os.path.basename(path)}: M {r['M']:.4f}  pooled ML ADE+FDE {r['pooled']:.4f}  | {cells}",
              flush=True)
    if args.weights:
        print(f"sum of M over the {len(jobs)} splits: {total:.4f}")


if __name__ == "__main__":
    main()
