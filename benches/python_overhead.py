#!/usr/bin/env python3
"""Per-call cost of a 16-agent interactive `predict` through the mfp Python package.

Times `model.predict(histories)` (numpy in, Prediction with numpy arrays out, GIL released in
between) over many calls and prints the median and p99 per call; the Rust-side time of the same
scene (e.g. the criterion bench in benches/) is the comparison for the binding's overhead.

    pip install ./crates/mfp-py
    python benches/python_overhead.py [--model weights/x.safetensors] [--agents 16] [--calls 2000]

Without --model: the bundled default model if this build has one, else seeded random weights
with the reference architecture (K=3, 16 history steps, 25 future steps).
"""

import argparse
import json
import time

import numpy as np

import mfp


# Every width 1, one layer, one step: what is left of a call is conversion and dispatch.
TINY = {
    "name": "tiny", "modes": 1, "hist_steps": 2, "fut_steps": 1, "input_embedding_size": 1,
    "encoder_size": 1, "encoder_layers": 1, "dyn_embedding_size": 1, "nbr_atten_embedding_size": 1,
    "dec_nbr_enc_size": 1, "decoder_size": 1, "decoder_layers": 1, "bidirectional": False,
    "num_slots": 1, "key_dim": 1, "key_hidden_size": 1, "slot_hidden_size": 1,
}


def scene(n, hist_steps, dt, seed=0):
    """n cars in four lanes at 8-15 m/s, [n, hist_steps, 2], oldest first."""
    rng = np.random.default_rng(seed)
    t = np.arange(hist_steps) * dt
    speed = rng.uniform(8.0, 15.0, size=n)
    x0 = rng.uniform(-40.0, 40.0, size=n)
    lane = (np.arange(n) % 4) * 3.7
    h = np.empty((n, hist_steps, 2))
    h[:, :, 0] = x0[:, None] + speed[:, None] * t
    h[:, :, 1] = lane[:, None] + rng.normal(0.0, 0.05, size=(n, hist_steps))
    return h


def timed(fn, calls, warmup):
    for _ in range(warmup):
        fn()
    out = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter_ns()
        fn()
        out[i] = time.perf_counter_ns() - t0
    return out / 1e3  # microseconds


def report(label, us):
    med, p99 = np.median(us), np.percentile(us, 99)
    print(f"{label:<44} median {med:9.1f} us   p99 {p99:9.1f} us   (n={len(us)})")
    return {"median_us": float(med), "p99_us": float(p99), "calls": int(len(us))}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", help="model file (default: bundled default model or random reference weights)")
    ap.add_argument("--agents", type=int, default=16)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=100)
    ap.add_argument("--json", action="store_true", help="also print the results as one JSON line")
    args = ap.parse_args()

    if args.model:
        model, source = mfp.Model.load(args.model), args.model
    elif mfp.has_default_model():
        model, source = mfp.Model.default(), "bundled default"
    else:
        model, source = mfp.Model.random({"modes": 3}, seed=0), "random reference weights"
    print(f"mfp {mfp.__version__}: {model!r} ({source})")
    hist = scene(args.agents, model.hist_steps, model.dt)
    hist32 = hist.astype(np.float32)
    print(f"scene: {args.agents} agents, all neighbours, interactive rollout, {args.calls} calls")

    results = {
        "predict_f64": report("predict(histories f64)", timed(lambda: model.predict(hist), args.calls, args.warmup)),
        "predict_f32": report("predict(histories f32)", timed(lambda: model.predict(hist32), args.calls, args.warmup)),
        "predict_means": report(
            "predict(...).means (incl. attribute access)",
            timed(lambda: model.predict(hist).means, args.calls, args.warmup),
        ),
    }
    # The binding's fixed cost: the same call on a one-unit network, where compute is ~nothing.
    tiny = mfp.Model.random(TINY, seed=0)
    tiny_hist = hist[:, -tiny.hist_steps :]
    results["overhead_tiny_model"] = report(
        "predict on a 1-unit model (binding floor)", timed(lambda: tiny.predict(tiny_hist), args.calls, args.warmup)
    )
    batch = [hist] * 16
    many = timed(lambda: model.predict_many(batch), max(10, args.calls // 16), max(2, args.warmup // 16))
    results["predict_many_16_per_scene"] = report("predict_many(16 scenes), per scene", many / len(batch))
    if args.json:
        print(json.dumps({"agents": args.agents, "model": model.name, **results}))


if __name__ == "__main__":
    main()
