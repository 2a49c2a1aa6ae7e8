"""How much the place's own past *tracks* know beyond its flow field: an analogue predictor (no
network) against constant velocity and the scene-flow path. Validation data only.

    python training/analogue_headroom.py [--data ../shared/data/eth_ucy] [--memory-seconds 30]

Every protocol window (8 observed -> 12 predicted at 0.4 s) of every ETH/UCY validation file; the
memory at a window is every stretch of a track of the same file that ended (its last future point
observed) at or before the window's last observed frame and began no longer than the memory span
before it: what a system that has watched the place knows, as on a test recording. The analogue
prediction is constant velocity plus the confidence-weighted mean of what constant velocity got
wrong for the remembered agents that stood near the same point moving about the same way: weights
``exp(-|p - P|^2 / 2 h_p^2 - |v - V|^2 / 2 h_v^2)`` on the last position and displacement,
confidence ``W / (W + kappa)``; ``--frame heading`` turns and scales each remembered correction
into the agent's own direction and speed first. Reports M (the mean over a split's recordings of
(ADE + FDE) / CV's) for every split, next to the shipped scene-flow path's.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Dict, List

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train.eth_ucy import ALL_SCENES, DT, OBS, PRED, SPLITS, constant_velocity, contiguous_tracks, \
    default_data_dir, read_file, windows_from_array  # noqa: E402
from mfp_train.scene_flow import causal, flow_extrapolate  # noqa: E402
from scene_flow_headroom import file_samples, one_set  # noqa: E402


def track_stretches(arr: np.ndarray, steps: int = PRED):
    """(end frame, last observed position [S, 2], last displacement [S, 2], CV residual
    [S, steps, 2]) of every stretch of 2 observed + ``steps`` future positions of one track."""
    ends, pos, vel, res = [], [], [], []
    k = np.arange(1, steps + 1)[:, None]
    for tr in contiguous_tracks(arr):
        xy = tr[:, 2:4]
        for i in range(1, len(tr) - steps):
            p, v = xy[i], xy[i] - xy[i - 1]
            ends.append(tr[i + steps, 0]); pos.append(p); vel.append(v)
            res.append(xy[i + 1:i + 1 + steps] - (p + k * v))
    return (np.asarray(ends), np.asarray(pos).reshape(-1, 2), np.asarray(vel).reshape(-1, 2),
            np.asarray(res).reshape(-1, steps, 2))


def to_heading(res: np.ndarray, v_from: np.ndarray, v_to: np.ndarray) -> np.ndarray:
    """Corrections ``res`` [S, T, 2] of agents moving by ``v_from`` [S, 2], turned and scaled to an
    agent moving by ``v_to`` [2]."""
    s_from = np.linalg.norm(v_from, axis=1)
    s_to = np.linalg.norm(v_to)
    if s_to < 1e-6:
        return res * 0.0
    ok = s_from > 1e-6
    c = np.where(ok, (v_from[:, 0] * v_to[0] + v_from[:, 1] * v_to[1]) / np.maximum(s_from, 1e-9) ** 2, 0.0)
    s = np.where(ok, (v_from[:, 0] * v_to[1] - v_from[:, 1] * v_to[0]) / np.maximum(s_from, 1e-9) ** 2, 0.0)
    out = np.empty_like(res)
    out[..., 0] = c[:, None] * res[..., 0] - s[:, None] * res[..., 1]
    out[..., 1] = s[:, None] * res[..., 0] + c[:, None] * res[..., 1]
    return out


def analogue(hist: np.ndarray, mem, hp: float, hv: float, kappa: float, frame: str) -> np.ndarray:
    """Constant velocity [N, PRED, 2] plus the remembered agents' confidence-weighted corrections."""
    pos, vel, res = mem
    p, v = hist[:, -1], hist[:, -1] - hist[:, -2]
    out = constant_velocity(hist)
    if not len(pos):
        return out
    d2 = ((p[:, None] - pos[None]) ** 2).sum(-1) / (2 * hp * hp) + ((v[:, None] - vel[None]) ** 2).sum(-1) / (2 * hv * hv)
    w = np.exp(-d2)
    W = w.sum(1)
    conf = W / (W + kappa)
    for i in range(len(hist)):
        if W[i] <= 0:
            continue
        r = res if frame == "world" else to_heading(res, vel, v[i])
        out[i] += conf[i] * np.tensordot(w[i], r, axes=(0, 0)) / W[i]
    return out


def recording_cases(data_dir: str, rec: str, seconds: float):
    va = read_file(os.path.join(data_dir, "val", f"{rec}_val.txt"))
    frames = np.unique(va[:, 0])
    step = np.min(np.diff(frames))
    span = seconds * step / DT
    ends, pos, vel, res = track_stretches(va)
    samples = file_samples(va)
    cases = []
    for now, w in windows_from_array(va, with_frames=True):
        keep = (ends <= now) & (ends >= now - span)
        cases.append((w[:, :OBS], w[:, OBS:], (pos[keep], vel[keep], res[keep]), causal(samples, now, span)))
    return cases


def ratios(cases, predict) -> float:
    acc = np.zeros(4)
    for hist, fut, mem, flow_mem in cases:
        cv, pr = constant_velocity(hist), predict(hist, mem, flow_mem)
        e, c = np.linalg.norm(pr - fut, axis=-1), np.linalg.norm(cv - fut, axis=-1)
        acc += [e.mean(1).sum(), e[:, -1].sum(), c.mean(1).sum(), c[:, -1].sum()]
    return (acc[0] + acc[1]) / (acc[2] + acc[3])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=None, help="ETH/UCY directory (default ../shared/data/eth_ucy)")
    ap.add_argument("--memory-seconds", type=float, default=30.0)
    ap.add_argument("--hp", type=float, nargs="+", default=[0.5, 1.0, 2.0], help="position radii (m)")
    ap.add_argument("--hv", type=float, nargs="+", default=[0.05, 0.1, 0.2], help="velocity radii (m per step)")
    ap.add_argument("--kappa", type=float, nargs="+", default=[0.3, 1.0, 3.0])
    ap.add_argument("--frame", choices=["world", "heading"], nargs="+", default=["world", "heading"])
    ap.add_argument("--flow", default="2,0.2,1,0.5", help="the scene-flow path to compare with (the shipped set)")
    args = ap.parse_args(argv)
    data_dir = args.data or default_data_dir()
    recs = list(ALL_SCENES)
    cases: Dict[str, List] = {r: recording_cases(data_dir, r, args.memory_seconds) for r in recs}
    splits = {s: [r for r in recs if r not in held] for s, held in SPLITS.items()}
    flow = one_set(args.flow, 0.05)
    print("| predictor | " + " | ".join(splits) + " | mean | " + " | ".join(recs) + " |")
    print("|---|" + "---|" * (len(splits) + 1 + len(recs)))

    def show(label, per):
        m = [np.mean([per[r] for r in rs]) for rs in splits.values()]
        print(f"| {label} | " + " | ".join(f"{x:.4f}" for x in m) + f" | {np.mean(m):.4f} | "
              + " | ".join(f"{per[r]:.3f}" for r in recs) + " |", flush=True)

    show(f"flow path {args.flow}", {r: ratios(cs, lambda h, m, fm: flow_extrapolate(h, fm[0], fm[1], PRED, flow))
                                    for r, cs in cases.items()})
    for frame in args.frame:
        for hp in args.hp:
            for hv in args.hv:
                for kappa in args.kappa:
                    per = {r: ratios(cs, lambda h, m, fm: analogue(h, m, hp, hv, kappa, frame)) for r, cs in cases.items()}
                    show(f"analogue {frame} h_p {hp} h_v {hv} kappa {kappa}", per)


if __name__ == "__main__":
    main()
