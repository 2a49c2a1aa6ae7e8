"""Urban vehicle trajectories from a small self-written traffic simulator (numpy, seeded, 10 Hz).

    python training/make_urban_data.py --out ../runs/urban/data.pkl \
        --train-seeds 24 --val-seeds 4 --test-seeds 4 --seconds 60

NOISE IS ALREADY IN THE STORED POSITIONS. The windows hold "annotated" positions: perception-like
noise on 2 Hz keyframes, linearly interpolated to 10 Hz like the nuScenes annotations (see
`annotate` in `mfp_train/urban/annotation.py`). A trainer must NOT add
`make_highway_data.add_noise` on top of these windows.

What is simulated (one random world per seed; details and measured realism in URBAN_DATA.md):

* an urban grid of 2-lane streets (one lane per direction) and one 4-lane arterial, crossing at
  signalised intersections (fixed-time cycles, amber, all-red; permissive left turns that yield to
  oncoming traffic) and two-way-stop intersections (the minor road stops, then yields);
* optionally a separate multi-lane highway segment (25-31 m/s limits, sometimes a slow bottleneck
  that makes stop-and-go queues);
* vehicles follow lanes with the Intelligent Driver Model, slow down for curves, queue at red
  lights and start from rest, turn left/right along smooth cubic arcs, change lanes on multi-lane
  roads (incentive + safety check), enter at the map boundary and leave it;
* a large share of parked vehicles (kerbside rows and parking lots), some of which pull out into
  traffic during the scene, and vehicles that stop at the kerb to park;
* optionally pedestrians (type `pedestrian`) on sidewalks, for a mixed demo log (vehicles only in
  the windows).

Output (pickle), the structure of make_highway_data.py: ``{"windows": {split: [window]},
"test_tracks": {(scenario, seed): tracks}, "tracks": {str(seed): vehicle tracks}, "hz": 10, "args": ...}``
("tracks": every seed's vehicles, for scene-flow memories, mfp_train/vehicle_memory.py), a window being
``{"hist": [N,16,2], "fut": [N,25,2], "ids", "types", "headings" [N], "moved" [N], "scenario", "t0"}``
(3 s history at 0.2 s: frames t-30..t step 2; 5 s future: t+2..t+50; a window every 10 frames;
agents = vehicles present throughout the 81 frames; scenario "urban" or "highway").
Seeds: train 0.., val 1000.., test 2000.. . `scene_rows(seed, seconds)` gives raw rows
``(track_id, timestep, x, y, heading, object_type)`` for `mfp-cli convert --format argoverse`
(`--csv-seed SEED --csv PATH` writes one such file).

The simulator lives in `mfp_train/urban/`: `roads` (lanes, the street grid, parking, the highway),
`traffic` (vehicles and pedestrians stepping at 10 Hz), `annotation` (keyframe noise, tracks, rows
and windows of one scene) and `realism` (the statistics table of `--stats`). This file is the
command line.
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train.urban.annotation import EXACT_STATIC, scene_rows, scene_tracks, scene_windows, write_csv  # noqa: E402
from mfp_train.urban.realism import compare  # noqa: E402
from mfp_train.urban.roads import HZ  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=False)
    ap.add_argument("--train-seeds", type=int, default=10)
    ap.add_argument("--val-seeds", type=int, default=3)
    ap.add_argument("--test-seeds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--stride", type=int, default=10)
    ap.add_argument("--no-keyframes", action="store_true", help="10 Hz noise instead of 2 Hz keyframes")
    ap.add_argument("--park-scale", type=float, default=1.0, help="scales the kerbside parking occupancy")
    ap.add_argument("--exact-static", type=float, default=EXACT_STATIC,
                    help="share of stationary tracks stored without any noise (nuScenes-like); 0 = all noisy")
    ap.add_argument("--csv-seed", type=int, default=None, help="write one scene's raw rows (with pedestrians)")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--stats", action="store_true",
                    help="print the realism table: train split vs nuScenes TRAIN+VAL (needs ../shared data)")
    ap.add_argument("--csv-seconds", type=float, default=20.0)
    args = ap.parse_args(argv)
    if args.csv_seed is not None:
        rows = scene_rows(args.csv_seed, args.csv_seconds, keyframes=not args.no_keyframes,
                          park_scale=args.park_scale, exact_static=args.exact_static)
        write_csv(rows, args.csv)
        print(f"wrote {args.csv}: {len(rows)} rows, {len({r[0] for r in rows})} tracks")
        if not args.out:
            return
    if not args.out:
        raise SystemExit("--out is required")
    data = {"train": [], "val": [], "test": []}
    test_tracks = {}
    vehicle_tracks = {}
    stat_tracks = {}
    t0 = time.time()
    for split, base, count in (("train", 0, args.train_seeds), ("val", 1000, args.val_seeds),
                               ("test", 2000, args.test_seeds)):
        for seed in range(base, base + count):
            tr = scene_tracks(seed, args.seconds, keyframes=not args.no_keyframes, park_scale=args.park_scale,
                              exact_static=args.exact_static)
            ws = scene_windows(tr, seed, args.stride)
            data[split].extend(ws)
            vehicle_tracks[str(seed)] = {k: t for k, t in tr.items() if t["type"] == "vehicle"}
            if split == "test":
                test_tracks[("urban", seed)] = tr
            if split == "train" and args.stats:
                stat_tracks.update({(seed, k): t for k, t in tr.items()})
            print(f"{split} seed {seed}: {len(tr)} vehicles, {len(ws)} windows, "
                  f"{sum(len(w['ids']) for w in ws)} agent windows ({time.time() - t0:.0f} s)", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "wb") as f:
        pickle.dump({"windows": data, "test_tracks": test_tracks, "tracks": vehicle_tracks, "hz": HZ, "args": vars(args)}, f)
    print(f"wrote {args.out} in {time.time() - t0:.0f} s: " + ", ".join(
        f"{k} {len(v)} scenes / {sum(len(w['ids']) for w in v)} agents" for k, v in data.items()))
    if args.stats:
        compare(data["train"], stat_tracks)


if __name__ == "__main__":
    main()
