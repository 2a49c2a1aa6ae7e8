"""Realism statistics, the same code for simulated and nuScenes windows and tracks
(URBAN_DATA.md quotes the table)."""

from __future__ import annotations

import math
import os

import numpy as np

SPEED_EDGES = [0.0, 0.5, 2.0, 5.0, 10.0, 15.0, 20.0, 25.0, 1e9]


def _dir(a):
    return np.arctan2(a[:, 1], a[:, 0])


def window_stats(windows) -> dict:
    """Shares over agent windows: current speed buckets, parked, starts from rest, stops, turning."""
    hist = np.concatenate([w["hist"] for w in windows])
    fut = np.concatenate([w["fut"] for w in windows])
    n = len(hist)
    speed = np.linalg.norm(hist[:, -1] - hist[:, -2], axis=1) / 0.2
    fspeed = np.linalg.norm(fut[:, -1] - fut[:, -2], axis=1) / 0.2
    moved_h = np.linalg.norm(hist[:, -1] - hist[:, 0], axis=1)
    moved_f = np.linalg.norm(fut[:, -1] - hist[:, -1], axis=1)
    out = {"agent windows": n, "agents / window": n / max(len(windows), 1)}
    for lo, hi in zip(SPEED_EDGES[:-1], SPEED_EDGES[1:]):
        out[f"speed {lo:g}-{hi:g}" if hi < 1e8 else f"speed >{lo:g}"] = float(np.mean((speed >= lo) & (speed < hi)))
    out["parked (hist < 0.5 m)"] = float(np.mean(moved_h < 0.5))
    out["static all 8 s (< 0.5 m)"] = float(np.mean((moved_h < 0.5) & (moved_f < 0.5)))
    out["start from rest"] = float(np.mean((moved_h < 0.5) & (moved_f > 2.0)))
    out["stop in future"] = float(np.mean((speed > 3.0) & (fspeed < 0.5)))
    d0 = hist[:, -1] - hist[:, -4]
    d1 = fut[:, -1] - fut[:, -4]
    ok = (np.linalg.norm(d0, axis=1) > 1.0) & (np.linalg.norm(d1, axis=1) > 1.0)
    dh = np.abs(np.angle(np.exp(1j * (_dir(d1) - _dir(d0)))))
    out["turning > 30 deg (of moving)"] = float(np.mean(dh[ok] > math.radians(30))) if ok.any() else float("nan")
    out["moving both ends"] = float(np.mean(ok))
    out["mean speed of moving (m/s)"] = float(np.mean(speed[speed > 0.5])) if (speed > 0.5).any() else 0.0
    return out


def track_noise_stats(tracks) -> dict:
    """Annotation noise proxies on 10 Hz tracks (vehicles): stationary jitter and keyframe roughness."""
    const = jit = 0
    jit_std, jit_step, lat, hdev = [], [], [], []
    for t in tracks.values():
        if t["type"] != "vehicle" or len(t["frames"]) < 30:
            continue
        f, p, h = t["frames"], t["xyh"][:, :2], t["xyh"][:, 2]
        if np.linalg.norm(p[-1] - p[0]) < 0.5 and np.ptp(p[:, 0]) < 1.0 and np.ptp(p[:, 1]) < 1.0:
            if np.ptp(p[:, 0]) < 1e-6 and np.ptp(p[:, 1]) < 1e-6:
                const += 1
            else:
                jit += 1
                jit_std.append(float(np.mean(np.std(p, axis=0))))
                kf = p[(f % 5) == 0]
                if len(kf) > 5:
                    jit_step.append(float(np.mean(np.std(np.diff(kf, axis=0), axis=0))))
            continue
        kf = p[(f % 5) == 0]
        if len(kf) < 5:
            continue
        v = np.diff(kf, axis=0)
        sp = np.linalg.norm(v, axis=1)
        if sp.mean() / 0.5 < 3.0 or sp.min() < 1e-3:
            continue
        a = kf[2:] - 2 * kf[1:-1] + kf[:-2]
        u = v[1:] / sp[1:, None]
        lat.extend((a[:, 0] * -u[:, 1] + a[:, 1] * u[:, 0]).tolist())
        vv = np.diff(p, axis=0)
        m = np.linalg.norm(vv, axis=1) > 0.3
        hdev.extend(np.angle(np.exp(1j * (h[:-1][m] - _dir(vv[m])))).tolist())
    def med(x, scale=1.0):
        return float(scale * np.median(np.abs(x))) if len(x) else float("nan")

    return {"stationary tracks exactly constant": const / max(const + jit, 1),
            "stationary jitter std (m, median)": med(jit_std),
            "stationary keyframe step std (m, median)": med(jit_step),
            "keyframe lateral 2nd diff, robust std (m)": med(lat, 1.4826),
            "heading - travel direction, median abs (rad)": med(hdev)}


def compare(sim_windows, sim_tracks, nu_dir=None):
    """Print simulated vs nuScenes TRAIN+VAL statistics (never TEST) as a markdown table."""
    from .. import nuscenes as nu
    d = nu_dir or nu.default_data_dir()
    nw, nt = [], {}
    for sc in nu.SPLITS["train"] + nu.SPLITS["val"]:
        tr = nu.read_tracks(os.path.join(d, sc + ".csv"))
        nw.extend(nu.windows_from_tracks(tr, sc))
        nt.update({(sc, k): v for k, v in tr.items()})
    urban = [w for w in sim_windows if w["scenario"] == "urban"]
    ut = {k: t for k, t in sim_tracks.items() if t.get("region") == "urban"}
    a = {**window_stats(sim_windows), **track_noise_stats(sim_tracks)}
    au = {**window_stats(urban), **track_noise_stats(ut)}
    b = {**window_stats(nw), **track_noise_stats(nt)}
    lines = ["| statistic | simulated (all) | simulated (urban only) | nuScenes TRAIN+VAL |",
             "|---|---|---|---|"]
    for k in a:
        if k == "agent windows":
            fmt = "{:.0f}".format
        elif any(u in k for u in ("(m", "(rad", "m/s", "/ window")):
            fmt = "{:.3f}".format
        else:
            fmt = "{:.1%}".format
        lines.append(f"| {k} | {fmt(a[k])} | {fmt(au[k])} | {fmt(b[k])} |")
    print("\n".join(lines))
    return a, b
