#!/usr/bin/env python3
"""The Python binding against the Rust core on the same scenes, alternating in one process (so
both see the same machine load): `mfp.Model.predict(hist, threads=T)` (numpy in, Prediction
out) and `mfp._mfp._bench_core(model, hist, T)`, which times the core's `Model::predict_into`
on a reused `Workspace::with_threads(T)` as a Rust caller would (1 = the calling thread,
T >= 2 = the workspace's own pool, 0 = rayon's global pool). The two sides alternate in blocks
of `--block` calls whose first call is not counted: with two pools on a small machine, the
idle workers of one still spin while the other's start, which a call-by-call alternation
would charge to whichever side comes second. Prints medians, minima (on a loaded machine the
minimum is the better estimate of the uncontended time) and the ratios Python / Rust.

    python benches/binding_vs_rust.py [--threads 1 2] [--sizes 1 16 128] [--calls 60] [--block 6]
    (needs: pip install ./crates/mfp-py)

Weights and scenes are those of `--example latency`: the reference architecture with K = 3,
seed 42 (`mfp_benches::reference_model`) and `traffic_scene(n, 16, 0.2)`, rebuilt here.
"""

import argparse
import os
import time

import numpy as np

import mfp
from mfp._mfp import _bench_core


def traffic(n, hist_steps=16, dt=0.2):
    """`mfp_benches::traffic_scene`: lanes 3.5 m apart, 10 m gaps, 10-16 m/s."""
    i = np.arange(n)[:, None]
    t = np.arange(hist_steps)[None, :]
    h = np.empty((n, hist_steps, 2))
    h[:, :, 0] = (i // 4) * 10.0 + (10.0 + i % 7) * dt * t
    h[:, :, 1] = (i % 4) * 3.5 + 0.05 * np.sin(t * 0.3 + i)
    return h


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return (time.perf_counter() - t0) * 1e3


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 128])
    ap.add_argument("--calls", type=int, default=60, help="calls per side and case (a third at N > 16)")
    ap.add_argument("--block", type=int, default=6, help="calls per side before switching")
    args = ap.parse_args()
    model = mfp.Model.random(None, seed=42)
    print(f"{os.cpu_count()} cpus, load average at start {os.getloadavg()[0]:.1f}; "
          f"mfp {mfp.__version__}")
    print("| threads | N | Rust ms (median / min) | Python ms (median / min) | Python / Rust (medians) | (minima) |")
    print("|---|---|---|---|---|---|")
    for t in args.threads:
        for n in args.sizes:
            hist = traffic(n)
            rust, py = [], []
            core = lambda: _bench_core(model, hist, t)[0]  # noqa: E731
            ours = lambda: _timed(lambda: model.predict(hist, threads=t))  # noqa: E731
            calls = args.calls if n <= 16 else max(args.block, args.calls // 3)
            while len(rust) < calls:
                for side, out in ((core, rust), (ours, py)):
                    side()  # the first of a block: the other side's pool still winding down
                    out.extend(side() for _ in range(args.block - 1))
            r, p = np.median(rust), np.median(py)
            r0, p0 = min(rust), min(py)
            print(f"| {t} | {n} | {r:.3f} / {r0:.3f} | {p:.3f} / {p0:.3f} | {p / r:.3f} | {p0 / r0:.3f} |",
                  flush=True)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
