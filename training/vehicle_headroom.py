"""How far simple predictors get past constant velocity on vehicle validation data (no network).

    python training/vehicle_headroom.py --data ../runs/urban/data.pkl

On the simulator's validation seeds and the nuScenes TRAIN and VAL scenes (never TEST): constant
velocity (last displacement), zero velocity for parked vehicles (moved < 0.5 m over the history),
a speed damping of 0.98 per step for moving ones, the constant-turn-rate prior's path (the last
displacement turned every step by the turn rate over the last 2 steps), and a least-squares linear map from the 16
point-of-view history positions (heading-rotated, current position at the origin) to the 25 future
offsets from constant velocity, fitted on the simulated training windows. weights/README.md quotes
it ("Learning the means"): if these beat constant velocity, a network that does not has not learned
what its inputs allow.
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import torch  # noqa: E402

from mfp_train import nuscenes  # noqa: E402
from mfp_train.reference import prior_path, prior_turn_rate  # noqa: E402

T = 25


def point_of_view(windows):
    """(hist, fut) of every agent window in its heading-rotated frame centred at its current position."""
    h = np.concatenate([w["hist"] for w in windows])
    f = np.concatenate([w["fut"] for w in windows])
    th = np.concatenate([w["headings"] for w in windows])
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]

    def rotate(p):                                   # R^T (p - ref)
        d = p - h[:, -1:, :]
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)
    return rotate(h), rotate(f)


def features(lh):
    v = lh[:, -1] - lh[:, -2]
    return np.concatenate([lh.reshape(len(lh), -1), np.linalg.norm(v, axis=-1, keepdims=True),
                           np.ones((len(lh), 1))], 1)


def cv_path(lh):
    return (lh[:, -1] - lh[:, -2])[:, None, :] * np.arange(1, T + 1)[None, :, None]


def turn_rate_path(lh, k=2):
    """The constant-turn-rate prior's path (mfp_train/reference.py, turn rate over the last k steps)."""
    h = torch.as_tensor(lh, dtype=torch.float64)
    vel = h[:, -1] - h[:, -2]
    return prior_path(vel, prior_turn_rate(h, k), T).numpy()


def report(name, lh, lf, w):
    cv = cv_path(lh)
    ctr = turn_rate_path(lh)
    parked = np.linalg.norm(lh[:, -1] - lh[:, 0], axis=-1) < nuscenes.PARKED_M
    damp = (lh[:, -1] - lh[:, -2])[:, None, :] * np.cumsum(0.98 ** np.arange(1, T + 1))[None, :, None]
    rules = np.where(parked[:, None, None], 0.0, damp)
    linear = cv + (features(lh) @ w).reshape(-1, T, 2)

    def err(p, m=slice(None)):
        e = np.linalg.norm(p - lf, axis=-1)[m]
        return f"{e.mean():.3f} / {e[:, -1].mean():.3f}"
    print(f"| {name} | {len(lh)} | {parked.mean():.0%} | {err(cv)} | {err(ctr)} | {err(rules)} | {err(linear)} | "
          f"{err(cv, ~parked)} | {err(ctr, ~parked)} | {err(linear, ~parked)} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=os.path.join(os.path.dirname(HERE), "..", "runs", "urban", "data.pkl"))
    ap.add_argument("--real-data", default=nuscenes.default_data_dir())
    args = ap.parse_args(argv)
    with open(args.data, "rb") as f:
        d = pickle.load(f)
    lh, lf = point_of_view(d["windows"]["train"])
    w = np.linalg.lstsq(features(lh), (lf - cv_path(lh)).reshape(len(lh), -1), rcond=None)[0]
    print("ADE / FDE in metres; rules: zero velocity if parked, else speed x0.98 per step; "
          "linear: fitted on the simulated training windows\n")
    print("| windows | agents | parked | CV | turn rate | rules | linear | CV, moving | turn rate, moving | linear, moving |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    report("simulated validation seeds", *point_of_view(d["windows"]["val"]), w)
    for split in ("train", "val"):
        report(f"nuScenes {split.upper()}", *point_of_view(nuscenes.load_windows(split, args.real_data)), w)


if __name__ == "__main__":
    main()
