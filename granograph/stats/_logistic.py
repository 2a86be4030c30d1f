"""The two-packing exponential tilt as a plain logistic regression (the hot path of ``analyze``).

With two packings the softmax model of :mod:`._softmax` is a logistic
regression of "from p" on the covariates (G, or G and the tile area A) with
log-odds c - sum_j delta_j x_j. The same maximum likelihood and the same
cluster-robust sandwich, written for a handful of parameters: a (k+1) x (k+1)
Newton step per iteration instead of the general multinomial machinery,
which costs more per fit (the two timed with ``benchmarks/bench_tilt.py``:
docs/stats.md, "Tilt (no bins)").
"""
from __future__ import annotations

import numpy as np

from ._common import InsufficientDataError

__all__ = ["tilt_fit", "logistic_fit"]

_MAX_ITER = 200


def _loglik(t, y):
    """sum_i [y_i t_i - log(1 + e^{t_i})], stable for large |t|."""
    return float(y @ t - np.sum(np.logaddexp(0.0, t)))


def logistic_fit(xq, xp, lq, lp):
    """MLE of log P(p | x) / P(q | x) = c - sum_j d_j x_j and the cluster-robust covariance of (c, d).

    ``xq`` (n_q, k), ``xp`` (n_p, k): validated covariates of the two
    packings; ``lq``, ``lp``: their block labels (0..n-1). Returns
    ``(d (k,), cov_d (k, k), c, loglik)``: d_j = alpha_j,p - alpha_j,q.
    The covariates are standardised for the fit (a well-conditioned
    information whatever their units) and the results transformed back.
    """
    x = np.concatenate([xq, xp])
    n, k = x.shape
    y = np.concatenate([np.zeros(xq.shape[0]), np.ones(xp.shape[0])])
    mu, scale = x.mean(axis=0), x.std(axis=0)
    if np.any(scale == 0):
        raise InsufficientDataError("a covariate takes one value in both packings: its tilt is not identified")
    # one row per column of the design (1, z_1 .. z_k): contiguous rows, products as BLAS calls
    design = np.empty((k + 1, n))
    design[0] = 1.0
    design[1:] = ((x - mu) / scale).T
    theta = np.zeros(k + 1)
    theta[0] = np.log(xp.shape[0] / xq.shape[0])
    t = theta @ design
    loglik = _loglik(t, y)

    def information(t):
        pi = 0.5 * (1.0 + np.tanh(0.5 * t))  # the logistic function, overflow-free
        return pi, (design * (pi * (1.0 - pi))) @ design.T

    for _ in range(_MAX_ITER):
        pi, info = information(t)
        grad = design @ (y - pi)
        try:
            step = np.linalg.solve(info, grad)
        except np.linalg.LinAlgError:
            raise InsufficientDataError("the tilt fit is singular: the packings' samples barely overlap") from None
        if not float(grad @ step) > 1e-12:  # Newton decrement: distance to the optimum in units of the errors
            break
        s = 1.0
        while True:
            new_theta = theta + s * step
            new_t = new_theta @ design
            new = _loglik(new_t, y)
            if new >= loglik - 1e-12 * abs(loglik) or s < 1e-10:
                break
            s *= 0.5
        theta, t, loglik = new_theta, new_t, new
    else:
        raise InsufficientDataError(f"the tilt fit did not converge in {_MAX_ITER} Newton steps: "
                                    "the packings' samples are nearly separable")
    pi, info = information(t)
    score = design * (y - pi)
    # cluster sums of the scores, centred within each packing (the sample sizes are fixed by design)
    meat = np.zeros((k + 1, k + 1))
    for lab, rows in ((lq, slice(0, xq.shape[0])), (lp, slice(xq.shape[0], n))):
        n_in = int(lab.max()) + 1
        if n_in < 2:
            raise InsufficientDataError("a packing has a single block: the cluster-robust variance needs "
                                        "at least 2 blocks per packing")
        u = np.stack([np.bincount(lab, weights=score[j, rows], minlength=n_in) for j in range(k + 1)], axis=1)
        u -= u.mean(axis=0)
        meat += (n_in / (n_in - 1.0)) * (u.T @ u)
    bread = np.linalg.inv(info)
    cov = bread @ meat @ bread
    d = -theta[1:] / scale
    cov_d = cov[1:, 1:] / np.outer(scale, scale)
    return d, cov_d, float(theta[0] + d @ mu), loglik


def tilt_fit(xq, xp, lq, lp):
    """MLE of log P(p | G) / P(q | G) = c - d G and the cluster-robust error of d.

    ``xq``, ``xp``: validated samples; ``lq``, ``lp``: their block labels
    (0..n-1). Returns ``(d, d_err, c)``: d = alpha_p - alpha_q.
    """
    d, cov, c, _ = logistic_fit(xq[:, None], xp[:, None], lq, lp)
    return float(d[0]), float(np.sqrt(cov[0, 0])), c
