"""Cut the planning example from the urban sample log: SCENE.json and PLANS.json.

    python examples/planning/make_example.py          # writes examples/planning/{scene,plans}.json
    cargo run --release -p mfp-cli -- plan --model weights/default.safetensors \
        --scene examples/planning/scene.json --plans examples/planning/plans.json \
        --png docs/plan-intersection.png

The scene is `samples/urban_sample.mcap` at t = 6.6 s: vehicle `veh63` pulls away from the kerb
into an intersection while `veh187` comes round the corner towards its path. Every vehicle with
a full 3 s history (16 positions at 0.2 s, the default vehicle model's grid) within 60 m of the
ego is in the scene. The three candidate plans of the ego (25 steps of 0.2 s) share its real
path (what it drove in the log, extended straight past the log's 5 s), with different speed
profiles, and a third that keeps its current heading:

* `go`: accelerate at 3 m/s² (to at most 11 m/s) along the path: reaches the crossing early;
* `yield`: brake to a stop (2.5 m/s²), wait until 2.4 s, then pull away at 2 m/s²;
* `keep lane`: hold the current speed and heading (no turn).

Needs only numpy and the `mcap` reader package.
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np
from mcap.reader import make_reader

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..", "..")
LOG = os.path.join(ROOT, "samples", "urban_sample.mcap")
T_NOW = 6.6            # seconds since the log's first message
EGO = "veh63"
DT, HIST, FUT = 0.2, 16, 25
RADIUS = 60.0


def read_tracks(path):
    tracks, types, first = {}, {}, None
    with open(path, "rb") as f:
        for schema, _, msg in make_reader(f).iter_messages():
            if schema is None or schema.name != "mfp.AgentStates":
                continue
            first = msg.log_time if first is None else min(first, msg.log_time)
            for a in json.loads(msg.data)["agents"]:
                tracks.setdefault(a["id"], {})[msg.log_time] = (a["x"], a["y"])
                types[a["id"]] = a.get("type")
    return tracks, types, first


def along(path, s):
    """Points at arc lengths `s` along a polyline, extended straight past its end."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.r_[0.0, np.cumsum(seg)]
    out = []
    for x in s:
        if x >= cum[-1]:
            d = (path[-1] - path[-2]) / max(seg[-1], 1e-9)
            out.append(path[-1] + d * (x - cum[-1]))
        else:
            i = max(int(np.searchsorted(cum, x, side="right")) - 1, 0)
            w = (x - cum[i]) / max(seg[i], 1e-9)
            out.append(path[i] * (1 - w) + path[i + 1] * w)
    return np.array(out)


def distances(v0, accel):
    """Arc length after each step for an acceleration profile accel(t, v) (Euler, 0.02 s)."""
    s, v, t, out, h = 0.0, v0, 0.0, [], 0.02
    for k in range(1, FUT + 1):
        while t < k * DT - 1e-9:
            v = max(v + accel(t, v) * h, 0.0)
            s += v * h
            t += h
        out.append(s)
    return np.array(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--time", type=float, default=T_NOW, help="seconds since the log's start")
    ap.add_argument("--ego", default=EGO, help="the ego's id in the log")
    ap.add_argument("--out-dir", default=HERE)
    args = ap.parse_args()
    write(args.time, args.ego, args.out_dir, read_tracks(LOG))


def write(t_now, ego_id, out_dir, log):
    tracks, types, first = log
    now = first + round(t_now * 1e9)
    grid = [now + round(k * DT * 1e9) for k in range(-(HIST - 1), FUT + 1)]
    ego = np.array([tracks[ego_id][t] for t in grid])
    agents = []
    for i, tr in sorted(tracks.items()):
        if types[i] != "vehicle" or not all(t in tr for t in grid[:HIST]):
            continue
        hist = np.array([tr[t] for t in grid[:HIST]])
        if np.linalg.norm(hist[-1] - ego[HIST - 1]) > RADIUS:
            continue
        agents.append({"id": i, "history": hist.round(3).tolist()})
    agents.sort(key=lambda a: a["id"] != ego_id)  # the ego first
    with open(os.path.join(out_dir, "scene.json"), "w") as f:
        json.dump({"agents": agents}, f)

    p0 = ego[HIST - 1]
    v_now = (ego[HIST - 1] - ego[HIST - 3]) / (2 * DT)
    speed = float(np.linalg.norm(v_now))
    # Its real path from now on (what it drove), densified; past the log, straight on.
    path = ego[HIST - 1:]
    go = along(path, distances(speed, lambda t, v: 3.0 if v < 11.0 else 0.0))
    yld = along(path, distances(speed, lambda t, v: -2.5 if t < 2.4 else 2.0))
    heading = v_now / max(speed, 1e-9)
    keep = np.array([p0 + heading * speed * DT * k for k in range(1, FUT + 1)])
    plans = [
        {"name": "yield", "path": yld.round(3).tolist()},
        {"name": "go", "path": go.round(3).tolist()},
        {"name": "keep lane", "path": keep.round(3).tolist()},
    ]
    with open(os.path.join(out_dir, "plans.json"), "w") as f:
        json.dump({"ego": ego_id, "plans": plans}, f)
    print(f"{len(agents)} vehicles in the scene, ego {ego_id} at {p0.round(1).tolist()}, "
          f"{speed:.1f} m/s; wrote scene.json and plans.json in {os.path.relpath(out_dir)}")


if __name__ == "__main__":
    main()
