"""Shared fixtures of the mfp Python tests: small random models and synthetic scenes."""

import pathlib

import numpy as np
import pytest

import mfp

REPO = pathlib.Path(__file__).resolve().parents[3]

# Small enough that every test runs in milliseconds, with every feature of the reference network.
SMALL = {
    "name": "small-k3",
    "hist_steps": 6,
    "fut_steps": 8,
    "modes": 3,
    "input_embedding_size": 8,
    "encoder_size": 16,
    "dyn_embedding_size": 8,
    "nbr_atten_embedding_size": 12,
    "dec_nbr_enc_size": 4,
    "decoder_size": 16,
    "key_hidden_size": 8,
    "slot_hidden_size": 8,
}


def make_histories(n, hist_steps, seed=0, dtype=np.float64):
    """n agents driving roughly along x in lanes, [n, hist_steps, 2], oldest first."""
    rng = np.random.default_rng(seed)
    t = np.arange(hist_steps, dtype=np.float64) * 0.2
    speed = rng.uniform(5.0, 15.0, size=n)
    x0 = rng.uniform(-20.0, 20.0, size=n)
    lane = rng.integers(0, 4, size=n) * 3.7
    h = np.empty((n, hist_steps, 2))
    h[:, :, 0] = x0[:, None] + speed[:, None] * t[None, :]
    h[:, :, 1] = lane[:, None] + rng.normal(0.0, 0.05, size=(n, hist_steps))
    return h.astype(dtype)


def make_futures(histories, fut_steps, seed=1):
    """Constant-velocity continuations with noise, [n, fut_steps, 2]."""
    rng = np.random.default_rng(seed)
    v = histories[:, -1] - histories[:, -2]
    steps = np.arange(1, fut_steps + 1, dtype=np.float64)
    fut = histories[:, -1][:, None, :] + steps[None, :, None] * v[:, None, :]
    return fut + rng.normal(0.0, 0.1, size=fut.shape)


@pytest.fixture(scope="session")
def model():
    return mfp.Model.random(SMALL, seed=3)


@pytest.fixture(scope="session")
def rotate_model():
    return mfp.Model.random(dict(SMALL, name="small-rotate", point_of_view="rotate"), seed=4)


@pytest.fixture
def hist(model):
    return make_histories(5, model.hist_steps)


@pytest.fixture
def fut(model, hist):
    return make_futures(hist, model.fut_steps)
