"""What a perception stack would store: 2 Hz keyframes with position and heading noise,
interpolated to 10 Hz; one scene as tracks, raw rows or protocol windows."""

from __future__ import annotations

import math

import numpy as np

from ..nuscenes import windows_from_tracks
from .traffic import simulate

EXACT_STATIC = 0.35   # share of stationary tracks with noise-free (constant) annotations


def _ar1(rng, k, rho, dims):
    """k steps of a unit-variance AR(1) process (stationary start)."""
    z = rng.normal(0, 1, (k, dims))
    e = np.empty_like(z)
    e[0] = z[0]
    c = math.sqrt(1 - rho * rho)
    for i in range(1, k):
        e[i] = rho * e[i - 1] + c * z[i]
    return e


def _logu(rng, lo, hi):
    return math.exp(rng.uniform(math.log(lo), math.log(hi)))


def annotate(tracks, rng, keyframes: bool = True, exact_static: float = EXACT_STATIC):
    """Noisy copies of true tracks, like nuScenes annotations.

    keyframes=True: 2 Hz keyframes (global frame % 5 == 0) get the noise, intermediate frames are the
    linear interpolation (positions and unwrapped headings); tracks are trimmed to keyframes.
    Per vehicle track, noise = slow drift + white part (measured on nuScenes TRAIN+VAL: a parked
    car's box wanders by ~0.08 m std but moves only ~0.026 m std between keyframes):
    drift std log-uniform [0.08, 0.3] m, AR(1) with rho 0.985 per keyframe (time constant ~33 s);
    white std log-uniform [0.006, 0.03] m for moving, [0.004, 0.02] m for stationary tracks;
    1 % outlier keyframes (0.15 m std). Heading: drift [0.004, 0.03] rad + white [0.003, 0.02]
    rad. A share ``exact_static`` (default 35 %) of the stationary tracks gets no noise at all
    (nuScenes has many parked cars whose box never changes). keyframes=False: the same processes on every 10 Hz frame (drift rho
    0.985 ** (1/5)).
    """
    out = {}
    for vid, tr in tracks.items():
        f, xyh = tr["frames"], tr["xyh"].copy()
        if keyframes:
            keep = np.nonzero(f % 5 == 0)[0]
            if len(keep) < 2:
                continue
            f, xyh = f[keep[0]:keep[-1] + 1], xyh[keep[0]:keep[-1] + 1]
            key = np.nonzero(f % 5 == 0)[0]
            rho = 0.985
        else:
            key = np.arange(len(f))
            rho = 0.985 ** 0.2
        still = np.linalg.norm(xyh[-1, :2] - xyh[0, :2]) < 0.5 and np.ptp(xyh[:, 0]) < 0.5
        k = len(key)
        if tr["type"] == "pedestrian":
            drift, white, drift_h, white_h = rng.uniform(0.03, 0.1), rng.uniform(0.02, 0.05), 0.1, 0.1
        else:
            drift, white = _logu(rng, 0.08, 0.3), _logu(rng, *((0.004, 0.02) if still else (0.006, 0.03)))
            drift_h, white_h = _logu(rng, 0.004, 0.03), _logu(rng, 0.003, 0.02)
        if still and rng.uniform() < exact_static:
            drift = white = drift_h = white_h = 0.0
        e = np.zeros((k, 3))
        e[:, :2] = drift * _ar1(rng, k, rho, 2) + white * rng.normal(0, 1, (k, 2))
        e[:, 2] = drift_h * _ar1(rng, k, rho, 1)[:, 0] + white_h * rng.normal(0, 1, k)
        out_mask = rng.uniform(size=k) < 0.01
        e[out_mask, :2] += rng.normal(0, 0.15, (int(out_mask.sum()), 2)) * (white > 0)
        kp = xyh[key].copy()
        kp[:, 2] = np.unwrap(kp[:, 2])
        kp += e
        if keyframes:
            ff = np.arange(len(f))
            res = np.stack([np.interp(ff, key, kp[:, j]) for j in range(3)], 1)
        else:
            res = kp
        res[:, 2] = np.angle(np.exp(1j * res[:, 2]))
        out[vid] = {"type": tr["type"], "region": tr["region"], "frames": f, "xyh": res}
    return out


def world_transform(tracks, rng):
    """Random rotation + translation; mirrored (left-hand traffic, like Singapore) half the time."""
    ang = rng.uniform(-math.pi, math.pi)
    mirror = rng.uniform() < 0.5
    off = rng.uniform(-500, 500, 2)
    c, s = math.cos(ang), math.sin(ang)
    for tr in tracks.values():
        x, y, h = tr["xyh"][:, 0].copy(), tr["xyh"][:, 1].copy(), tr["xyh"][:, 2].copy()
        if mirror:
            x, h = -x, math.pi - h
        tr["xyh"][:, 0] = c * x - s * y + off[0]
        tr["xyh"][:, 1] = s * x + c * y + off[1]
        tr["xyh"][:, 2] = np.angle(np.exp(1j * (h + ang)))
    return tracks


def scene_tracks(seed: int, seconds: float, keyframes: bool = True, pedestrians: int = 0,
                 exact_static: float = EXACT_STATIC, **kw):
    """Annotated (noisy), transformed tracks of one seed."""
    true = simulate(seed, seconds, pedestrians=pedestrians, **kw)
    rng = np.random.default_rng([seed, 7])
    return world_transform(annotate(true, rng, keyframes, exact_static), rng)


def scene_rows(seed: int, seconds: float = 20.0, pedestrians: int = 20, **kw):
    """Rows (track_id, timestep, x, y, heading, object_type) of one scene, sorted by time then id."""
    tr = scene_tracks(seed, seconds, pedestrians=pedestrians, **kw)
    rows = []
    for vid, t in tr.items():
        for f, (x, y, h) in zip(t["frames"].tolist(), t["xyh"].tolist()):
            rows.append((f"{t['type'][:3]}{vid}", int(f), x, y, h, t["type"]))
    rows.sort(key=lambda r: (r[1], r[0]))
    return rows


def write_csv(rows, path):
    with open(path, "w") as f:
        f.write("track_id,timestep,position_x,position_y,heading,object_type\n")
        for r in rows:
            f.write(f"{r[0]},{r[1]},{r[2]:.3f},{r[3]:.3f},{r[4]:.4f},{r[5]}\n")


TILE = 80.0   # m: a window holds the vehicles of one tile (by position at t), like a sensor's view


def scene_windows(tracks, seed, stride=10, tile=TILE):
    """Windows of one seed: per region ("urban" / "highway"), per start frame, per occupied tile."""
    rng = np.random.default_rng([seed, 11])
    ox, oy = rng.uniform(0, tile, 2)
    out = []
    for region in ("urban", "highway"):
        sub = {k: t for k, t in tracks.items() if t["type"] == "vehicle" and t["region"] == region}
        for w in windows_from_tracks(sub, region, stride):
            cur = w["hist"][:, -1]
            cell = np.floor((cur - [ox, oy]) / tile).astype(np.int64)
            keys = cell[:, 0] * 1_000_003 + cell[:, 1]
            for key in np.unique(keys):
                m = np.nonzero(keys == key)[0]
                out.append(dict(hist=w["hist"][m], fut=w["fut"][m], ids=[w["ids"][i] for i in m],
                                types=[w["types"][i] for i in m], headings=w["headings"][m],
                                moved=w["moved"][m], scenario=region, t0=w["t0"], seed=seed))
    return out
