"""The numpy side of ``time_correlation`` (mfp_train/metrics.py, mfp_train/time_correlation.py)
against a dense 2T-dimensional Gaussian written out here, and the fit against a known R.

numpy only: the two modules are loaded as a package of their own (``mfp_train_np``, conftest.py;
``mfp_train/__init__.py`` imports torch), so this runs in CI's test venv without torch.
"""

from __future__ import annotations

import importlib
import math

import numpy as np

metrics = importlib.import_module("mfp_train_np.metrics")
tc = importlib.import_module("mfp_train_np.time_correlation")

N, K, T = 3, 2, 5


def ar1(steps, phi):
    lag = np.abs(np.arange(steps)[:, None] - np.arange(steps)[None, :])
    return phi ** lag


def mixture(rng):
    means = rng.normal(size=(N, K, T, 2)) * 2
    a = rng.normal(size=(N, K, T, 2, 2))
    covs = a @ np.swapaxes(a, -1, -2) + 0.3 * np.eye(2)
    probs = rng.dirichlet(np.ones(K), size=N)
    fut = means[:, 0] + rng.normal(size=(N, T, 2))
    return probs, means, covs, fut


def dense_traj(probs, means, covs, fut, r):
    """log sum_k pi_k N(vec y; vec mu_k, C_k), C_k[(t,a),(s,b)] = R_ts (S_t S_s)_ab, S by eigh."""
    out = np.zeros(N)
    for n in range(N):
        terms = []
        for k in range(K):
            roots = []
            for t in range(T):
                w, v = np.linalg.eigh(covs[n, k, t])
                roots.append(v @ np.diag(np.sqrt(w)) @ v.T)
            big = np.block([[r[t, s] * roots[t] @ roots[s] for s in range(T)] for t in range(T)])
            d = (fut[n] - means[n, k]).reshape(-1)
            ll = -T * math.log(2 * math.pi) - 0.5 * np.linalg.slogdet(big)[1] - 0.5 * d @ np.linalg.solve(big, d)
            terms.append(math.log(probs[n, k]) + ll)
        m = max(terms)
        out[n] = m + math.log(sum(math.exp(x - m) for x in terms))
    return out


def test_path_density_is_the_dense_gaussian_and_identity_the_product():
    rng = np.random.default_rng(3)
    probs, means, covs, fut = mixture(rng)
    r = 0.6 * ar1(T, 0.9) + 0.4 * np.eye(T)
    traj, marg = metrics.traj_and_marginal(probs, means, covs, fut, r)
    np.testing.assert_allclose(traj, dense_traj(probs, means, covs, fut, r), rtol=0, atol=1e-9)
    plain, plain_marg = metrics.traj_and_marginal(probs, means, covs, fut)
    np.testing.assert_allclose(metrics.traj_and_marginal(probs, means, covs, fut, np.eye(T))[0], plain, atol=1e-10)
    np.testing.assert_array_equal(marg, plain_marg)
    assert np.abs(traj - plain).min() > 0.1


def test_samples_keep_each_step_and_move_together():
    rng = np.random.default_rng(4)
    probs, means, covs, _ = mixture(rng)
    probs = np.tile([1.0, 0.0], (N, 1))            # mode 0 only, so the moments are one Gaussian's
    r = ar1(T, 0.8)
    s = metrics.sample_mixture(probs, means, covs, 40000, np.random.default_rng(5), r)    # [S, N, T, 2]
    n = 1
    d = s[:, n] - means[n, 0]
    for t in range(T):
        np.testing.assert_allclose(np.cov(d[:, t].T), covs[n, 0, t], rtol=0.05, atol=0.05)
    e = metrics.whiten(s[:, n], means[n, 0], covs[n, 0])                                   # [S, T, 2]
    emp = np.einsum("sta,sua->tu", e, e) / (2 * len(e))
    np.testing.assert_allclose(emp, r, atol=0.03)


def test_fit_recovers_a_known_correlation():
    rng = np.random.default_rng(6)
    r = 0.7 * ar1(T, 0.95) + 0.3 * np.eye(T)
    preds = []
    for _ in range(40):
        probs, means, covs, _ = mixture(rng)
        probs = np.tile([0.5, 0.5], (N * 50, 1))
        means, covs = np.repeat(means, 50, 0), np.repeat(covs, 50, 0)
        # Futures drawn from mode 0, far from mode 1, so the posterior mode is the true one.
        means[:, 1] += 100.0
        fut = metrics.sample_mixture(np.tile([1.0, 0.0], (len(means), 1)), means, covs, 1, rng, r)[0]
        preds.append((probs, means, covs, fut))
    got = tc.fit_time_correlation(preds)
    assert np.array_equal(got, got.T) and np.all(np.diag(got) == 1.0)
    np.testing.assert_allclose(got, r, atol=0.03)
