"""Scores of predicted Gaussian mixtures against true futures, shared by evaluate.py and the
scripts that reuse its tables: exact bivariate-normal densities, trajectory and per-horizon
mixture likelihoods, seeded mixture samples, highest-density-region levels for calibration, and
the constant-velocity Gaussian baseline. numpy only; no model, no engine.
"""

from __future__ import annotations

import json
import math

import numpy as np

from .eth_ucy import constant_velocity


def gauss_logpdf(y, mean, cov):
    """log N(y | mean, cov) for [..., 2] / [..., 2, 2] (normalised bivariate normal)."""
    d = y - mean
    a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    det = a * c - b * b
    quad = (c * d[..., 0] ** 2 - 2 * b * d[..., 0] * d[..., 1] + a * d[..., 1] ** 2) / det
    return -math.log(2 * math.pi) - 0.5 * np.log(det) - 0.5 * quad


def logsumexp(x, axis):
    m = np.max(x, axis=axis, keepdims=True)
    return (m + np.log(np.sum(np.exp(x - m), axis=axis, keepdims=True))).squeeze(axis)


def sym_sqrt(cov):
    """Symmetric square root of [..., 2, 2] SPD matrices: (cov + s I) / t, s = sqrt|cov|, t = sqrt(tr + 2s)."""
    s = np.sqrt(np.maximum(cov[..., 0, 0] * cov[..., 1, 1] - cov[..., 0, 1] * cov[..., 1, 0], 0.0))
    t = np.sqrt(cov[..., 0, 0] + cov[..., 1, 1] + 2 * s)
    return (cov + s[..., None, None] * np.eye(2)) / t[..., None, None]


def whiten(y, means, covs):
    """Whitened errors cov^{-1/2} (y - mean) with the symmetric root, [..., T, 2]."""
    return np.linalg.solve(sym_sqrt(covs), (y - means)[..., None])[..., 0]


def traj_and_marginal(probs, means, covs, fut, time_corr=None):
    """(traj loglik [N], marginal log density [N, T]) of fut [N,T,2] under [N,K,T,...] mixtures.

    ``time_corr`` [T, T] (the model config's ``time_correlation``): a mode's whitened errors
    e_t = cov_t^{-1/2} (y_t - mean_t) are correlated across steps by it, per axis, so the path
    density is sum_t (-log 2 pi - 1/2 log|cov_t|) - 1/2 sum_axis e^T R^-1 e - log|R|; None: the
    product of the per-step densities. The marginals do not depend on it.
    """
    lp = gauss_logpdf(fut[:, None], means, covs)                    # [N, K, T]
    logpi = np.log(np.clip(probs, 1e-300, None))[..., None]
    if time_corr is None:
        path = lp.sum(-1)
    else:
        r = np.asarray(time_corr, np.float64)
        e = whiten(fut[:, None], means, covs)                        # [N, K, T, 2]
        quad = np.einsum("nkta,ts,nksa->nk", e, np.linalg.inv(r), e)
        det = covs[..., 0, 0] * covs[..., 1, 1] - covs[..., 0, 1] ** 2
        norm = (-math.log(2 * math.pi) - 0.5 * np.log(det)).sum(-1)
        path = norm - 0.5 * quad - np.linalg.slogdet(r)[1]
    return logsumexp(logpi[..., 0] + path, 1), logsumexp(logpi + lp, 1)


def sample_mixture(probs, means, covs, num, rng, time_corr=None):
    """[num, N, T, 2]: a mode per agent and sample, then per step a Gaussian draw, the steps
    independent or, with ``time_corr`` [T, T], correlated as in :func:`traj_and_marginal`."""
    n, k, t, _ = means.shape
    modes = np.stack([rng.choice(k, size=num, p=p / p.sum()) for p in probs], 1)   # [num, N]
    mu = means[np.arange(n)[None, :], modes]                                     # [num, N, T, 2]
    cv = covs[np.arange(n)[None, :], modes]
    z = rng.standard_normal(mu.shape)
    if time_corr is None:
        L = np.linalg.cholesky(cv + 1e-12 * np.eye(2))
        return mu + np.einsum("...ij,...j->...i", L, z)
    z = np.einsum("ts,...sa->...ta", np.linalg.cholesky(np.asarray(time_corr, np.float64)), z)
    return mu + np.einsum("...ij,...j->...i", sym_sqrt(cv), z)


def file_time_correlation(path):
    """The model file's ``time_correlation`` [T, T] (None without one), read from its safetensors
    header: every backend's path densities and numpy samples use it (docs/model-format.md)."""
    with open(path, "rb") as f:
        n = int.from_bytes(f.read(8), "little")
        header = json.loads(f.read(n))
    r = json.loads(header.get("__metadata__", {}).get("mfp.config", "{}")).get("time_correlation")
    return None if r is None else np.asarray(r, np.float64)


def samples_to_snt(s, n, num):
    """Engine samples to [num, N, T, 2] (accepts [num,N,T,2] or [N,num,T,2])."""
    s = np.asarray(s, np.float64)
    if s.shape[0] == num and s.shape[1] == n:
        return s
    if s.shape[0] == n and s.shape[1] == num:
        return s.transpose(1, 0, 2, 3)
    raise ValueError(f"unexpected sample shape {s.shape}")


CAL_SAMPLES = 1000
CAL_LEVELS = (0.5, 0.9)


def hdr_levels(probs, means, covs, y, rng, num=CAL_SAMPLES):
    """Highest-density-region level of true points y [N, 2] under 2-D Gaussian mixtures (weights
    probs [N, K], means [N, K, 2], covs [N, K, 2, 2]): the mixture's mass on points of higher
    density than y, estimated with `num` seeded samples (standard error <= 0.5/sqrt(num)). y lies
    inside the q-region when its level is < q.
    """
    n, k = probs.shape
    modes = np.stack([rng.choice(k, size=num, p=p / p.sum()) for p in probs], 0)        # [N, S]
    mu = means[np.arange(n)[:, None], modes]                                           # [N, S, 2]
    L = np.linalg.cholesky(covs[np.arange(n)[:, None], modes] + 1e-12 * np.eye(2))
    x = mu + np.einsum("nsij,nsj->nsi", L, rng.standard_normal(mu.shape))

    def log_density(pts):                                                              # [N, S', 2]
        lp = gauss_logpdf(pts[:, :, None, :], means[:, None], covs[:, None])           # [N, S', K]
        return logsumexp(lp + np.log(np.clip(probs, 1e-300, None))[:, None, :], 2)

    ly = log_density(y[:, None, :])[:, 0]
    return (log_density(x) > ly[:, None]).mean(1)


def cv_hdr_levels(pred, y, var):
    """Closed-form HDR level of y under the isotropic CV Gaussian N(pred, var I): 1 - exp(-d^2/2)."""
    d2 = ((y - pred) ** 2).sum(-1) / var
    return 1.0 - np.exp(-0.5 * d2)


def cal_steps(dt, fut_steps):
    """Steps (0-based) nearest to 1, 3 and 5 s, capped at the horizon; duplicates removed."""
    out = []
    for sec in (1.0, 3.0, 5.0):
        st = min(max(int(math.floor(sec / dt + 0.5 + 1e-9)), 1), fut_steps) - 1
        if st not in out:
            out.append(st)
    return out


def ade_fde(pred, fut):
    e = np.linalg.norm(pred - fut, axis=-1)
    return e.mean(-1), e[..., -1]


class Acc:
    def __init__(self):
        self.sums, self.n = {}, 0

    def add(self, n, **vals):
        for k, v in vals.items():
            self.sums[k] = self.sums.get(k, 0.0) + np.asarray(v, np.float64).sum(0)
        self.n += n

    def mean(self):
        return {k: v / self.n for k, v in self.sums.items()}


def fit_cv_sigma(pairs):
    """ML isotropic variance per horizon of the CV error on training (hist, fut) pairs: [T]."""
    se, n = 0.0, 0
    for hist, fut in pairs:
        e = constant_velocity(hist, fut.shape[1]) - fut
        se = se + (e ** 2).sum(-1).sum(0)
        n += len(hist)
    return se / (2 * n)
