"""The two-packing exponential tilt as a plain logistic regression (the hot path of ``analyze``).

With two packings the softmax model of :mod:`._softmax` is a logistic
regression of "from p" on G with log-odds c - delta_alpha G. The same
maximum likelihood and the same cluster-robust sandwich, written for two
parameters: a 2 x 2 Newton step per iteration instead of the general
(2P - 2)-parameter machinery, about twenty times faster per fit.
"""
from __future__ import annotations

import numpy as np

from ._common import InsufficientDataError

__all__ = ["tilt_fit"]

_MAX_ITER = 200


def _loglik(t, y):
    """sum_i [y_i t_i - log(1 + e^{t_i})], stable for large |t|."""
    return float(y @ t - np.sum(np.logaddexp(0.0, t)))


def tilt_fit(xq, xp, lq, lp):
    """MLE of log P(p | G) / P(q | G) = c - d G and the cluster-robust error of d.

    ``xq``, ``xp``: validated samples; ``lq``, ``lp``: their block labels
    (0..n-1). Returns ``(d, d_err, c)``: d = alpha_p - alpha_q.
    """
    g = np.concatenate([xq, xp])
    y = np.concatenate([np.zeros(xq.size), np.ones(xp.size)])
    mu, scale = g.mean(), g.std()
    z = (g - mu) / scale  # standardised: a well-conditioned 2 x 2 information whatever the units
    theta = np.array([np.log(xp.size / xq.size), 0.0])
    t = theta[0] + theta[1] * z
    loglik = _loglik(t, y)
    for _ in range(_MAX_ITER):
        pi = 0.5 * (1.0 + np.tanh(0.5 * t))  # the logistic function, overflow-free
        r = y - pi
        grad = np.array([r.sum(), r @ z])
        w = pi * (1.0 - pi)
        wz = w * z
        info = np.array([[w.sum(), wz.sum()], [wz.sum(), wz @ z]])
        try:
            step = np.linalg.solve(info, grad)
        except np.linalg.LinAlgError:
            raise InsufficientDataError("the tilt fit is singular: the packings' samples barely overlap") from None
        if not float(grad @ step) > 1e-12:  # Newton decrement: distance to the optimum in units of the errors
            break
        s = 1.0
        while True:
            new_theta = theta + s * step
            new_t = new_theta[0] + new_theta[1] * z
            new = _loglik(new_t, y)
            if new >= loglik - 1e-12 * abs(loglik) or s < 1e-10:
                break
            s *= 0.5
        theta, t, loglik = new_theta, new_t, new
    else:
        raise InsufficientDataError(f"the tilt fit did not converge in {_MAX_ITER} Newton steps: "
                                    "the packings' samples are nearly separable in G")
    pi = 0.5 * (1.0 + np.tanh(0.5 * t))
    w = pi * (1.0 - pi)
    wz = w * z
    info = np.array([[w.sum(), wz.sum()], [wz.sum(), wz @ z]])
    r = y - pi
    # cluster sums of the scores (r, r z), centred within each packing (the sample sizes are fixed by design)
    meat = np.zeros((2, 2))
    for lab, rows in ((lq, slice(0, xq.size)), (lp, slice(xq.size, g.size))):
        n_in = int(lab.max()) + 1
        if n_in < 2:
            raise InsufficientDataError("a packing has a single block: the cluster-robust variance needs "
                                        "at least 2 blocks per packing")
        s0 = np.bincount(lab, weights=r[rows], minlength=n_in)
        s1 = np.bincount(lab, weights=(r * z)[rows], minlength=n_in)
        u = np.stack([s0 - s0.mean(), s1 - s1.mean()], axis=1)
        meat += (n_in / (n_in - 1.0)) * (u.T @ u)
    bread = np.linalg.inv(info)
    cov = bread @ meat @ bread
    d = -theta[1] / scale
    return float(d), float(np.sqrt(cov[1, 1]) / scale), float(theta[0] + d * mu)
