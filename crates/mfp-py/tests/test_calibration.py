"""Prediction.hdr_level: highest-density-region levels of true positions, against the closed
form of a single Gaussian and an independent numpy Monte Carlo of the mixture."""

import numpy as np
import pytest

import mfp

from conftest import SMALL, make_futures, make_histories


def mahalanobis2(mean, cov, y):
    d = y - mean
    return d @ np.linalg.solve(cov, d)


def test_single_mode_levels_match_the_closed_form():
    model = mfp.Model.random(dict(SMALL, name="k1", modes=1, point_of_view="rotate"), seed=5)
    hist = make_histories(4, model.hist_steps, seed=2)
    pred = model.predict(hist, headings=np.full(4, 0.2))
    step = 3
    mean, cov = pred.means[:, 0, step], pred.covs[:, 0, step]
    # Points at a range of Mahalanobis distances along each covariance's first axis.
    scale = np.array([0.3, 1.0, 1.8, 2.6])
    truth = mean + scale[:, None] * np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
    want = np.array([1 - np.exp(-0.5 * mahalanobis2(mean[n], cov[n], truth[n])) for n in range(4)])
    got = pred.hdr_level(truth, step, samples=4000, seed=1)
    assert got.shape == (4,) and got.dtype == np.float64
    se = np.sqrt(want * (1 - want) / 4000)
    assert np.all(np.abs(got - want) <= 4 * se + 1e-3), (got, want)


def numpy_levels(pred, truth, step, draws, rng):
    """Independent estimator: sample the mixture with numpy, compare mixture densities."""
    out = []
    for n in range(pred.n_agents):
        w, mu, cov = pred.mode_probs[n], pred.means[n, :, step], pred.covs[n, :, step]
        inv, det = np.linalg.inv(cov), np.linalg.det(cov)

        def dens(x):
            d = x[:, None, :] - mu[None]
            q = np.einsum("skd,kde,ske->sk", d, inv, d)
            return (w * np.exp(-0.5 * q) / (2 * np.pi * np.sqrt(det))).sum(axis=1)

        k = rng.choice(len(w), size=draws, p=w / w.sum())
        chol = np.linalg.cholesky(cov)
        x = mu[k] + np.einsum("sde,se->sd", chol[k], rng.standard_normal((draws, 2)))
        out.append(np.mean(dens(x) > dens(truth[n][None])[0]))
    return np.array(out)


def test_mixture_levels_match_an_independent_monte_carlo(model):
    hist = make_histories(5, model.hist_steps, seed=4)
    fut = make_futures(hist, model.fut_steps, seed=6)
    pred = model.predict(hist)
    for step in [0, model.fut_steps - 1]:
        got = pred.hdr_level(fut[:, step], step, samples=4000, seed=3)
        want = numpy_levels(pred, fut[:, step], step, 40000, np.random.default_rng(0))
        assert np.all(np.abs(got - want) < 0.04), (step, got, want)
    # Whole futures at once: [N, T], the same as step by step.
    all_steps = pred.hdr_level(fut, samples=500, seed=9)
    assert all_steps.shape == (5, model.fut_steps)
    for t in range(model.fut_steps):
        np.testing.assert_array_equal(all_steps[:, t], pred.hdr_level(fut[:, t], t, samples=500, seed=9))
    assert np.all((all_steps >= 0) & (all_steps <= 1))


def test_levels_are_deterministic_and_fixed_agents_are_nan(model):
    hist = make_histories(3, model.hist_steps, seed=1)
    fut = make_futures(hist, model.fut_steps)
    pred = model.predict(hist)
    a = pred.hdr_level(fut[:, 2], 2)
    np.testing.assert_array_equal(a, pred.hdr_level(fut[:, 2], 2))
    np.testing.assert_array_equal(a, pred.hdr_level(fut[:, 2].tolist(), 2, seed=None))
    # The mean of a unimodal-looking mixture is dense: a far point is at level ~1.
    far = pred.means[:, 0, 2] + 1e4
    assert np.all(pred.hdr_level(far, 2) == 1.0)
    given = model.predict(hist, given={0: fut[0]})
    lv = given.hdr_level(fut[:, 1], 1)
    assert np.isnan(lv[0]) and np.all(np.isfinite(lv[1:]))
    assert np.isnan(pred.hdr_level(np.full((3, 2), np.nan), 0)).all()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(truth=np.zeros((3, 2)), step=99), "step"),
        (dict(truth=np.zeros((3, 2)), step=-1), "step"),
        (dict(truth=np.zeros((3, 2)), step=True), "step"),
        (dict(truth=np.zeros((2, 2)), step=0), "truth: expected shape"),
        (dict(truth=np.zeros((3, 2)), step=None), "truth: expected shape"),
        (dict(truth="abc", step=0), "truth"),
        (dict(truth=np.zeros((3, 2)), step=0, samples=0), "samples"),
        (dict(truth=np.zeros((3, 2)), step=0, samples=10**12), "samples"),
        (dict(truth=np.zeros((3, 2)), step=0, seed=-1), "seed"),
    ],
)
def test_bad_arguments_are_value_errors(model, kwargs, match):
    pred = model.predict(make_histories(3, model.hist_steps))
    with pytest.raises(ValueError, match=match):
        pred.hdr_level(**kwargs)
