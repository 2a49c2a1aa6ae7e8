#!/usr/bin/env python3
"""Logs per minute of `mfp.fleet.run` on a local Ray with 1 and 2 CPUs (one task per log),
and of the in-process loop (`use_ray=False`) for comparison.

    pip install "./crates/mfp-py[fleet]"
    python benches/fleet.py [--log samples/highway_sample.mcap] [--copies 8] [--cpus 1 2]

Each configuration runs in a fresh process with a fresh `ray.init(num_cpus=N)`; one warm-up
task first starts the workers, so the figure is the steady rate (Ray's start-up is printed
separately). The logs are copies of one log (default: samples/highway_sample.mcap, 20 s of
highway traffic, replayed with the bundled models). Ray's workers run at nice 0 here (Ray's
default is 15; `RAY_worker_niceness` overrides).
"""

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent


def one(cpus, logs, every):
    import mfp.fleet as fleet

    start = time.perf_counter()
    if cpus == 0:
        startup = 0.0
        t0 = time.perf_counter()
        rows = fleet.run(logs, use_ray=False, progress=False, every=every)
    else:
        import ray

        # Ray runs its workers at nice 15 by default: on a machine shared with other work the
        # benchmark would measure the scheduler's priorities, not the replay.
        os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
        fleet.run(logs[:cpus], progress=False, every=every)  # start the workers
        startup = time.perf_counter() - start
        t0 = time.perf_counter()
        rows = fleet.run(logs, progress=False, every=every)
        ray.shutdown()
    secs = time.perf_counter() - t0
    assert all(not r["error"] for r in rows), [r["error"] for r in rows if r["error"]]
    return {"cpus": cpus, "logs": len(logs), "seconds": secs, "logs_per_minute": 60 * len(logs) / secs,
            "startup_seconds": startup}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", default=str(HERE.parent / "samples" / "highway_sample.mcap"))
    ap.add_argument("--copies", type=int, default=8)
    ap.add_argument("--cpus", type=int, nargs="+", default=[1, 2], help="0: the in-process loop")
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--dir", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child is not None:
        logs = sorted(str(p) for p in pathlib.Path(a.dir).glob("*.mcap"))
        print(json.dumps(one(a.child, logs, a.every)))
        return
    with tempfile.TemporaryDirectory(prefix="mfp-fleet-bench-") as d:
        for i in range(a.copies):
            shutil.copy(a.log, os.path.join(d, f"log_{i:03d}.mcap"))
        print("| CPUs | logs | seconds | logs per minute | Ray start-up + warm-up (s) |")
        print("|---|---|---|---|---|")
        for cpus in a.cpus:
            out = subprocess.run([sys.executable, __file__, "--child", str(cpus), "--dir", d, "--every", str(a.every)],
                                 capture_output=True, text=True, check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            name = "in-process loop" if cpus == 0 else str(cpus)
            print(f"| {name} | {r['logs']} | {r['seconds']:.1f} | {r['logs_per_minute']:.1f} | {r['startup_seconds']:.1f} |",
                  flush=True)


if __name__ == "__main__":
    main()
