"""The constant-turn-rate prior of the PyTorch module (mfp_train/reference.py), with and without a
decaying turn rate, against closed forms.

Needs torch; skips with the reason without it (``python -m pytest -q training/tests``).
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

try:
    import torch
except ImportError as e:
    torch = None
    MISSING = f"the training code needs torch (training/requirements.txt): {e}"
else:
    MISSING = None
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from mfp_train.reference import MFPNet, prior_path, prior_turn_rate, resolve_params, world_gaussians
    from mfp_train.scene_flow import mode_bases, params_from_config

pytestmark = pytest.mark.skipif(MISSING is not None, reason=MISSING or "")


def circle(n_points: int, radius: float, step_angle: float) -> "torch.Tensor":
    a = step_angle * torch.arange(n_points, dtype=torch.float64)
    return torch.stack([radius * torch.sin(a), radius * (1 - torch.cos(a))], -1)   # starts along +x, turns left


@pytest.mark.parametrize("k", [1, 2, 5])
def test_a_circle_turns_by_its_step_angle(k):
    left = circle(9, 20.0, 0.05)
    right = left * torch.tensor([1.0, -1.0], dtype=torch.float64)
    w = prior_turn_rate(torch.stack([left, right]), k)
    assert torch.allclose(w, torch.tensor([0.05, -0.05], dtype=torch.float64), atol=1e-12)


def test_straight_standing_and_short_histories_do_not_turn():
    line = torch.arange(6, dtype=torch.float64)[:, None] * torch.tensor([1.0, 0.5], dtype=torch.float64)
    still = torch.zeros(6, 2, dtype=torch.float64)
    crawl = line * 1e-4                                            # displacements below 1e-3 m
    w = prior_turn_rate(torch.stack([line, still, crawl]), 2)
    assert torch.equal(w, torch.zeros(3, dtype=torch.float64))
    assert torch.equal(prior_turn_rate(line[None, :3], 2), torch.zeros(1, dtype=torch.float64))


def test_the_path_follows_the_circle_and_is_constant_velocity_without_a_turn():
    pts = circle(20, 15.0, 0.08)
    hist, fut = pts[None, :8], pts[8:]
    vel = hist[:, -1] - hist[:, -2]
    path = prior_path(vel, prior_turn_rate(hist, 2), 12)[0] + hist[0, -1]
    assert torch.allclose(path, fut, atol=1e-9)
    straight = prior_path(vel, torch.zeros(1, dtype=torch.float64), 12)[0]
    assert torch.allclose(straight, torch.arange(1, 13, dtype=torch.float64)[:, None] * vel, rtol=0, atol=1e-12)


def test_turn_steps_are_checked_against_the_history():
    p = dict(modes=1, encoder_size=4, decoder_size=4, hist_len_orig_hz=5, fut_len_orig_hz=4, subsampling=1,
             dyn_embedding_size=4, input_embedding_size=4, nbr_atten_embedding_size=4, dec_nbr_enc_size=4,
             bi_direc=False, prior="constant_turn_rate")
    assert resolve_params(dict(p, prior_turn_steps=4))["prior_turn_steps"] == 4
    with pytest.raises(ValueError, match="prior_turn_steps"):
        resolve_params(dict(p, prior_turn_steps=5))
    assert math.isclose(resolve_params(p)["prior_turn_steps"], 2)


def test_a_decaying_turn_rate_turns_by_the_geometric_sum():
    # w = pi/2, decay 1/2: the velocity (2, 0) points at pi/2, 3pi/4, 7pi/8, 15pi/16 after 1..4 steps;
    # the half-angle formulas give cos and sin of pi/8 and pi/16.
    h = math.sqrt(0.5)
    c8, s8 = math.sqrt(2 + math.sqrt(2)) / 2, math.sqrt(2 - math.sqrt(2)) / 2
    c16, s16 = math.sqrt(2 + 2 * c8) / 2, math.sqrt(2 - 2 * c8) / 2
    want = torch.tensor([[0.0, 2.0], [-2 * h, 2 + 2 * h], [-2 * h - 2 * c8, 2 + 2 * h + 2 * s8],
                         [-2 * h - 2 * c8 - 2 * c16, 2 + 2 * h + 2 * s8 + 2 * s16]], dtype=torch.float64)
    vel = torch.tensor([[2.0, 0.0]], dtype=torch.float64)
    path = prior_path(vel, torch.tensor([math.pi / 2], dtype=torch.float64), 4, 0.5)[0]
    assert torch.allclose(path, want, rtol=0, atol=1e-14)


def test_no_decay_is_the_constant_rate_and_zero_decay_turns_once():
    vel = torch.tensor([[1.5, 0.5], [-0.3, 2.0]], dtype=torch.float64)
    w = torch.tensor([0.3, -0.05], dtype=torch.float64)
    assert torch.equal(prior_path(vel, w, 9, 1.0), prior_path(vel, w, 9))
    c, s = torch.cos(w), torch.sin(w)
    turned = torch.stack([c * vel[:, 0] - s * vel[:, 1], s * vel[:, 0] + c * vel[:, 1]], -1)
    steps = torch.arange(1, 10, dtype=torch.float64)[None, :, None]
    assert torch.allclose(prior_path(vel, w, 9, 0.0), steps * turned[:, None], rtol=0, atol=1e-12)


def test_turn_decay_is_checked_with_the_turn_rate_prior_only():
    p = dict(modes=1, encoder_size=4, decoder_size=4, hist_len_orig_hz=5, fut_len_orig_hz=4, subsampling=1,
             dyn_embedding_size=4, input_embedding_size=4, nbr_atten_embedding_size=4, dec_nbr_enc_size=4,
             bi_direc=False, prior="constant_turn_rate")
    assert resolve_params(p)["prior_turn_decay"] == 1.0
    for decay in (0.0, 0.9, 1.0):
        assert resolve_params(dict(p, prior_turn_decay=decay))["prior_turn_decay"] == decay
    for decay in (-0.1, 1.5, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"prior_turn_decay must be in \[0, 1\]"):
            resolve_params(dict(p, prior_turn_decay=decay))
    resolve_params(dict(p, prior="constant_velocity", prior_turn_decay=1.5))


def vehicle_flow_params(modes: int, **flow) -> dict:
    """A small network with the vehicle default's scene_flow prior and speed trend (10, 5)."""
    flow = dict(radius=1.0, relax=1.0, direction_power=4.0, confidence=0.25, min_speed=0.2, memory_seconds=30.0,
                trend_fit=10, trend_steps=5, **flow)
    return dict(modes=modes, encoder_size=8, decoder_size=8, hist_len_orig_hz=30, fut_len_orig_hz=50, subsampling=2,
                dyn_embedding_size=4, input_embedding_size=4, nbr_atten_embedding_size=4, dec_nbr_enc_size=4,
                use_gru=True, bi_direc=False, remove_y_mean=False, point_of_view="rotate",
                prior="scene_flow", prior_fit_steps=2, scene_flow=flow)


def braking_and_accelerating(gap: float) -> "torch.Tensor":
    """Histories [3, 16, 2] along x, ``gap`` metres apart: speeding up, braking, standing (metres per step)."""
    t = torch.arange(16, dtype=torch.float64)
    speeds = [(1.5, 0.04), (2.0, -0.05), (0.01, 0.0)]        # metres per step and their change per step
    return torch.stack([torch.stack([v * t + 0.5 * a * t * t, gap * i + 0.0 * t], -1) for i, (v, a) in enumerate(speeds)])


def test_a_scene_flow_base_in_training_units_is_the_metre_base_scaled():
    # The vehicle trainer runs the network on positions / 10 (length_unit 10): the flow path and its
    # speed trend are walked in metres (their parameters' unit), so the base scales exactly.
    params = vehicle_flow_params(2, speed_power=0.75)
    hist = braking_and_accelerating(0.3)
    memory = (hist[:, 1:].reshape(-1, 2).numpy() + [0.0, 0.4], (hist[:, 1:] - hist[:, :-1]).reshape(-1, 2).numpy())
    metre, unit = MFPNet(params).double(), MFPNet(params).double()
    unit.length_unit = 10.0
    for mem in (None, memory):
        b_m = metre(hist, [[], [], []], memory=mem).base
        b_u = unit(hist / 10.0, [[], [], []], memory=mem).base
        assert torch.allclose(b_u * 10.0, b_m, rtol=0, atol=1e-9)
    # The trend moved the accelerating and the braking agent off constant velocity, not the standing one.
    cv = torch.arange(1, 26, dtype=torch.float64)[:, None] * (hist[:, -1] - hist[:, -2]).norm(dim=-1)
    along = metre(hist, [[], [], []]).base[..., 0]
    assert along[0, -1] > cv[-1, 0] + 1.0 and along[1, -1] < cv[-1, 1] - 1.0
    assert torch.allclose(along[2], cv[:, 2], atol=1e-12)


def test_plain_modes_give_each_mode_its_base_in_the_rollout_and_the_means():
    # modes 0 and 1 with the speed trend, mode 2 without: the module's own bases (walked from the
    # memory) equal the trainer's precomputed ones, a zero output layer predicts them, and the
    # training unit scales them exactly.
    params = vehicle_flow_params(3, plain_modes=1)
    flow = params["scene_flow"]
    hist = braking_and_accelerating(4.0)
    memory = (hist[:, 1:].reshape(-1, 2).numpy() + [0.0, 0.4], (hist[:, 1:] - hist[:, :-1]).reshape(-1, 2).numpy())
    net, unit = MFPNet(params).double(), MFPNet(params).double()
    unit.length_unit = 10.0
    with torch.no_grad():
        for k in range(3):
            net.op[k].weight[:2] = 0.0
            net.op[k].bias[:2] = 0.0
    nbrs = [[1, 2], [0, 2], [0, 1]]
    for mem in (None, memory):
        given = mode_bases(hist.numpy(), *(mem or (np.zeros((0, 2)), np.zeros((0, 2)))), 25,
                           params_from_config(flow), 3)
        assert given.shape == (3, 3, 25, 2)
        s = net(hist, nbrs, memory=mem)
        s_given = net(hist, nbrs, base_world=torch.as_tensor(given))
        assert s.base.shape == (3, 3, 25, 2)
        assert torch.allclose(s.base, s_given.base, rtol=0, atol=1e-9)
        assert torch.allclose(unit(hist / 10.0, nbrs, memory=mem).base * 10.0, s.base, rtol=0, atol=1e-9)
        with torch.no_grad():
            mean, _ = world_gaussians(s.rollout("interactive")["params"], s.ref, s.rot, s.base)
        assert torch.allclose(mean.permute(1, 0, 2, 3), torch.as_tensor(given), rtol=0, atol=1e-9)
        # The braking and the accelerating agent's trend separates the modes; the standing one's does not.
        gap = (s.base[0] - s.base[2]).norm(dim=-1)[:, -1]
        assert gap[0] > 1.0 and gap[1] > 1.0 and gap[2] < 1e-12
        assert torch.equal(s.base[0], s.base[1])
