"""Opt-in 16-bit weight storage from Python: a new model, close to f32, travels with pickle."""

import pickle

import numpy as np
import pytest

import mfp
from conftest import SMALL, make_histories


@pytest.fixture(scope="module")
def model():
    return mfp.Model.random(SMALL, seed=3)


@pytest.mark.parametrize("precision, bound", [("f16", 1e-2), ("bf16", 1e-1)])
def test_reduced_precision_is_close_and_leaves_the_original_alone(model, precision, bound):
    hist = make_histories(7, model.hist_steps, seed=1)
    ref = model.predict(hist, threads=1)
    small = model.with_weight_precision(precision)
    assert (model.weight_precision, small.weight_precision) == ("f32", precision)
    assert small.hash == model.hash  # the same file, stored differently in memory
    p = small.predict(hist, threads=1)
    diff = np.abs(p.means - ref.means).max()
    assert 0 < diff < bound, diff  # rounded weights move the means, a little
    assert np.array_equal(model.predict(hist, threads=1).means, ref.means)
    # Deterministic, and the same for any thread count.
    assert np.array_equal(small.predict(hist, threads=2).means, p.means)


def test_pickle_keeps_the_precision(model):
    hist = make_histories(4, model.hist_steps, seed=2)
    small = model.with_weight_precision("F16")
    back = pickle.loads(pickle.dumps(small))
    assert back.weight_precision == "f16"
    assert np.array_equal(back.predict(hist).means, small.predict(hist).means)
    assert pickle.loads(pickle.dumps(model)).weight_precision == "f32"


def test_unknown_precision_is_a_value_error(model):
    with pytest.raises(ValueError, match="precision.*f32, f16 or bf16"):
        model.with_weight_precision("f8")
