"""Recording balance of the pedestrian training loss (mfp_train/eth_ucy.py: scene_balance_weights)
against hand-computed weights.

numpy only: eth_ucy.py is loaded by its path, so this runs in CI's test venv without torch.
"""

from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest

_PATH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "mfp_train", "eth_ucy.py")
_spec = importlib.util.spec_from_file_location("eth_ucy_balance", _PATH)
eth_ucy = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(eth_ucy)

# Recording "a" has 100 agents in two windows, "b" 4 in one.
LABELS, COUNTS = ["a", "b", "a"], [60, 4, 40]


def shares(w):
    tot = {lab: 0.0 for lab in LABELS}
    for lab, wi, c in zip(LABELS, w, COUNTS):
        tot[lab] += wi * c
    return tot


def test_alpha_zero_weighs_every_agent_alike():
    np.testing.assert_array_equal(eth_ucy.scene_balance_weights(LABELS, COUNTS, 0.0), np.ones(3))


def test_square_root_balance():
    w = eth_ucy.scene_balance_weights(LABELS, COUNTS, 0.5)
    s = shares(w)
    assert s["a"] / s["b"] == pytest.approx(np.sqrt(100) / np.sqrt(4))   # sqrt(n) each: 10 : 2
    assert w[0] == w[2]
    assert np.dot(w, COUNTS) / sum(COUNTS) == pytest.approx(1.0)        # mean 1 over the agents
    assert w[1] / w[0] == pytest.approx(5.0)                             # n^-0.5: (4 / 100)^-0.5


def test_full_balance_gives_every_recording_the_same_share():
    s = shares(eth_ucy.scene_balance_weights(LABELS, COUNTS, 1.0))
    assert s["a"] == pytest.approx(s["b"]) == pytest.approx(52.0)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="2 labels for 3 windows"):
        eth_ucy.scene_balance_weights(LABELS[:2], COUNTS, 0.5)
    with pytest.raises(ValueError, match="alpha"):
        eth_ucy.scene_balance_weights(LABELS, COUNTS, 1.5)
