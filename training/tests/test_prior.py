"""The constant-turn-rate prior of the PyTorch module (mfp_train/reference.py) against closed forms.

Needs torch; skips with the reason without it (``python -m pytest -q training/tests``).
"""

from __future__ import annotations

import math
import os
import sys

import pytest

try:
    import torch
except ImportError as e:
    torch = None
    MISSING = f"the training code needs torch (training/requirements.txt): {e}"
else:
    MISSING = None
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from mfp_train.reference import prior_path, prior_turn_rate, resolve_params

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
