"""Every kind of bad input raises a clear exception naming the argument; nothing crashes."""

import numpy as np
import pytest

import mfp
from conftest import SMALL, make_futures, make_histories


def raises(match, fn, *args, exc=ValueError, **kwargs):
    with pytest.raises(exc, match=match) as info:
        fn(*args, **kwargs)
    return str(info.value)


# ---- histories -------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((6, 2)), r"histories: expected an array of shape \[N, 6, 2\].*rank 2 with shape \(6, 2\)"),
        (np.zeros((1, 2, 6, 2)), r"histories: .*rank 4"),
        (np.zeros((3, 5, 2)), r"histories: .*hist_steps=6 positions per agent, got shape \(3, 5, 2\)"),
        (np.zeros((3, 7, 2)), r"histories: .*hist_steps=6.*\(3, 7, 2\)"),
        (np.zeros((3, 6, 3)), r"histories: .*last axis: x, y.*\(3, 6, 3\)"),
        (np.zeros(()), r"histories: .*rank 0"),
        ("abc", r"histories: expected a float array of shape \[N, 6, 2\].*str"),
        (None, r"histories: expected a float array"),
        ([[[0, 0]] * 6, [[0, 0]] * 5], r"histories: .*cannot convert list"),
        ({"a": 1}, r"histories: "),
        (np.array([["a"] * 2] * 6)[None], r"histories: expected a real-valued float array"),
    ],
)
def test_bad_histories(model, bad, match):
    raises(match, model.predict, bad)
    raises(match, model.log_likelihood, bad, np.zeros((3, 8, 2)))
    raises(match, model.conditional_log_likelihood, bad, np.zeros((3, 8, 2)), {})


def test_empty_histories(model):
    # An empty scene predicts nothing (issue 16, see test_travel.py) but has no likelihood.
    bad, match = np.zeros((0, 6, 2)), r"histories: .*at least one agent, got shape \(0, 6, 2\)"
    assert model.predict(bad).n_agents == 0
    raises(match, model.log_likelihood, bad, np.zeros((3, 8, 2)))
    raises(match, model.conditional_log_likelihood, bad, np.zeros((3, 8, 2)), {})


@pytest.mark.parametrize("dtype", [np.complex128, "U3", "datetime64[s]"])
def test_non_real_histories(model, hist, dtype):
    raises(r"histories: expected a real-valued float array .* got dtype", model.predict, hist.astype(dtype))


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_histories(model, hist, value):
    bad = hist.copy()
    bad[2, 4, 1] = value
    raises(r"histories: agent 2, step 4 is not finite", model.predict, bad)
    raises(r"histories: agent 2, step 4 is not finite", model.predict, bad.astype(np.float32))


# ---- neighbors -------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "bad, match",
    [
        ([[1]] * 4, r"neighbors: expected None or a list of N=5 .*got 4 lists"),
        ([[1]] * 6, r"neighbors: .*got 6 lists"),
        ([[1], [0], [5], [], []], r"neighbors\[2\]: neighbour index 5 is out of range for a scene of 5 agents"),
        ([[1], [0], [-1], [], []], r"neighbors\[2\]: neighbour index -1 is out of range"),
        ([[1], [1], [], [], []], r"neighbors\[1\]: agent 1 cannot be its own neighbour"),
        ([[1, 2, 1], [], [], [], []], r"neighbors\[0\]: agent 1 is listed twice"),
        ([[1.5], [], [], [], []], r"neighbors\[0\]: expected an integer agent index, got 1.5"),
        ([[True], [], [], [], []], r"neighbors\[0\]: expected an integer agent index, got a bool"),
        ([1, [], [], [], []], r"neighbors\[0\]: expected a list of agent indices, got int"),
        (["12", [], [], [], []], r"neighbors\[0\]: expected a list of agent indices, got str"),
        (5, r"neighbors: expected None or a list"),
        ("01234", r"neighbors: expected None or a list"),
    ],
)
def test_bad_neighbors(model, hist, fut, bad, match):
    raises(match, model.predict, hist, neighbors=bad)
    raises(match, model.log_likelihood, hist, fut, neighbors=bad)


# ---- headings --------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros(4), r"headings: expected None or an array of shape \[N=5\].*got shape \(4,\)"),
        (np.zeros((5, 1)), r"headings: .*\[N=5\].*got shape \(5, 1\)"),
        (np.array([0, 0, np.nan, 0, 0]), r"headings: agent 2 heading is not finite"),
        ("north", r"headings: expected a float array"),
    ],
)
def test_bad_headings(model, hist, bad, match):
    raises(match, model.predict, hist, headings=bad)


# ---- rollout ---------------------------------------------------------------------------------

@pytest.mark.parametrize("bad", ["teacher", "Interactive", "", 3, b"interactive"])
def test_bad_rollout(model, hist, bad):
    raises(r"rollout: expected 'interactive' or 'independent'", model.predict, hist, rollout=bad)
    raises(r"rollout: expected", model.predict_many, [hist], rollout=bad)


# ---- given -----------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "bad, match",
    [
        ({5: np.zeros((8, 2))}, r"given: agent index 5 is out of range for a scene of 5 agents"),
        ({-1: np.zeros((8, 2))}, r"given: agent index -1 is out of range"),
        ({"0": np.zeros((8, 2))}, r"given: expected an integer agent index, got '0'"),
        ({0: np.zeros((7, 2))}, r"given\[0\]: expected a plan of shape \[8, 2\].*got shape \(7, 2\)"),
        ({0: np.zeros((9, 2))}, r"given\[0\]: expected a plan of shape \[8, 2\].*fut_steps=8.*\(9, 2\)"),
        ({0: np.zeros((1, 8, 2))}, r"given\[0\]: .*got shape \(1, 8, 2\)"),
        ({0: np.zeros((8, 3))}, r"given\[0\]: .*\(8, 3\)"),
        ({0: np.full((8, 2), np.nan)}, r"given\[0\]: step 0 is not finite"),
        ({0: "plan"}, r"given\[0\]: expected a float array"),
        ([np.zeros((8, 2))], r"given: expected None or a dict"),
    ],
)
def test_bad_given(model, hist, fut, bad, match):
    raises(match, model.predict, hist, given=bad)
    raises(match, model.conditional_log_likelihood, hist, fut, bad)


def test_given_needs_interactive(model, hist, fut):
    raises(
        r"given: plans \(a hypothetical rollout\) need rollout='interactive', got rollout='independent'",
        model.predict,
        hist,
        rollout="independent",
        given={0: fut[0]},
    )


# ---- futures ---------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "shape, match",
    [
        ((4, 8, 2), r"futures: expected an array of shape \[N=5, 8, 2\].*5-agent scene.*got shape \(4, 8, 2\)"),
        ((5, 7, 2), r"futures: .*fut_steps=8 positions per agent, got shape \(5, 7, 2\)"),
        ((5, 8), r"futures: .*rank 2"),
        ((5, 8, 1), r"futures: .*last axis"),
    ],
)
def test_bad_futures(model, hist, shape, match):
    for fn in (model.log_likelihood, model.marginal_log_density, model.mode_posterior):
        raises(match, fn, hist, np.zeros(shape))
    raises(match, model.conditional_log_likelihood, hist, np.zeros(shape), {0: np.zeros((8, 2))})


def test_non_finite_futures(model, hist, fut):
    bad = fut.copy()
    bad[3, 7, 0] = np.nan
    raises(r"futures: agent 3, step 7 is not finite", model.log_likelihood, hist, bad)
    raises(r"futures: agent 3, step 7 is not finite", model.conditional_log_likelihood, hist, bad, {0: fut[0]})


# ---- predict_many ----------------------------------------------------------------------------

def test_bad_scenes(model, hist):
    raises(r"scenes: expected a list of scenes", model.predict_many, 5)
    msg = raises(r"scenes\[1\]: histories: .*got shape \(5, 5, 2\)", model.predict_many, [hist, hist[:, :5]])
    assert "scenes[0]" not in msg
    raises(r"scenes\[0\]: neighbors\[0\]: neighbour index 9", model.predict_many, [{"histories": hist, "neighbors": [[9]] * 5}])
    raises(r"scenes\[0\]: unknown scene key 'history'", model.predict_many, [{"history": hist}])
    raises(r"scenes\[0\]: histories: a scene dict needs", model.predict_many, [{"neighbors": None}])
    raises(r"scenes\[2\]: given: agent index 7", model.predict_many, [hist, hist, {"histories": hist, "given": {7: np.zeros((8, 2))}}])
    raises(r"scenes\[0\]: given: plans .* need rollout='interactive'", model.predict_many,
           [{"histories": hist, "given": {0: np.zeros((8, 2))}}], rollout="independent")


# ---- sample ----------------------------------------------------------------------------------

def test_bad_sample_arguments(model, hist):
    p = model.predict(hist)
    raises(r"num: expected a non-negative integer", p.sample, -1)
    raises(r"num: expected a non-negative integer", p.sample, 2.5)
    raises(r"num: expected a non-negative integer", p.sample, "10")
    raises(r"num: .* exceed the limit", p.sample, 10**12)
    raises(r"num: .* exceed the limit", p.sample, 2**62)
    raises(r"seed: expected None or an integer in \[0, 2\*\*64\)", p.sample, 1, seed=-1)
    raises(r"seed: expected None or an integer", p.sample, 1, seed=2**64)
    raises(r"seed: expected None or an integer", p.sample, 1, seed="x")


# ---- models ----------------------------------------------------------------------------------

def test_missing_model_file(tmp_path):
    path = tmp_path / "nope.safetensors"
    msg = raises(r"nope\.safetensors", mfp.Model.load, path, exc=FileNotFoundError)
    assert "cannot read model file" in msg
    raises(r"cannot read model file", mfp.Model.load, tmp_path, exc=OSError)


@pytest.mark.parametrize(
    "content, match",
    [
        (b"", r"not valid safetensors"),
        (b"garbage garbage garbage", r"not valid safetensors"),
        (b"\x10\x00\x00\x00\x00\x00\x00\x00{\"a\":1}        ", r"safetensors"),
    ],
)
def test_bad_model_file(tmp_path, content, match):
    path = tmp_path / "bad.safetensors"
    path.write_bytes(content)
    msg = raises(match, mfp.Model.load, path, exc=mfp.ModelError)
    assert str(path) in msg
    assert isinstance(mfp.ModelError("x"), ValueError)
    raises(r"model bytes: ", mfp.Model.from_bytes, content, exc=mfp.ModelError)


def test_truncated_and_corrupted_model(tmp_path):
    data = mfp.random_model_bytes(SMALL, seed=0)
    for cut in (len(data) // 2, len(data) - 4, 9):
        path = tmp_path / f"cut{cut}.safetensors"
        path.write_bytes(data[:cut])
        msg = raises(r".", mfp.Model.load, path, exc=mfp.ModelError)
        assert str(path) in msg
    # A model file without the mfp.config metadata.
    pytest.importorskip("safetensors", reason="safetensors package not installed")
    from safetensors.numpy import save

    plain = save({"op_modes.weight": np.zeros((3, 20), dtype=np.float32)})
    raises(r"no `mfp.config` metadata", mfp.Model.from_bytes, plain, exc=mfp.ModelError)
    bad_cfg = save({"x": np.zeros(1, dtype=np.float32)}, metadata={"mfp.config": "{\"modes\": 3}"})
    raises(r"mfp.config", mfp.Model.from_bytes, bad_cfg, exc=mfp.ModelError)


def test_bad_from_bytes_argument():
    raises(r"data: expected bytes, bytearray or memoryview", mfp.Model.from_bytes, "a string")
    raises(r"data: expected bytes", mfp.Model.from_bytes, 5)


@pytest.mark.parametrize(
    "config, match",
    [
        ({"bogus": 1}, r"config: .*bogus"),
        ({"modes": 0}, r"config: .*modes"),
        ({"decoder_size": 1 << 40}, r"config: .*decoder_size"),
        ({"rbf_kernel": "cosine"}, r"config: "),
        ({"dt": -1.0}, r"config: .*dt"),
        ({"dt": float("nan")}, r"config: dt must be finite, got nan"),
        ({"prior": "constant_turn_rate", "prior_turn_decay": float("nan")}, r"config: prior_turn_decay must be finite"),
        ({"displacement_mean": [0.0, float("inf")]}, r"config: displacement_mean must be finite"),
        ("small", r"config: expected None or a dict"),
        ({"name": object()}, r"config: not JSON-serialisable"),
    ],
)
def test_bad_random_config(config, match):
    raises(match, mfp.Model.random, config)
    raises(match, mfp.random_model_bytes, config)


def test_bad_random_seed():
    raises(r"seed: ", mfp.Model.random, None, -3)


def test_garbage_never_crashes(model):
    """A sweep of odd inputs: each raises an ordinary exception, the interpreter survives."""
    rng = np.random.default_rng(0)
    odd = [
        None, 0, 1.5, "x", b"x", [], [[]], [[[]]], {}, object(), np.zeros(0), np.zeros((1, 6, 2, 1)),
        np.zeros((2, 6, 2), dtype=np.complex128), np.zeros((2, 6, 2), dtype=object),
        np.zeros((2, 6, 2), dtype=bool), rng.normal(size=(2, 6, 2)) * 1e300,
    ]
    for h in odd:
        for nb in (None, [[1], [0]], [[5], []], "x"):
            try:
                model.predict(h, neighbors=nb)
            except (ValueError, TypeError):
                pass


def test_huge_scenes_are_refused_not_crashing(model):
    """5000 agents that all see each other: 25M attention edges, refused before any allocation."""
    h = make_histories(5000, model.hist_steps)
    raises(r"histories: a scene of 5000 agents with 24995000 neighbour edges .* exceeds the limit", model.predict, h)
    raises(r"scenes\[0\]: histories: a scene of 5000 agents", model.predict_many, [h])
    # The same agents with sparse lists are fine.
    ring = [[(a + 1) % 5000] for a in range(5000)]
    assert model.predict(h, neighbors=ring, rollout="independent").means.shape == (5000, 3, 8, 2)
