#!/usr/bin/env python3
"""Replay throughput, 1 thread against 2 (or any --threads), as a markdown table.

For each log: `mfp-cli replay LOG --threads T --metrics-json ...` run --reps times per thread
count, the counts interleaved (1 2 1 2 ...) so that a machine's load drifts over all of them
alike. Reported: agent predictions per second of the replay loop (the summary's `seconds`:
reading, tracking, predicting, encoding, compressing, scoring; model loading left out), the
log's duration over that time (x real time), and the speed-up over the first thread count.
Medians over the repetitions.

Logs: the repository's sample logs with the bundled models, and a converted ETH/UCY scene
(BIWI HOTEL with `weights/eth_ucy_hotel.safetensors`) when ../shared/data/eth_ucy is present.
Needs only the standard library and a release build:

    cargo build --release -p mfp-cli
    python3 benches/replay_throughput.py --threads 1 2 --reps 5
"""

import argparse
import json
import os
import platform
import statistics
import struct
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def log_span_s(path):
    """Message time span of an MCAP file from its Statistics record (None without one)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 8 + 29 or data[-8:] != b"\x89MCAP0\r\n":
        return None
    footer = data[-8 - 29:-8]
    if footer[0] != 0x02:
        return None
    summary_start = struct.unpack_from("<Q", footer, 9)[0]
    pos = summary_start
    while summary_start and pos + 9 <= len(data) - 8 - 29:
        op = data[pos]
        n = struct.unpack_from("<Q", data, pos + 1)[0]
        if op == 0x0B:
            body = data[pos + 9:pos + 9 + n]
            start, end = struct.unpack_from("<QQ", body, 8 + 2 + 4 + 4 + 4 + 4)
            return (end - start) / 1e9
        pos += 9 + n
    return None


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def eth_ucy_scene(tmp, binary):
    src = os.path.join(ROOT, "..", "shared", "data", "eth_ucy", "all_data", "biwi_hotel.txt")
    if not os.path.exists(src):
        print(f"(skipping ETH/UCY: {os.path.relpath(src)} not found)", file=sys.stderr)
        return None
    out = os.path.join(tmp, "biwi_hotel.mcap")
    subprocess.run([binary, "convert", "--format", "eth-ucy", src, "--out", out],
                   check=True, stdout=subprocess.DEVNULL)
    return ("ETH/UCY BIWI HOTEL (converted)", out,
            ["--model", os.path.join(ROOT, "weights", "eth_ucy_hotel.safetensors")])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "mfp-cli"))
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--extra", nargs=argparse.REMAINDER, default=[],
                    help="more replay options for every run (e.g. --no-scene)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        logs = [
            ("highway sample", os.path.join(ROOT, "samples", "highway_sample.mcap"), []),
            ("urban sample", os.path.join(ROOT, "samples", "urban_sample.mcap"), []),
        ]
        eth = eth_ucy_scene(tmp, a.bin)
        if eth:
            logs.append(eth)
        rows = []
        for name, path, extra in logs:
            span = log_span_s(path)
            runs = {t: [] for t in a.threads}
            for _ in range(a.reps):
                for t in a.threads:
                    mj = os.path.join(tmp, "m.json")
                    cmd = [a.bin, "replay", path, "--out", os.path.join(tmp, "out.mcap"),
                           "--threads", str(t), "--metrics-json", mj] + extra + a.extra
                    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
                    with open(mj) as f:
                        s = json.load(f)
                    runs[t].append((s["seconds"], s["predictions"], s["predict_seconds"]))
            base = None
            for t in a.threads:
                secs = statistics.median(r[0] for r in runs[t])
                preds = runs[t][0][1]
                pred_share = statistics.median(r[2] / (r[0] * t) for r in runs[t])
                base = base or secs
                rt = f"{span / secs:.1f}" if span else "?"
                rows.append((name, t, preds, secs, preds / secs, rt, base / secs, pred_share))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"Machine: {cpu_name()}, {os.cpu_count()} logical CPUs; load average {load:.1f} "
          f"at the start of printing; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.")
    print(f"`python3 benches/replay_throughput.py --threads {' '.join(map(str, a.threads))} "
          f"--reps {a.reps}`, runs interleaved by thread count, medians.\n")
    print("| log | threads | agent predictions | replay s | agent predictions/s | × real time "
          "| speed-up | predicting share |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, t, preds, secs, rate, rt, up, share in rows:
        print(f"| {name} | {t} | {preds} | {secs:.2f} | {rate:,.0f} | {rt} | {up:.2f}× "
              f"| {share:.0%} |")


if __name__ == "__main__":
    main()
