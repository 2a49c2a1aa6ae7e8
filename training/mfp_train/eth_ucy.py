"""ETH/UCY pedestrian data: windows of the standard 8 -> 12 protocol (0.4 s steps).

Files are tab separated ``frame pedestrian_id x y`` (metres). A window is 20 consecutive annotated
frames (frame step 10); its agents are the pedestrians present in all 20 frames (the
Social-GAN / Social-STGCNN / Trajectron++ convention). Every annotated frame starts a window.
The data is read from a path given on the command line and never copied into the repository.
"""

from __future__ import annotations

import os
from typing import Dict, List, Sequence

import numpy as np

OBS, PRED = 8, 12
SEQ = OBS + PRED
DT = 0.4

SPLITS: Dict[str, List[str]] = {
    "eth": ["biwi_eth"],
    "hotel": ["biwi_hotel"],
    "univ": ["students001", "students003"],
    "zara1": ["crowds_zara01"],
    "zara2": ["crowds_zara02"],
}
ALL_SCENES = ["biwi_eth", "biwi_hotel", "crowds_zara01", "crowds_zara02", "crowds_zara03",
              "students001", "students003", "uni_examples"]


def default_data_dir() -> str:
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return os.path.normpath(os.path.join(repo, "..", "shared", "data", "eth_ucy"))


def read_file(path: str) -> np.ndarray:
    rows = []
    with open(path) as f:
        for line in f:
            parts = line.strip().split()
            if len(parts) >= 4:
                rows.append([float(v) for v in parts[:4]])
    return np.asarray(rows, dtype=np.float64)


def windows_from_array(data: np.ndarray, with_frames: bool = False) -> List[np.ndarray]:
    """Scenes [N, 20, 2] (world frame) of every 20-frame window with >= 1 full-length pedestrian;
    ``with_frames``: (frame of the last observed position, scene) pairs instead."""
    frames = np.unique(data[:, 0])
    if len(frames) < 2:
        return []
    step = np.min(np.diff(frames))
    by_frame = {f: data[data[:, 0] == f] for f in frames}
    out = []
    for f0 in frames:
        fs = [f0 + i * step for i in range(SEQ)]
        if fs[-1] not in by_frame or any(f not in by_frame for f in fs):
            continue
        ids = set(by_frame[fs[0]][:, 1])
        for f in fs[1:]:
            ids &= set(by_frame[f][:, 1])
            if not ids:
                break
        if not ids:
            continue
        ids = sorted(ids)
        scene = np.zeros((len(ids), SEQ, 2))
        for t, f in enumerate(fs):
            rows = by_frame[f]
            pos = {r[1]: r[2:4] for r in rows}
            for i, pid in enumerate(ids):
                scene[i, t] = pos[pid]
        out.append((fs[OBS - 1], scene) if with_frames else scene)
    return out


def windows_with_memory(data: np.ndarray, seconds: float, step_seconds: float = DT) -> list:
    """(scene, (positions, velocities)) of every window of :func:`windows_from_array`, the second
    the file's own causal memory at the window's present: every pair of annotations one step
    apart (its velocity their difference) of the last ``seconds`` (the scene_flow prior's
    memory; ``step_seconds`` is the file's step)."""
    from .scene_flow import causal, track_samples
    frames = np.unique(data[:, 0])
    if len(frames) < 2:
        return []
    fstep = np.min(np.diff(frames))
    mem = track_samples(data[:, 0], data[:, 1], data[:, 2:4], fstep)
    span = seconds / step_seconds * fstep
    return [(w, causal(mem, now, span)) for now, w in windows_from_array(data, with_frames=True)]


def load_windows(data_dir: str, part: str, scenes: Sequence[str]) -> List[np.ndarray]:
    """part: 'train', 'val' or 'all_data'."""
    out = []
    for sc in scenes:
        name = sc + ".txt" if part == "all_data" else f"{sc}_{part}.txt"
        out.extend(windows_from_array(read_file(os.path.join(data_dir, part, name))))
    return out


def contiguous_tracks(data: np.ndarray):
    """Each pedestrian's rows [L, 4] in frame order, split where an annotated frame is missing:
    the stretches along which positions may be interpolated or differenced."""
    frames = np.unique(data[:, 0])
    step = np.min(np.diff(frames)) if len(frames) > 1 else 1.0
    for pid in np.unique(data[:, 1]):
        tr = data[data[:, 1] == pid]
        tr = tr[np.argsort(tr[:, 0])]
        yield from np.split(tr, np.flatnonzero(np.diff(tr[:, 0]) > step) + 1)


def resample_array(data: np.ndarray, factor: float, phase: float = 0.0) -> np.ndarray:
    """The file's annotations resampled to a step of ``factor`` annotated steps (linear
    interpolation along each pedestrian's track, never across a gap in it), relabelled with the
    frame step 10 so that :func:`windows_from_array` reads it like an annotated file. ``phase``
    (a fraction of the new step) shifts the grid, so two phases give two sets of windows."""
    frames = np.unique(data[:, 0])
    if len(frames) < 2 or factor <= 0:
        return np.zeros((0, 4))
    step = np.min(np.diff(frames))
    grid0 = frames[0] + phase * factor * step
    rows = []
    for seg in contiguous_tracks(data):
        if len(seg) < 2:
            continue
        k0 = int(np.ceil((seg[0, 0] - grid0) / (factor * step) - 1e-9))
        k1 = int(np.floor((seg[-1, 0] - grid0) / (factor * step) + 1e-9))
        for k in range(k0, k1 + 1):
            f = grid0 + k * factor * step
            rows.append([k * 10.0, seg[0, 1], np.interp(f, seg[:, 0], seg[:, 2]), np.interp(f, seg[:, 0], seg[:, 3])])
    return np.asarray(rows, dtype=np.float64).reshape(-1, 4)


def time_scaled_windows(data_dir: str, part: str, scenes: Sequence[str], factors: Sequence[float],
                        phases: Sequence[float] = (0.0,)) -> List[np.ndarray]:
    """Windows of each file resampled to each step factor (on each grid phase): the same
    pedestrians over a longer (factor > 1) stretch of real time, for time-scale augmentation."""
    out = []
    for sc in scenes:
        data = read_file(os.path.join(data_dir, part, f"{sc}_{part}.txt"))
        for fac in factors:
            for phase in phases:
                out.extend(windows_from_array(resample_array(data, fac, phase)))
    return out


def scene_balance_weights(labels: Sequence[str], counts: Sequence[int], alpha: float) -> np.ndarray:
    """Per-window loss weight of each agent so that a recording with n training agents weighs
    n^(1 - alpha) in total instead of n (0: every agent alike; 1: every recording alike),
    normalised to mean 1 over the agents. ``labels[i]`` is window i's recording, ``counts[i]``
    its number of agents. Temperature sampling of unbalanced sources (alpha 0.5: square-root)."""
    labels = list(labels)
    counts = np.asarray(counts, dtype=np.float64)
    if len(labels) != len(counts):
        raise ValueError(f"{len(labels)} labels for {len(counts)} windows")
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must lie in [0, 1], got {alpha}")
    per_source = {}
    for lab, c in zip(labels, counts):
        per_source[lab] = per_source.get(lab, 0.0) + c
    w = np.array([per_source[lab] ** -alpha for lab in labels])
    return w * counts.sum() / max((w * counts).sum(), 1e-300)


def training_scenes(split: str) -> List[str]:
    """The scenes a split trains and validates on: every scene but its held-out ones ("all": every scene)."""
    held = [] if split == "all" else SPLITS[split]
    return [s for s in ALL_SCENES if s not in held]


def split_sets(data_dir: str, split: str):
    """(train, val, test) lists of scenes [N, 20, 2] for a leave-one-scene-out split; split "all"
    trains and validates on every scene and has no test set (the shipped pedestrian default)."""
    held = [] if split == "all" else SPLITS[split]
    others = training_scenes(split)
    return (load_windows(data_dir, "train", others), load_windows(data_dir, "val", others),
            load_windows(data_dir, "all_data", held))


def radius_neighbours(cur: np.ndarray, radius: float) -> List[List[int]]:
    """Neighbour lists (ascending index) of agents whose current positions are within radius."""
    d = np.linalg.norm(cur[:, None, :] - cur[None, :, :], axis=-1)
    n = cur.shape[0]
    return [[m for m in range(n) if m != i and d[i, m] <= radius] for i in range(n)]


def constant_velocity(hist: np.ndarray, T: int = PRED) -> np.ndarray:
    """Last displacement extrapolated: hist [N, H, 2] -> [N, T, 2]."""
    v = hist[:, -1] - hist[:, -2]
    return hist[:, -1][:, None, :] + v[:, None, :] * np.arange(1, T + 1)[None, :, None]


if __name__ == "__main__":
    import sys
    d = sys.argv[1] if len(sys.argv) > 1 else default_data_dir()
    for split in SPLITS:
        tr, va, te = split_sets(d, split)
        ade, fde, n = 0.0, 0.0, 0
        for s in te:
            p = constant_velocity(s[:, :OBS])
            e = np.linalg.norm(p - s[:, OBS:], axis=-1)
            ade += e.mean(1).sum(); fde += e[:, -1].sum(); n += len(s)
        print(f"{split}: train {len(tr)} scenes {sum(len(s) for s in tr)} agents, val {len(va)}/"
              f"{sum(len(s) for s in va)}, test {len(te)}/{n}; CV ADE {ade/n:.2f} FDE {fde/n:.2f}")
