"""The correlation of a mode's whitened errors across the horizon (config ``time_correlation``,
docs/model-format.md), fitted to predictions and their true futures. numpy only.
"""

from __future__ import annotations

import numpy as np

from .metrics import gauss_logpdf, whiten


def fit_time_correlation(preds) -> np.ndarray:
    """R [T, T] from ``preds``, per window (probs [N,K], means [N,K,T,2], covs [N,K,T,2,2],
    fut [N,T,2]): every agent's posterior mode under independent steps, its whitened errors
    e_t = cov_t^{-1/2} (y_t - mean_t) (symmetric root), R_ts = mean(e_t . e_s) /
    sqrt(mean|e_t|^2 mean|e_s|^2) with both axes pooled; exactly symmetric, unit diagonal."""
    steps = preds[0][1].shape[2]
    acc, count = np.zeros((steps, steps)), 0
    for probs, means, covs, fut in preds:
        n = len(fut)
        lp = np.log(np.clip(probs, 1e-300, None)) + gauss_logpdf(fut[:, None], means, covs).sum(-1)
        chosen = whiten(fut[:, None], means, covs)[np.arange(n), lp.argmax(1)]   # [N, T, 2]
        acc += np.einsum("nta,nsa->ts", chosen, chosen)
        count += n
    c = acc / max(count, 1)
    d = np.sqrt(np.diag(c))
    r = c / d[:, None] / d[None, :]
    r = 0.5 * (r + r.T)
    np.fill_diagonal(r, 1.0)
    return r
