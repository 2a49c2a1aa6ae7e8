"""How much a scene's own past motion knows about the future: the scene-flow prior of
mfp_train/scene_flow.py (constant velocity turned toward the flow of the agents that passed the same
place earlier, its speed kept or, with a speed power, following the place's speeds) against
constant velocity, no network. Validation data only.

    python training/scene_flow_headroom.py --pedestrians [--split zara1] [--memory past|train+past]
    python training/scene_flow_headroom.py --vehicles
    python training/scene_flow_headroom.py --nuscenes-pedestrians [--exclude-own]

Pedestrians: every protocol window (8 observed -> 12 predicted at 0.4 s) of the split's validation
files; the memory at a window is every pair of consecutive annotated positions of the same file
observed up to the window's last observed frame (``past``: what a system sees that has watched
the place since the file began, as it would on a test recording), or also the recording's
training file (``train+past``). Vehicles: the nuScenes mini TRAIN and VAL scenes (the TEST scenes
are never read here), protocol windows (16 -> 25 at 0.2 s, one a second), the memory of the
scene's vehicle tracks up to the window's present. Reports ADE/FDE against constant velocity,
pooled and per recording / scene, and for pedestrians M, the mean over recordings of
(ADE + FDE) / (CV ADE + FDE), as the benchmark averages its scenes.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from typing import Dict, List, Tuple

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mfp_train import nuscenes, vehicle_memory  # noqa: E402
from mfp_train.eth_ucy import DT, OBS, PRED, default_data_dir, read_file, training_scenes, windows_from_array  # noqa: E402
from mfp_train.scene_flow import (FlowParams, causal, flow_extrapolate, flow_path, grid, model_config,  # noqa: E402
                                  params_from_config, track_samples)

Case = Tuple[np.ndarray, np.ndarray, np.ndarray, tuple, object]   # hist, fut, moving, (mem_pos, mem_vel), headings


def file_samples(arr: np.ndarray):
    frames = np.unique(arr[:, 0])
    step = np.min(np.diff(frames)) if len(frames) > 1 else 1.0
    return track_samples(arr[:, 0], arr[:, 1], arr[:, 2:4], step)


def pedestrian_cases(data_dir: str, split: str, memory: str, seconds: float = np.inf) -> Dict[str, List[Case]]:
    out = {}
    for rec in training_scenes(split):
        va = read_file(os.path.join(data_dir, "val", f"{rec}_val.txt"))
        mem = file_samples(va)
        frames = np.unique(va[:, 0])
        span = seconds * np.min(np.diff(frames)) / DT          # seconds -> the file's frame numbers
        if memory == "train+past":
            t, p, v = file_samples(read_file(os.path.join(data_dir, "train", f"{rec}_train.txt")))
            mem = (np.concatenate([np.full(len(t), -np.inf), mem[0]]), np.concatenate([p, mem[1]]),
                   np.concatenate([v, mem[2]]))
        out[rec] = [(w[:, :OBS], w[:, OBS:], np.ones(len(w), bool), causal(mem, now, span), None)
                    for now, w in windows_from_array(va, with_frames=True)]
    return out


def vehicle_cases(data_dir: str, stride: int = 10, seconds: float = np.inf) -> Dict[str, List[Case]]:
    out = {}
    for split in ("train", "val"):
        for w in vehicle_memory.nuscenes_windows(split, data_dir, seconds, stride):
            out.setdefault(w["scenario"], []).append((w["hist"], w["fut"], ~nuscenes.parked_mask(w["hist"]),
                                                      w["memory"], w["headings"]))
    return out


def nuscenes_pedestrian_cases(data_dir: str, seconds: float = 30.0) -> Dict[str, List[Case]]:
    """The nuScenes TRAIN and VAL pedestrian windows of evaluate.py (0.4 s grid, 8 -> 12), each
    with its scene's pedestrian memory; by split."""
    from evaluate import nuscenes_ped_windows
    return {split: [(h, f, np.ones(len(h), bool), m, None) for h, f, _, m in nuscenes_ped_windows(split, data_dir,
                                                                                              memory_seconds=seconds)]
            for split in ("train", "val")}


def own_trail_excluded(hist: np.ndarray, mp: np.ndarray, mv: np.ndarray, steps: int, params) -> np.ndarray:
    """flow_extrapolate with each agent's own history samples left out of its memory (the memory's
    samples sit exactly on the annotated positions, so an agent's own are those on its history)."""
    out = np.empty((len(hist), steps, 2))
    for i, h in enumerate(hist):
        keep = (np.abs(mp[:, None, :] - h[None]).sum(-1).min(1) > 1e-9) if len(mp) else np.zeros(0, bool)
        out[i] = flow_extrapolate(h[None], mp[keep], mv[keep], steps, params)[0]
    return out


def group_velocity(hist: np.ndarray, radius: float) -> np.ndarray:
    """Each agent's last displacement averaged over its group [N, 2]: the agents (itself included)
    whose positions stayed within ``radius`` of its own at every history step."""
    together = np.linalg.norm(hist[:, None] - hist[None], axis=-1).max(-1) < radius
    return together.astype(float) @ (hist[:, -1] - hist[:, -2]) / together.sum(1, keepdims=True)


def most_likely(model, hist: np.ndarray, headings=None, memory=None) -> np.ndarray:
    """The engine's most likely mode [N, T, 2] for a window (interactive rollout, the model's own
    neighbour policy; vehicles with their tracked headings; a scene_flow model with ``memory``)."""
    from evaluate import scene_memory
    p = model.predict(hist, rollout="interactive", headings=headings, memory=scene_memory(model, memory))
    means, probs = np.asarray(p.means, np.float64), np.asarray(p.mode_probs)
    return means[np.arange(len(hist)), probs.argmax(1)]


def score(cases: Dict[str, List[Case]], params, steps: int, moving_only: bool, model=None, exclude_own=False,
          group=0.0):
    """{name: (ADE, FDE, CV ADE, CV FDE, agents)}. With a model (a constant-velocity-prior model):
    its most likely mode with the constant-velocity path under it replaced by the flow path, i.e.
    the network's correction on top of the scene-flow prior (its rollout fed back CV-based
    positions, so this approximates a network trained on the flow prior). With ``group`` > 0 the
    flow path starts from :func:`group_velocity` instead of the agent's own last displacement (and
    a scene_flow model's most likely mode has its own flow path replaced by that one)."""
    res = {}
    for name, cs in cases.items():
        acc = np.zeros(4)
        n = 0
        for hist, fut, moving, (mp, mv), headings in cs:
            keep = moving if moving_only else np.ones(len(hist), bool)
            if not keep.any():
                continue
            cv = flow_extrapolate(hist[keep], mp[:0], mv[:0], steps, replace(params, trend_fit=0))   # CV itself
            if group:
                pr = flow_path(hist[keep, -1], group_velocity(hist, group)[keep], mp, mv, steps, params)
            else:
                pr = (own_trail_excluded if exclude_own else flow_extrapolate)(hist[keep], mp, mv, steps, params)
            if model is not None:
                # The model's base under its most likely mode: CV, or (--group-radius) its own flow path.
                under = flow_extrapolate(hist[keep], mp, mv, steps, params) if group else cv
                ml = most_likely(model, hist, headings, (mp, mv) if group else None)[keep]
                cv, pr = ml, ml - under + pr
            e, c = np.linalg.norm(pr - fut[keep], axis=-1), np.linalg.norm(cv - fut[keep], axis=-1)
            acc += [e.mean(1).sum(), e[:, -1].sum(), c.mean(1).sum(), c[:, -1].sum()]
            n += int(keep.sum())
        res[name] = (*(acc / max(n, 1)), n)
    return res


def report(title: str, cases, sets, steps: int, moving_only: bool, model=None, exclude_own=False,
           group=0.0) -> None:
    names = list(cases)
    print(f"\n{title}\n")
    base = "the model's most likely mode" if model is not None else "CV"
    print(f"| parameters | pooled ADE / FDE ({base}) | M | " + " | ".join(names) + " |")
    print("|---|---|---|" + "---|" * len(names))
    for label, params in sets.items():
        res = score(cases, params, steps, moving_only, model, exclude_own, group)
        tot = sum(r[4] for r in res.values())
        pooled = [sum(r[i] * r[4] for r in res.values()) / max(tot, 1) for i in range(4)]
        ratios = [(r[0] + r[1]) / (r[2] + r[3]) for r in res.values() if r[4]]
        print(f"| {label} | {pooled[0]:.3f} / {pooled[1]:.3f} ({pooled[2]:.3f} / {pooled[3]:.3f}) | "
              f"{np.mean(ratios):.4f} | " + " | ".join(f"{(r[0] + r[1]) / (r[2] + r[3]):.3f}" if r[4] else "-"
                                                for r in res.values()) + " |", flush=True)


def one_set(spec: str, min_speed: float, trend: str = "") -> FlowParams:
    """The parameters of ``--params`` "H,BETA[,KAPPA[,GAMMA]]" and ``--trend`` "L,K": the trainers'
    ``--scene-flow`` spec, ``--scene-flow-speed`` and ``--scene-flow-trend``, read as the model
    config would hold them."""
    parts = spec.split(",")
    if not 2 <= len(parts) <= 4:
        raise SystemExit(f"--params {spec!r}: expected H,BETA[,KAPPA[,GAMMA]]")
    gamma = float(parts[3]) if len(parts) == 4 else 0.0
    return params_from_config(model_config(",".join(parts[:3]), min_speed, np.inf, gamma, trend)["scene_flow"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    kind = ap.add_mutually_exclusive_group(required=True)
    kind.add_argument("--pedestrians", action="store_true")
    kind.add_argument("--vehicles", action="store_true")
    kind.add_argument("--nuscenes-pedestrians", action="store_true",
                      help="the nuScenes TRAIN and VAL pedestrian windows (the TEST scenes are never read here)")
    ap.add_argument("--split", default="zara1", help="pedestrians: whose validation files (never its test scene)")
    ap.add_argument("--memory", choices=["past", "train+past"], default="past")
    ap.add_argument("--data", default=None, help="ETH/UCY or nuScenes mini directory (default ../shared/data/...)")
    ap.add_argument("--stride", type=int, default=10,
                    help="vehicles: frames between windows (10: one a second, the protocol; 1: every tick, as replay)")
    ap.add_argument("--memory-seconds", type=float, default=np.inf,
                    help="forget what was observed longer ago than this (default: remember everything)")
    ap.add_argument("--params", default=None, metavar="H,BETA[,KAPPA[,GAMMA]]",
                    help="one parameter set (radius in metres, relaxation, confidence constant (1), speed "
                         "power (0)) instead of the sweep")
    ap.add_argument("--trend", nargs="+", default=[""], metavar="L,K",
                    help="with --params: the speed trend (the trainers' --scene-flow-trend; default none); "
                         "several: a row each")
    ap.add_argument("--group-radius", type=float, default=0.0, metavar="R",
                    help="pedestrians: start each flow path from the mean last displacement of the agents whose "
                         "positions stayed within R metres of its own over the whole history (its group)")
    ap.add_argument("--exclude-own", action="store_true",
                    help="leave each agent's own history samples out of its memory")
    ap.add_argument("--model", default=None,
                    help="a constant-velocity-prior model file: score its most likely mode against the same mode "
                         "on top of the flow path; with --group-radius a scene_flow model, its own flow path "
                         "replaced by the group's (needs `pip install ./crates/mfp-py`)")
    args = ap.parse_args(argv)
    model = None
    if args.model:
        import mfp
        model = mfp.Model.load(args.model)
    pedestrians = args.pedestrians or args.nuscenes_pedestrians
    min_speed = 0.05 if pedestrians else 0.2
    if args.params:
        sets = {args.params + (f", trend {t}" if t else ""): one_set(args.params, min_speed, t) for t in args.trend}
    elif pedestrians:
        sets = grid([0.5, 1.0, 2.0], [0.1, 0.2, 0.3], [4.0], min_speed)
    else:
        sets = grid([1.0, 2.0, 4.0], [0.1, 0.3, 0.5, 0.7, 1.0], [4.0], min_speed)
    vs = "the model's" if model is not None else "CV's"
    if args.pedestrians:
        cases = pedestrian_cases(args.data or default_data_dir(), args.split, args.memory, args.memory_seconds)
        report(f"ETH/UCY, {args.split} split, validation files, memory {args.memory}: (ADE + FDE) / {vs} per recording",
               cases, sets, PRED, False, model, args.exclude_own, args.group_radius)
    elif args.nuscenes_pedestrians:
        cases = nuscenes_pedestrian_cases(args.data or nuscenes.default_data_dir(),
                                          30.0 if np.isinf(args.memory_seconds) else args.memory_seconds)
        report(f"nuScenes mini pedestrians, TRAIN and VAL: (ADE + FDE) / {vs} per split", cases, sets, PRED, False,
               model, args.exclude_own)
    else:
        cases = vehicle_cases(args.data or nuscenes.default_data_dir(), args.stride, args.memory_seconds)
        report(f"nuScenes mini TRAIN + VAL, moving vehicles (>= 0.5 m over the history), a window every {args.stride} "
               f"frames: (ADE + FDE) / {vs} per scene",
               cases, sets, 25, True, model, args.exclude_own)


if __name__ == "__main__":
    main()
