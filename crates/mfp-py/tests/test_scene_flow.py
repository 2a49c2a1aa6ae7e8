"""The scene_flow prior through the Python API: `mfp.SceneMemory` and `memory=`."""

import numpy as np
import pytest

import mfp
from conftest import SMALL

FLOW = dict(radius=3.0, relax=0.3, direction_power=4.0, confidence=1.0, min_speed=0.05, memory_seconds=30.0)
CONFIG = dict(SMALL, name="small-flow", prior="scene_flow", prior_fit_steps=2, scene_flow=FLOW,
              point_of_view="rotate", remove_y_mean=False)


def walkers(n=4, seed=0):
    rng = np.random.default_rng(seed)
    h = SMALL["hist_steps"]
    start = rng.uniform(-10, 10, (n, 1, 2))
    v = np.array([1.0, 0.2]) + rng.normal(0, 0.1, (n, 1, 2))
    return start + v * np.arange(h)[None, :, None]


def bent_memory(model, hist, turn=0.4):
    """Samples along every walker's way ahead, their velocities turned by `turn` rad."""
    c, s = np.cos(turn), np.sin(turn)
    v = hist[:, -1] - hist[:, -2]
    ahead = hist[:, -1][:, None] + v[:, None] * np.arange(1, SMALL["fut_steps"] + 1)[None, :, None]
    vel = np.repeat(v @ np.array([[c, s], [-s, c]]), ahead.shape[1], axis=0)
    memory = mfp.SceneMemory(model)
    memory.observe(ahead.reshape(-1, 2), vel, 0.0)
    return memory


def test_a_memory_turns_the_prediction_and_none_is_constant_velocity():
    model = mfp.Model.random(CONFIG, seed=3)
    cv = mfp.Model.random(dict(CONFIG, prior="constant_velocity", scene_flow=None), seed=3)
    assert model.config["scene_flow"] == FLOW and cv.config["scene_flow"] is None
    hist = walkers()
    # Without a memory the scene_flow model is the constant-velocity model, number for number.
    np.testing.assert_array_equal(model.predict(hist).means, cv.predict(hist).means)
    memory = bent_memory(model, hist)
    assert len(memory) == hist.shape[0] * SMALL["fut_steps"] and memory.params == FLOW
    turned = model.predict(hist, memory=memory).means
    assert np.abs(turned - cv.predict(hist).means).max() > 0.3
    # Likelihoods read the same memory.
    fut = turned[:, 0]
    assert not np.allclose(model.log_likelihood(hist, fut, memory=memory), model.log_likelihood(hist, fut))
    memory.clear()
    assert len(memory) == 0
    np.testing.assert_array_equal(model.predict(hist, memory=memory).means, cv.predict(hist).means)


def test_the_memory_forgets_what_is_older_than_its_span_and_beyond_its_capacity():
    model = mfp.Model.random(CONFIG, seed=3)
    memory = mfp.SceneMemory(model, capacity=3)
    assert memory.capacity == 3
    memory.observe([[0.0, 0.0], [1.0, 0.0]], [[0.5, 0.0], [0.5, 0.0]], [0.0, 10.0])
    memory.observe([[2.0, 0.0]], [[0.5, 0.0]], 35.0)
    # 0 s is more than 30 s before 35 s; standing samples are never remembered.
    assert len(memory) == 2
    memory.observe([[3.0, 0.0]], [[0.01, 0.0]], 36.0)
    assert len(memory) == 2 and "2 of 3 samples" in repr(memory)


def test_bad_memories_are_value_errors_naming_the_argument():
    model = mfp.Model.random(CONFIG, seed=3)
    with pytest.raises(ValueError, match="no scene_flow prior"):
        mfp.SceneMemory(mfp.Model.random(SMALL, seed=1))
    with pytest.raises(ValueError, match="expected an mfp.Model"):
        mfp.SceneMemory(object())
    with pytest.raises(ValueError, match="capacity"):
        mfp.SceneMemory(model, capacity=0)
    memory = mfp.SceneMemory(model)
    with pytest.raises(ValueError, match=r"positions: expected shape \[M, 2\]"):
        memory.observe(np.zeros((3, 3)), np.zeros((3, 2)), 0.0)
    with pytest.raises(ValueError, match="velocities: 2 rows for 3 positions"):
        memory.observe(np.zeros((3, 2)), np.zeros((2, 2)), 0.0)
    with pytest.raises(ValueError, match="times"):
        memory.observe(np.zeros((3, 2)), np.ones((3, 2)), [0.0, 1.0])
    with pytest.raises(ValueError, match="sample 1 is not finite"):
        memory.observe([[0.0, 0.0], [np.nan, 0.0]], np.ones((2, 2)), 0.0)
    assert len(memory) == 0
    # A memory for another model's parameters, or given to a model without the prior.
    other = mfp.Model.random(dict(CONFIG, scene_flow=dict(FLOW, radius=1.0)), seed=3)
    hist = walkers()
    with pytest.raises(ValueError, match="memory.*built for"):
        other.predict(hist, memory=memory)
    with pytest.raises(ValueError, match="memory.*no scene_flow prior"):
        mfp.Model.random(SMALL, seed=1).predict(hist, memory=memory)
    with pytest.raises(ValueError, match="scene_flow"):
        mfp.Model.random(dict(CONFIG, scene_flow=None))


def test_predict_many_reads_each_scenes_memory():
    model = mfp.Model.random(CONFIG, seed=3)
    hist = walkers()
    memory = bent_memory(model, hist)
    many = model.predict_many([{"histories": hist, "memory": memory}, {"histories": hist}, hist])
    np.testing.assert_array_equal(many[0].means, model.predict(hist, memory=memory).means)
    np.testing.assert_array_equal(many[1].means, model.predict(hist).means)
    np.testing.assert_array_equal(many[2].means, model.predict(hist).means)
    assert np.abs(many[0].means - many[1].means).max() > 0.3
    with pytest.raises(ValueError, match=r"scenes\[1\]: memory: expected an mfp.SceneMemory, got list"):
        model.predict_many([hist, {"histories": hist, "memory": [[0.0, 0.0]]}])
    cv = mfp.Model.random(dict(CONFIG, prior="constant_velocity", scene_flow=None), seed=3)
    with pytest.raises(ValueError, match=r"scenes\[0\]: .*memory"):
        cv.predict_many([{"histories": hist, "memory": memory}])
