"""Generate multi-agent vehicle trajectories with highway-env (IDM / MOBIL traffic) at 10 Hz.

    python training/make_highway_data.py --out ../runs/highway/data.pkl

Scenarios highway-v0, merge-v0, roundabout-v0, intersection-v0, simulated at 10 Hz
(simulation_frequency = policy_frequency = 10). The controlled (ego) vehicle always takes IDLE;
episode termination (ego crash / arrival) is ignored and the simulation runs for a fixed duration, so
the ego is just one more recorded vehicle. Every vehicle's position (m) and heading are recorded at
every step. Seeds: train 0..N_train-1, val 1000.., test 2000.. (per scenario).

Windows (NGSIM protocol): 3 s history + 5 s future at 10 Hz, subsampled by 2 -> 16 history
positions (t-3.0 .. t s, step 0.2 s) and 25 future steps; a window starts every `--stride` frames,
its agents are the vehicles present throughout (81 frames). Output: an .npz with, per split,
a list of scenes `hist [N,16,2]`, `fut [N,25,2]`, `scenario` (pickled object arrays), and the raw
tracks of the test episodes (for the sample log).
"""

from __future__ import annotations

import argparse
import os
import pickle
import time
import warnings

import numpy as np

warnings.filterwarnings("ignore")

HZ = 10
HIST_FRAMES, FUT_FRAMES, SUB = 30, 50, 2          # 3 s, 5 s at 10 Hz, subsampled by 2
SCENARIOS = {
    "highway": ("highway-v0", {"vehicles_count": 20, "lanes_count": 3, "duration": 40}, 30.0),
    "merge": ("merge-v0", {}, 30.0),
    "roundabout": ("roundabout-v0", {"duration": 40}, 30.0),
    "intersection": ("intersection-v0", {"duration": 40, "spawn_probability": 0.6,
                                         "initial_vehicle_count": 10}, 30.0),
}


def simulate(env_id: str, extra: dict, seconds: float, seed: int):
    """Tracks {vehicle_key: {frame: (x, y, heading)}} of one episode at 10 Hz."""
    import gymnasium as gym
    import highway_env  # noqa: F401
    env = gym.make(env_id)
    u = env.unwrapped
    cfg = {"simulation_frequency": HZ, "policy_frequency": HZ}
    cfg.update(extra)
    u.configure(cfg)
    env.reset(seed=seed)
    idle = u.action_type.actions_indexes["IDLE"]
    keys, tracks = {}, {}
    for frame in range(int(seconds * HZ) + 1):
        for v in u.road.vehicles:
            k = keys.setdefault(id(v), len(keys))
            tracks.setdefault(k, {})[frame] = (float(v.position[0]), float(v.position[1]), float(v.heading))
        u.step(idle)
    env.close()
    return tracks


def windows(tracks, stride: int):
    """Scenes (hist [N,16,2], fut [N,25,2], ids, headings [N]) of the episode."""
    if not tracks:
        return []
    last = max(max(t) for t in tracks.values())
    out = []
    span = HIST_FRAMES + FUT_FRAMES
    for t0 in range(0, last - span + 1, stride):
        frames = list(range(t0, t0 + span + 1))
        ids = [k for k, tr in tracks.items() if all(f in tr for f in frames)]
        if not ids:
            continue
        arr = np.array([[tracks[k][f] for f in frames] for k in ids])          # [N, 81, 3]
        hist = arr[:, 0:HIST_FRAMES + 1:SUB, :2]                                 # 16
        fut = arr[:, HIST_FRAMES + SUB::SUB, :2]                                 # 25
        moved = np.linalg.norm(arr[:, -1, :2] - arr[:, 0, :2], axis=-1)
        out.append(dict(hist=hist, fut=fut, ids=ids, headings=arr[:, HIST_FRAMES, 2], moved=moved))
    return out


NOISE_STD = 0.1   # m: simulated measurement noise added at load time (see add_noise)


def add_noise(windows, split: str, std: float = NOISE_STD):
    """Copies of the windows with i.i.d. Gaussian position noise (std metres), seeded per split.

    The simulator's positions are exact (83 % of the highway vehicles keep a lateral coordinate
    that is constant to the last bit), which makes the trajectory density unbounded; a tracker's
    noise makes it well posed. Train, validation and test all use it (seeds 0 / 1 / 2).
    """
    rng = np.random.default_rng({"train": 0, "val": 1, "test": 2}[split])
    out = []
    for w in windows:
        w = dict(w)
        w["hist"] = w["hist"] + rng.normal(0.0, std, w["hist"].shape)
        w["fut"] = w["fut"] + rng.normal(0.0, std, w["fut"].shape)
        out.append(w)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--train", type=int, default=12, help="train episodes per scenario")
    ap.add_argument("--val", type=int, default=3)
    ap.add_argument("--test", type=int, default=3)
    ap.add_argument("--stride", type=int, default=10, help="frames between window starts (train)")
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    args = ap.parse_args(argv)
    data = {"train": [], "val": [], "test": []}
    test_tracks = {}
    t0 = time.time()
    for name in args.scenarios:
        env_id, extra, seconds = SCENARIOS[name]
        for split, base, count in (("train", 0, args.train), ("val", 1000, args.val), ("test", 2000, args.test)):
            for seed in range(base, base + count):
                tr = simulate(env_id, extra, seconds, seed)
                ws = windows(tr, args.stride)
                for w in ws:
                    w["scenario"] = name
                data[split].extend(ws)
                if split == "test":
                    test_tracks[(name, seed)] = tr
                print(f"{name} {split} seed {seed}: {len(tr)} vehicles, {len(ws)} windows, "
                      f"{sum(len(w['ids']) for w in ws)} agent windows ({time.time() - t0:.0f} s)", flush=True)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "wb") as f:
        pickle.dump({"windows": data, "test_tracks": test_tracks, "hz": HZ, "args": vars(args)}, f)
    print(f"wrote {args.out}: " + ", ".join(f"{k} {len(v)} scenes / {sum(len(w['ids']) for w in v)} agents"
                                             for k, v in data.items()))


if __name__ == "__main__":
    main()
