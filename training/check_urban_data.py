"""Checks of the urban simulator (make_urban_data.py, mfp_train/urban/) and the nuScenes loader; exits 1 on failure.

    python training/check_urban_data.py

Independent references: raw track rows for the window slicing, closed-form straight-line motion
and the PyTorch model's own prior for `constant_velocity`, the frame % 5 structure of keyframe
interpolation, and physical invariants of the traffic (no vehicle overlaps its leader on a lane,
nobody crosses a red stop line). The nuScenes checks are skipped, with the reason, when
../shared/data/nuscenes_mini is absent.
"""

from __future__ import annotations

import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train.urban import annotation, roads, traffic  # noqa: E402
from mfp_train import nuscenes as nu  # noqa: E402

FAILS = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        FAILS.append(what)


def check_constant_velocity():
    t = np.arange(16, dtype=float)
    v = np.array([[1.5, -0.5], [0.0, 0.0], [-3.0, 2.0]])
    hist = v[:, None, :] * t[None, :, None] + np.array([[1.0, 2.0]])[:, None, :]
    want = hist[:, -1][:, None, :] + v[:, None, :] * np.arange(1, 26)[None, :, None]
    for k in (2, 3, 4, 6, 16):
        check(np.allclose(nu.constant_velocity(hist, 25, k), want), f"constant_velocity fit {k}: straight line exact")
    rng = np.random.default_rng(0)
    noisy = rng.normal(0, 1, (5, 16, 2))
    try:
        import torch
        from mfp_train.reference import prior_velocity
    except ImportError as e:
        print(f"skip constant_velocity vs the model prior: {e}")
    else:
        for k in (2, 3, 6):
            ref = prior_velocity(torch.as_tensor(noisy), k).numpy()
            got = nu.constant_velocity(noisy, 1, k)[:, 0] - noisy[:, -1]
            check(np.allclose(got, ref), f"constant_velocity fit {k} == reference.prior_velocity")
    try:
        nu.constant_velocity(noisy, 5, 1)
        check(False, "fit_steps 1 rejected")
    except ValueError:
        check(True, "fit_steps 1 rejected")


def check_windows_against_tracks(tracks, windows, label):
    bad = 0
    for w in windows[:50]:
        for i, k in enumerate(w["ids"]):
            tr = tracks[k]
            idx = {int(f): j for j, f in enumerate(tr["frames"])}
            rows = tr["xyh"][[idx[w["t0"] + f] for f in range(0, 81, 2)], :2]
            if not (np.array_equal(rows[:16], w["hist"][i]) and np.array_equal(rows[16:], w["fut"][i])):
                bad += 1
    check(bad == 0, f"{label}: hist = frames t0..t0+30 step 2, fut = t0+32..t0+80 step 2 ({bad} mismatches)")


def check_simulator():
    a = annotation.scene_tracks(4, 12)
    b = annotation.scene_tracks(4, 12)
    same = a.keys() == b.keys() and all(np.array_equal(a[k]["xyh"], b[k]["xyh"]) for k in a)
    check(same, "same seed -> identical tracks")
    c = annotation.scene_tracks(5, 12)
    check(not (len(a) == len(c) and all(k in c and np.array_equal(a[k]["xyh"], c[k]["xyh"]) for k in a)),
          "different seeds -> different tracks")
    ws = annotation.scene_windows(a, 4)
    check(len(ws) > 0 and all(w["hist"].shape[1:] == (16, 2) and w["fut"].shape[1:] == (25, 2) for w in ws),
          "window shapes [N,16,2] / [N,25,2]")
    check(all(t == "vehicle" for w in ws for t in w["types"]), "windows hold vehicles only")
    check_windows_against_tracks(a, ws, "urban windows")
    # keyframe interpolation: second differences vanish off keyframes (interior of a key interval)
    worst = 0.0
    for tr in a.values():
        f, p = tr["frames"], tr["xyh"][:, :2]
        if len(f) < 3:
            continue
        dd = np.abs(p[2:] - 2 * p[1:-1] + p[:-2]).max(axis=1)
        off = (f[1:-1] % 5) != 0
        if off.any():
            worst = max(worst, float(dd[off].max()))
    check(worst < 1e-9, f"annotations linear between 2 Hz keyframes (max off-key 2nd diff {worst:.1e})")
    check(all(int(tr["frames"][0]) % 5 == 0 and int(tr["frames"][-1]) % 5 == 0 for tr in a.values()),
          "tracks start and end on keyframes")


def check_traffic_invariants(seed=2, steps=900):
    """Seed 2 has the highway (lane changes, bottleneck) as well as the urban grid."""
    sim = traffic.Sim(seed, horizon=steps / 10)
    w = sim.world
    overlap = red_run = 0
    for _ in range(steps):
        before = {v.id: (v.lane, v.s) for v in sim.vehs.values() if v.state == "drive"}
        sim.step()
        for lane_id, lst in sim.occ.items():
            for (s1, _), (s2, _) in zip(lst[:-1], lst[1:]):
                if s2 - s1 < roads.VEH_LEN - 1.0:
                    overlap += 1
        for v in sim.vehs.values():
            if v.id not in before or v.state != "drive":
                continue
            lane0, s0 = before[v.id]
            ln = w.lanes[lane0]
            if sim.t > 5.0 and lane0 != v.lane and w.lanes[v.lane].kind == "connector" and ln.node is not None \
                    and w.nodes[ln.node]["signal"]:
                axis = w.streets[ln.approach[0]]["axis"]
                # crossed the line this step: red for the whole step and not committed before
                if traffic.signal_state(w.nodes[ln.node], axis, sim.t - 0.1) == "red" and \
                        traffic.signal_state(w.nodes[ln.node], axis, sim.t - 3.0) == "red":
                    red_run += 1
    check(overlap == 0, f"no vehicle overlaps its leader on a lane ({overlap} overlaps in {steps} steps)")
    check(red_run == 0, f"nobody enters an intersection after 3 s of red ({red_run})")


def check_nuscenes():
    d = nu.default_data_dir()
    if not os.path.isdir(d):
        print(f"skip nuScenes checks: {d} not found")
        return
    check(sorted(sum(nu.SPLITS.values(), [])) == sorted(f[:-4] for f in os.listdir(d) if f.endswith(".csv")),
          "the split covers every scene exactly once")
    tr = nu.read_tracks(os.path.join(d, "scene-0061.csv"))
    ws = nu.windows_from_tracks(tr, "scene-0061")
    check_windows_against_tracks(tr, ws, "nuScenes scene-0061 windows")
    check(all(set(w["types"]) == {"vehicle"} for w in ws), "nuScenes windows: vehicles only by default")
    ped = nu.windows_from_tracks(nu.read_tracks(os.path.join(d, "scene-0061.csv"), ("pedestrian",)), "x")
    check(len(ped) > 0 and all(set(w["types"]) == {"pedestrian"} for w in ped),
          "types=('pedestrian',) selects pedestrians")


def main():
    check_constant_velocity()
    check_simulator()
    check_traffic_invariants()
    check_nuscenes()
    if FAILS:
        print(f"{len(FAILS)} check(s) failed")
        sys.exit(1)
    print("all checks passed")


if __name__ == "__main__":
    main()
