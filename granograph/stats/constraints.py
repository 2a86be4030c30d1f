"""Two conserved quantities: Gamma_m and the force-tile area A_m (issue 14; Wu & Teitel, PRE 92, 022207, 2015).

The canonical hypothesis with two constraints, for packing p,

    P_p(G, A) = Omega(G, A) exp(-alpha_p G - alpha_A,p A) / Z(alpha_p, alpha_A,p),

with one density of states Omega shared by the packings compared. Omega drops
out of the probability that a pooled sample at (G, A) comes from packing p, so
the one-constraint estimators of :mod:`.pairs` and :mod:`.group` extend with
A as a second covariate: a logistic regression for a pair
(:func:`delta_alphas_tilt`), a multinomial one for many packings
(:func:`alphas_joint_area`), no bins, errors cluster-robust over spatial
blocks. :func:`constraint_test` asks whether the second constraint is needed.
Formulas and assumptions: docs/stats.md.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._value import FrozenValue
from ._common import InsufficientDataError, ValidationError, frozen, labels, sample, sample_list
from ._logistic import logistic_fit
from ._softmax import softmax_fit, softmax_fit_covariates
from .group import _joint_members
from .pairs import _z

__all__ = ["DeltaAlphas", "AlphasArea", "ConstraintTest", "delta_alphas_tilt", "alphas_joint_area",
           "constraint_test", "CONSTRAINTS"]

#: The constraint sets of ``granograph analyze --constraints``: Gamma_m alone, or Gamma_m and A_m.
CONSTRAINTS = ("gamma", "gamma,area")


@dataclass(frozen=True, eq=False)
class DeltaAlphas(FrozenValue):
    """(delta_alpha, delta_alpha_A) of a pair of packings under the two-constraint hypothesis.

    Attributes
    ----------
    delta_alpha, delta_alpha_err : float
        alpha_p - alpha_q (1 / Gamma) and its cluster-robust standard error.
    delta_alpha_A, delta_alpha_A_err : float
        alpha_A,p - alpha_A,q (1 / area, area in force^2) and its error.
    cov : (2, 2) float64
        Covariance of (delta_alpha, delta_alpha_A): the two are correlated
        when G and A are.
    intercept : float
        c of the log-odds c - delta_alpha G - delta_alpha_A A.
    n_used : int
        n_p + n_q.
    """

    delta_alpha: float
    delta_alpha_err: float
    delta_alpha_A: float
    delta_alpha_A_err: float
    cov: np.ndarray
    intercept: float
    n_used: int

    def confidence_interval(self, level: float = 0.6827, which: str = "alpha") -> tuple[float, float]:
        """The normal-approximation interval of ``which`` (``"alpha"`` or ``"area"``) at ``level``."""
        if which not in ("alpha", "area"):
            raise ValidationError(f"which must be 'alpha' or 'area', got {which!r}")
        v, e = (self.delta_alpha, self.delta_alpha_err) if which == "alpha" else (self.delta_alpha_A,
                                                                                   self.delta_alpha_A_err)
        h = _z(level) * e
        return (v - h, v + h)


def _pair_covariates(g, a, gname, aname):
    x, y = sample(g, gname), sample(a, aname)
    if y.shape != x.shape:
        raise ValidationError(f"{aname} must have one value per sample of {gname}, shape {x.shape}, got {y.shape}")
    return np.stack([x, y], axis=1)


def delta_alphas_tilt(gp, gq, ap, aq, *, blocks_p=None, blocks_q=None) -> DeltaAlphas:
    """(delta_alpha, delta_alpha_A) of two packings by logistic regression on G and A, no bins.

    Under the two-constraint hypothesis the log-odds that a pooled sample at
    (G, A) comes from p rather than q is exactly

        log[n_p P_p(G, A) / (n_q P_q(G, A))] = c - delta_alpha G - delta_alpha_A A

    (Omega cancels). The three parameters maximise the conditional
    log-likelihood (Newton's method, covariates standardised); the covariance
    is the cluster-robust sandwich of the same fit with the blocks as
    clusters, centred within each packing, exactly as for the one-constraint
    :func:`granograph.stats.delta_alpha_tilt`, which is this fit without A.

    Parameters
    ----------
    gp, gq : (n_p,), (n_q,) arrays
        Gamma_m samples of packings p and q.
    ap, aq : (n_p,), (n_q,) arrays
        The tile areas A_m of the same clusters.
    blocks_p, blocks_q : int arrays, optional
        Block label of each sample; None: independent samples.

    Returns
    -------
    DeltaAlphas

    Raises
    ------
    InsufficientDataError
        The samples' G do not overlap, the fit does not converge (separable
        samples), or a packing has a single block.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import delta_alphas_tilt
    >>> rng = np.random.default_rng(0)
    >>> def draw(alpha, alpha_a, n):   # Omega(G, A) of G = U + V, A = U + W with power-law U, V, W
    ...     u, v, w = rng.gamma(4, 1 / (alpha + alpha_a), n), rng.gamma(4, 1 / alpha, n), rng.gamma(4, 1 / alpha_a, n)
    ...     return u + v, u + w
    >>> (gp, ap), (gq, aq) = draw(1.5, 2.5, 4000), draw(1.0, 2.0, 4000)
    >>> res = delta_alphas_tilt(gp, gq, ap, aq)
    >>> abs(res.delta_alpha - 0.5) < 4 * res.delta_alpha_err, abs(res.delta_alpha_A - 0.5) < 4 * res.delta_alpha_A_err
    (True, True)
    """
    xp, xq = _pair_covariates(gp, ap, "gp", "ap"), _pair_covariates(gq, aq, "gq", "aq")
    lp, lq = labels(blocks_p, xp.shape[0], "blocks_p"), labels(blocks_q, xq.shape[0], "blocks_q")
    if not (xp[:, 0].min() < xq[:, 0].max() and xq[:, 0].min() < xp[:, 0].max()):
        raise InsufficientDataError("the G samples of p and q do not overlap: delta_alpha is not identified")
    d, cov, c, _ = logistic_fit(xq, xp, lq, lp)
    err = np.sqrt(np.diag(cov))
    return DeltaAlphas(float(d[0]), float(err[0]), float(d[1]), float(err[1]), frozen(cov), c,
                       int(xp.shape[0] + xq.shape[0]))


@dataclass(frozen=True, eq=False)
class AlphasArea(FrozenValue):
    """(alpha_p, alpha_A,p) of each packing of a group, each up to one constant.

    Attributes
    ----------
    alpha, err : (P,) float64
        alpha_p - alpha_reference (1 / Gamma) and standard errors (0 for the
        reference, NaN outside the connected set).
    alpha_A, alpha_A_err : (P,) float64
        alpha_A,p - alpha_A,reference (1 / area) and standard errors.
    cov : (2P, 2P) float64
        Covariance of (alpha, alpha_A) stacked, alpha first.
    reference : int
        The packing with alpha = alpha_A = 0.
    connected : (P,) bool
        Packings in the fit (the largest component of the overlap graph in G).
    loglik : float
        The maximised conditional log-likelihood.
    n_used : int
        Samples in the fit.
    """

    alpha: np.ndarray
    err: np.ndarray
    alpha_A: np.ndarray
    alpha_A_err: np.ndarray
    cov: np.ndarray
    reference: int
    connected: np.ndarray
    loglik: float
    n_used: int


def _group(samples, areas, blocks):
    """Validated (G, A) arrays per packing, labels, and the packings of the largest overlap component."""
    gs = sample_list(samples)
    ars = sample_list(areas, "areas")
    if len(ars) != len(gs):
        raise ValidationError(f"areas must hold one array per packing ({len(gs)}), got {len(ars)}")
    for k, (g, a) in enumerate(zip(gs, ars)):
        if a.shape != g.shape:
            raise ValidationError(f"areas[{k}] must have one value per sample, shape {g.shape}, got {a.shape}")
    labs, members = _joint_members(gs, blocks)
    return gs, ars, labs, members


def alphas_joint_area(samples, areas, *, blocks=None) -> AlphasArea:
    """(alpha_p, alpha_A,p) of all packings of a group in one fit with no bins.

    Assumes one density of states Omega(G, A) for the group. The probability
    that a pooled sample at (G, A) comes from packing p is

        pi_p(G, A) = exp(eta_p - alpha_p G - alpha_A,p A) / sum_q exp(eta_q - alpha_q G - alpha_A,q A),

    the multinomial fit of :func:`granograph.stats.alphas_joint` with A as a
    second covariate: the same likelihood, Newton iteration, cluster-robust
    sandwich (blocks as clusters, centred within each packing) and gauge
    (alpha = alpha_A = 0 for the first packing of the largest component of
    the overlap graph in G; packings outside it are NaN).

    Parameters
    ----------
    samples, areas : sequences of (n_p,) arrays
        Gamma_m and A_m of the clusters of each packing, P >= 2.
    blocks : sequence of (n_p,) int arrays, optional
        Block labels per packing (at least 2 blocks each).

    Returns
    -------
    AlphasArea

    Raises
    ------
    InsufficientDataError
        Fewer than 2 packings, no two that overlap, a single block, no convergence.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import alphas_joint_area
    >>> rng = np.random.default_rng(1)
    >>> true = [(1.0, 2.0), (1.2, 2.3), (1.4, 1.8)]
    >>> draws = [(rng.gamma(4, 1 / (a + b), 3000), rng.gamma(4, 1 / a, 3000), rng.gamma(4, 1 / b, 3000))
    ...          for a, b in true]
    >>> res = alphas_joint_area([u + v for u, v, _ in draws], [u + w for u, _, w in draws])
    >>> bool(np.all(np.abs(res.alpha_A - np.array([0.0, 0.3, -0.2])) < 4 * res.alpha_A_err + 1e-12))
    True
    """
    gs, ars, labs, members = _group(samples, areas, blocks)
    x = [np.stack([gs[p], ars[p]], axis=1) for p in members]
    alpha, _, cov, loglik = softmax_fit_covariates(x, [labs[p] for p in members], reference=0)
    n, nm = len(gs), members.size
    full = np.full((n, 2), np.nan)
    full[members] = alpha
    big = np.full((2 * n, 2 * n), np.nan)
    idx = np.concatenate([members, n + members])
    big[np.ix_(idx, idx)] = cov
    err = np.sqrt(np.clip(np.diag(big), 0.0, None))
    connected = np.zeros(n, bool)
    connected[members] = True
    return AlphasArea(frozen(full[:, 0]), frozen(err[:n]), frozen(full[:, 1]), frozen(err[n:]), frozen(big),
                      int(members[0]), frozen(connected, np.bool_), float(loglik),
                      int(sum(gs[p].size for p in members)) if nm else 0)


@dataclass(frozen=True, eq=False)
class ConstraintTest(FrozenValue):
    """Is the second constraint (the tile area) needed? One- against two-constraint fits of one group.

    Attributes
    ----------
    statistic : float
        The robust Wald statistic W = a^T V^-1 a of the area tilts
        a = (alpha_A,p - alpha_A,ref) of the free packings, V their
        cluster-robust covariance; chi-square with ``dof`` degrees of freedom
        when alpha_A is the same for every packing.
    dof : int
        P - 1: the parameters the second constraint adds.
    p_value : float
        P(chi2_dof > statistic).
    lr : float
        The naive likelihood-ratio statistic 2 (loglik_two - loglik_one); it
        treats the samples as independent, so with overlapping clusters it
        is inflated and is reported, not tested.
    aic_diff, bic_diff : float
        AIC and BIC of the two-constraint fit minus those of the one-constraint
        fit (``2 dof - lr`` and ``dof log n - lr``; negative favours two
        constraints). Like ``lr`` they assume independent samples.
    preferred : str
        ``"gamma,area"`` when ``p_value < level``, else ``"gamma"``.
    level : float
    loglik_one, loglik_two : float
        The maximised log-likelihoods.
    n_used : int
        Samples in both fits.
    fit : AlphasArea
        The two-constraint fit the test was made on.
    """

    statistic: float
    dof: int
    p_value: float
    lr: float
    aic_diff: float
    bic_diff: float
    preferred: str
    level: float
    loglik_one: float
    loglik_two: float
    n_used: int
    fit: AlphasArea


def constraint_test(samples, areas, *, blocks=None, level: float = 0.01) -> ConstraintTest:
    """Test the one-constraint hypothesis (alpha only) against two constraints (alpha and alpha_A).

    Both fits are the joint multinomial fits of one group
    (:func:`granograph.stats.alphas_joint`, :func:`alphas_joint_area`) on the
    same packings. The one-constraint model is the two-constraint one with
    alpha_A,p = alpha_A,ref for every p (P - 1 restrictions). The likelihood
    ratio 2 (l_two - l_one) is chi-square only for independent samples;
    clusters grown from every seed overlap, so it is inflated by about the
    number of samples per independent block. The test therefore uses the
    Wald form with the cluster-robust (sandwich) covariance V of the area
    tilts a of the two-constraint fit,

        W = a^T V^-1 a  ~  chi2(P - 1),

    which is asymptotically equivalent to the likelihood ratio when the
    samples are independent and stays valid when they are correlated within
    blocks. AIC and BIC differences are reported beside it (with the naive
    likelihoods: they share the LR's inflation). ``preferred`` follows the
    Wald test at ``level``.

    Parameters
    ----------
    samples, areas : sequences of (n_p,) arrays
        Gamma_m and A_m per packing (P >= 2).
    blocks : sequence of (n_p,) int arrays, optional
        Block labels per packing.
    level : float
        Significance level in (0, 1) for ``preferred``.

    Returns
    -------
    ConstraintTest

    Raises
    ------
    InsufficientDataError
        As :func:`alphas_joint_area`.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import constraint_test
    >>> rng = np.random.default_rng(2)
    >>> draws = [(rng.gamma(4, 1 / (a + 2.0), 3000), rng.gamma(4, 1 / a, 3000), rng.gamma(4, 1 / 2.0, 3000))
    ...          for a in (1.0, 1.3, 1.6)]      # one alpha_A for all: the area carries no information
    >>> constraint_test([u + v for u, v, _ in draws], [u + w for u, _, w in draws]).preferred
    'gamma'
    """
    from scipy import stats as sps
    if not (isinstance(level, (float, int)) and 0.0 < level < 1.0):
        raise ValidationError(f"level must lie in (0, 1), got {level!r}")
    gs, ars, labs, members = _group(samples, areas, blocks)
    two = alphas_joint_area(samples, areas, blocks=blocks)
    _, _, _, loglik_one = softmax_fit([gs[p] for p in members], [labs[p] for p in members], reference=0)
    n = len(gs)
    free = members[1:]
    a = two.alpha_A[free]
    v = two.cov[np.ix_(n + free, n + free)]
    try:
        stat = float(a @ np.linalg.solve(v, a))
    except np.linalg.LinAlgError:
        raise InsufficientDataError("the covariance of the area tilts is singular") from None
    dof = int(free.size)
    lr = 2.0 * (two.loglik - loglik_one)
    n_used = two.n_used
    p_value = float(sps.chi2.sf(stat, dof))
    return ConstraintTest(stat, dof, p_value, float(lr), float(2 * dof - lr), float(dof * np.log(n_used) - lr),
                          "gamma,area" if p_value < level else "gamma", float(level), float(loglik_one),
                          two.loglik, n_used, two)
