"""Raster context (use_context): `context=` against the PyTorch fixture, refusals, `mfp.rasterize`."""

import numpy as np
import pytest

import mfp
from conftest import REPO, SMALL, make_histories

FIXTURES = REPO / "crates/mfp-core/tests/fixtures"
CASE = "ref_k2_bi_context"


def fixture():
    st = pytest.importorskip("safetensors.numpy")
    path = FIXTURES / f"{CASE}.case.safetensors"
    if not path.is_file():
        pytest.skip(f"{path} is missing")
    return mfp.Model.load(FIXTURES / f"{CASE}.model.safetensors"), st.load_file(str(path))


def small_context_model():
    cfg = dict(SMALL, use_context=True, context_height=100, context_width=30)
    return mfp.Model.random(cfg, seed=4)


def test_context_predictions_match_the_pytorch_reference():
    model, t = fixture()
    ctx = t["context"]
    assert ctx.dtype == np.uint8 and ctx.shape == (4, 3, 660, 60)
    for rollout in ("independent", "interactive"):
        p = model.predict(t["hist"], rollout=rollout, context=ctx)
        assert np.abs(p.means - t[f"{rollout}.mean"]).max() <= 1e-4
    # float input of the same values is the same input
    p32 = model.predict(t["hist"], rollout="independent", context=ctx.astype(np.float32))
    p64 = model.predict(t["hist"], rollout="independent", context=ctx.astype(np.float64))
    assert np.array_equal(p32.means, p64.means)
    ll = model.log_likelihood(t["hist"], t["fut"], context=ctx)
    assert np.abs(ll - t["causal.traj_loglik"]).max() <= 1e-3
    many = model.predict_many([{"histories": t["hist"], "context": ctx}], rollout="independent")
    assert np.array_equal(many[0].means, p64.means)


def test_missing_or_misshapen_context_is_a_value_error():
    model = small_context_model()
    hist = make_histories(2, SMALL["hist_steps"])
    with pytest.raises(ValueError, match="uses raster context"):
        model.predict(hist)
    with pytest.raises(ValueError, match=r"\[N=2, 3, 100, 30\].*got shape \(2, 3, 100, 31\)"):
        model.predict(hist, context=np.zeros((2, 3, 100, 31), np.uint8))
    bad = np.zeros((2, 3, 100, 30))
    bad[1, 0, 5, 5] = np.nan
    with pytest.raises(ValueError, match="agent 1"):
        model.predict(hist, context=bad)
    plain = mfp.Model.random(SMALL, seed=1)
    with pytest.raises(ValueError, match="no raster context"):
        plain.predict(hist, context=np.zeros((2, 3, 100, 30), np.uint8))
    ok = model.predict(hist, context=np.zeros((2, 3, 100, 30), np.uint8))
    assert ok.means.shape == (2, SMALL["modes"], SMALL["fut_steps"], 2)


def test_rasterize_draws_the_reference_layout():
    # Agent 0 drives along +y; agent 1 is 10 m ahead of it; a lane line 1.2 m to its right (+x).
    hist = np.zeros((2, 5, 2))
    hist[:, :, 1] = np.arange(5) - 4.0
    hist[1, :, 1] += 10.0
    lanes = [np.array([[1.2, -20.0], [1.2, 120.0]])]
    img = mfp.rasterize(hist, lanes=lanes)
    assert img.shape == (2, 3, 660, 60) and img.dtype == np.uint8
    res = 0.1524
    assert img[0, 1, 60, 30] == 255                                # G: own position, row 60, col 30
    assert img[0, 0, 60 + round(10 / res), 30] == 255              # R: the neighbour ahead
    assert img[0, 2, 300, 30 + round(1.2 / res)] == 255            # B: the lane
    assert img[0, :, 300, 5].max() == 0
    # Feeding the crops straight into a use_context model of that crop size works.
    cfg = dict(SMALL, hist_steps=5, use_context=True)
    p = mfp.Model.random(cfg, seed=2).predict(hist, context=img)
    assert np.isfinite(p.means).all()


def test_rasterize_occupancy_and_errors():
    hist = np.zeros((1, 2, 2))
    hist[0, 0] = [-1.0, 0.0]                                       # heading +x
    grid = np.zeros((50, 50), np.uint8)
    grid[:, 45] = 200                                              # world x = 20 with origin -25
    img = mfp.rasterize(hist, occupancy=grid, map_origin=(-25.0, -25.0), map_resolution=1.0,
                        height=110, width=30, resolution=1.0, heading_up=True)
    assert img[0, 2, 10 + 20, 15] == 200 and img[0, 2, 10 + 21, 15] == 0
    with pytest.raises(ValueError, match="map_origin"):
        mfp.rasterize(hist, occupancy=grid)
    with pytest.raises(ValueError, match="not both"):
        mfp.rasterize(hist, occupancy=grid, lanes=[np.zeros((2, 2))], map_origin=(0, 0), map_resolution=1.0)
    with pytest.raises(ValueError, match=r"lanes\[0\]"):
        mfp.rasterize(hist, lanes=[np.zeros((2, 3))])
