"""Write crates/mfp-core/tests/fixtures/scene_flow{,_speed,_trend}.flow.safetensors: the scene-flow path
of mfp_train/scene_flow.py (numpy, the definition) for a synthetic place, so that the engine's
SceneMemory::flow_path is checked against it (crates/mfp-core/tests/scene_flow_parity.rs).

    python training/make_scene_flow_fixture.py [--out-dir DIR]

The place: a walkway bending through a quarter circle (radius 8 m) walked both ways, a straight
crossing, a few standing people, all with noise; the agents asked about stand on and off it,
heading with and against it, one standing. The second file has the speed ratio on (speed_power
0.75) and the walkers on the bend slowing from 1.2 to 0.4 times their pace along it. The third adds
the speed trend (trend_fit 10, trend_steps 5) and gives each agent a history of 11 positions whose
speed ramps (braking to a stop, pulling away, steady), stored as agent_hist. Seeded; float64
throughout.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np
from safetensors.numpy import save_file

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "mfp_train"))

from scene_flow import FlowParams, flow_extrapolate  # noqa: E402

DEFAULT_OUT_DIR = os.path.join(HERE, "..", "crates", "mfp-core", "tests", "fixtures")
PARAMS = FlowParams(radius=2.0, relax=0.2, direction_power=4.0, confidence=1.0, min_speed=0.05)
SPEED_PARAMS = FlowParams(radius=2.0, relax=0.2, direction_power=4.0, confidence=1.0, min_speed=0.05,
                          speed_power=0.75)
TREND_PARAMS = FlowParams(radius=2.0, relax=0.2, direction_power=4.0, confidence=1.0, min_speed=0.05,
                          speed_power=0.75, trend_fit=10, trend_steps=5)
STEPS = 12
HIST = 11


def place(rng: np.random.Generator, slowing: bool = False):
    pos, vel = [], []
    # The bend: centre (0, 8), from (0, 0) heading +x round to (8, 8) heading +y; 0.5 m per step.
    for _ in range(40):
        r = 8.0 + rng.normal(0, 0.6)
        a = np.arange(-np.pi / 2, 0.0, 0.5 / r) + rng.uniform(0, 0.5 / r)
        p = np.stack([r * np.cos(a), 8.0 + r * np.sin(a)], 1)
        v = np.diff(p, axis=0)
        if slowing:                        # 1.2 -> 0.4 times the pace along the arc
            v = v * np.linspace(1.2, 0.4, len(v))[:, None]
        back = rng.random() < 0.3
        pos.append(p[1:] if not back else p[:-1][::-1])
        vel.append(v if not back else -v[::-1])
    # The crossing: along y = 4, both ways, 0.4 m per step.
    for _ in range(15):
        x = np.arange(-10.0, 14.0, 0.4)
        sign = 1 if rng.random() < 0.5 else -1
        pos.append(np.stack([x, 4.0 + rng.normal(0, 0.3, len(x))], 1))
        vel.append(np.tile([0.4 * sign, 0.0], (len(x), 1)))
    # People standing (below min_speed: remembered by neither implementation).
    pos.append(rng.uniform(-2, 10, (20, 2)))
    vel.append(rng.normal(0, 0.01, (20, 2)))
    pos, vel = np.concatenate(pos), np.concatenate(vel)
    return pos + rng.normal(0, 0.05, pos.shape), vel + rng.normal(0, 0.02, vel.shape)


def agents(rng: np.random.Generator):
    p = np.array([[0.5, 0.0], [4.0, 0.9], [7.5, 6.0], [2.0, 4.1], [20.0, 20.0], [5.0, 1.5], [6.0, 3.0], [1.0, 0.2]])
    v = np.array([[0.5, 0.0], [0.45, 0.15], [-0.1, -0.5], [0.4, 0.05], [0.3, 0.3], [0.02, 0.01], [0.0, 0.45],
                  [0.2, 0.45]])
    return p + rng.normal(0, 0.01, p.shape), v


def ramped_histories(rng: np.random.Generator, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
    """Histories [N, HIST, 2] ending at ``pos`` with last displacement ``vel``, the step speeds
    before it ramping by a per-agent rate (some braking hard, some pulling away, one steady)."""
    rates = np.array([-0.04, 0.03, -0.1, 0.0, 0.05, -0.002, 0.02, -0.06])[:len(pos)]
    out = np.empty((len(pos), HIST, 2))
    for n, (p, v, r) in enumerate(zip(pos, vel, rates)):
        speed = np.linalg.norm(v)
        unit = v / max(speed, 1e-12)
        steps = np.maximum(speed - r * np.arange(HIST - 1)[::-1], 0.0)       # the last one is |v|
        # A little noise on every displacement but the last, which stays exactly ``vel``.
        noise = rng.normal(0, 0.003, (HIST - 1, 2)) * (np.arange(HIST - 1) < HIST - 2)[:, None]
        disp = steps[:, None] * unit[None] + noise
        out[n] = p - np.concatenate([np.cumsum(disp[::-1], 0)[::-1], np.zeros((1, 2))])
    return out


def write(path: str, params: FlowParams, slowing: bool) -> None:
    rng = np.random.default_rng(20261217)
    mem_pos, mem_vel = place(rng, slowing)
    pos, vel = agents(rng)
    hist = ramped_histories(rng, pos, vel) if params.trend_fit else np.stack([pos - vel, pos], 1)
    expected = flow_extrapolate(hist, mem_pos, mem_vel, STEPS, params)
    keys = ["radius", "relax", "direction_power", "confidence", "min_speed"] + (["speed_power"] if params.speed_power
                                                                                 else [])
    keys += ["trend_fit", "trend_steps"] if params.trend_fit else []
    meta = {"params": {**{k: getattr(params, k) for k in keys}, "memory_seconds": 30.0},
            "cutoff_radii": params.cutoff, "steps": STEPS}
    tensors = {"mem_pos": mem_pos, "mem_vel": mem_vel, "agent_pos": pos, "agent_vel": vel, "expected": expected}
    if params.trend_fit:
        tensors["agent_hist"] = hist
    save_file(tensors, path, metadata={"mfp.scene_flow": json.dumps(meta)})
    cv = pos[:, None] + vel[:, None] * np.arange(1, STEPS + 1)[None, :, None]
    print(f"wrote {os.path.relpath(path)}: {len(mem_pos)} samples, {len(pos)} agents; final distance from "
          f"constant velocity per agent (m): {np.round(np.linalg.norm(expected[:, -1] - cv[:, -1], axis=1), 3)}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out-dir", default=DEFAULT_OUT_DIR)
    args = ap.parse_args(argv)
    write(os.path.join(args.out_dir, "scene_flow.flow.safetensors"), PARAMS, False)
    write(os.path.join(args.out_dir, "scene_flow_speed.flow.safetensors"), SPEED_PARAMS, True)
    write(os.path.join(args.out_dir, "scene_flow_trend.flow.safetensors"), TREND_PARAMS, True)


if __name__ == "__main__":
    main()
