"""Tensorial stress statistics: the deviatoric parts of Sigma_A and their law at fixed Gamma_m (issue 14).

The cluster stress Sigma_A (2 x 2, force x length, compression positive) is
Gamma_m / 2 times the identity plus a traceless symmetric part with two
components, the shear ``s = (Sigma_xy + Sigma_yx) / 2`` and the normal
difference ``d = (Sigma_xx - Sigma_yy) / 2``, and the invariant magnitude
``tau = sqrt(s^2 + d^2)`` (half the difference of the principal values;
rotating the axes by theta rotates (d, s) by 2 theta). Photoelastic
experiments find the deviatoric components Gaussian at fixed pressure
(Bililign, Kollmer & Daniels, PRL 122, 038001, 2019): :func:`deviatoric_stats`
measures their joint law with Gamma_m and tests that.

Under the canonical hypothesis P_p(G, s, d) = Omega(G, s, d) exp(-alpha_p G) / Z,
the law of (s, d) at fixed G is Omega(G, s, d) / Omega(G) for every packing:
samples of packings of one group may be pooled at fixed G whatever their alpha.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._value import FrozenValue
from ..packing import _int_value
from ._common import InsufficientDataError, ValidationError, frozen, labels, sample

__all__ = ["DeviatoricParts", "DeviatoricStats", "ComponentStats", "deviatoric", "deviatoric_stats"]

#: Fewest samples per Gamma_m bin of :func:`deviatoric_stats`.
_MIN_PER_BIN = 20
#: Most jackknife groups: more blocks are dealt into this many groups (a delete-a-group jackknife).
_MAX_GROUPS = 400


@dataclass(frozen=True, eq=False)
class DeviatoricParts(FrozenValue):
    """The deviatoric parts of many 2 x 2 stresses.

    Attributes
    ----------
    shear : (K,) float64
        ``(Sigma_xy + Sigma_yx) / 2``.
    normal_diff : (K,) float64
        ``(Sigma_xx - Sigma_yy) / 2``.
    magnitude : (K,) float64
        ``sqrt(shear^2 + normal_diff^2)``: rotation invariant, half the
        difference of the principal values of the symmetric part.
    """

    shear: np.ndarray
    normal_diff: np.ndarray
    magnitude: np.ndarray


def deviatoric(stress) -> DeviatoricParts:
    """Shear, normal difference and magnitude of the deviatoric part of each stress.

    Parameters
    ----------
    stress : (K, 2, 2) or (2, 2) array_like
        Stresses, e.g. :func:`granograph.cluster_stresses` (any units; the
        parts carry the same).

    Returns
    -------
    DeviatoricParts

    Examples
    --------
    >>> from granograph.stats import deviatoric
    >>> p = deviatoric([[[3.0, 1.0], [1.0, 1.0]]])
    >>> p.shear.tolist(), p.normal_diff.tolist(), p.magnitude.round(6).tolist()
    ([1.0], [1.0], [1.414214])
    """
    try:
        s = np.asarray(stress, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError("stress must be an array of 2 x 2 stresses") from None
    if s.shape == (2, 2):
        s = s[None]
    if s.ndim != 3 or s.shape[1:] != (2, 2):
        raise ValidationError(f"stress must have shape (K, 2, 2), got {s.shape}")
    shear = 0.5 * (s[:, 0, 1] + s[:, 1, 0])
    diff = 0.5 * (s[:, 0, 0] - s[:, 1, 1])
    return DeviatoricParts(frozen(shear), frozen(diff), frozen(np.hypot(shear, diff)))


@dataclass(frozen=True, eq=False)
class ComponentStats(FrozenValue):
    """One deviatoric component (shear or normal difference): its law and its Gaussianity at fixed Gamma_m.

    Attributes
    ----------
    mean, mean_err : float
        Mean over all samples and its jackknife error (isotropic
        packings: 0 within the error).
    sd : float
        Standard deviation over all samples.
    bin_mean, bin_mean_err, bin_var : (B,) float64
        Mean (with its jackknife error) and variance in each Gamma_m bin.
    skewness, skewness_err : float
        Skewness of the component standardised at fixed Gamma_m (below), and
        its jackknife error; 0 for a Gaussian.
    kurtosis, kurtosis_err : float
        Excess kurtosis of the same, and its error; 0 for a Gaussian.
    statistic : float
        ``m^T C^-1 m`` with m = (skewness, kurtosis) and C their
        jackknife covariance: chi-square with 2 degrees of freedom for
        a Gaussian component.
    p_value : float
        P(chi2_2 > statistic).
    """

    mean: float
    mean_err: float
    sd: float
    bin_mean: np.ndarray
    bin_mean_err: np.ndarray
    bin_var: np.ndarray
    skewness: float
    skewness_err: float
    kurtosis: float
    kurtosis_err: float
    statistic: float
    p_value: float


@dataclass(frozen=True, eq=False)
class DeviatoricStats(FrozenValue):
    """The joint law of the deviatoric components with Gamma_m (:func:`deviatoric_stats`).

    Attributes
    ----------
    edges : (B + 1,) float64
        Gamma_m bins (quantiles of the pooled samples).
    count : (B,) int64
        Samples per bin.
    bin_gamma : (B,) float64
        Mean Gamma_m in each bin.
    bin_magnitude : (B,) float64
        Mean magnitude ``tau`` in each bin.
    shear, normal_diff : ComponentStats
    corr_magnitude, corr_magnitude_err : float
        Pearson correlation of Gamma_m and tau over all samples and its
        jackknife error.
    n_used, n_blocks : int
        Samples and blocks.
    """

    edges: np.ndarray
    count: np.ndarray
    bin_gamma: np.ndarray
    bin_magnitude: np.ndarray
    shear: ComponentStats
    normal_diff: ComponentStats
    corr_magnitude: float
    corr_magnitude_err: float
    n_used: int
    n_blocks: int


class _Blocks:
    """Sums per bin of the samples' values, for the data and for every delete-a-group jackknife replicate.

    The blocks are dealt into at most ``_MAX_GROUPS`` groups (block b into
    group b mod G); replicate g leaves group g out, so its sums are the
    data's minus those of group g, and every statistic below costs one
    (G, B) table per power of the values.
    """

    def __init__(self, lab, k, n_bins):
        self.k, self.n_bins = k, n_bins
        self.n_blocks = int(lab.max()) + 1
        self.n_groups = min(self.n_blocks, _MAX_GROUPS)
        self.group = lab % self.n_groups

    def per_bin(self, v):
        """(1 + G, B) sums of ``v`` per bin, data and replicates."""
        t = np.bincount(self.group * self.n_bins + self.k, weights=v,
                        minlength=self.n_groups * self.n_bins).reshape(self.n_groups, self.n_bins)
        whole = t.sum(axis=0)
        return np.vstack([whole, whole - t])

    def total(self, v):
        """(1 + G,) sums of ``v``."""
        t = np.bincount(self.group, weights=v, minlength=self.n_groups)
        return np.concatenate([[t.sum()], t.sum() - t])

    def cov(self, values):
        """Jackknife covariance of the statistics ``values`` (1 + G, q): (G - 1)/G sum_g (t_g - mean)(t_g - mean)^T."""
        t = np.asarray(values, np.float64)[1:]
        d = t - t.mean(axis=0)
        return (self.n_groups - 1.0) / self.n_groups * (d.T @ d)

    def err(self, values):
        """Jackknife standard error of each column of ``values`` (1 + G, ...), NaN-safe per column."""
        t = np.asarray(values, np.float64)[1:]
        d = t - np.nanmean(t, axis=0)
        return np.sqrt((self.n_groups - 1.0) / self.n_groups * np.nansum(d * d, axis=0))


def _moments(blocks: _Blocks, y, count):
    """Skewness and excess kurtosis of ``y`` standardised within each bin, for the data and each replicate.

    ``y`` is already standardised with the data's bin means and sds (so the
    power sums stay well scaled); each replicate restandardises with its own.
    """
    s1, s2, s3, s4 = (blocks.per_bin(y ** p) for p in (1, 2, 3, 4))
    with np.errstate(invalid="ignore", divide="ignore"):
        m = s1 / count
        c2 = s2 / count - m ** 2
        c3 = s3 / count - 3 * m * s2 / count + 2 * m ** 3
        c4 = s4 / count - 4 * m * s3 / count + 6 * m ** 2 * s2 / count - 3 * m ** 4
        n = count
        ok = n > 3
        # the adjusted Fisher-Pearson estimators G1, G2: the plain moment ratios of a bin of n samples are
        # biased (the excess kurtosis by -6 / (n + 1)), which over 20 bins of a few hundred samples is a
        # sizeable fraction of the error of the pooled value
        g1 = c3 / c2 ** 1.5
        g2 = c4 / c2 ** 2 - 3.0
        skew_b = np.where(ok, g1 * np.sqrt(n * (n - 1)) / (n - 2), 0.0)
        kurt_b = np.where(ok, (n - 1) / ((n - 2) * (n - 3)) * ((n + 1) * g2 + 6.0), 0.0)
        w = np.where(ok, n, 0.0)
        skew = (w * skew_b).sum(axis=1) / w.sum(axis=1)
        kurt = (w * kurt_b).sum(axis=1) / w.sum(axis=1)
    return skew, kurt


def _component(blocks: _Blocks, v, r, k, count, n_bins) -> ComponentStats:
    """ComponentStats of values ``v`` (their ratios r = v / G standardised for the moments)."""
    from scipy import stats as sps
    # data standardisation of r per bin, to keep the power sums well scaled
    c0 = np.bincount(k, minlength=n_bins).astype(np.float64)
    mu = np.bincount(k, weights=r, minlength=n_bins) / c0
    sd = np.sqrt(np.maximum(np.bincount(k, weights=(r - mu[k]) ** 2, minlength=n_bins) / c0, 0.0))
    if np.any(sd == 0):
        raise InsufficientDataError("a component is constant within a Gamma_m bin: no law to test")
    y = (r - mu[k]) / sd[k]
    skew, kurt = _moments(blocks, y, count)
    both = np.stack([skew, kurt], axis=1)
    if not np.all(np.isfinite(both)):
        raise InsufficientDataError("a jackknife replicate has a Gamma_m bin too small for its moments")
    cov = blocks.cov(both)
    obs = both[0]
    try:
        stat = float(obs @ np.linalg.solve(cov, obs))
    except np.linalg.LinAlgError:
        raise InsufficientDataError("the jackknife covariance of the moments is singular") from None
    total = blocks.total(v)
    n_rep = blocks.total(np.ones_like(v))
    means = total / n_rep
    centre = float(means[0])
    vb = blocks.per_bin(v - centre)
    vb2 = blocks.per_bin((v - centre) ** 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        bm = vb / count
        bvar = vb2[0] / count[0] - bm[0] ** 2
    return ComponentStats(mean=centre, mean_err=float(blocks.err(means)), sd=float(np.std(v)),
                          bin_mean=frozen(bm[0] + centre), bin_mean_err=frozen(blocks.err(bm)),
                          bin_var=frozen(bvar * count[0] / np.maximum(count[0] - 1, 1)),
                          skewness=float(obs[0]), skewness_err=float(np.sqrt(cov[0, 0])), kurtosis=float(obs[1]),
                          kurtosis_err=float(np.sqrt(cov[1, 1])), statistic=stat, p_value=float(sps.chi2.sf(stat, 2)))


def deviatoric_stats(gamma, shear, normal_diff, *, blocks=None, bins: int = 20) -> DeviatoricStats:
    """The law of the deviatoric components at fixed Gamma_m, and a Gaussianity test robust to block correlation.

    Gamma_m is cut into ``bins`` quantile bins of the pooled samples. Per bin:
    the count, the mean Gamma_m, the mean and variance of the shear and of the
    normal difference, the mean magnitude tau. Over all samples: the mean of
    each component (isotropy: 0) and the correlation of Gamma_m with tau.

    **Gaussianity at fixed Gamma_m.** Each component v is taken relative to
    its Gamma_m, r = v / G (the deviatoric scale grows with Gamma_m; at fixed
    G the ratio is Gaussian exactly when v is, and it keeps the spread nearly
    constant inside a bin, so a bin's finite width hardly mixes scales), and
    standardised within its bin, z = (r - mean_b) / sd_b. The skewness and
    excess kurtosis of z (the adjusted Fisher–Pearson G1, G2 of each bin,
    weighted by its count) are 0 for a Gaussian law at fixed G. Their
    covariance C comes from a delete-a-block jackknife (each replicate leaves
    out one block, or one group of blocks when there are more than 400, and
    redoes the whole standardisation), so samples correlated within blocks
    do not fake significance: W = m^T C^-1 m ~ chi2(2), m = (skewness,
    kurtosis). Why moments and not a Kolmogorov–Smirnov or Anderson–Darling
    distance: those need the null law of the distance for standardised,
    correlated samples, which only a model of the correlation could give;
    the jackknife gives the moments' sampling covariance from the data. Why
    the jackknife and not a block bootstrap: with correlated blocks the
    bootstrap understated the spread of the kurtosis (on synthetic data; the
    jackknife matched it), and the test rejected a Gaussian law too often.
    The chi-square law of W is asymptotic: it needs thousands of effectively
    independent samples. With a few hundred the kurtosis is skewed and
    correlated with its own error, and the test rejects a true Gaussian law
    more often than its level says (the calibration, measured on synthetic
    data with ``tests/test_deviatoric.py``: docs/stats.md, "Deviatoric
    stress").

    Errors: delete-a-block jackknife standard errors, the blocks as units.

    Parameters
    ----------
    gamma, shear, normal_diff : (n,) arrays
        Gamma_m and the deviatoric components (:func:`deviatoric`) of the
        same clusters; pool several packings of a group with their
        (packing, block) labels.
    blocks : (n,) int array, optional
        Block labels; None: independent samples.
    bins : int
        Quantile bins of Gamma_m (>= 1; each must hold at least 20 samples).

    Returns
    -------
    DeviatoricStats

    Raises
    ------
    InsufficientDataError
        Fewer than 20 samples per bin, a component constant in a bin, or
        fewer than 2 blocks.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import deviatoric_stats
    >>> rng = np.random.default_rng(0)
    >>> g = rng.gamma(20.0, 1.0, 20000)
    >>> res = deviatoric_stats(g, 0.1 * g * rng.normal(size=g.size), 0.1 * g * rng.normal(size=g.size))
    >>> bool(res.shear.p_value > 1e-3), bool(abs(res.shear.mean) < 4 * res.shear.mean_err)
    (True, True)
    >>> res = deviatoric_stats(g, 0.1 * g * rng.laplace(size=g.size), 0.1 * g * rng.normal(size=g.size))
    >>> bool(res.shear.p_value < 1e-6), bool(res.shear.kurtosis > 1.5)   # Laplace: excess kurtosis 3
    (True, True)
    """
    g = sample(gamma, "gamma")
    comps = []
    for name, v in (("shear", shear), ("normal_diff", normal_diff)):
        a = sample(v, name)
        if a.shape != g.shape:
            raise ValidationError(f"{name} must have one value per sample of gamma, shape {g.shape}, got {a.shape}")
        comps.append(a)
    if np.any(g <= 0):
        raise ValidationError("gamma must be > 0 (compressive clusters): the components are scaled by it")
    lab = labels(blocks, g.size, "blocks")
    nb = _int_value(bins, "bins")
    if nb < 1:
        raise ValidationError(f"bins must be an integer >= 1, got {bins!r}")
    if g.size < _MIN_PER_BIN * nb:
        raise InsufficientDataError(f"{g.size} samples for {nb} bins: at least {_MIN_PER_BIN} per bin are needed")
    if int(lab.max()) + 1 < 2:
        raise InsufficientDataError("a single block: the jackknife needs at least 2")
    edges = np.quantile(g, np.linspace(0.0, 1.0, nb + 1))
    edges = np.unique(edges)
    if edges.size < 2:
        raise InsufficientDataError("Gamma_m takes one value: no bins")
    nb = edges.size - 1
    k = np.clip(np.searchsorted(edges, g, side="right") - 1, 0, nb - 1)
    count0 = np.bincount(k, minlength=nb)
    if count0.min() < _MIN_PER_BIN:
        raise InsufficientDataError(f"a Gamma_m bin holds {int(count0.min())} samples (ties): at least "
                                    f"{_MIN_PER_BIN} are needed")
    bl = _Blocks(lab, k, nb)
    count = bl.per_bin(np.ones(g.size))
    shear_s, diff_s = (_component(bl, v, v / g, k, count, nb) for v in comps)
    tau = np.hypot(comps[0], comps[1])
    # correlation of G and tau from standardised power sums (data and replicates)
    gz = (g - g.mean()) / g.std()
    tz = (tau - tau.mean()) / tau.std() if tau.std() > 0 else np.zeros_like(tau)
    n = bl.total(np.ones(g.size))
    sg, st, sgg, stt, sgt = (bl.total(v) for v in (gz, tz, gz * gz, tz * tz, gz * tz))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = (sgt / n - sg * st / n ** 2) / np.sqrt((sgg / n - (sg / n) ** 2) * (stt / n - (st / n) ** 2))
    tau_bin = np.bincount(k, weights=tau, minlength=nb) / count0
    g_bin = np.bincount(k, weights=g, minlength=nb) / count0
    return DeviatoricStats(frozen(edges), frozen(count0, np.int64), frozen(g_bin), frozen(tau_bin), shear_s, diff_s,
                           float(corr[0]), float(bl.err(corr)), int(g.size), int(bl.n_blocks))
