"""The exponential-tilt fit with no bins: multinomial logistic regression on G.

Under the canonical hypothesis P_p(G) = Omega(G) exp(-alpha_p G) / Z(alpha_p)
with one shared Omega, the probability that a sample at G comes from packing p,
given that it comes from one of the P packings, is a softmax that Omega drops
out of:

    pi_p(G) = exp(eta_p - alpha_p G) / sum_q exp(eta_q - alpha_q G),
    eta_p = log(n_p / Z(alpha_p)).

The conditional log-likelihood sum_i log pi_{c_i}(G_i) is concave; it is
maximised by Newton's method with a backtracking line search, the Hessian
from matrix products over the samples. The gauge eta_ref = alpha_ref = 0
removes the one free constant. The covariance is the cluster-robust sandwich
H^-1 M H^-1 of the same fit, with the block labels as clusters and the
packings as strata (each packing's sample size is fixed by design, so the
cluster scores are centred within their packing).

Used by :func:`granograph.stats.delta_alpha_tilt` (two packings) and
:func:`granograph.stats.alphas_joint` (a group).
"""
from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.linalg import blas
from scipy.sparse.csgraph import connected_components

from ._common import InsufficientDataError

__all__ = ["overlap_components", "softmax_fit", "softmax_fit_covariates"]

_MAX_ITER = 200
_GROUPS = 512


def overlap_components(samples) -> np.ndarray:
    """Component label of each packing in the graph of strict overlaps.

    p and q overlap when min_p < max_q and min_q < max_p. The MLE of the
    softmax fit is finite exactly when this graph is connected: a linear
    log-odds that does not lose likelihood must vanish between two packings
    that overlap, so on a connected graph no direction of the parameters
    improves the fit without bound (no separation).
    """
    lo = np.array([s.min() for s in samples])
    hi = np.array([s.max() for s in samples])
    adj = (lo[:, None] < hi[None, :]) & (lo[None, :] < hi[:, None])
    return connected_components(sparse.csr_matrix(adj), directed=False)[1]


def _softmax(s):
    """Row-wise log-sum-exp and softmax of the (N, P) scores, one exp per entry."""
    top = s.max(axis=1, keepdims=True)
    e = np.exp(s - top)
    tot = e.sum(axis=1, keepdims=True)
    return (top + np.log(tot))[:, 0], e / tot


def _information(pi, weights, free):
    """-d2l/dtheta2 = [[D(1), D(z)], [D(z), D(z^2)]] over the free classes, D(a) = diag(pi^T a) - (a pi)^T pi.

    ``weights`` = (w1, wz, wzz) per row of ``pi``: the multiplicity of the row and its sums of z and z^2.
    """
    blocks = []
    for w in weights:
        d = np.diag(w @ pi) - (pi * w[:, None]).T @ pi
        blocks.append(d[np.ix_(free, free)])
    return np.block([[blocks[0], blocks[1]], [blocks[1], blocks[2]]])


def _gram(a):
    """a^T a of a C-contiguous (n, k) block, by a symmetric rank-k update (half the work of a product)."""
    upper = blas.dsyrk(1.0, a.T, trans=0)
    return upper + np.triu(upper, 1).T


def _cluster_offsets(blocks):
    """Cluster number of every pooled sample (packing after packing) and the first cluster of each packing."""
    offsets = np.concatenate([[0], np.cumsum([int(b.max()) + 1 for b in blocks])])
    cluster = np.concatenate([b + offsets[p] for p, b in enumerate(blocks)])
    n_in = np.diff(offsets)
    if np.any(n_in < 2):
        bad = int(np.flatnonzero(n_in < 2)[0])
        raise InsufficientDataError(f"packing {bad} has a single block: the cluster-robust variance needs "
                                    "at least 2 blocks per packing")
    return cluster, offsets


def _cluster_meat(per_sample, cluster, offsets):
    """sum_g n_s / (n_s - 1) (S_g - mean_s S)(S_g - mean_s S)^T over the clusters g of every packing s.

    ``per_sample`` (N, k): the score of every sample; ``cluster`` (N,) its
    cluster, numbered packing after packing from ``offsets``. The cluster
    scores are centred within their packing: its sample size is fixed by
    design, so its mean score is not noise.
    """
    n_clusters = int(offsets[-1])
    n = per_sample.shape[0]
    n_in = np.diff(offsets).astype(np.float64)
    member = sparse.csr_matrix((np.ones(n), (cluster, np.arange(n))), shape=(n_clusters, n))
    per_cluster = member @ per_sample
    stratum = np.repeat(np.arange(n_in.size), np.diff(offsets))
    means = np.add.reduceat(per_cluster, offsets[:-1], axis=0) / n_in[:, None]
    centred = (per_cluster - means[stratum]) * np.sqrt(n_in / (n_in - 1.0))[stratum, None]
    return centred.T @ centred


def softmax_fit_covariates(samples, blocks, reference: int = 0):
    """The softmax model with several covariates: pi_p(x) = exp(eta_p - alpha_p . x) / sum_q exp(eta_q - alpha_q . x).

    ``samples``: a list of validated (n_p, k) arrays (one column per
    covariate, e.g. Gamma_m and the tile area A_m), whose overlap graph in
    the first covariate is connected; ``blocks``: each packing's labels.
    Returns ``(alpha (P, k), eta (P,), cov (P k, P k), loglik)`` in the
    gauge alpha[reference] = eta[reference] = 0; ``cov`` is ordered
    covariate by covariate (``alpha[:, 0]`` of every packing, then
    ``alpha[:, 1]``, ...).

    The same likelihood, Newton iteration and cluster-robust sandwich as
    :func:`softmax_fit` (which, for one covariate, adds a compressed
    Hessian), with the information summed over the samples exactly: per
    pair of columns (j, l) of x = (1, z_1 .. z_k), the block
    diag(pi^T (x_j x_l)) - (x_j x_l pi)^T pi over the free packings.
    """
    n_pk = len(samples)
    k = samples[0].shape[1]
    sizes = np.array([s.shape[0] for s in samples])
    c = np.concatenate(samples)
    cls = np.repeat(np.arange(n_pk), sizes)
    mu, scale = c.mean(axis=0), c.std(axis=0)
    if np.any(scale == 0):
        raise InsufficientDataError("a covariate takes one value in every packing: its tilt is not identified")
    x = np.empty((c.shape[0], k + 1))
    x[:, 0] = 1.0
    x[:, 1:] = (c - mu) / scale
    free = np.flatnonzero(np.arange(n_pk) != reference)
    nf = free.size
    cluster, offsets = _cluster_offsets(blocks)
    onehot = np.zeros((c.shape[0], n_pk))
    onehot[np.arange(c.shape[0]), cls] = 1.0
    observed = (onehot.T @ x)[free].T.reshape(-1)  # sum over each free packing's samples of x, column by column
    pairs = [(j, jj) for j in range(k + 1) for jj in range(j, k + 1)]
    products = {jl: x[:, jl[0]] * x[:, jl[1]] for jl in pairs}

    def unpack(theta):
        coef = np.zeros((k + 1, n_pk))
        coef[:, free] = theta.reshape(k + 1, nf)
        return coef

    def evaluate(theta):
        scores = x @ unpack(theta)
        lse, pi = _softmax(scores)
        loglik = float(scores[np.arange(c.shape[0]), cls].sum() - lse.sum())
        fitted = (pi[:, free].T @ x).T.reshape(-1)
        return loglik, observed - fitted, pi

    def information(pi):
        pf = pi[:, free]
        info = np.empty(((k + 1) * nf, (k + 1) * nf))
        for j, jj in pairs:
            w = products[(j, jj)]
            d = np.diag(w @ pf) - (pf * w[:, None]).T @ pf
            info[j * nf:(j + 1) * nf, jj * nf:(jj + 1) * nf] = d
            info[jj * nf:(jj + 1) * nf, j * nf:(j + 1) * nf] = d.T
        return info

    theta = np.zeros((k + 1) * nf)
    theta[:nf] = np.log(sizes[free] / sizes[reference])
    loglik, grad, pi = evaluate(theta)
    for _ in range(_MAX_ITER):
        try:
            step = np.linalg.solve(information(pi), grad)
        except np.linalg.LinAlgError:
            raise InsufficientDataError("the tilt fit is singular: the packings' samples barely overlap") from None
        if not float(grad @ step) > 1e-12:
            break
        t = 1.0
        while True:
            new = evaluate(theta + t * step)
            if new[0] >= loglik - 1e-12 * abs(loglik) or t < 1e-10:
                break
            t *= 0.5
        theta = theta + t * step
        loglik, grad, pi = new
    else:
        raise InsufficientDataError(f"the tilt fit did not converge in {_MAX_ITER} Newton steps: "
                                    "the packings' samples are nearly separable")
    info = information(pi)
    resid = onehot[:, free] - pi[:, free]
    per_sample = np.concatenate([resid * x[:, [j]] for j in range(k + 1)], axis=1)
    meat = _cluster_meat(per_sample, cluster, offsets)
    bread = np.linalg.inv(info)
    cov_theta = bread @ meat @ bread
    coef = unpack(theta)
    alpha = -(coef[1:] / scale[:, None]).T  # (P, k)
    eta = coef[0] - (coef[1:] * (mu / scale)[:, None]).sum(axis=0)
    cov = np.zeros((k * n_pk, k * n_pk))
    for j in range(k):
        for jj in range(k):
            block = cov_theta[(j + 1) * nf:(j + 2) * nf, (jj + 1) * nf:(jj + 2) * nf] / (scale[j] * scale[jj])
            cov[np.ix_(j * n_pk + free, jj * n_pk + free)] = block
    return alpha, eta, cov, loglik


def softmax_fit(samples, blocks, reference: int = 0):
    """Fit the softmax model to ``samples`` (a list of validated 1-D arrays whose overlap graph is connected).

    ``blocks`` holds each packing's labels 0..n_blocks-1. Returns ``(alpha (P,),
    eta (P,), cov (P, P) of alpha, loglik)`` in the gauge alpha[reference] =
    eta[reference] = 0.

    Newton's method with the exact gradient and a compressed Hessian: the
    Hessian depends on the samples only through their G, so the sorted samples
    are summarised in at most ``_GROUPS`` groups of equal count (the softmax at
    the group mean). That changes the steps, not the fixed point (the gradient
    is exact); it is first iterated to convergence on the compressed
    likelihood, whose cost does not grow with N, then polished on the exact
    one. The sandwich at the optimum uses the exact Hessian.
    """
    n_pk = len(samples)
    sizes = np.array([s.size for s in samples])
    g = np.concatenate(samples)
    cls = np.repeat(np.arange(n_pk), sizes)
    # standardised G: the Hessian is well conditioned whatever the units of Gamma_m
    mu, scale = g.mean(), g.std()
    z = (g - mu) / scale
    free = np.flatnonzero(np.arange(n_pk) != reference)
    nf = free.size
    sum_z = np.bincount(cls, weights=z, minlength=n_pk)
    cluster, offsets = _cluster_offsets(blocks)
    n_in = np.diff(offsets).astype(np.float64)

    zs = np.sort(z)
    cuts = np.unique(np.linspace(0, z.size, min(z.size, _GROUPS) + 1).astype(np.int64))
    w1 = np.diff(cuts).astype(np.float64)
    wz = np.add.reduceat(zs, cuts[:-1])
    zbar = wz / w1
    group_w = (w1, wz, w1 * zbar * zbar)  # the compressed likelihood's own Hessian weights

    def unpack(theta):
        eta = np.zeros(n_pk)
        beta = np.zeros(n_pk)
        eta[free], beta[free] = theta[:nf], theta[nf:]
        return eta, beta

    def evaluate(theta, exact):
        """log-likelihood, gradient, (compressed) information and, when exact, the softmax at theta."""
        eta, beta = unpack(theta)
        linear = sizes @ eta + sum_z @ beta  # sum_i s_{c_i}(z_i): exact in both likelihoods
        lse_g, pi_g = _softmax(eta[None, :] + zbar[:, None] * beta[None, :])
        info = _information(pi_g, group_w, free)
        pi = None
        if exact:
            lse, pi = _softmax(eta[None, :] + z[:, None] * beta[None, :])
            loglik, fitted = linear - lse.sum(), np.concatenate([pi.sum(axis=0), z @ pi])
        else:
            loglik, fitted = linear - w1 @ lse_g, np.concatenate([w1 @ pi_g, wz @ pi_g])
        grad = np.concatenate([sizes, sum_z]) - fitted
        return float(loglik), np.concatenate([grad[:n_pk][free], grad[n_pk:][free]]), info, pi

    theta = np.concatenate([np.log(sizes[free] / sizes[reference]), np.zeros(nf)])
    for exact in (False, True):
        loglik, grad, info, pi = evaluate(theta, exact)
        for _ in range(_MAX_ITER):
            try:
                step = np.linalg.solve(info, grad)
            except np.linalg.LinAlgError:
                raise InsufficientDataError("the tilt fit is singular: the packings' samples barely overlap") from None
            decrement = float(grad @ step)
            # the Newton decrement is (theta - theta_hat)^T I (theta - theta_hat): distance in units of the errors
            if not decrement > 1e-12:
                break
            t = 1.0
            while True:
                new = evaluate(theta + t * step, exact)
                if new[0] >= loglik - 1e-12 * abs(loglik) or t < 1e-10:
                    break
                t *= 0.5
            theta = theta + t * step
            loglik, grad, info, pi = new
        else:
            if exact:
                raise InsufficientDataError(f"the tilt fit did not converge in {_MAX_ITER} Newton steps: "
                                            "the packings' samples are nearly separable in G")
    eta, beta = unpack(theta)

    # Exact information and cluster-robust meat. Per sample, with x_i = (1, z_i), q_i = pi_i (x) x_i and
    # f_i = e_{c_i} (x) x_i (zero for the reference packing), the score is u_i = f_i - q_i and the
    # information is sum_i [diag(pi_i) (x) x_i x_i^T - q_i q_i^T]; the Gram matrices of q, one per packing,
    # serve both.
    pf = pi[:, free]
    q = np.concatenate([pf, pf * z[:, None]], axis=1)
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    rows = [slice(bounds[k], bounds[k + 1]) for k in range(n_pk)]
    grams = [_gram(q[r]) for r in rows]
    d1, dz, dzz = pf.sum(axis=0), z @ pf, (z * z) @ pf
    info = np.block([[np.diag(d1), np.diag(dz)], [np.diag(dz), np.diag(dzz)]]) - sum(grams)
    col = np.full(n_pk, -1)
    col[free] = np.arange(nf)
    factor = n_in / (n_in - 1.0)  # small-sample correction of the variance of a sum of n_in clusters
    meat = np.zeros_like(info)
    if int(offsets[-1]) == g.size:  # every sample its own cluster: the meat from the same Gram matrices
        for k, r in enumerate(rows):
            uu = grams[k].copy()
            u_sum = -q[r].sum(axis=0)
            if k != reference:
                idx = [col[k], nf + col[k]]
                zk = z[r]
                fq = np.stack([q[r].sum(axis=0), zk @ q[r]])
                uu[idx, :] -= fq
                uu[:, idx] -= fq.T
                uu[np.ix_(idx, idx)] += [[sizes[k], zk.sum()], [zk.sum(), zk @ zk]]
                u_sum[idx] += [sizes[k], zk.sum()]
            meat += factor[k] * (uu - np.outer(u_sum, u_sum) / sizes[k])
    else:  # cluster sums of the scores, centred within each packing
        per_sample = -q
        mine = np.flatnonzero(cls != reference)
        per_sample[mine, col[cls[mine]]] += 1.0
        per_sample[mine, nf + col[cls[mine]]] += z[mine]
        meat = _cluster_meat(per_sample, cluster, offsets)
    bread = np.linalg.inv(info)
    cov_theta = bread @ meat @ bread

    # back to G: eta' + beta' (G - mu) / scale = (eta' - beta' mu / scale) - alpha G
    alpha = -beta / scale
    eta = eta - beta * mu / scale
    cov = np.zeros((n_pk, n_pk))
    cov[np.ix_(free, free)] = cov_theta[nf:, nf:] / scale**2
    return alpha, eta, cov, loglik
