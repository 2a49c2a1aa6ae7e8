"""How much a speed correction to constant velocity can gain on ETH/UCY validation windows.

    python training/cv_headroom.py [--split zara1] [--data DIR]

Prints, on the split's validation windows only (never a test scene): constant velocity; every
extrapolation scaled by one global speed factor; and the per-agent best factor chosen with
hindsight (an upper bound for corrections that only change speed). Then whether the history says
which walkers keep their speed: factors fitted on the training windows, one global and one per
tercile of the history's speed variation |dv| / v, scored on the validation windows.
weights/README.md quotes it.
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


def steadiness(hist: np.ndarray) -> np.ndarray:
    """Mean |change of step length| over the mean step length of each history, [N] (0: steady)."""
    step = np.linalg.norm(np.diff(hist, axis=1), axis=-1)
    return np.abs(np.diff(step, axis=1)).mean(1) / np.maximum(step.mean(1), 1e-6)


def best_factor(hist: np.ndarray, fut: np.ndarray, grid: np.ndarray) -> float:
    """The global speed factor of ``grid`` with the lowest ADE on these windows."""
    return float(grid[np.argmin([np.linalg.norm(scaled(hist, f) - fut, axis=-1).mean() for f in grid])])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--split", default="zara1")
    ap.add_argument("--data", default=default_data_dir())
    args = ap.parse_args(argv)
    tr, va, _ = split_sets(args.data, args.split)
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

    xt = np.concatenate(tr)
    th, tf = xt[:, :OBS], xt[:, OBS:]
    fine = np.arange(0.8, 1.1001, 0.01)
    g = best_factor(th, tf, fine)
    report(f"global factor {g:.2f} (fit on training)", scaled(hist, g))
    # Groups: walkers slower than 0.5 m/s on average (group 3), the others by tercile of |dv| / v.
    moving_t, moving_v = (np.linalg.norm(np.diff(h, axis=1), axis=-1).mean(1) >= 0.2 for h in (th, hist))
    edges = np.quantile(steadiness(th)[moving_t], [1 / 3, 2 / 3])
    group_t = np.where(moving_t, np.digitize(steadiness(th), edges), 3)
    group_v = np.where(moving_v, np.digitize(steadiness(hist), edges), 3)
    factors = np.array([best_factor(th[group_t == b], tf[group_t == b], fine) for b in range(4)])
    report("by steadiness (fit on training)", scaled(hist, factors[group_v]))
    print(f"  moving walkers (>= 0.5 m/s) by |dv|/v terciles at {edges[0]:.3f} / {edges[1]:.3f}: factors "
          + " / ".join(f"{f:.2f}" for f in factors[:3]) + f"; slower walkers {factors[3]:.2f}")


if __name__ == "__main__":
    main()
