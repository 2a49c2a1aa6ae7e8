"""Models that travel (pickled as their model file) and empty scenes (an empty prediction)."""

import copy
import multiprocessing
import pickle

import numpy as np
import pytest

import mfp
from conftest import SMALL, make_histories


def _predict_in_child(model, hist):
    return model.hash, model.predict(hist, threads=1).means


def test_pickle_is_the_model_file(model):
    data = pickle.dumps(model)
    back = pickle.loads(data)
    assert back.hash == model.hash and back.config == model.config
    # Cheap: the pickle is the model file plus a few bytes of framing, not the weights as
    # Python objects.
    assert len(data) < len(mfp.random_model_bytes(SMALL, seed=3)) + 200
    hist = make_histories(4, model.hist_steps, seed=2)
    np.testing.assert_array_equal(back.predict(hist).means, model.predict(hist).means)


def test_pickle_of_a_loaded_and_a_default_model(tmp_path):
    path = tmp_path / "m.safetensors"
    path.write_bytes(mfp.random_model_bytes(SMALL, seed=8))
    loaded = mfp.Model.load(path)
    assert pickle.loads(pickle.dumps(loaded)).hash == loaded.hash
    if mfp.has_default_model():
        d = mfp.Model.default()
        assert pickle.loads(pickle.dumps(d, protocol=5)).hash == d.hash


def test_copies_are_the_model_itself(model):
    assert copy.copy(model) is model
    assert copy.deepcopy(model) is model
    assert copy.deepcopy([model])[0] is model


def test_models_cross_process_boundaries(model):
    hist = make_histories(3, model.hist_steps, seed=4)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        h, means = pool.apply(_predict_in_child, (model, hist))
    assert h == model.hash
    np.testing.assert_array_equal(means, model.predict(hist, threads=1).means)


@pytest.mark.parametrize("rollout", ["interactive", "independent"])
def test_an_empty_scene_predicts_nothing(model, rollout):
    p = model.predict(np.zeros((0, model.hist_steps, 2)), rollout=rollout)
    assert p.n_agents == 0 and p.modes == model.modes and p.fut_steps == model.fut_steps
    assert p.mode_probs.shape == (0, model.modes)
    assert p.means.shape == (0, model.modes, model.fut_steps, 2)
    assert p.covs.shape == (0, model.modes, model.fut_steps, 2, 2)
    assert p.fixed.shape == (0,)
    assert p.sample(5, seed=1).shape == (5, 0, model.fut_steps, 2)
    assert p.hdr_level(np.zeros((0, model.fut_steps, 2))).shape == (0, model.fut_steps)
    # float32, neighbour lists and headings of nobody are fine too.
    p = model.predict(np.zeros((0, model.hist_steps, 2), np.float32), neighbors=[], headings=np.zeros(0))
    assert p.n_agents == 0


def test_an_empty_scene_in_a_batch(model):
    hist = make_histories(3, model.hist_steps, seed=1)
    out = model.predict_many([np.zeros((0, model.hist_steps, 2)), {"histories": hist}])
    assert [p.n_agents for p in out] == [0, 3]
    np.testing.assert_array_equal(out[1].means, model.predict(hist).means)


def test_an_empty_scene_still_checks_its_arguments(model):
    empty = np.zeros((0, model.hist_steps, 2))
    with pytest.raises(ValueError, match=r"given: agent index 0 is out of range: the scene has no agents"):
        model.predict(empty, given={0: np.zeros((model.fut_steps, 2))})
    with pytest.raises(ValueError, match=r"histories: .*hist_steps=6.*\(0, 5, 2\)"):
        model.predict(np.zeros((0, 5, 2)))
    with pytest.raises(ValueError, match=r"neighbors: .*got 1 lists"):
        model.predict(empty, neighbors=[[]])
    # Likelihoods of nobody's future stay an error (there is nothing to evaluate).
    with pytest.raises(ValueError, match="at least one agent"):
        model.log_likelihood(empty, np.zeros((0, model.fut_steps, 2)))
