"""Scene-flow memories for vehicle windows (nuScenes mini and the urban simulator).

A vehicle window (``nuscenes.windows_from_tracks`` format: 10 Hz frames, present at frame
``t0 + HIST_FRAMES``) gets as its memory every pair of positions of its scene's tracks 0.2 s (one
model step) apart, observed up to the window's present and no longer ago than the memory's span:
what ``online::Tracker`` collects when it replays the log at 10 Hz.
"""

from __future__ import annotations

from typing import Dict, Optional, Tuple

import numpy as np

from .nuscenes import HIST_FRAMES, HZ, SUB, split_tracks, windows_from_tracks
from .scene_flow import causal, track_samples


def tracks_memory(tracks: Dict[object, dict]) -> Tuple[np.ndarray, ...]:
    """(time in frames, position [M, 2], velocity per 0.2 s step [M, 2]) of every pair of positions
    of one track SUB frames apart, for {id: {"frames": [T], "xyh": [T, 3]}} tracks."""
    if not tracks:
        return np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2))
    times = np.concatenate([t["frames"] for t in tracks.values()]).astype(np.float64)
    ids = np.concatenate([np.full(len(t["frames"]), i) for i, t in enumerate(tracks.values())])
    xy = np.concatenate([np.asarray(t["xyh"])[:, :2] for t in tracks.values()]).astype(np.float64)
    return track_samples(times, ids, xy, SUB)


def window_memory(memory: Tuple[np.ndarray, ...], window: dict, seconds: float) -> Tuple[np.ndarray, np.ndarray]:
    """(positions, velocities) of ``memory`` observed by the window's present, the last ``seconds``."""
    return causal(memory, window["t0"] + HIST_FRAMES, seconds * HZ)


def attach_nuscenes(windows: list, tracks_by_scene: Dict[str, Dict[object, dict]], seconds: float) -> list:
    """Each window (its "scenario" the scene name) with "memory" from its scene's tracks."""
    mems = {name: tracks_memory(tr) for name, tr in tracks_by_scene.items()}
    return [dict(w, memory=window_memory(mems[w["scenario"]], w, seconds)) for w in windows]


def attach_simulated(windows: list, tracks: Dict[str, Dict[object, dict]], seconds: float) -> list:
    """Simulated windows (make_urban_data.py: "seed", "scenario" = region) with "memory" from the
    vehicle tracks of their seed's region (``tracks`` keyed by str(seed), the data file's "tracks")."""
    mems = {}
    out = []
    for w in windows:
        key = (w["seed"], w["scenario"])
        if key not in mems:
            sub = {k: t for k, t in tracks[str(w["seed"])].items() if t.get("region", w["scenario"]) == w["scenario"]}
            mems[key] = tracks_memory(sub)
        out.append(dict(w, memory=window_memory(mems[key], w, seconds)))
    return out


def nuscenes_windows(split: str, data_dir: Optional[str] = None, seconds: float = 30.0, stride: int = 10) -> list:
    """``nuscenes.load_windows`` (vehicles), each window with its scene's "memory"."""
    out = []
    for sc, tracks in split_tracks(split, data_dir).items():
        out += attach_nuscenes(windows_from_tracks(tracks, sc, stride), {sc: tracks}, seconds)
    return out
