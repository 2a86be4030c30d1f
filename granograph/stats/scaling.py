"""The scaling form: x = N' Gamma_m / Gamma_N and its gamma law P_m(x) (DESIGN §7).

With a density of states Omega ~ Gamma^{N a}, the distribution of
x = N' Gamma_m / Gamma_N over m-grain clusters is predicted to be

    P_m(x) = a^{m a + 1} x^{m a} exp(-a x) / Gamma(m a + 1),

a gamma law with shape m a + 1 and rate a (mean m + 1/a). Many packings
collapse on it, and a(<z>) gives the equation of state alpha = N a / Gamma_N.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import positive_number
from .._value import FrozenValue
from ._common import InsufficientDataError, ValidationError, labels, sample

__all__ = ["GammaLawFit", "scaling_x", "fit_gamma_law"]


def scaling_x(gamma_m, n_nonrattlers, gamma_n) -> np.ndarray:
    """The scaling variable x = N' Gamma_m / Gamma_N.

    Parameters
    ----------
    gamma_m : array
        Cluster virials Gamma_m (any shape).
    n_nonrattlers : int or array
        N', the non-rattler count of the packing (> 0); broadcasts against
        ``gamma_m``.
    gamma_n : float or array
        Gamma_N, the packing's total virial (> 0); broadcasts likewise.

    Returns
    -------
    x : float64 array of the broadcast shape
        Dimensionless; its mean over clusters that tile the packing is m.

    Examples
    --------
    >>> from granograph.stats import scaling_x
    >>> scaling_x([0.5, 1.0], 100, 50.0).tolist()
    [1.0, 2.0]
    """
    values = {}
    for name, v in (("gamma_m", gamma_m), ("n_nonrattlers", n_nonrattlers), ("gamma_n", gamma_n)):
        try:
            values[name] = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValidationError(f"{name} must be numeric") from None
        if not np.all(np.isfinite(values[name])):
            raise ValidationError(f"{name} must be finite")
    for name in ("n_nonrattlers", "gamma_n"):
        if not np.all(values[name] > 0):
            raise ValidationError(f"{name} must be > 0")
    try:
        return np.asarray(values["n_nonrattlers"] * values["gamma_m"] / values["gamma_n"], dtype=np.float64)
    except ValueError as exc:
        raise ValidationError(f"gamma_m, n_nonrattlers and gamma_n do not broadcast: {exc}") from None


@dataclass(frozen=True, eq=False)
class GammaLawFit(FrozenValue):
    """Maximum-likelihood fit of the scaling form P_m(x) (shape m a + 1, rate a).

    Attributes
    ----------
    a : float
        The rate a (per unit x).
    a_err : float
        Standard error: cluster-robust (sandwich) with blocks, observed
        information for independent samples.
    m : float
        Cluster size.
    n : int
        Samples used.
    gof : float
        Kolmogorov-Smirnov distance sup_x |F_n(x) - F(x; a)| between the
        empirical and the fitted CDF (0..1, smaller is better; about
        0.9 / sqrt(n) is typical for independent samples of the law).
    loglik : float
        Log-likelihood at the fit.
    """

    a: float
    a_err: float
    m: float
    n: int
    gof: float
    loglik: float

    @property
    def shape(self) -> float:
        """m a + 1."""
        return self.m * self.a + 1.0

    def pdf(self, x) -> np.ndarray:
        """The fitted density P_m(x) = a^{m a + 1} x^{m a} exp(-a x) / Gamma(m a + 1)."""
        from scipy import stats as sps
        return sps.gamma.pdf(np.asarray(x, dtype=np.float64), self.shape, scale=1.0 / self.a)

    def cdf(self, x) -> np.ndarray:
        """The fitted cumulative distribution."""
        from scipy import stats as sps
        return sps.gamma.cdf(np.asarray(x, dtype=np.float64), self.shape, scale=1.0 / self.a)

    def confidence_interval(self, level: float = 0.6827) -> tuple[float, float]:
        """The normal-approximation interval a -/+ z a_err at ``level``."""
        from scipy import stats as sps
        if not 0.0 < level < 1.0:
            raise ValidationError(f"level must lie in (0, 1), got {level!r}")
        h = float(sps.norm.ppf(0.5 + 0.5 * level)) * self.a_err
        return (self.a - h, self.a + h)


def fit_gamma_law(x, m, *, blocks=None) -> GammaLawFit:
    """Maximum-likelihood a of the scaling form P_m(x) = a^{m a+1} x^{m a} e^{-a x} / Gamma(m a + 1).

    The score per sample is

        s_i(a) = m log a + (m a + 1)/a + m log x_i - x_i - m psi(m a + 1),

    and sum_i s_i(a) = 0 has exactly one root (the log-likelihood is concave
    in a), found by Brent's method from a moment bracket. Errors: with
    ``blocks``, the cluster-robust (sandwich) variance
    [G / (G - 1)] sum_g S_g^2 / H^2 over the G blocks (S_g the block's summed
    score, H = n l''(a) with l''(a) = m/a - 1/a^2 - m^2 psi'(m a + 1));
    without, the observed information -1/H. Assumes every sample follows the
    same law (the collapse of the packings pooled).

    Parameters
    ----------
    x : (n,) array
        Scaling variables x = N' Gamma_m / Gamma_N (> 0), e.g. pooled over
        packings with :func:`scaling_x`.
    m : float
        Cluster size (> 0).
    blocks : (n,) int array, optional
        Block label of each sample (spatial blocks, or the packing when
        pooling packings); at least 2 blocks.

    Returns
    -------
    GammaLawFit

    Raises
    ------
    InsufficientDataError
        Fewer than 3 samples, or samples with no spread (a diverges).

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import fit_gamma_law
    >>> m, a = 8, 2.0
    >>> x = np.random.default_rng(0).gamma(m * a + 1, 1 / a, 5000)
    >>> fit = fit_gamma_law(x, m)
    >>> bool(abs(fit.a - a) < 4 * fit.a_err), bool(fit.gof < 0.03)
    (True, True)
    """
    from scipy import optimize, special, stats as sps  # imported on use: scipy.stats is slow to import (docs/stats.md)

    v = sample(x, "x")
    if not np.all(v > 0):
        raise ValidationError(f"x must be > 0; element {int(np.flatnonzero(v <= 0)[0])} is not")
    mm = positive_number("m", m)
    lab = labels(blocks, v.size, "blocks")
    n = v.size
    if n < 3:
        raise InsufficientDataError(f"{n} samples: the gamma-law fit needs at least 3")
    mean_x, mean_log = float(v.mean()), float(np.log(v).mean())

    def score(a):  # mean score per sample
        return mm * np.log(a) + mm + 1.0 / a - mm * special.digamma(mm * a + 1.0) + mm * mean_log - mean_x

    var = float(v.var())
    if not var > 0:
        raise InsufficientDataError("all x are equal: the rate a is not determined")
    a0 = mean_x / var  # the moment estimate (mean / variance of a gamma law)
    lo, hi = a0, a0
    for _ in range(200):
        if score(lo) > 0:
            break
        lo *= 0.5
    for _ in range(200):
        if score(hi) < 0:
            break
        hi *= 2.0
    else:
        raise InsufficientDataError("the x samples are too narrow for a gamma law of this m: a diverges")
    a = float(optimize.brentq(score, lo, hi, xtol=1e-14 * hi, rtol=1e-14))
    shape = mm * a + 1.0
    per_sample = mm * np.log(a) + shape / a + mm * np.log(v) - v - mm * special.digamma(shape)
    curv = n * (mm / a - 1.0 / a**2 - mm**2 * special.polygamma(1, shape))
    if blocks is None:
        a_err = float(np.sqrt(-1.0 / curv))
    else:
        n_blocks = int(lab.max()) + 1
        if n_blocks < 2:
            raise InsufficientDataError("a single block: the cluster-robust variance needs at least 2")
        per_block = np.bincount(lab, weights=per_sample, minlength=n_blocks)
        a_err = float(np.sqrt(n_blocks / (n_blocks - 1.0) * (per_block**2).sum()) / abs(curv))
    loglik = float((shape * np.log(a) + mm * a * np.log(v) - a * v).sum() - n * special.gammaln(shape))
    cdf = np.sort(sps.gamma.cdf(v, shape, scale=1.0 / a))
    k = np.arange(1, n + 1)
    gof = float(max((k / n - cdf).max(), (cdf - (k - 1) / n).max()))
    return GammaLawFit(a, a_err, mm, int(n), gof, loglik)
