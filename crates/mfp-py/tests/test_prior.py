"""The motion priors (config `prior`, `prior_fit_steps`, `prior_turn_steps`, `prior_turn_decay`)
through the Python API."""

import json

import numpy as np
import pytest
from safetensors.numpy import load as st_load
from safetensors.numpy import save as st_save

import mfp
from conftest import SMALL

CV = dict(SMALL, name="small-cv", prior="constant_velocity", prior_fit_steps=4)


def metadata_config(data: bytes) -> dict:
    n = int.from_bytes(data[:8], "little")
    return json.loads(json.loads(data[8 : 8 + n])["__metadata__"]["mfp.config"])


def test_config_exposes_the_prior_and_old_files_stay_as_they_were():
    plain = mfp.Model.random(SMALL, seed=1)
    assert plain.config["prior"] == "none" and plain.config["prior_fit_steps"] == 2
    # The file of a prior-free model does not mention the prior; its dict rebuilds the same file.
    assert "prior" not in metadata_config(mfp.random_model_bytes(SMALL, seed=1))
    assert mfp.Model.random(plain.config, seed=1).hash == plain.hash
    cv = mfp.Model.random(CV, seed=1)
    assert cv.config["prior"] == "constant_velocity" and cv.config["prior_fit_steps"] == 4
    stored = metadata_config(mfp.random_model_bytes(CV, seed=1))
    assert (stored["prior"], stored["prior_fit_steps"]) == ("constant_velocity", 4)
    assert mfp.Model.random(cv.config, seed=1).hash == cv.hash
    assert cv.hash != mfp.Model.random(dict(CV, prior_fit_steps=3), seed=1).hash


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(prior_fit_steps=1), r"prior_fit_steps = 1 is outside 2\.\.=hist_steps \(= 6\)"),
        (dict(prior_fit_steps=7), r"prior_fit_steps = 7"),
        (dict(prior="constant_acceleration"), r"constant_acceleration"),
    ],
)
def test_bad_prior_configs_are_value_errors(bad, match):
    with pytest.raises(ValueError, match=match):
        mfp.Model.random(dict(CV, **bad))


def zero_mean_outputs(data: bytes) -> bytes:
    """The same model file with the mean rows and biases of every op.k zeroed."""
    config = metadata_config(data)
    tensors = dict(st_load(data))
    for name, v in tensors.items():
        if name.startswith("op.") and not name.startswith("op_modes"):
            v = v.copy()
            v[:2] = 0.0
            tensors[name] = v
    return st_save(tensors, metadata={"mfp.config": json.dumps(config)})


@pytest.mark.parametrize("pov", ["translate", "rotate"])
@pytest.mark.parametrize("fit", [2, 4])
def test_zero_output_layer_predicts_constant_velocity(pov, fit):
    config = dict(CV, point_of_view=pov, prior_fit_steps=fit, remove_y_mean=False)
    model = mfp.Model.from_bytes(zero_mean_outputs(mfp.random_model_bytes(config, seed=5)))
    rng = np.random.default_rng(fit)
    n, h, t_n = 5, SMALL["hist_steps"], SMALL["fut_steps"]
    steps = np.arange(h)[None, :, None]
    hist = (np.array([4.2e6, -3.1e6]) + rng.uniform(-40, 40, (n, 1, 2))
            + rng.uniform(-6, 6, (n, 1, 2)) * steps + 0.04 * steps**2 + rng.normal(0, 0.1, (n, h, 2)))
    want = np.empty((n, t_n, 2))
    for a in range(n):
        rel = hist[a, -fit:] - hist[a, -1]
        v = [np.polyfit(np.arange(fit), rel[:, d], 1)[0] for d in range(2)]
        want[a] = hist[a, -1] + np.arange(1, t_n + 1)[:, None] * np.array(v)
    for rollout in ("interactive", "independent"):
        means = model.predict(hist, rollout=rollout).means
        np.testing.assert_allclose(means, np.broadcast_to(want[:, None], means.shape), rtol=0, atol=2e-9)
    pred = model.predict(hist, given={0: want[0] + 1.0})
    free = pred.means[1:]
    np.testing.assert_allclose(free, np.broadcast_to(want[1:, None], free.shape), rtol=0, atol=2e-9)


def test_the_turn_rate_prior_and_its_steps_are_in_the_config():
    ctr = dict(CV, name="small-ctr", prior="constant_turn_rate", prior_turn_steps=3)
    model = mfp.Model.random(ctr, seed=1)
    assert (model.config["prior"], model.config["prior_turn_steps"]) == ("constant_turn_rate", 3)
    stored = metadata_config(mfp.random_model_bytes(ctr, seed=1))
    assert (stored["prior_fit_steps"], stored["prior_turn_steps"]) == (4, 3)
    assert mfp.Model.random(model.config, seed=1).hash == model.hash
    # Only the turn-rate prior writes the key: the other dicts rebuild their files unchanged.
    assert "prior_turn_steps" not in metadata_config(mfp.random_model_bytes(CV, seed=1))
    assert mfp.Model.random(CV, seed=1).config["prior_turn_steps"] == 2
    with pytest.raises(ValueError, match=r"prior_turn_steps = 5 is outside 1\.\.=hist_steps - 2 \(= 4\)"):
        mfp.Model.random(dict(ctr, prior_turn_steps=5))


def test_the_turn_decay_is_in_the_config_and_in_files_only_below_one():
    ctr = dict(CV, name="small-ctr", prior="constant_turn_rate", prior_turn_steps=3)
    constant = mfp.Model.random(ctr, seed=1)
    assert constant.config["prior_turn_decay"] == 1.0
    assert "prior_turn_decay" not in metadata_config(mfp.random_model_bytes(ctr, seed=1))
    # 1 spelled out is the constant rate: the same file.
    assert mfp.Model.random(dict(ctr, prior_turn_decay=1.0), seed=1).hash == constant.hash
    decaying = dict(ctr, prior_turn_decay=0.9)
    model = mfp.Model.random(decaying, seed=1)
    assert model.config["prior_turn_decay"] == 0.9
    assert metadata_config(mfp.random_model_bytes(decaying, seed=1))["prior_turn_decay"] == 0.9
    assert mfp.Model.random(model.config, seed=1).hash == model.hash != constant.hash
    # The other priors ignore it: their files are unchanged.
    assert mfp.Model.random(dict(CV, prior_turn_decay=0.5), seed=1).hash == mfp.Model.random(CV, seed=1).hash
    for bad in (1.5, -0.25):
        with pytest.raises(ValueError, match=rf"prior_turn_decay = {bad} is outside 0\.\.=1"):
            mfp.Model.random(dict(ctr, prior_turn_decay=bad))
