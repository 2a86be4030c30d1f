"""alpha of every packing of a group, and the equation of state alpha(Gamma_N) (DESIGN §7).

alpha is known only up to one constant (only differences enter P_p / P_q):
the results fix the gauge alpha[reference] = 0. Two estimators: least squares
over a graph of pairwise delta_alpha (:func:`alphas_from_pairs`), and one joint
fit with no bins over all packings (:func:`alphas_joint`, multinomial logistic
regression on G, pymbar-like: one shared Omega, uncertainties from the same
fit). :func:`fit_alpha_gamma` fits alpha_p = C + b n_p / Gamma_N,p.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components

from .._value import FrozenValue
from ..packing import _int_array, _int_value
from ._common import InsufficientDataError, ValidationError, frozen, label_list, sample_list
from ._softmax import overlap_components, softmax_fit

__all__ = ["Alphas", "AlphaGammaFit", "alphas_from_pairs", "alphas_joint", "fit_alpha_gamma"]


@dataclass(frozen=True, eq=False)
class Alphas(FrozenValue):
    """alpha of each packing of a group, up to one constant.

    Attributes
    ----------
    alpha : (P,) float64
        alpha_p - alpha_reference (1 / Gamma); NaN outside the connected set.
    err : (P,) float64
        Standard errors (0 for the reference, NaN outside the connected set).
    cov : (P, P) float64
        Covariance of ``alpha`` in this gauge (zero row and column for the
        reference, NaN outside the connected set).
    reference : int
        The packing with alpha = 0: the first packing of the connected set.
    method : str
        ``"pairs"`` or ``"joint"``.
    connected : (P,) bool
        Packings whose alpha is determined: the largest connected component
        of the pair graph (``"pairs"``) or of the graph of overlapping samples
        (``"joint"``).
    """

    alpha: np.ndarray
    err: np.ndarray
    cov: np.ndarray
    reference: int
    method: str
    connected: np.ndarray


def _largest(labels_: np.ndarray) -> np.ndarray:
    """Mask of the largest component (ties: the one with the smallest member)."""
    sizes = np.bincount(labels_)
    best = int(np.flatnonzero(sizes == sizes.max())[0]) if sizes.size else 0
    # components are labelled in order of their first member, so the first of the largest wins ties
    return labels_ == best


def _joint_members(arrays, blocks):
    """Block labels per packing and the packings of the largest overlap component, for a joint fit.

    Raises InsufficientDataError for a group of one packing or one without two overlapping packings.
    """
    if len(arrays) < 2:
        raise InsufficientDataError("a group of one packing: alpha differences need at least two")
    labs = label_list(blocks, [a.size for a in arrays])
    members = np.flatnonzero(_largest(overlap_components(arrays)))
    if members.size < 2:
        raise InsufficientDataError("no two packings of the group have overlapping samples")
    return labs, members


def _gauge_result(n, members, reference, alpha_sub, cov_sub, method) -> Alphas:
    """Embed the fit of the ``members`` into P packings: NaN for the others."""
    alpha = np.full(n, np.nan)
    cov = np.full((n, n), np.nan)
    alpha[members] = alpha_sub
    cov[np.ix_(members, members)] = cov_sub
    err = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    connected = np.zeros(n, dtype=bool)
    connected[members] = True
    return Alphas(frozen(alpha), frozen(err), frozen(cov), int(reference), method, frozen(connected, np.bool_))


def alphas_from_pairs(n_packings: int, pairs, delta, err, *, delta_cov=None) -> Alphas:
    """alpha_p up to one constant from pairwise delta_alpha, by weighted least squares on the pair graph.

    Minimises sum_k [(alpha_{p_k} - alpha_{q_k} - delta_k) / err_k]^2 with
    alpha_reference = 0, where the reference is the first packing of the
    largest connected component of the graph of pairs; packings outside that
    component are NaN and ``connected`` False. ``cov`` is (A^T W A)^-1 of the
    design matrix A with W = diag(1 / err^2): that assumes the pair estimates
    are independent. Estimates from pairs that share a packing are not
    (the packing's samples enter both), and then ``cov`` is too small; pass
    their covariance as ``delta_cov`` (generalised least squares,
    W = delta_cov^-1, e.g. from a joint bootstrap), or use
    :func:`alphas_joint`, one fit with consistent errors.

    Parameters
    ----------
    n_packings : int
        P.
    pairs : (K, 2) int array
        (p, q) of each estimate, 0 <= p, q < P, p != q.
    delta : (K,) array
        alpha_p - alpha_q.
    err : (K,) array
        Standard errors of ``delta`` (> 0).
    delta_cov : (K, K) array, optional
        Full covariance of ``delta`` (positive definite); replaces ``err``
        in the weights when given.

    Returns
    -------
    Alphas
        ``method="pairs"``.

    Raises
    ------
    InsufficientDataError
        No pairs.

    Examples
    --------
    >>> from granograph.stats import alphas_from_pairs
    >>> res = alphas_from_pairs(4, [[1, 0], [2, 1], [2, 0]], [1.0, 1.0, 2.0], [0.1, 0.1, 0.1])
    >>> res.alpha[:3].round(6).tolist(), res.connected.tolist()
    ([0.0, 1.0, 2.0], [True, True, True, False])
    """
    n = _int_value(n_packings, "n_packings")
    if n < 1:
        raise ValidationError(f"n_packings must be >= 1, got {n_packings!r}")
    pr = _int_array(pairs, "pairs")
    if pr.size == 0:
        raise InsufficientDataError("no pairs: alpha is not determined")
    if pr.ndim != 2 or pr.shape[1] != 2:
        raise ValidationError(f"pairs must have shape (K, 2), got {pr.shape}")
    k = pr.shape[0]
    d = np.asarray(delta, dtype=np.float64)
    s = np.asarray(err, dtype=np.float64)
    for name, v in (("delta", d), ("err", s)):
        if v.shape != (k,):
            raise ValidationError(f"{name} must have shape ({k},), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValidationError(f"{name} must be finite")
    if not np.all(s > 0):
        raise ValidationError("err must be > 0")
    if pr.min() < 0 or pr.max() >= n:
        raise ValidationError(f"pairs must index packings 0..{n - 1}")
    if np.any(pr[:, 0] == pr[:, 1]):
        raise ValidationError("pairs must join two different packings")
    graph = sparse.csr_matrix((np.ones(k), (pr[:, 0], pr[:, 1])), shape=(n, n))
    members = np.flatnonzero(_largest(connected_components(graph, directed=False)[1]))
    reference = int(members[0])
    use = np.isin(pr[:, 0], members)  # a pair is inside the component or wholly outside it
    col = np.full(n, -1)
    free = members[1:]
    col[free] = np.arange(free.size)
    a = np.zeros((int(use.sum()), free.size))
    rows = np.arange(a.shape[0])
    for side, sign in ((0, 1.0), (1, -1.0)):
        c = col[pr[use, side]]
        a[rows[c >= 0], c[c >= 0]] = sign
    if delta_cov is None:
        weight = np.diag(1.0 / s[use] ** 2)
    else:
        dc = np.asarray(delta_cov, dtype=np.float64)
        if dc.shape != (k, k) or not np.all(np.isfinite(dc)):
            raise ValidationError(f"delta_cov must be a finite ({k}, {k}) array, got shape {dc.shape}")
        try:
            weight = np.linalg.inv(np.linalg.cholesky(dc[np.ix_(use, use)]))
        except np.linalg.LinAlgError:
            raise ValidationError("delta_cov must be positive definite") from None
        weight = weight.T @ weight
    normal = a.T @ weight @ a
    cov_free = np.linalg.inv(normal)
    alpha_free = cov_free @ (a.T @ (weight @ d[use]))
    alpha_sub = np.concatenate([[0.0], alpha_free])
    cov_sub = np.zeros((members.size, members.size))
    cov_sub[1:, 1:] = cov_free
    return _gauge_result(n, members, reference, alpha_sub, cov_sub, "pairs")


def alphas_joint(samples, *, blocks=None) -> Alphas:
    """alpha_p of all packings of a group in one fit with no bins (multinomial logistic regression on G).

    Assumes one density of states Omega for the whole group. Then the
    probability that a pooled sample at G comes from packing p is

        pi_p(G) = exp(eta_p - alpha_p G) / sum_q exp(eta_q - alpha_q G),

    exactly, with class intercepts eta_p = log(n_p / Z(alpha_p)). (eta,
    alpha) maximise the conditional log-likelihood sum_i log pi_{c_i}(G_i) by
    Newton's method (vectorised: the Hessian from matrix products over the
    samples). ``cov`` is the cluster-robust sandwich covariance of the same
    fit, the blocks of each packing as clusters (centred within each packing,
    whose sample size is fixed by design); blocks=None treats every sample
    as its own cluster.

    Separation: packings p and q overlap when min_p < max_q and min_q < max_p.
    The MLE is finite exactly when the graph of overlaps is connected; the fit
    is made on its largest component, and packings outside it are NaN with
    ``connected`` False. The gauge is alpha[reference] = 0 with reference
    the first packing of that component (0 when all overlap).

    Parameters
    ----------
    samples : sequence of (n_p,) arrays
        Gamma_m samples of each packing, P >= 2.
    blocks : sequence of (n_p,) int arrays, optional
        Block labels per packing (each packing needs at least 2 blocks).

    Returns
    -------
    Alphas
        ``method="joint"``.

    Raises
    ------
    InsufficientDataError
        Fewer than 2 packings, an empty sample, no two packings that overlap,
        a packing with a single block.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import alphas_joint
    >>> rng = np.random.default_rng(0)
    >>> true = np.array([1.0, 1.2, 1.4])
    >>> res = alphas_joint([rng.gamma(8.0, 1 / a, 2000) for a in true])
    >>> bool(np.all(np.abs(res.alpha - (true - true[0])) < 4 * res.err + 1e-12)), res.reference
    (True, 0)
    """
    arrays = sample_list(samples)
    labs, members = _joint_members(arrays, blocks)
    alpha_sub, _, cov_sub, _ = softmax_fit([arrays[p] for p in members], [labs[p] for p in members], reference=0)
    return _gauge_result(len(arrays), members, int(members[0]), alpha_sub, cov_sub, "joint")


@dataclass(frozen=True, eq=False)
class AlphaGammaFit(FrozenValue):
    """The equation of state alpha_p = C + b u_p, u_p = n_p / Gamma_N,p.

    Attributes
    ----------
    b, b_err : float
        Slope and its standard error (gauge-free: from alpha differences).
    C, C_err : float
        Intercept in the gauge of ``anchor`` (NaN without an anchor).
    u : (P,) float64
        n_p / Gamma_N,p.
    alpha : (P,) float64
        The alphas used: shifted onto the anchor when one is given, as given
        otherwise.
    chi2 : float
        Generalised chi-square of the differences about the fitted line.
    dof : int
        Differences minus 1.
    used : (P,) bool
        Packings with a finite alpha.
    """

    b: float
    b_err: float
    C: float
    C_err: float
    u: np.ndarray
    alpha: np.ndarray
    chi2: float
    dof: int
    used: np.ndarray


def fit_alpha_gamma(alpha, cov, n, gamma_n, *, anchor=None, anchor_err=None) -> AlphaGammaFit:
    """Fit alpha_p = C + b u_p with u_p = n_p / Gamma_N,p, alpha known up to one constant.

    b: alpha carries an arbitrary constant, so b comes from the differences
    d_p = alpha_p - alpha_r (r the first packing with a finite alpha), whose
    covariance S = L cov L^T (L the difference operator) does not depend on
    the gauge: generalised least squares of d = b (u - u_r),

        b = x^T S^-1 d / x^T S^-1 x,  b_err = (x^T S^-1 x)^-1/2,  x = u - u_r.

    C needs an absolute value of alpha, which ratios of distributions cannot
    give. ``anchor`` supplies it: absolute alpha per packing from the scaling
    form (a_p n_p / Gamma_N,p, see :func:`fit_gamma_law`). It is used only to
    fix the constant: alpha is shifted so that the weighted mean of
    alpha - anchor is 0 (weights 1 / anchor_err^2, or equal), and then
    C = weighted mean of (alpha - b u) in that gauge, which equals the weighted
    mean of (anchor - b u). C_err combines the spread of the anchors about the
    line (from ``anchor_err`` when given, else from their scatter, with P - 1
    degrees of freedom) with b_err. Anchors that are NaN are left out; with no
    finite anchor (or ``anchor=None``) C and C_err are NaN and alpha keeps its
    gauge, and one anchor without ``anchor_err`` gives C with a NaN C_err.

    Parameters
    ----------
    alpha : (P,) array
        alpha in any gauge (:class:`Alphas`.alpha); NaN entries are left out.
    cov : (P, P) array
        Its covariance (:class:`Alphas`.cov).
    n : (P,) array
        Non-rattler count N' of each packing.
    gamma_n : (P,) array
        Total virial Gamma_N of each packing (> 0).
    anchor : (P,) array, optional
        Absolute alpha of each packing (NaN: none for that packing).
    anchor_err : (P,) array, optional
        Standard errors of ``anchor`` (> 0).

    Returns
    -------
    AlphaGammaFit

    Raises
    ------
    InsufficientDataError
        Fewer than two packings with a finite alpha, or all u equal.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import fit_alpha_gamma
    >>> u = np.array([1.0, 2.0, 4.0])
    >>> alpha = 0.5 * u - 0.5          # alpha_true = 0.3 + 0.5 u in the gauge alpha[0] = 0
    >>> cov = np.diag([0.0, 1e-4, 1e-4])
    >>> fit = fit_alpha_gamma(alpha, cov, 1000 * u, np.full(3, 1000.0), anchor=0.3 + 0.5 * u)
    >>> round(fit.b, 6), round(fit.C, 6)
    (0.5, 0.3)
    """
    a = np.asarray(alpha, dtype=np.float64)
    if a.ndim != 1 or a.size == 0:
        raise ValidationError(f"alpha must be a non-empty 1-D array, got shape {a.shape}")
    p = a.size
    c = np.asarray(cov, dtype=np.float64)
    if c.shape != (p, p):
        raise ValidationError(f"cov must have shape ({p}, {p}), got {c.shape}")
    nn = np.asarray(n, dtype=np.float64)
    gn = np.asarray(gamma_n, dtype=np.float64)
    for name, v in (("n", nn), ("gamma_n", gn)):
        if v.shape != (p,):
            raise ValidationError(f"{name} must have shape ({p},), got {v.shape}")
        if not np.all(np.isfinite(v) & (v > 0)):
            raise ValidationError(f"{name} must be finite and > 0")
    u = nn / gn
    used = np.isfinite(a)
    idx = np.flatnonzero(used)
    if idx.size < 2:
        raise InsufficientDataError(f"{idx.size} packings with a finite alpha: b needs at least two")
    sub = c[np.ix_(idx, idx)]
    if not np.all(np.isfinite(sub)):
        raise ValidationError("cov must be finite where alpha is")
    x = u[idx[1:]] - u[idx[0]]
    if not np.any(x != 0):
        raise InsufficientDataError("all packings have the same n / gamma_n: b is not determined")
    diff = np.hstack([-np.ones((idx.size - 1, 1)), np.eye(idx.size - 1)])
    s = diff @ sub @ diff.T
    d = a[idx[1:]] - a[idx[0]]
    try:
        chol = np.linalg.cholesky(s)
    except np.linalg.LinAlgError:
        raise ValidationError("cov must be positive definite on the alpha differences") from None
    # whiten: S^-1/2 x, S^-1/2 d by triangular solves
    xw = np.linalg.solve(chol, x)
    dw = np.linalg.solve(chol, d)
    info = float(xw @ xw)
    b = float(xw @ dw) / info
    b_err = info ** -0.5
    chi2 = float(((dw - b * xw) ** 2).sum())
    out = a.copy()
    big_c = big_c_err = np.nan
    if anchor is not None:
        anc = np.asarray(anchor, dtype=np.float64)
        if anc.shape != (p,):
            raise ValidationError(f"anchor must have shape ({p},), got {anc.shape}")
        ok = np.isfinite(anc[idx])
        if anchor_err is None:
            w = np.ones(idx.size)
        else:
            ae = np.asarray(anchor_err, dtype=np.float64)
            if ae.shape != (p,):
                raise ValidationError(f"anchor_err must have shape ({p},), got {ae.shape}")
            if np.any(ae[idx][ok] <= 0):
                raise ValidationError("anchor_err must be > 0")
            ok &= np.isfinite(ae[idx])
            w = 1.0 / np.where(ok, ae[idx], 1.0) ** 2
        anchored, w = idx[ok], w[ok]
        if anchored.size:
            def w_mean(v):
                return float((w * v).sum() / w.sum())

            out[idx] = a[idx] - w_mean(a[anchored] - anc[anchored])
            big_c = w_mean(out[anchored] - b * u[anchored])
            u_bar = w_mean(u[anchored])
            if anchor_err is not None:
                var_mean = 1.0 / float(w.sum())
            elif anchored.size > 1:
                # the variance of a mean of the anchors, each one's variance from their scatter about the line
                resid = anc[anchored] - big_c - b * u[anchored]
                var_mean = float((resid**2).sum()) / (anchored.size - 1) / anchored.size
            else:
                var_mean = np.nan
            big_c_err = float(np.sqrt(var_mean + (u_bar * b_err) ** 2))
    return AlphaGammaFit(b, b_err, float(big_c), float(big_c_err), frozen(u), frozen(out), chi2, int(idx.size - 2),
                         frozen(used, np.bool_))
