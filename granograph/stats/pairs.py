"""delta-alpha of a pair of packings: the ratio test, the binned fit, the tilt and the rescaling test (DESIGN §7).

Canonical hypothesis: P_p(G) = Omega(G) exp(-alpha_p G) / Z(alpha_p) with one
Omega for both packings, so

    log(P_p / P_q)(G) = const - delta_alpha G,      delta_alpha = alpha_p - alpha_q.

Four estimators of delta_alpha from the Gamma_m samples ``gp``, ``gq`` of the
two packings; their formulas, assumptions and errors are in docs/stats.md.
Block labels (``blocks_p``, ``blocks_q``) mark samples that are resampled
together (correlated clusters); None means independent samples.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._value import FrozenValue
from ._common import InsufficientDataError, ValidationError, edges_array, frozen, labels, n_boot_value, rng_of, sample
from ._logistic import tilt_fit
from .bins import bin_index
from .resample import block_bootstrap

__all__ = ["RatioTest", "DeltaAlpha", "Rescaling", "ratio_test", "delta_alpha_binned", "delta_alpha_tilt",
           "rescaling_test"]

_MIN_BINS = 3


def _z(level: float) -> float:
    from scipy import stats as sps
    if not 0.0 < level < 1.0:
        raise ValidationError(f"level must lie in (0, 1), got {level!r}")
    return float(sps.norm.ppf(0.5 + 0.5 * level))


@dataclass(frozen=True, eq=False)
class DeltaAlpha(FrozenValue):
    """An estimate of delta_alpha = alpha_p - alpha_q.

    Attributes
    ----------
    delta_alpha : float
        alpha_p - alpha_q, in units of 1 / Gamma.
    delta_alpha_err : float
        Its standard error (how it is computed depends on ``method``).
    intercept : float
        ``method="binned"``: the intercept of log(P_p / P_q)(G) (densities);
        ``method="tilt"``: the intercept c of the log-odds c - delta_alpha G
        that a sample at G comes from p rather than q.
    n_used : int
        ``"binned"``: bins used (with samples of either packing);
        ``"tilt"``: samples used (n_p + n_q).
    method : str
        ``"binned"`` or ``"tilt"``.
    """

    delta_alpha: float
    delta_alpha_err: float
    intercept: float
    n_used: int
    method: str

    def confidence_interval(self, level: float = 0.6827) -> tuple[float, float]:
        """The normal-approximation interval delta_alpha -/+ z delta_alpha_err at ``level``."""
        h = _z(level) * self.delta_alpha_err
        return (self.delta_alpha - h, self.delta_alpha + h)


@dataclass(frozen=True, eq=False)
class RatioTest(FrozenValue):
    """The ratio test of two packings on shared bins.

    Attributes
    ----------
    dgamma : (K,) float64
        G - G' > 0 over the pairs of bins where all four counts are > 0; the G of
        a bin is the midpoint of the two packings' mean G inside it.
    r : (K,) float64
        log[P_p(G) P_q(G') / (P_p(G') P_q(G))]; the hypothesis says r = -delta_alpha dgamma.
    r_err : (K,) float64
        Block-bootstrap standard error of each r (NaN where fewer than two
        replicates had all four counts > 0).
    slope, slope_err : float
        Weighted fit of r = slope * dgamma through the origin, and its
        block-bootstrap standard error.
    delta_alpha, delta_alpha_err : float
        -slope and slope_err.
    n_points : int
        K.
    bins : (K, 2) int64
        The bins (of G, of G') of each point.
    """

    dgamma: np.ndarray
    r: np.ndarray
    r_err: np.ndarray
    slope: float
    slope_err: float
    delta_alpha: float
    delta_alpha_err: float
    n_points: int
    bins: np.ndarray


@dataclass(frozen=True, eq=False)
class Rescaling(FrozenValue):
    """The rescaling test: P_q(G) exp(-delta_alpha G), renormalised, against P_p(G).

    Attributes
    ----------
    delta_alpha : float
        The delta_alpha used (given, or the one that minimises ``distance``).
    distance : float
        Hellinger distance between the binned reference and rescaled laws,
        sqrt(1 - sum_b sqrt(p_b t_b)) with p_b, t_b their probabilities per
        bin: 0 when they coincide, 1 when they do not overlap; about
        sqrt(B / (8 n)) from sampling noise alone when the hypothesis holds.
    reference : (B,) float64
        Density of p on the bins.
    rescaled : (B,) float64
        Density of q reweighted by exp(-delta_alpha G) sample by sample,
        normalised to integrate to 1 over the bins.
    edges : (B + 1,) float64
    n_used : int
        Bins where both packings have samples.
    """

    delta_alpha: float
    distance: float
    reference: np.ndarray
    rescaled: np.ndarray
    edges: np.ndarray
    n_used: int


class _Binned:
    """The binned data of a pair: counts, in-bin abscissae and the binomial tilt fit, for rows of replicates.

    Arrays are (R, B): row 0 can be the data and the others bootstrap replicates. ``x`` is the abscissa of
    each bin, the midpoint of the two packings' mean G in it (their pooled mean where one is empty): under
    the tilt, log(P_p,b / P_q,b) = const - delta_alpha x_b holds to second order in delta_alpha times the bin
    width, where the bin centre is first order.
    """

    def __init__(self, cp, cq, sp, sq, centres):
        self.cp, self.cq = cp.astype(np.float64), cq.astype(np.float64)
        self.t = self.cp + self.cq
        self.both = (self.cp > 0) & (self.cq > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mid = 0.5 * (sp / self.cp + sq / self.cq)
            pooled = (sp + sq) / self.t
        self.x = np.where(self.both, mid, np.where(self.t > 0, pooled, centres))
        self.slope, self.intercept = self._binomial_fit()
        # two bins with both packings at distinct G are needed for a finite fit (no separation)
        self.slope = np.where(self.both.sum(axis=-1) >= 2, self.slope, np.nan)
        self.log_np_nq = np.log(np.maximum(self.cp.sum(axis=-1), 1) / np.maximum(self.cq.sum(axis=-1), 1))

    def _binomial_fit(self):
        """Binomial maximum likelihood of c_p given c_p + c_q in each bin, logit = intercept + slope x (IRLS)."""
        from scipy import special
        a, t, x = self.cp, self.t, self.x
        use = t > 0
        # start: empirical logits (finite in every bin) weighted by their inverse variance
        w = np.where(use, 1.0 / (1.0 / (a + 0.5) + 1.0 / (t - a + 0.5)), 0.0)
        slope, icpt = _wls_rows(x, np.log((a + 0.5) / (t - a + 0.5)), w)
        for _ in range(100):
            eta = icpt[..., None] + slope[..., None] * x
            pi = special.expit(eta)
            w = np.where(use, t * pi * (1.0 - pi), 0.0)
            with np.errstate(invalid="ignore", divide="ignore"):
                work = eta + np.where(w > 0, (a - t * pi) / w, 0.0)
            new_slope, new_icpt = _wls_rows(x, work, w)
            with np.errstate(invalid="ignore"):
                done = np.all(~(np.abs(new_slope - slope) > 1e-13 * (1.0 + np.abs(new_slope))))
            slope, icpt = new_slope, new_icpt
            if done:
                break
        return slope, icpt

    def fitted_variance(self):
        """Binomial variance of log(c_p / c_q) per bin from the fitted probabilities, 1 / (t pi (1 - pi))."""
        from scipy import special
        pi = special.expit(self.intercept[..., None] + self.slope[..., None] * self.x)
        with np.errstate(divide="ignore"):
            return np.where(self.both, 1.0 / (self.t * pi * (1.0 - pi)), np.inf)


def _binned_pair(gp, gq, edges, blocks_p, blocks_q, n_boot, rng, what):
    """The data (row 0) and the block-bootstrap replicates (rows 1..) of a pair, binned; the shared bins."""
    e = edges_array(edges)
    xp, xq = sample(gp, "gp"), sample(gq, "gq")
    lp, lq = labels(blocks_p, xp.size, "blocks_p"), labels(blocks_q, xq.size, "blocks_q")
    n_rep = n_boot_value(n_boot)
    gen = rng_of(rng)
    # p and q are resampled independently: they are different packings
    p = block_bootstrap(xp, e, lp, n_rep, gen)
    q = block_bootstrap(xq, e, lq, n_rep, gen)
    both = _shared(p[0], q[0], what)
    stack = [np.vstack([d[0], d[2]]) for d in (p, q)] + [np.vstack([d[1], d[3]]) for d in (p, q)]
    return _Binned(*stack, 0.5 * (e[1:] + e[:-1])), both


def _shared(cp, cq, what: str) -> np.ndarray:
    """Bins where both packings have samples; at least three, or InsufficientDataError."""
    both = np.flatnonzero((cp > 0) & (cq > 0))
    if both.size < _MIN_BINS:
        raise InsufficientDataError(f"{what}: {both.size} bins where both packings have samples "
                                    f"(p: {int(cp.sum())} samples, q: {int(cq.sum())} inside the edges); "
                                    f"at least {_MIN_BINS} are needed")
    return both


def _boot_err(values) -> float:
    """Standard deviation of the finite bootstrap replicates; InsufficientDataError when fewer than two are."""
    v = values[np.isfinite(values)]
    if v.size < 2:
        raise InsufficientDataError("fewer than two bootstrap replicates had enough shared bins for a fit")
    return float(v.std(ddof=1))


def ratio_test(gp, gq, edges, *, blocks_p=None, blocks_q=None, n_boot: int = 200, rng=None) -> RatioTest:
    """The ratio test of the canonical hypothesis for packings p and q.

    For every pair of bins G > G' where all four counts are > 0,

        r = log[P_p(G) P_q(G') / (P_p(G') P_q(G))] = -delta_alpha (G - G'),

    the normalisations and bin widths cancel, so r = L(G) - L(G') with
    L = log(c_p / c_q) from the counts c. G of a bin is the midpoint of the
    two packings' mean G in it (exact to second order in delta_alpha times
    the bin width; the bin centre is only first order). The slope is the
    weighted fit through the origin, slope = sum w dG r / sum w dG^2, with
    w = 1 / (var L(G) + var L(G')) and var L = 1 / (t pi (1 - pi)) the binomial
    variance from the pooled count t and the probability pi fitted by
    :func:`delta_alpha_binned` (weights from the raw counts would correlate
    with the noise of r and bias the slope). The K points share bins, so
    they are not independent: ``slope_err`` and ``r_err`` are block-bootstrap
    standard deviations (the blocks of p and of q resampled independently,
    the whole fit redone on each replicate over the pairs still defined).

    Parameters
    ----------
    gp, gq : (n_p,), (n_q,) arrays
        Gamma_m samples of packings p and q.
    edges : (B + 1,) array
        Shared bins (:func:`shared_bins`).
    blocks_p, blocks_q : int arrays, optional
        Block label of each sample; None: independent samples.
    n_boot : int
        Bootstrap replicates (>= 2).
    rng : int, numpy Generator or None

    Returns
    -------
    RatioTest

    Raises
    ------
    InsufficientDataError
        Fewer than 3 bins where both packings have samples.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import ratio_test, shared_bins
    >>> rng = np.random.default_rng(1)
    >>> gp, gq = rng.gamma(6.0, 1 / 2.0, 4000), rng.gamma(6.0, 1 / 1.5, 4000)   # alpha_p = 2, alpha_q = 1.5
    >>> res = ratio_test(gp, gq, shared_bins([gp, gq], 20), rng=2)
    >>> bool(abs(res.delta_alpha - 0.5) < 4 * res.delta_alpha_err)
    True
    """
    data, both = _binned_pair(gp, gq, edges, blocks_p, blocks_q, n_boot, rng, "ratio test")
    lo, hi = np.triu_indices(both.size, 1)  # bins ascend: hi is the bin of larger G of each pair
    x = data.x[:, both]
    with np.errstate(divide="ignore", invalid="ignore"):
        ell = np.where(data.both[:, both], np.log(data.cp[:, both]) - np.log(data.cq[:, both]), np.nan)
    var = data.fitted_variance()[:, both]
    dg = x[:, hi] - x[:, lo]
    r = ell[:, hi] - ell[:, lo]
    w = 1.0 / (var[:, hi] + var[:, lo])
    defined = w > 0
    r0 = np.where(defined, r, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (w * dg * r0).sum(axis=1) / (w * dg * dg).sum(axis=1)
    slope = np.where(np.isfinite(data.slope), slope, np.nan)
    boot, ok = r0[1:], defined[1:]
    n_def = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = boot.sum(axis=0) / n_def
        r_err = np.sqrt(np.where(ok, (boot - mean) ** 2, 0.0).sum(axis=0) / (n_def - 1))
    r_err = np.where(n_def >= 2, r_err, np.nan)
    slope_err = _boot_err(slope[1:])
    return RatioTest(frozen(dg[0]), frozen(r[0]), frozen(r_err), float(slope[0]), slope_err, -float(slope[0]),
                     slope_err, int(hi.size), frozen(np.stack([both[hi], both[lo]], axis=1), np.int64))


def _wls_rows(x, y, w):
    """Weighted straight-line fit y = a + b x along the last axis (zero weight drops a point): (b, a)."""
    sw = w.sum(axis=-1)
    y = np.where(w > 0, y, 0.0)
    x = np.broadcast_to(x, w.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        xm = (w * x).sum(axis=-1) / sw
        ym = (w * y).sum(axis=-1) / sw
        dx = x - xm[..., None]
        b = (w * dx * y).sum(axis=-1) / (w * dx * dx).sum(axis=-1)
    return b, ym - b * xm


def delta_alpha_binned(gp, gq, edges, *, blocks_p=None, blocks_q=None, n_boot: int = 200, rng=None) -> DeltaAlpha:
    """delta_alpha from a weighted straight-line fit of log(P_p / P_q) against G on shared bins.

    Under the tilt, y_b = log[(c_pb / n_p) / (c_qb / n_q)] = intercept - delta_alpha G_b.
    The fit is weighted least squares with the binomial weights
    w_b = t_b pi_b (1 - pi_b) (t_b = c_pb + c_qb; pi_b the fitted probability
    that a sample of bin b is from p), iterated (IRLS) to the binomial maximum
    likelihood of c_pb given t_b with logit pi_b = log(n_p / n_q) + y_b. That
    is the fit of log(P_p / P_q) with weights from the (fitted) counts; unlike
    weights and logs of the raw counts it is not biased by bins with few
    samples, and bins where only one packing has samples enter it with a
    finite weight (dropping them would bias delta_alpha: they are dropped
    exactly when a count fluctuates to zero). At least 3 bins where both
    packings have samples are required. G_b is the midpoint of the two
    packings' mean G in bin b (their pooled mean where one is empty): exact
    to second order in delta_alpha times the bin width. ``delta_alpha_err``
    is the block-bootstrap standard deviation of the fitted delta_alpha
    (blocks of p and of q resampled independently, the fit redone on each
    replicate).

    Parameters
    ----------
    gp, gq : (n_p,), (n_q,) arrays
        Gamma_m samples of packings p and q.
    edges : (B + 1,) array
        Shared bins (:func:`shared_bins`).
    blocks_p, blocks_q : int arrays, optional
        Block label of each sample; None: independent samples.
    n_boot : int
        Bootstrap replicates (>= 2).
    rng : int, numpy Generator or None

    Returns
    -------
    DeltaAlpha
        ``method="binned"``, ``n_used`` = bins with samples of either packing.

    Raises
    ------
    InsufficientDataError
        Fewer than 3 bins where both packings have samples.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import delta_alpha_binned, shared_bins
    >>> rng = np.random.default_rng(1)
    >>> gp, gq = rng.gamma(6.0, 1 / 2.0, 4000), rng.gamma(6.0, 1 / 1.5, 4000)
    >>> res = delta_alpha_binned(gp, gq, shared_bins([gp, gq], 20), rng=2)
    >>> res.method, bool(abs(res.delta_alpha - 0.5) < 4 * res.delta_alpha_err)
    ('binned', True)
    """
    data, _ = _binned_pair(gp, gq, edges, blocks_p, blocks_q, n_boot, rng, "binned fit")
    intercept = float(data.intercept[0] - data.log_np_nq[0])
    return DeltaAlpha(-float(data.slope[0]), _boot_err(data.slope[1:]), intercept, int((data.t[0] > 0).sum()),
                      "binned")


def delta_alpha_tilt(gp, gq, *, blocks_p=None, blocks_q=None) -> DeltaAlpha:
    """delta_alpha from the exponential tilt, with no bins: logistic regression of "from p" on G.

    Pool the samples; under the hypothesis the probability that a sample at
    G comes from p is a logistic function with log-odds

        log[n_p P_p(G) / (n_q P_q(G))] = c - delta_alpha G,

    exactly (Omega cancels). (c, delta_alpha) maximise the conditional
    log-likelihood (Newton's method); ``delta_alpha_err`` is the
    cluster-robust (sandwich) standard error of the same fit, with the blocks
    as clusters, centred within each packing (the two sample sizes are fixed
    by design). It needs at least two blocks per packing; with
    ``blocks_p = blocks_q = None`` each sample is its own cluster.

    Parameters
    ----------
    gp, gq : (n_p,), (n_q,) arrays
        Gamma_m samples of packings p and q.
    blocks_p, blocks_q : int arrays, optional
        Block label of each sample; None: independent samples.

    Returns
    -------
    DeltaAlpha
        ``method="tilt"``, ``intercept`` = c, ``n_used`` = n_p + n_q.

    Raises
    ------
    InsufficientDataError
        The samples of p and q do not overlap (the fit would diverge), or a
        packing has a single block.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import delta_alpha_tilt
    >>> rng = np.random.default_rng(1)
    >>> gp, gq = rng.gamma(6.0, 1 / 2.0, 4000), rng.gamma(6.0, 1 / 1.5, 4000)
    >>> res = delta_alpha_tilt(gp, gq)
    >>> res.method, bool(abs(res.delta_alpha - 0.5) < 4 * res.delta_alpha_err)
    ('tilt', True)
    """
    xp, xq = sample(gp, "gp"), sample(gq, "gq")
    lp, lq = labels(blocks_p, xp.size, "blocks_p"), labels(blocks_q, xq.size, "blocks_q")
    if not (xp.min() < xq.max() and xq.min() < xp.max()):  # the strict overlap of overlap_components
        raise InsufficientDataError(f"the samples of p [{xp.min()}, {xp.max()}] and q [{xq.min()}, {xq.max()}] "
                                    "do not overlap: delta_alpha is not identified")
    d, err, intercept = tilt_fit(xq, xp, lq, lp)
    return DeltaAlpha(d, err, intercept, int(xp.size + xq.size), "tilt")


def rescaling_test(gp, gq, edges, delta_alpha=None) -> Rescaling:
    """The rescaling test: does P_q(G) exp(-delta_alpha G), renormalised, lie on P_p(G)?

    The rescaled law reweights every sample of q by exp(-delta_alpha G_i)
    (exact: no bin approximation), binned on the shared edges: probabilities
    t_b = sum_{i in b} exp(-delta_alpha G_i) / sum_i exp(-delta_alpha G_i),
    against the reference p_b = c_pb / n_p. ``distance`` is their Hellinger
    distance sqrt(1 - sum_b sqrt(p_b t_b)). With ``delta_alpha=None``
    delta_alpha is fitted by minimising that distance (a minimum-Hellinger-
    distance estimator, started from :func:`delta_alpha_binned`'s fit); it
    reports no error bar (the other estimators do).

    Parameters
    ----------
    gp, gq : (n_p,), (n_q,) arrays
        Gamma_m samples of packings p (the reference) and q (rescaled).
    edges : (B + 1,) array
        Shared bins (:func:`shared_bins`).
    delta_alpha : float, optional
        alpha_p - alpha_q to test; None: fit it.

    Returns
    -------
    Rescaling

    Raises
    ------
    InsufficientDataError
        Fewer than 3 bins where both packings have samples.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import rescaling_test, shared_bins
    >>> rng = np.random.default_rng(1)
    >>> gp, gq = rng.gamma(6.0, 1 / 2.0, 4000), rng.gamma(6.0, 1 / 1.5, 4000)
    >>> edges = shared_bins([gp, gq], 20)
    >>> fit = rescaling_test(gp, gq, edges)
    >>> bool(abs(fit.delta_alpha - 0.5) < 0.1), bool(fit.distance < 0.05)
    (True, True)
    >>> bool(rescaling_test(gp, gq, edges, delta_alpha=0.0).distance > 3 * fit.distance)
    True
    """
    from scipy import optimize  # imported on use, as scipy.stats: `import granograph` stays light for workers

    e = edges_array(edges)
    xp, xq = sample(gp, "gp"), sample(gq, "gq")
    kq = bin_index(xq, e)
    gq_in, kq = xq[kq >= 0], kq[kq >= 0]
    cp = np.histogram(xp, e)[0].astype(np.float64)
    cq = np.bincount(kq, minlength=e.size - 1).astype(np.float64)
    both = _shared(cp, cq, "rescaling test")
    widths = np.diff(e)
    prob_p = cp / cp.sum()
    shift = gq_in.mean()  # exp(-d (G - shift)) keeps the weights in range; the normalisation removes shift

    def rescaled_probs(d):
        s = -d * (gq_in - shift)
        mass = np.bincount(kq, weights=np.exp(s - s.max()), minlength=e.size - 1)
        return mass / mass.sum()

    def distance(d):
        return float(np.sqrt(max(0.0, 1.0 - np.sqrt(prob_p * rescaled_probs(d)).sum())))

    if delta_alpha is None:
        centres = 0.5 * (e[1:] + e[:-1])
        sp = np.bincount(bin_index(xp, e)[bin_index(xp, e) >= 0], weights=xp[bin_index(xp, e) >= 0],
                         minlength=e.size - 1)
        sq = np.bincount(kq, weights=gq_in, minlength=e.size - 1)
        start = _Binned(cp[None], cq[None], sp[None], sq[None], centres)
        d = -float(start.slope[0])
        # the tilt moves the mass across the used range when |d - d0| * range ~ 1: bracket well beyond
        half = 20.0 / (e[both[-1] + 1] - e[both[0]])
        for _ in range(8):
            res = optimize.minimize_scalar(distance, bounds=(d - half, d + half), method="bounded",
                                           options={"xatol": 1e-10 * half})
            at_edge = abs(abs(res.x - d) - half) < 1e-3 * half
            d = float(res.x)
            if not at_edge:
                break
            half *= 4.0
    else:
        try:
            d = float(delta_alpha)
        except (TypeError, ValueError):
            d = np.nan
        if not np.isfinite(d):
            raise ValidationError(f"delta_alpha must be a finite number, got {delta_alpha!r}")
    t = rescaled_probs(d)
    return Rescaling(d, distance(d), frozen(prob_p / widths), frozen(t / widths), frozen(e), int(both.size))
