"""Scene-flow memories of vehicle windows (mfp_train/vehicle_memory.py): the samples a tracker at
10 Hz collects, nothing after the window's present, nothing from another region of a simulated
seed. numpy only (runs in CI); the nuScenes check skips without ../shared."""

from __future__ import annotations

import importlib
import os

import numpy as np
import pytest

vm = importlib.import_module("mfp_train_np.vehicle_memory")
nuscenes = importlib.import_module("mfp_train_np.nuscenes")


def track(x0, v, frames, region="urban", y=0.0):
    f = np.arange(*frames)
    xyh = np.stack([x0 + v * f / 10.0, np.full(len(f), y), np.zeros(len(f))], 1)
    return {"frames": f, "xyh": xyh, "type": "vehicle", "region": region}


def test_every_pair_one_model_step_apart_is_a_sample():
    # 10 m/s along x for frames 0..99 (10 Hz): a sample at every frame from the third on,
    # stamped and placed at the later position, moving 2 m per 0.2 s step.
    t, pos, vel = vm.tracks_memory({"a": track(0.0, 10.0, (0, 100))})
    assert len(t) == 98 and t.min() == 2 and t.max() == 99
    np.testing.assert_allclose(vel, np.tile([2.0, 0.0], (98, 1)))
    np.testing.assert_allclose(pos[:, 0], t)
    empty = vm.tracks_memory({})
    assert all(len(a) == 0 for a in empty)


def test_a_window_remembers_only_its_past_and_its_span():
    mem = vm.tracks_memory({"a": track(0.0, 10.0, (0, 400))})
    w = {"t0": 100}                                    # present: frame 130
    pos, vel = vm.window_memory(mem, w, seconds=5.0)  # frames 80..130
    assert len(pos) == 51
    assert pos[:, 0].max() == pytest.approx(130.0) and pos[:, 0].min() == pytest.approx(80.0)


def test_a_simulated_window_remembers_its_own_region_of_its_own_seed():
    tracks = {"7": {"u": track(0.0, 10.0, (0, 200)), "h": track(0.0, 30.0, (0, 200), region="highway", y=5.0)},
              "8": {"o": track(0.0, 10.0, (0, 200), y=-5.0)}}
    windows = [dict(seed=7, scenario="urban", t0=50), dict(seed=7, scenario="highway", t0=50),
               dict(seed=8, scenario="urban", t0=50)]
    got = vm.attach_simulated(windows, tracks, seconds=30.0)
    ys = [np.unique(w["memory"][0][:, 1]) for w in got]
    assert [y.tolist() for y in ys] == [[0.0], [5.0], [-5.0]]
    assert all(len(w["memory"][0]) == 79 for w in got)   # frames 2..80
    assert "memory" not in windows[0]                     # the input windows are left alone


DATA = nuscenes.default_data_dir()


@pytest.mark.skipif(not os.path.isdir(DATA), reason=f"nuScenes mini CSVs not found at {DATA}")
def test_nuscenes_windows_are_the_protocol_windows_with_their_scene_memory():
    plain = nuscenes.load_windows("val", DATA)
    with_memory = vm.nuscenes_windows("val", DATA, seconds=30.0)
    assert len(plain) == len(with_memory) > 0
    for a, b in zip(plain, with_memory):
        np.testing.assert_array_equal(a["hist"], b["hist"])
        pos, vel = b["memory"]
        # A tracker has seen each agent's last step by the present: it is in the memory.
        last = a["hist"][:, -1]
        moving = np.linalg.norm(a["hist"][:, -1] - a["hist"][:, -2], axis=1) > 0
        for p in last[moving]:
            assert np.min(np.abs(pos - p).sum(1)) < 1e-9
