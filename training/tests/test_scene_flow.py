"""The scene-flow prior of mfp_train/scene_flow.py: constant velocity where the memory has nothing
to say, the speed kept, a turn toward the remembered flow, nothing from the future. numpy only
(the ``mfp_train_np`` package of conftest.py; runs in CI): ``python -m pytest -q training/tests``."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

constant_velocity = importlib.import_module("mfp_train_np.eth_ucy").constant_velocity
_flow = importlib.import_module("mfp_train_np.scene_flow")
FlowParams, causal, flow_extrapolate, track_samples = (_flow.FlowParams, _flow.causal, _flow.flow_extrapolate,
                                                       _flow.track_samples)

PARAMS = FlowParams(radius=1.0, relax=0.3, direction_power=4.0, confidence=1.0, min_speed=0.05)


def agents():
    """Three walkers along +x at 0.4, 0.5 and 0.6 m per step, and one standing (2 mm steps)."""
    hist = np.zeros((4, 8, 2))
    for i, speed in enumerate([0.4, 0.5, 0.6, 0.002]):
        hist[i, :, 0] = speed * np.arange(8)
        hist[i, :, 1] = 3.0 * i
    return hist


def field(direction_deg: float, speed: float = 0.5):
    """A dense memory covering the agents' area, every sample moving in one direction."""
    xs, ys = np.meshgrid(np.arange(-2, 12, 0.5), np.arange(-2, 12, 0.5))
    pos = np.stack([xs.ravel(), ys.ravel()], 1)
    a = np.deg2rad(direction_deg)
    vel = np.tile([speed * np.cos(a), speed * np.sin(a)], (len(pos), 1))
    return pos, vel


def test_an_empty_memory_is_constant_velocity():
    hist = agents()
    got = flow_extrapolate(hist, np.zeros((0, 2)), np.zeros((0, 2)), 12, PARAMS)
    # Step by step (p += v) against the closed form (p + k v): equal to rounding.
    np.testing.assert_allclose(got, constant_velocity(hist, 12), rtol=0, atol=1e-12)


def test_no_relaxation_and_flows_the_other_way_or_across_are_constant_velocity():
    hist = agents()
    cv = constant_velocity(hist, 12)
    pos, vel = field(45.0)
    np.testing.assert_allclose(flow_extrapolate(hist, pos, vel, 12, FlowParams(1.0, 0.0)), cv, atol=1e-12)
    for deg in (90.0, 180.0, -135.0):        # cos <= 0 with every agent's heading: weight 0
        np.testing.assert_allclose(flow_extrapolate(hist, *field(deg), 12, PARAMS), cv, atol=1e-12)


def test_a_flow_turns_the_walkers_toward_it_keeping_their_speed_and_leaves_the_standing_one():
    hist = agents()
    got = flow_extrapolate(hist, *field(45.0), 12, PARAMS)
    steps = np.diff(np.concatenate([hist[:, -1:], got], 1), axis=1)            # [N, 12, 2]
    speed = np.linalg.norm(steps, axis=-1)
    np.testing.assert_allclose(speed[:3], np.array([0.4, 0.5, 0.6])[:, None] * np.ones((3, 12)), rtol=1e-12)
    heading = np.rad2deg(np.arctan2(steps[:3, :, 1], steps[:3, :, 0]))
    assert np.all(np.diff(heading, axis=1) > 0)                                # turning left every step
    assert np.all(heading[:, -1] > 30.0) and np.all(heading < 45.0 + 1e-9)     # toward 45 degrees, never past
    np.testing.assert_allclose(got[3], constant_velocity(hist, 12)[3], rtol=0, atol=1e-12)   # below min_speed


def test_samples_pair_consecutive_positions_of_one_track_and_the_memory_is_causal():
    times = np.array([0.0, 0.4, 0.8, 0.4, 1.6, 2.0])
    ids = np.array([1, 1, 1, 2, 2, 2])
    xy = np.array([[0, 0], [1, 0], [3, 0], [5, 5], [5, 6], [5, 8]], float)
    t, pos, vel = track_samples(times, ids, xy, 0.4)
    # Track 1: two pairs; track 2: only 1.6 -> 2.0 (0.4 -> 1.6 is a gap).
    np.testing.assert_allclose(t, [0.4, 0.8, 2.0])
    np.testing.assert_allclose(pos, [[1, 0], [3, 0], [5, 8]])
    np.testing.assert_allclose(vel, [[1, 0], [2, 0], [0, 2]])
    p, v = causal((t, pos, vel), 0.8)
    np.testing.assert_allclose(v, [[1, 0], [2, 0]])
    assert len(causal((t, pos, vel), 0.3)[0]) == 0
    np.testing.assert_allclose(causal((t, pos, vel), 2.0, span=1.2)[1], [[2, 0], [0, 2]])   # forgets t < 0.8


@pytest.mark.parametrize("n_mem", [1, 50])
def test_more_remembered_mass_turns_more(n_mem):
    hist = agents()[:1]
    pos = np.tile(hist[0, -1], (n_mem, 1))
    vel = np.tile([0.5 * np.cos(0.5), 0.5 * np.sin(0.5)], (n_mem, 1))
    got = flow_extrapolate(hist, pos, vel, 1, PARAMS)
    step = got[0, 0] - hist[0, -1]
    # One step: the blend weight is beta * mass / (mass + kappa), mass = n * cos(0.5)^4 at distance 0.
    mass = n_mem * np.cos(0.5) ** 4
    c = mass / (mass + 1.0)
    want = (1 - 0.3 * c) * np.array([0.4, 0.0]) + 0.3 * c * vel[0]
    np.testing.assert_allclose(step, want / np.linalg.norm(want) * 0.4, rtol=1e-12)


def test_samples_across_rows_in_between_and_in_any_row_order():
    # A 10 Hz track paired at 0.2 s (two frames), rows shuffled, a second id interleaved.
    times = np.array([3, 0, 4, 1, 2, 0, 2], float)
    ids = np.array([7, 7, 7, 7, 7, 9, 9])
    xy = np.array([[9, 0], [0, 0], [16, 0], [1, 0], [4, 0], [0, 5], [0, 9]], float)
    t, pos, vel = track_samples(times, ids, xy, 2)
    got = sorted(zip(t.tolist(), pos[:, 1].tolist(), vel.tolist()))      # (time, which track by y, velocity)
    assert got == [(2.0, 0.0, [4.0, 0.0]), (2.0, 9.0, [0.0, 4.0]), (3.0, 0.0, [8.0, 0.0]), (4.0, 0.0, [12.0, 0.0])]


@pytest.mark.parametrize("gamma", [0.0, 0.5, 1.0, 2.0])
def test_with_a_speed_power_a_walker_slows_where_the_place_slowed_by_the_same_ratio(gamma):
    # A lane along +y (a sample every 5 cm at x = 0): 0.8 m per step before y = 0, 0.4 after.
    # h 0.5 m (cutoff 2 m) and kappa tiny (c = 1 within 1e-9): from y = -3 the walker sees only
    # 0.8, from y = 2 on only 0.4, so its pace there is exactly 0.5 (0.4 / 0.8)^gamma.
    y = np.arange(-100, 201) * 0.05
    pos = np.stack([np.zeros_like(y), y], 1)
    vel = np.stack([np.zeros_like(y), np.where(y < 0, 0.8, 0.4)], 1)
    params = FlowParams(radius=0.5, relax=0.2, confidence=1e-12, min_speed=0.05, speed_power=gamma)
    hist = np.array([[[0.0, -3.5], [0.0, -3.0]]])
    path = np.concatenate([hist[:, -1:], flow_extrapolate(hist, pos, vel, 40, params)], 1)[0]
    steps = np.diff(path, axis=0)[path[:-1, 1] >= 2.0]
    assert len(steps) > 5
    np.testing.assert_allclose(steps[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(steps[:, 1], 0.5 * 0.5 ** gamma, atol=1e-9)


def test_a_speed_power_where_the_place_kept_one_pace_keeps_the_walkers_speed():
    hist = agents()
    pos, vel = field(10.0, speed=0.7)
    got = flow_extrapolate(hist, pos, vel, 12, FlowParams(1.0, 0.3, 4.0, 1.0, 0.05, speed_power=1.0))
    plain = flow_extrapolate(hist, pos, vel, 12, PARAMS)
    np.testing.assert_allclose(got, plain, atol=1e-12)


def ramp(rates, steps=11, speed=0.5):
    """Walkers along +x whose step speeds ended at ``speed`` after changing by ``rates`` per step."""
    hist = np.zeros((len(rates), steps, 2))
    for i, r in enumerate(rates):
        d = np.maximum(speed - r * np.arange(steps - 1)[::-1], 0.0)
        hist[i, 1:, 0] = np.cumsum(d)
        hist[i, :, 1] = 3.0 * i
    return hist


def test_the_speed_trend_is_the_slope_of_the_last_step_speeds():
    hist = ramp([0.02, -0.01, 0.0])
    assert np.allclose(_flow.speed_trend(hist, 10), [0.02, -0.01, 0.0], atol=1e-12)
    assert np.allclose(_flow.speed_trend(hist, 50), _flow.speed_trend(hist, 10))   # fewer speeds: all of them
    assert np.all(_flow.speed_trend(hist[:, -2:], 10) == 0)                        # one speed: no trend


def test_a_trend_continues_for_its_steps_then_holds_and_never_reverses():
    params = FlowParams(radius=1.0, relax=0.3, min_speed=0.05, trend_fit=10, trend_steps=4)
    hist = ramp([0.02, -0.2])
    got = flow_extrapolate(hist, np.zeros((0, 2)), np.zeros((0, 2)), 8, params)
    steps = np.diff(np.concatenate([hist[:, -1:, 0], got[..., 0]], 1), axis=1)
    # Speed 0.5 rising by 0.02 per step for 4 steps, then held; the braking walker stops.
    assert np.allclose(steps[0], [0.52, 0.54, 0.56, 0.58, 0.58, 0.58, 0.58, 0.58])
    assert np.allclose(steps[1], [0.3, 0.1, 0, 0, 0, 0, 0, 0]) and np.all(steps[1] >= 0)
    # No trend asked for: the path without one, bit for bit.
    plain = FlowParams(radius=1.0, relax=0.3, min_speed=0.05)
    assert np.array_equal(flow_extrapolate(hist, *field(0.0), 8, plain),
                          _flow.flow_path(hist[:, -1], hist[:, -1] - hist[:, -2], *field(0.0), 8, plain,
                                          np.zeros(2)))


def test_a_model_config_writes_the_trend_counts_as_integers_and_refuses_bad_ones():
    cfg = _flow.model_config("1,1,0.25", 0.2, 30.0, 0.75, "10,5")["scene_flow"]
    assert (cfg["trend_fit"], cfg["trend_steps"]) == (10, 5)
    params = _flow.params_from_config(cfg)
    assert isinstance(params.trend_fit, int) and params.trend_steps == 5
    assert "trend_fit" not in _flow.model_config("1,1", 0.2, 30.0)["scene_flow"]
    for bad in ("1,5", "10", "10,0", "2.5,3"):
        with pytest.raises(ValueError):
            _flow.model_config("1,1", 0.2, 30.0, 0.0, bad)


def test_plain_modes_walk_the_path_without_the_trend_and_need_one():
    cfg = _flow.model_config("1,1,0.25", 0.2, 30.0, 0.75, "10,5", 2)["scene_flow"]
    params = _flow.params_from_config(cfg)
    assert cfg["plain_modes"] == 2 and isinstance(params.plain_modes, int)
    assert "plain_modes" not in _flow.model_config("1,1", 0.2, 30.0, 0.0, "10,5")["scene_flow"]
    with pytest.raises(ValueError, match="needs a speed trend"):
        _flow.model_config("1,1", 0.2, 30.0, 0.0, "", 1)
    hist = ramp([0.02, -0.01, 0.0])
    mem = field(0.2)
    bases = _flow.mode_bases(hist, *mem, 8, params, 3)
    assert bases.shape == (3,) + flow_extrapolate(hist, *mem, 8, params).shape
    assert np.array_equal(bases[0], flow_extrapolate(hist, *mem, 8, params))
    untrended = _flow.flow_path(hist[:, -1], hist[:, -1] - hist[:, -2], *mem, 8, params)
    assert np.array_equal(bases[1], untrended) and np.array_equal(bases[2], untrended)
    assert np.abs(bases[0] - bases[1]).max() > 0.05
    # Without plain modes the one shared path; with as many plain modes as modes, refused.
    shared = _flow.mode_bases(hist, *mem, 8, _flow.params_from_config(dict(cfg, plain_modes=0)), 3)
    assert np.array_equal(shared, bases[0])
    with pytest.raises(ValueError, match="below the 2 modes"):
        _flow.mode_bases(hist, *mem, 8, params, 2)
