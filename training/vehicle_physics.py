"""The motion priors on their own (no network) on the nuScenes scenes we may look at: TRAIN and VAL.

    python training/vehicle_physics.py [--real-data ../shared/data/nuscenes_mini]

Every vehicle window is scored twice: once on the protocol windows (one every 1 s, as training
and model selection see them) and once at every 0.1 s tick, as `mfp-cli replay` scores a log. The
two differ for turn rates: nuScenes tracks are 2 Hz keyframes interpolated to 10 Hz, and a window
every 1 s always ends on a keyframe, so its last displacement is a whole keyframe segment; a tick
between keyframes sees a kink instead. Predictors: constant velocity (last displacement), the
constant-turn-rate prior over k steps, and the same with the turn rate decaying by a factor per
future step (`prior_turn_decay`); then, split by scene set, constant velocity held still below a
speed (a standstill deadband: the last displacement scaled by clip((|v| - a) / a, 0, 1), so agents
slower than a metres per step stay where they are and those faster than 2a keep their velocity),
for the parked vehicles' annotation jitter. The prior paths are the models' own
(`mfp_train/reference.py`), so a zero output layer predicts exactly these; weights/README.md
quotes both tables. TEST is never read.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import torch  # noqa: E402

from mfp_train import nuscenes  # noqa: E402
from mfp_train.reference import prior_path, prior_turn_rate  # noqa: E402

T = 25
SPLITS = ("train", "val")
PREDICTORS = [("constant velocity", 0, 1.0)] + [(f"turn rate k = {k}", k, 1.0) for k in (2, 3, 5, 7)] + [
    (f"turn rate k = 5, decay {g}", 5, g) for g in (0.97, 0.95, 0.93, 0.9)] + [("turn rate k = 4, decay 0.93", 4, 0.93)]


def path(hist: np.ndarray, k: int, decay: float) -> np.ndarray:
    """[N, T, 2] world positions of the prior's path (the models compute it in the point of view;
    a rotation does not change it)."""
    h = torch.as_tensor(hist - hist[:, -1:, :], dtype=torch.float64)
    vel = h[:, -1] - h[:, -2]
    turn = prior_turn_rate(h, k) if k else torch.zeros(len(h), dtype=torch.float64)
    return hist[:, -1][:, None, :] + prior_path(vel, turn, T, decay).numpy()


STANDSTILL = (0.02, 0.05, 0.1)   # metres per 0.2 s step: 0.1, 0.25, 0.5 m/s


def standstill(hist: np.ndarray, a: float) -> np.ndarray:
    """[N, T, 2] the constant-velocity path with the deadband of the module docstring (a = 0: CV)."""
    speed = np.linalg.norm(hist[:, -1] - hist[:, -2], axis=1)
    scale = np.clip((speed - a) / a, 0.0, 1.0) if a > 0 else np.ones_like(speed)
    last = hist[:, -1][:, None, :]
    return last + scale[:, None, None] * (path(hist, 0, 1.0) - last)


def windows(split: str, data_dir: str, stride: int):
    ws = nuscenes.load_windows(split, data_dir, stride=stride)
    return np.concatenate([w["hist"] for w in ws]), np.concatenate([w["fut"] for w in ws])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--real-data", default=nuscenes.default_data_dir())
    args = ap.parse_args(argv)
    sets, by_split = {}, {}
    for stride, label in ((10, "windows"), (1, "every tick")):
        parts = [windows(s, args.real_data, stride) for s in SPLITS]
        sets[label] = (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))
        by_split.update({f"{s.upper()} {label}": p for s, p in zip(SPLITS, parts)})
    print("nuScenes TRAIN + VAL vehicles, ADE / FDE in metres (ratio to constant velocity); "
          + ", ".join(f"{k}: {len(v[0])} agent windows" for k, v in sets.items()) + "\n")
    print("| predictor | protocol windows (every 1 s) | every tick (as replay) |")
    print("|---|---|---|")
    cv = {}
    for name, k, decay in PREDICTORS:
        cells = []
        for label, (h, f) in sets.items():
            e = np.linalg.norm(path(h, k, decay) - f, axis=-1)
            ade, fde = float(e.mean()), float(e[:, -1].mean())
            cv.setdefault(label, (ade, fde))
            cells.append(f"{ade:.3f} / {fde:.3f} ({ade / cv[label][0]:.2f} / {fde / cv[label][1]:.2f})")
        print(f"| {name} | " + " | ".join(cells) + " |")

    print("\nStandstill below a (m per step): ADE / FDE of all vehicles; of the parked ones (moved < 0.5 m "
          "over the history) in brackets\n")
    print("| a | " + " | ".join(by_split) + " |")
    print("|---|" + "---|" * len(by_split))
    for a in (0.0,) + STANDSTILL:
        cells = []
        for h, f in by_split.values():
            e = np.linalg.norm(standstill(h, a) - f, axis=-1)
            parked = nuscenes.parked_mask(h)
            cells.append(f"{e.mean():.3f} / {e[:, -1].mean():.3f} ({e[parked].mean():.3f} / {e[parked, -1].mean():.3f})")
        print(f"| {a:g}{' (CV)' if a == 0 else ''} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
