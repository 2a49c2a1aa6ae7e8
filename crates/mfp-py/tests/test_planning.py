"""Model.score_plans: planning by hypothetical rollouts from Python (issue 16)."""

import numpy as np
import pytest

import mfp
from conftest import REPO

VEHICLE = REPO / "weights" / "default.safetensors"


def driver(now, v, hist_steps=16, dt=0.2):
    back = np.arange(hist_steps - 1, -1, -1)[:, None] * dt
    return np.asarray(now, float) - back * np.asarray(v, float)


def crossing():
    """The ego at (0, -16) going +y and a car at (-16, 0) going +x, 8 m/s: both at (0, 0) in 2 s."""
    return np.stack([driver([0, -16], [0, 8]), driver([-16, 0], [8, 0])])


def along_y(speeds, dt=0.2):
    y = -16 + np.cumsum(np.asarray(speeds) * dt)
    return np.stack([np.zeros_like(y), y], axis=1)


@pytest.fixture(scope="module")
def vehicle():
    if not VEHICLE.exists():
        pytest.skip(f"{VEHICLE} is absent")
    return mfp.Model.load(VEHICLE)


def test_go_into_the_crossing_is_riskier_than_yield(vehicle):
    t = (np.arange(25) + 0.5) * 0.2
    go = along_y(np.full(25, 8.0))
    stop = along_y(np.maximum(8.0 - 4.0 * t, 0.0))
    out = vehicle.score_plans(crossing(), 0, np.stack([go, stop]))
    assert [r["plan"] for r in out] == [0, 1]
    g, y = out
    assert g["p_within"] > y["p_within"] + 0.3
    assert g["expected_min_distance"] + 2 < y["expected_min_distance"]
    assert (y["rank"], g["rank"]) == (1, 2)
    for r in out:
        assert r["p_within_lower"] <= r["p_within"] <= r["p_within_upper"]
        assert 0.0 <= r["p_within_sampled"] <= 1.0 and r["p_within_sampled_se"] >= 0.0
        assert r["p_within_agent"].shape == (2,) and r["p_within_agent"][0] == 0
        assert r["riskiest_agent"] == 1
        assert r["mode_posterior"].shape == (3,)
        assert r["mode_posterior"].sum() == pytest.approx(1.0)
        pred = r["prediction"]
        assert isinstance(pred, mfp.Prediction)
        assert pred.fixed.tolist() == [True, False]
    np.testing.assert_allclose(out[0]["prediction"].means[0, 0], go)


def test_matches_predict_with_given(vehicle):
    plan = along_y(np.full(25, 6.0))
    r = vehicle.score_plans(crossing(), 0, plan[None])[0]
    p = vehicle.predict(crossing(), given={0: plan})
    np.testing.assert_array_equal(r["prediction"].means, p.means)


def test_own_future_is_likelier_than_shifted_plans(vehicle):
    pred = vehicle.predict(crossing())
    k = int(np.argmax(pred.mode_probs[0]))
    own = pred.means[0, k]
    plans = [own] + [own + [dx, 0.0] for dx in (-1, -0.3, 0.3, 1)]
    ll = [r["log_likelihood"] for r in vehicle.score_plans(crossing(), 0, np.stack(plans))]
    assert ll[0] > max(ll[1:])


def test_bad_input_is_a_value_error():
    m = mfp.Model.random({"hist_steps": 4, "fut_steps": 5, "modes": 2}, seed=1)
    hist = np.stack([driver([1.2, y], [1, 0], 4) for y in (0.0, 2.0)])
    plan = np.stack([[1.2 + 0.4 * t, 0.0] for t in range(1, 6)])
    assert len(m.score_plans(hist, 0, plan[None])) == 1
    with pytest.raises(ValueError, match=r"plans: expected an array of shape \[P, 5, 2\]"):
        m.score_plans(hist, 0, plan[None, :4])
    bad = np.stack([plan, plan]).copy()
    bad[1, 3, 0] = np.nan
    with pytest.raises(ValueError, match="plans: plan 1, step 3 is not finite"):
        m.score_plans(hist, 0, bad)
    far = plan.copy()
    far[4] = [1e300, 0]
    with pytest.raises(ValueError, match="plans: plan 0: position 4 lies"):
        m.score_plans(hist, 0, far[None])
    with pytest.raises(ValueError, match="ego: agent index 2 is out of range"):
        m.score_plans(hist, 2, plan[None])
    with pytest.raises(ValueError, match="ego: agent index -1"):
        m.score_plans(hist, -1, plan[None])
    with pytest.raises(ValueError, match="radius"):
        m.score_plans(hist, 0, plan[None], radius=float("nan"))
    with pytest.raises(ValueError, match="distance_samples"):
        m.score_plans(hist, 0, plan[None], samples=0)
    with pytest.raises(ValueError, match="histories"):
        m.score_plans(hist[:, :3], 0, plan[None])
