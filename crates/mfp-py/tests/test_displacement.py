"""Displacement history inputs (config `history_input`, `displacement_mean`, `displacement_std`)
through the Python API."""

import json

import numpy as np
import pytest

import mfp
from conftest import SMALL

DISP = dict(SMALL, name="small-disp", history_input="displacement",
            displacement_mean=[0.5, -0.25], displacement_std=[0.75, 0.5])


def metadata_config(data: bytes) -> dict:
    n = int.from_bytes(data[:8], "little")
    return json.loads(json.loads(data[8 : 8 + n])["__metadata__"]["mfp.config"])


def test_config_exposes_the_input_and_old_files_stay_as_they_were():
    plain = mfp.Model.random(SMALL, seed=1)
    assert plain.config["history_input"] == "position"
    assert plain.config["displacement_std"] == [1.0, 1.0]
    assert "history_input" not in metadata_config(mfp.random_model_bytes(SMALL, seed=1))
    assert mfp.Model.random(plain.config, seed=1).hash == plain.hash
    disp = mfp.Model.random(DISP, seed=1)
    assert disp.config["history_input"] == "displacement"
    assert (disp.config["displacement_mean"], disp.config["displacement_std"]) == ([0.5, -0.25], [0.75, 0.5])
    assert mfp.Model.random(disp.config, seed=1).hash == disp.hash
    assert disp.hash != plain.hash


@pytest.mark.parametrize("bad, match", [
    (dict(displacement_std=[0.0, 1.0]), r"displacement_std"),
    (dict(history_input="velocity"), r"velocity"),
])
def test_bad_inputs_are_named(bad, match):
    with pytest.raises(ValueError, match=match):
        mfp.Model.random(dict(DISP, **bad), seed=1)


def test_translating_the_scene_translates_the_prediction():
    model = mfp.Model.random(DISP, seed=3)
    rng = np.random.default_rng(0)
    h = model.hist_steps
    hist = np.cumsum(rng.normal(0.4, 0.2, size=(3, h, 2)), axis=1)
    shift = np.array([3.0e5, -2.0e5])
    a = model.predict(hist)
    b = model.predict(hist + shift)
    np.testing.assert_allclose(b.means - shift, a.means, atol=1e-4)
    np.testing.assert_allclose(b.mode_probs, a.mode_probs, atol=1e-5)
