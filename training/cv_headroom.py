"""How much a speed correction to constant velocity can gain on ETH/UCY validation windows.

    python training/cv_headroom.py [--split zara1] [--data DIR]

Prints, on the split's validation windows only (never a test scene): constant velocity; every
extrapolation scaled by one global speed factor; and the per-agent best factor chosen with
hindsight (an upper bound for corrections that only change speed). weights/README.md quotes it.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from mfp_train.eth_ucy import OBS, PRED, constant_velocity, default_data_dir, split_sets  # noqa: E402


def scaled(hist: np.ndarray, factor) -> np.ndarray:
    """Last position plus ``factor`` times the constant-velocity displacement, [N, PRED, 2]."""
    v = constant_velocity(hist)[:, 0] - hist[:, -1]
    f = np.asarray(factor, dtype=float).reshape(-1, 1, 1)
    return hist[:, -1:] + f * v[:, None] * np.arange(1, PRED + 1)[None, :, None]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--split", default="zara1")
    ap.add_argument("--data", default=default_data_dir())
    args = ap.parse_args(argv)
    _, va, _ = split_sets(args.data, args.split)
    x = np.concatenate(va)
    hist, fut = x[:, :OBS], x[:, OBS:]

    def report(name, pred):
        e = np.linalg.norm(pred - fut, axis=-1)
        print(f"{name:<34} ADE {e.mean():.3f}  FDE {e[:, -1].mean():.3f}")

    print(f"split {args.split}: {len(x)} validation agent windows")
    report("constant velocity", scaled(hist, 1.0))
    for f in (0.9, 0.95, 1.05):
        report(f"global speed factor {f}", scaled(hist, f))
    grid = np.linspace(0.0, 2.0, 41)
    ade = np.stack([np.linalg.norm(scaled(hist, f) - fut, axis=-1).mean(1) for f in grid])
    print(f"{'per-agent best factor (hindsight)':<34} ADE {ade.min(0).mean():.3f}")


if __name__ == "__main__":
    main()
