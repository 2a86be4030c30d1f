"""Correlated frames of one run: the integrated autocorrelation time and errors from blocks of frames.

Consecutive frames of a trajectory are correlated, so a per-frame series
(Gamma_N, the mean of a cluster statistic, ...) holds fewer independent
values than frames. :func:`integrated_autocorrelation_time` measures how many
frames apart two values are effectively independent (Sokal's convention and
automatic window), :func:`block_length` turns that time into a length of
blocks of consecutive frames, and :func:`time_blocks` and
:func:`block_mean_error` take the error of the run's mean from the means of
those blocks (batch means).

Every sum behind the window runs in one fixed order (a plain-loop kernel
without fastmath, no FFT or BLAS): the window is a discrete outcome and is
the same on every CPU.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _pool
from .._checks import integer, positive_number
from .._kernels.autocorrelation import sokal_window
from .._value import FrozenValue
from ._common import InsufficientDataError, ValidationError, sample

__all__ = ["AutocorrelationTime", "integrated_autocorrelation_time", "block_length", "time_blocks",
           "block_mean_error"]

#: Fewest frames of a series whose autocorrelation time is estimated.
_MIN_FRAMES = 4
#: Sokal's rule of thumb: the estimate of tau is trustworthy from about this many autocorrelation times of data.
RELIABLE_TAUS = 50
#: Blocks of :func:`block_length` are this many autocorrelation times long (why: its docstring).
BLOCK_TAUS = 10


@dataclass(frozen=True, eq=False)
class AutocorrelationTime(FrozenValue):
    """The integrated autocorrelation time of one series, from Sokal's automatic window.

    Attributes
    ----------
    tau : float
        ``tau_int = 1/2 + sum_{t=1}^{W} rho(t)``, in frames (Sokal's
        convention): 1/2 for independent frames, and the variance of the mean
        of n frames is about ``2 tau sigma^2 / n``. Below 1/2 for an
        anticorrelated series.
    tau_err : float
        Its statistical error, ``sqrt(2 (2W + 1) / n) |tau|`` (Madras & Sokal).
    window : int
        The window ``W``: the smallest lag with ``W >= c tau(W)``.
    n : int
        Frames of the series.
    n_effective : float
        ``n / (2 tau)``, the number of effectively independent frames, capped
        at ``n`` (an anticorrelated series is not counted as more frames than
        it has).
    reliable : bool
        ``n >= 50 tau`` (Sokal's rule of thumb: below about 50 autocorrelation
        times of data the window and tau are themselves unreliable) and the
        window closed before the end of the series.
    """

    tau: float
    tau_err: float
    window: int
    n: int
    n_effective: float
    reliable: bool


def integrated_autocorrelation_time(x, *, c: float = 5.0) -> AutocorrelationTime:
    """Integrated autocorrelation time of a per-frame series, by Sokal's automatic window.

    With the mean subtracted, the autocovariance is ``C(t) = (1/n)
    sum_{i=0}^{n-1-t} d_i d_{i+t}`` (the biased estimator, which keeps
    ``|rho(t)| <= 1``) and ``rho(t) = C(t) / C(0)``. The estimate is
    ``tau(W) = 1/2 + sum_{t=1}^{W} rho(t)`` at the smallest window ``W`` with
    ``W >= c tau(W)`` (A. D. Sokal, *Monte Carlo methods in statistical
    mechanics: foundations and new algorithms*, Cargèse lectures 1996; N.
    Madras & A. D. Sokal, J. Stat. Phys. 50, 109, 1988): the window grows
    with tau, so it holds the correlated lags and leaves out the long noisy
    tail. For an autocorrelation ``rho(t) = e^(-t / tau)`` the window misses
    a fraction of about ``e^(-c)`` of tau (0.7 % at c = 5).

    An AR(1) series ``x_t = r x_{t-1} + e_t`` has ``tau = (1 + r) / (2 (1 - r))``.

    Sokal's convention is half that of :func:`granograph.fne.integrated_autocorrelation_time`
    (``1 + 2 sum rho``, the convention of ``emcee``), which also sets its window by that larger value.

    The autocovariance is summed lag by lag in a plain loop, not by FFT or
    BLAS: the window is a discrete outcome and must not depend on the CPU.
    The series is first scaled by a power of two so that its largest
    magnitude lies in [1/2, 1): exact (but for elements some 2^1000 times
    smaller than the largest, which are lost anyway), so the sums round as
    they would unscaled, and no square overflows or underflows. The work is
    O(n W).

    Parameters
    ----------
    x : (n,) array_like
        The series, one value per frame in frame order, n >= 4.
    c : float
        Window factor (> 0; default 5). Larger c trades a wider, noisier
        window for less of a slow tail left out.

    Returns
    -------
    AutocorrelationTime

    Raises
    ------
    ValidationError
        ``x`` not a 1-D array of finite numbers (the message names ``x`` and
        the first bad element), or ``c`` not a finite number > 0.
    InsufficientDataError
        Fewer than 4 frames, or a constant series: it has no variance, so no
        autocorrelation to measure (neither 1/2 nor any other tau is true of it).

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> from granograph.stats import integrated_autocorrelation_time
    >>> x = lfilter([1.0], [1.0, -0.8], np.random.default_rng(3).normal(size=20_000))  # AR(1), r = 0.8
    >>> a = integrated_autocorrelation_time(x)  # the truth is (1 + 0.8) / (2 (1 - 0.8)) = 4.5
    >>> bool(abs(a.tau - 4.5) < 3 * a.tau_err), a.reliable, a.window >= 5 * a.tau
    (True, True, True)
    """
    cc = positive_number("c", c)
    arr = sample(x, "x")
    n = arr.size
    if n < _MIN_FRAMES:
        raise InsufficientDataError(f"an autocorrelation time needs at least {_MIN_FRAMES} frames, got {n}")
    if np.all(arr == arr[0]):
        raise InsufficientDataError("x is constant: a series without variance has no autocorrelation time")
    # rho is scale free: scaling by a power of two is exact and changes no rounding of the sums, but keeps
    # the squares of the deviations from overflowing (x ~ 1e200) or underflowing (x ~ 1e-160)
    _, exponent = np.frexp(np.max(np.abs(arr)))
    scaled = np.ldexp(arr, -int(exponent))
    _, c0, tau, window = sokal_window(scaled, cc, buf=_pool)
    if not c0 > 0.0:
        # not reached: a non-constant series scaled to a largest magnitude in [1/2, 1) has a deviation of at
        # least 2^-54; kept so that a zero variance can never pass on as tau = 0
        raise InsufficientDataError("x has no variance that float64 resolves")
    tau = float(tau)
    window = int(window)
    tau_err = math.sqrt(2.0 * (2 * window + 1) / n) * abs(tau)
    n_eff = float(n) if 2.0 * tau <= 1.0 else min(float(n), n / (2.0 * tau))
    reliable = bool(n >= RELIABLE_TAUS * tau and window < n - 1)
    return AutocorrelationTime(tau=tau, tau_err=tau_err, window=window, n=n, n_effective=n_eff,
                               reliable=reliable)


def block_length(tau) -> int:
    """Frames per block for :func:`block_mean_error`: ``max(1, ceil(10 tau))``.

    Batch means underestimate the variance of the mean because neighbouring
    blocks are correlated across their common edge: to first order the
    relative bias is ``-2 sum_{t>=1} t C(t) / (b sum_{all t} C(t))`` for
    blocks of ``b`` frames, about ``-tau / b`` for an exponential decay
    (``-2 r / ((1 - r^2) b)`` for AR(1)). Longer blocks cut that bias but
    leave fewer blocks, and the error estimated from few blocks is itself
    noisy (the mean over it follows a t law with ``n_blocks - 1`` degrees
    of freedom, whose tails are heavier). Blocks of 10 tau balance the two
    for runs of about 100 to 500 tau: the variance is short by about 1/10
    (the error by 5 %) and a run of 100 tau still gives 10 blocks. Blocks of
    2 tau, "just longer than the correlation", leave the error too small by
    about a quarter.

    Measured on AR(1) runs of 2000 frames (r = 0, 0.5, 0.8, 0.95, 500 runs
    each, tau estimated from each run, ``tests/test_autocorrelation.py``):
    the true mean lies within 1 error in 63 - 68 % of runs (66.3 % pooled)
    and within 2 errors in 92 - 95 % (93.0 % pooled); with blocks of 2 tau,
    56 % and 87 % for the correlated runs. Runs shorter than about 100 tau
    give fewer than 10 blocks and a rougher error.

    Parameters
    ----------
    tau : float or AutocorrelationTime
        An integrated autocorrelation time in frames (Sokal's convention,
        :func:`integrated_autocorrelation_time`); any finite value (an
        estimate at or below zero gives blocks of one frame).

    Returns
    -------
    int
        At least 1.

    Examples
    --------
    >>> from granograph.stats import block_length
    >>> block_length(0.5), block_length(4.5), block_length(-0.2)
    (5, 45, 1)
    """
    value = tau.tau if isinstance(tau, AutocorrelationTime) else tau
    if isinstance(value, (bool, np.bool_)):
        raise ValidationError(f"tau must be a finite number, got {tau!r}")
    try:
        t = float(value)
    except (TypeError, ValueError):
        raise ValidationError(f"tau must be a finite number, got {tau!r}") from None
    if not math.isfinite(t):
        raise ValidationError(f"tau must be a finite number, got {tau!r}")
    return max(1, math.ceil(BLOCK_TAUS * t))


def time_blocks(n, length) -> np.ndarray:
    """Labels of consecutive blocks of ``length`` frames, the short last block merged into the one before.

    Frame i is in block ``min(i // length, n_blocks - 1)`` with ``n_blocks =
    max(1, n // length)``: every block holds ``length`` frames except the
    last, which holds ``length`` to ``2 length - 1``; a run shorter than
    ``length`` is one block.

    Parameters
    ----------
    n : int
        Frames (>= 0).
    length : int
        Frames per block (>= 1), e.g. :func:`block_length`.

    Returns
    -------
    (n,) int64
        Labels 0 .. n_blocks - 1, nondecreasing.

    Examples
    --------
    >>> from granograph.stats import time_blocks
    >>> time_blocks(7, 3).tolist(), time_blocks(2, 3).tolist()
    ([0, 0, 0, 1, 1, 1, 1], [0, 0])
    """
    nn = integer("n", n, 0)
    b = integer("length", length, 1)
    n_blocks = max(1, nn // b)
    return np.minimum(np.arange(nn, dtype=np.int64) // b, n_blocks - 1)


def block_mean_error(x, length) -> float:
    """Standard error of the mean of ``x`` from the means of blocks of consecutive frames (batch means).

    With blocks k of ``n_k`` frames (:func:`time_blocks`) and block means
    ``m_k``, the mean is ``m = sum_k n_k m_k / n`` and its error
    ``sqrt(s^2 / n)`` with ``s^2 = sum_k n_k (m_k - m)^2 / (n_blocks - 1)``:
    for block means independent with variance ``s^2 / n_k`` (blocks much
    longer than the autocorrelation time) this is unbiased, and with equal
    blocks it is the textbook ``std(m_k) / sqrt(n_blocks)``.

    Parameters
    ----------
    x : (n,) array_like
        The series, in frame order, finite.
    length : int
        Frames per block (>= 1), e.g. ``block_length(integrated_autocorrelation_time(x))``.

    Returns
    -------
    float

    Raises
    ------
    ValidationError
        ``x`` not 1-D finite numbers, ``length`` not an integer >= 1.
    InsufficientDataError
        Fewer than two blocks (n < 2 length): one block mean has no spread.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import block_mean_error
    >>> x = np.repeat([1.0, 3.0], 5)  # two blocks of five frames, means 1 and 3
    >>> block_mean_error(x, 5)  # sqrt((5 * 1 + 5 * 1) / 1 / 10)
    1.0
    """
    arr = sample(x, "x")
    b = integer("length", length, 1)
    n = arr.size
    if n < 2 * b:
        raise InsufficientDataError(f"block_mean_error needs at least two blocks of {b} frames, got {n} frames")
    lab = time_blocks(n, b)
    sizes = np.bincount(lab).astype(np.float64)
    means = np.bincount(lab, weights=arr) / sizes
    m = float(np.sum(sizes * means) / n)
    s2 = float(np.sum(sizes * (means - m) ** 2)) / (sizes.size - 1)
    return math.sqrt(s2 / n)
