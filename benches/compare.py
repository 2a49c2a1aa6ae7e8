#!/usr/bin/env python3
"""Side by side, in one process and alternating: the same weights and scenes through
our engine (via the `mfp` Python package), the PyTorch reference module (eager), and ONNX Runtime
(the reference module exported with torch.onnx.export, the interactive rollout unrolled for each
fixed scene). Reports medians, p99, ratios, each scene's FLOP count and the achieved GFLOP/s
against this machine's f32 GEMM peak (a large sgemm timed in the same run).

    /path/to/venv/bin/python benches/compare.py [--threads 1 2] [--sizes 1 16 128] [--reps 15]
    (needs: pip install ./crates/mfp-py torch onnx onnxruntime numpy safetensors)

Architecture: the reference's (K = 3, encoder 2x64, decoder 2x128 bidirectional, 16 history and
25 future steps), seeded random weights, every agent the neighbour of every other.
"""

import argparse
import os
import platform
import sys
import tempfile
import time

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "training"))

from mfp_train.reference import MFPNet  # noqa: E402
from export import export_model  # noqa: E402

import mfp  # noqa: E402

PARAMS = dict(modes=3, encoder_size=64, decoder_size=128, hist_len_orig_hz=30, fut_len_orig_hz=50,
              subsampling=2, dyn_embedding_size=32, input_embedding_size=32,
              nbr_atten_embedding_size=80, dec_nbr_enc_size=8, use_gru=True, bi_direc=True,
              use_context=False, remove_y_mean=True)
H, T, K, HD, ED = 16, 25, 3, 128, 64


def traffic(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(H) * 0.2
    speed = rng.uniform(10.0, 17.0, size=n)
    x0 = (np.arange(n) // 4) * 10.0
    lane = (np.arange(n) % 4) * 3.5
    h = np.empty((n, H, 2))
    h[:, :, 0] = x0[:, None] + speed[:, None] * t
    h[:, :, 1] = lane[:, None] + rng.normal(0.0, 0.05, size=(n, H))
    return h


def flops(n):
    """Multiply-adds x 2 of one interactive prediction (the dense layers; gates and attention
    element-wise work are not counted)."""
    e = n * (n - 1)
    dirs = 2
    enc = H * n * (2 * 32 + 3 * ED * 32 + 3 * ED * ED + 3 * ED * ED + 3 * ED * ED) + n * 128 * 32
    att = e * (130 * 32 + 32 * 8) + n * (1024 * 32 + 32 * 32 + 32 * 80) + e * 8 * 128
    step = n * (dirs * 3 * HD * 122 + dirs * 3 * HD * HD + dirs * 3 * HD * 2 * HD + dirs * 3 * HD * HD
                + 5 * 2 * HD + 16 * 32 + 32 * 32 + 32 * 8) + e * 8 * 2
    return 2 * (enc + att + K * T * step)


def executed_flops(n):
    """What our engine actually multiplies: the constant 112 columns of the decoder input once
    per mode instead of every step, the key network's neighbour part once per agent."""
    e = n * (n - 1)
    dirs = 2
    enc = H * n * (2 * 32 + 3 * ED * 32 + 3 * ED * ED + 3 * ED * ED + 3 * ED * ED) + n * 128 * 32
    att = n * 128 * 32 + e * (2 * 32 + 32 * 8) + n * (1024 * 32 + 32 * 32 + 32 * 80) + e * 8 * 128
    once = n * dirs * 3 * HD * 112
    step = n * (dirs * 3 * HD * 10 + dirs * 3 * HD * HD + dirs * 3 * HD * 2 * HD + dirs * 3 * HD * HD
                + 5 * 2 * HD + 16 * 32 + 32 * 32 + 32 * 8) + e * 8 * 2
    return 2 * (enc + att + K * (once + T * step))


class DenseAggregate(MFPNet):
    """MFPNet with the slot aggregation written as a one-hot matrix product: ONNX cannot export
    `index_add_` with repeated indices; the arithmetic is the same sum."""

    @staticmethod
    def aggregate(atten, owner, values, n):
        weighted = atten.t().unsqueeze(-1) * values.unsqueeze(1)                  # [E, S, D]
        onehot = (owner.unsqueeze(0) == torch.arange(n).unsqueeze(1)).to(values.dtype)
        return torch.mm(onehot, weighted.reshape(weighted.shape[0], -1))


class Unrolled(torch.nn.Module):
    """The reference interactive rollout for one fixed neighbour structure, as a traceable module."""

    def __init__(self, net, nbrs, y_mean):
        super().__init__()
        self.net, self.nbrs, self.y_mean = net, nbrs, y_mean

    def forward(self, hist):
        s = self.net(hist, self.nbrs, y_mean=self.y_mean)
        return s.rollout("interactive")["params"]


def sgemm_peak(threads, size=2048, reps=10):
    torch.set_num_threads(threads)
    a = torch.randn(size, size)
    b = torch.randn(size, size)
    torch.mm(a, b)
    best = min(_timed(lambda: torch.mm(a, b)) for _ in range(reps))
    return 2 * size ** 3 / best / 1e9


def _timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def stats(ts):
    ts = np.sort(np.asarray(ts) * 1e3)
    return float(np.median(ts)), float(ts[min(len(ts) - 1, int(round(0.99 * (len(ts) - 1))))])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 128])
    ap.add_argument("--reps", type=int, default=15)
    ap.add_argument("--no-onnx", action="store_true")
    ap.add_argument("--markdown", help="append the table to this file")
    args = ap.parse_args()

    torch.manual_seed(0)
    net = MFPNet(PARAMS).eval()
    dense = DenseAggregate(PARAMS).eval()
    dense.load_state_dict(net.state_dict())
    y_mean = torch.randn(T, 2) * 0.3
    tmp = tempfile.mkdtemp()
    path = os.path.join(tmp, "ref.safetensors")
    export_model(net, PARAMS, y_mean.numpy(), path, "compare-ref-k3")
    model = mfp.Model.load(path)
    ort = None
    if not args.no_onnx:
        try:
            import onnxruntime as ort  # noqa: F811
        except ImportError:
            print("onnxruntime not installed: skipping ONNX Runtime", file=sys.stderr)

    rows = []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
             f"load average at start {load:.1f}, "
             f"torch {torch.__version__}, onnxruntime {getattr(ort, '__version__', '-')}, "
             f"mfp {getattr(mfp, '__version__', '?')}"]
    for threads in args.threads:
        peak = sgemm_peak(threads)
        lines.append(f"threads {threads}: f32 sgemm peak (torch.mm 2048^3) {peak:.1f} GFLOP/s")
        torch.set_num_threads(threads)
        for n in args.sizes:
            hist = traffic(n)
            nbrs = [[m for m in range(n) if m != a] for a in range(n)]
            ht = torch.tensor(hist, dtype=torch.float32)
            # mfp: 1 = the calling thread; otherwise a pool of exactly `threads` threads.
            mt = threads
            runs = {
                "mfp": lambda: model.predict(hist, neighbors=nbrs, rollout="interactive", threads=mt),
            }
            with torch.no_grad():
                unrolled = Unrolled(net, nbrs, y_mean)
                runs["torch"] = lambda: unrolled(ht)
                if ort is not None:
                    onnx_path = os.path.join(tmp, f"mfp_{n}.onnx")
                    torch.onnx.export(Unrolled(dense, nbrs, y_mean), (ht,), onnx_path,
                                      opset_version=17, dynamo=False)
                    so = ort.SessionOptions()
                    so.intra_op_num_threads = threads
                    so.inter_op_num_threads = 1
                    sess = ort.InferenceSession(onnx_path, so, providers=["CPUExecutionProvider"])
                    feed = {sess.get_inputs()[0].name: hist.astype(np.float32)}
                    runs["onnxruntime"] = lambda: sess.run(None, feed)
                # Same numbers from all three (a benchmark of wrong answers measures nothing).
                ref = unrolled(ht).numpy()
                if "onnxruntime" in runs:
                    ort_diff = float(np.abs(runs["onnxruntime"]()[0] - ref).max())
                    assert ort_diff < 1e-3, f"onnxruntime disagrees with torch by {ort_diff}"
                ours = model.predict(hist, neighbors=nbrs, rollout="interactive", threads=mt)
                mu = ref[..., :2].transpose(2, 0, 1, 3) + y_mean.numpy()[None, None] + hist[:, -1][:, None, None]
                diff = float(np.abs(ours.means - mu).max())
                times = {k: [] for k in runs}
                for k, f in runs.items():
                    f()
                reps = max(3, args.reps if n <= 16 else args.reps // 3)
                for _ in range(reps):
                    for k, f in runs.items():
                        times[k].append(_timed(f))
            fl, ex = flops(n), executed_flops(n)
            res = {k: stats(v) for k, v in times.items()}
            m = res["mfp"][0]
            row = dict(threads=threads, n=n, flop=fl, diff=diff, peak=peak, **{f"{k}_ms": v for k, v in res.items()})
            rows.append(row)
            cells = [f"{threads}", f"{n}", f"{fl / 1e6:.0f}"]
            for k in ("mfp", "torch", "onnxruntime"):
                cells.append(f"{res[k][0]:.2f} / {res[k][1]:.2f}" if k in res else "-")
            cells.append(f"{res['torch'][0] / m:.1f}x")
            cells.append(f"{res['onnxruntime'][0] / m:.1f}x" if "onnxruntime" in res else "-")
            gf = ex / (m / 1e3) / 1e9
            cells.append(f"{ex / 1e6:.0f}")
            cells.append(f"{gf:.1f} ({100 * gf / peak:.0f}%)")
            cells.append(f"{diff:.1e}")
            print(" | ".join(cells), flush=True)
            lines.append("| " + " | ".join(cells) + " |")
    header = ("| threads | N | network MFLOP | mfp ms (median / p99) | torch eager ms | onnxruntime ms | "
              "torch / mfp | ort / mfp | MFLOP mfp executes | mfp GFLOP/s (% of sgemm peak) | "
              "max diff of means (m) |\n"
              "|---|---|---|---|---|---|---|---|---|---|---|")
    table = "\n".join(lines[: 1]) + "\n\n" + "\n".join(l for l in lines[1:] if not l.startswith("|"))
    table += "\n\n" + header + "\n" + "\n".join(l for l in lines if l.startswith("|")) + "\n"
    print(table)
    if args.markdown:
        with open(args.markdown, "a") as f:
            f.write(table)


if __name__ == "__main__":
    main()
