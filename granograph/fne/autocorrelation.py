"""Mixing diagnostics of a Markov chain: :func:`integrated_autocorrelation_time` and :func:`effective_sample_size`.

Sokal's automatic window over the FFT autocorrelation of each series; the
FNE sampler (:mod:`granograph.fne.sampler`) reports them for its observables,
and they take any chain.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InsufficientDataError, ValidationError

__all__ = ["integrated_autocorrelation_time", "effective_sample_size"]


def _autocorrelation(x: np.ndarray) -> np.ndarray:
    """Normalised autocorrelation ``rho(t)``, t = 0..n-1, of the columns of ``x`` (n, k), by FFT."""
    n = x.shape[0]
    d = x - x.mean(axis=0)
    size = 1 << (2 * n - 1).bit_length()  # zero padding: a linear, not circular, correlation
    spec = np.fft.rfft(d, n=size, axis=0)
    acov = np.fft.irfft(spec * np.conj(spec), n=size, axis=0)[:n]
    with np.errstate(invalid="ignore", divide="ignore"):
        return acov / acov[0]


def integrated_autocorrelation_time(x, c: float = 5.0):
    """Integrated autocorrelation time of a chain, by Sokal's automatic window.

    ``tau = 1 + 2 sum_{t=1}^{W} rho(t)``, with ``rho`` the normalised
    autocorrelation and ``W`` the smallest lag with ``W >= c tau(W)``
    (A. Sokal, *Monte Carlo methods in statistical mechanics*, Cargese
    lectures 1996; the rule of the ``emcee`` package). ``tau`` is in steps of
    the series: the variance of the mean of n steps is ``tau var(x) / n``.
    An AR(1) chain ``x_t = phi x_{t-1} + noise`` has ``tau = (1 + phi) / (1 - phi)``.
    The estimate is reliable when ``n`` is at least about 50 tau.

    Parameters
    ----------
    x : array_like (n,) or (n, k)
        One series, or k series as columns.
    c : float
        Window factor (default 5).

    Returns
    -------
    float, or (k,) float64 for 2-d input
        NaN for a constant series (no fluctuation to correlate).

    Raises
    ------
    InsufficientDataError
        Fewer than 2 steps.
    ValidationError
        ``c`` not positive, ``x`` not numbers or more than 2-d.

    Examples
    --------
    >>> import numpy as np, granograph as gg
    >>> from scipy.signal import lfilter
    >>> x = lfilter([1.0], [1.0, -0.5], np.random.default_rng(1).normal(size=100_000))  # AR(1), phi = 0.5
    >>> tau = gg.fne.integrated_autocorrelation_time(x)  # (1 + 0.5) / (1 - 0.5) = 3
    >>> bool(abs(tau - 3.0) < 0.2)
    True
    """
    if not (isinstance(c, (int, float)) and math.isfinite(c) and c > 0):
        raise ValidationError(f"c must be a positive number, got {c!r}")
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError("x must be numbers") from None
    if a.ndim not in (1, 2):
        raise ValidationError(f"x must be 1-d or 2-d, got shape {a.shape}")
    cols = a.reshape(a.shape[0], -1)
    n = cols.shape[0]
    if n < 2:
        raise InsufficientDataError(f"an autocorrelation time needs at least 2 steps, got {n}")
    rho = _autocorrelation(cols)
    taus = 2.0 * np.cumsum(rho, axis=0) - 1.0
    lags = np.arange(n)[:, None]
    ok = lags >= c * taus
    # first lag where the window condition holds; the whole series when it never does
    window = np.where(ok.any(axis=0), np.argmax(ok, axis=0), n - 1)
    out = taus[window, np.arange(cols.shape[1])]
    out = np.where(np.isfinite(rho[0]), out, np.nan)
    return float(out[0]) if a.ndim == 1 else out


def effective_sample_size(x, c: float = 5.0):
    """Effective number of independent samples of a chain, ``n / tau``.

    ``tau`` is :func:`integrated_autocorrelation_time` (Sokal's window, factor ``c``).

    Examples
    --------
    >>> import numpy as np, granograph as gg
    >>> float(gg.fne.effective_sample_size(np.random.default_rng(0).normal(size=10_000))) > 8_000
    True
    """
    tau = integrated_autocorrelation_time(x, c)
    n = np.shape(x)[0]
    return n / tau
