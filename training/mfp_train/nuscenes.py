"""nuScenes mini (real urban traffic) as MFP windows: 3 s history + 5 s future at 0.2 s steps.

Reads ``../shared/data/nuscenes_mini/scene-*.csv`` (relative to the repository root; see
:func:`default_data_dir`), rows ``track_id,timestep,position_x,position_y,heading,object_type`` at
10 Hz (2 Hz keyframes interpolated by the converter). The data is never copied into the repository.

Windows follow the vehicle protocol of ``training/make_highway_data.py``: 16 history positions
(frames t-30 .. t, step 2), 25 future positions (t+2 .. t+50), a window every ``stride`` = 10 frames,
agents = the tracks of the selected types present in all 81 frames. The positions are the
annotations as they are: no noise is added.

Fixed split (scene names):

* TRAIN (may be used for fine-tuning): scene-0061, scene-0553, scene-1100
* VAL (model selection): scene-0757, scene-0916
* TEST (held out, never used for any choice): scene-0103, scene-0655, scene-0796, scene-1077,
  scene-1094

Only TRAIN and VAL statistics were used to make the urban simulator (make_urban_data.py) realistic.

    python training/mfp_train/nuscenes.py [DATA_DIR]

prints per split the counts, the share of parked vehicles and constant-velocity baselines.
"""

from __future__ import annotations

import csv
import os
from typing import Dict, List, Optional, Sequence

import numpy as np

HZ = 10
HIST_FRAMES, FUT_FRAMES, SUB = 30, 50, 2
SPAN = HIST_FRAMES + FUT_FRAMES          # 80 frames between the first and the last position
PARKED_M = 0.5                           # moved less than this over the 3 s history = parked

SPLITS: Dict[str, List[str]] = {
    "train": ["scene-0061", "scene-0553", "scene-1100"],
    "val": ["scene-0757", "scene-0916"],
    "test": ["scene-0103", "scene-0655", "scene-0796", "scene-1077", "scene-1094"],
}


def default_data_dir() -> str:
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return os.path.normpath(os.path.join(repo, "..", "shared", "data", "nuscenes_mini"))


def read_tracks(path: str, types: Optional[Sequence[str]] = ("vehicle",)) -> Dict[str, dict]:
    """{track_id: {"type": str, "frames": int [T], "xyh": float [T, 3]}} sorted by frame.

    ``types=None`` keeps every object type. Raises ValueError naming the file and line of a row
    that does not parse."""
    raw: Dict[str, dict] = {}
    with open(path, newline="") as f:
        rd = csv.DictReader(f)
        need = {"track_id", "timestep", "position_x", "position_y", "heading", "object_type"}
        if rd.fieldnames is None or not need <= set(rd.fieldnames):
            raise ValueError(f"{path}: header must contain {sorted(need)}, got {rd.fieldnames}")
        for ln, r in enumerate(rd, start=2):
            kind = r["object_type"]
            if types is not None and kind not in types:
                continue
            try:
                row = (int(r["timestep"]), float(r["position_x"]), float(r["position_y"]),
                       float(r["heading"]))
            except (TypeError, ValueError) as e:
                raise ValueError(f"{path}:{ln}: bad number ({e})") from None
            tr = raw.setdefault(r["track_id"], {"type": kind, "rows": []})
            tr["rows"].append(row)
    out = {}
    for k, tr in raw.items():
        a = np.array(sorted(tr["rows"]), dtype=np.float64)
        out[k] = {"type": tr["type"], "frames": a[:, 0].astype(np.int64), "xyh": a[:, 1:]}
    return out


def windows_from_tracks(tracks: Dict[str, dict], scenario: str, stride: int = 10) -> List[dict]:
    """Window dicts hist [N,16,2], fut [N,25,2], ids, types, headings [N] (at t), moved [N]
    (displacement over the whole 8 s), scenario."""
    if not tracks:
        return []
    last = max(int(t["frames"][-1]) for t in tracks.values())
    lookup = {k: dict(zip(t["frames"].tolist(), range(len(t["frames"])))) for k, t in tracks.items()}
    out = []
    for t0 in range(0, last - SPAN + 1, stride):
        ids, rows = [], []
        for k, t in tracks.items():
            lk = lookup[k]
            idx = [lk.get(f) for f in range(t0, t0 + SPAN + 1)]
            if any(i is None for i in idx):
                continue
            ids.append(k)
            rows.append(t["xyh"][idx])
        if not ids:
            continue
        arr = np.stack(rows)                                                     # [N, 81, 3]
        out.append(dict(hist=arr[:, 0:HIST_FRAMES + 1:SUB, :2].copy(),
                        fut=arr[:, HIST_FRAMES + SUB::SUB, :2].copy(),
                        ids=ids, types=[tracks[k]["type"] for k in ids],
                        headings=arr[:, HIST_FRAMES, 2].copy(),
                        moved=np.linalg.norm(arr[:, -1, :2] - arr[:, 0, :2], axis=-1),
                        scenario=scenario, t0=t0))
    return out


def split_tracks(split: str, data_dir: Optional[str] = None,
                 types: Optional[Sequence[str]] = ("vehicle",)) -> Dict[str, Dict[str, dict]]:
    """{scene: read_tracks(scene)} of the scenes of ``split`` ('train', 'val', 'test') or of an
    explicit scene name."""
    d = data_dir or default_data_dir()
    scenes = SPLITS[split] if split in SPLITS else [split]
    out = {}
    for sc in scenes:
        path = os.path.join(d, sc + ".csv")
        if not os.path.exists(path):
            raise ValueError(f"{path}: nuScenes mini scene not found (see ../shared/data/nuscenes_mini/README.md)")
        out[sc] = read_tracks(path, types)
    return out


def load_windows(split: str, data_dir: Optional[str] = None, types: Optional[Sequence[str]] = ("vehicle",),
                 stride: int = 10) -> List[dict]:
    """All windows of the scenes of ``split`` ('train', 'val', 'test') or of an explicit scene name."""
    out = []
    for sc, tracks in split_tracks(split, data_dir, types).items():
        out.extend(windows_from_tracks(tracks, sc, stride))
    return out


def constant_velocity(hist: np.ndarray, T: int = 25, fit_steps: int = 2) -> np.ndarray:
    """hist [N, H, 2] -> [N, T, 2]: the last position plus k times the least-squares velocity per step
    of the last ``fit_steps`` points (2 = the last displacement); same rule as the model's prior."""
    if not 2 <= fit_steps <= hist.shape[1]:
        raise ValueError(f"fit_steps must be in 2..{hist.shape[1]}, got {fit_steps}")
    pts = hist[:, -fit_steps:, :]
    x = np.arange(fit_steps) - (fit_steps - 1) / 2.0
    v = (x[None, :, None] * (pts - pts.mean(1, keepdims=True))).sum(1) / (x * x).sum()
    return hist[:, -1][:, None, :] + v[:, None, :] * np.arange(1, T + 1)[None, :, None]


def parked_mask(hist: np.ndarray) -> np.ndarray:
    """Agents that moved less than PARKED_M over their 3 s history."""
    return np.linalg.norm(hist[:, -1] - hist[:, 0], axis=-1) < PARKED_M


def cv_errors(windows: List[dict], fit_steps: int):
    """(ADE, FDE, n) of constant_velocity over all agent windows."""
    ade = fde = 0.0
    n = 0
    for w in windows:
        e = np.linalg.norm(constant_velocity(w["hist"], w["fut"].shape[1], fit_steps) - w["fut"], axis=-1)
        ade += float(e.mean(1).sum())
        fde += float(e[:, -1].sum())
        n += len(e)
    return (ade / n, fde / n, n) if n else (float("nan"), float("nan"), 0)


def main(argv=None):
    import sys
    argv = sys.argv[1:] if argv is None else argv
    d = argv[0] if argv else default_data_dir()
    if not os.path.isdir(d):
        raise SystemExit(f"{d}: no nuScenes mini directory")
    for split in ("train", "val", "test"):
        ws = load_windows(split, d)
        n = sum(len(w["ids"]) for w in ws)
        parked = sum(int(parked_mask(w["hist"]).sum()) for w in ws)
        line = (f"{split}: {len(SPLITS[split])} scenes, {len(ws)} windows, {n} agent windows, "
                f"parked {parked / max(n, 1):.1%}")
        if split != "test":
            cv = [f"fit{k} {a:.2f}/{f:.2f}" for k in (2, 3, 4, 6) for a, f, _ in [cv_errors(ws, k)]]
            line += "; CV ADE/FDE " + ", ".join(cv)
        print(line)


if __name__ == "__main__":
    main()
