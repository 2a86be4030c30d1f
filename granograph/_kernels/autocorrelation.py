"""Sokal's automatic window over the autocovariance of one series, by plain loops.

The window is a discrete outcome (the first lag where a sum of
autocorrelations crosses a line), so every sum here runs in one fixed order,
compiled without fastmath: no FFT, no BLAS, no reassociation, and the same
window on every CPU.
"""
import numpy as np
from numba import njit


def sokal_window(x, c, buf=np):
    """Mean, lag-0 sum of squares, ``tau`` and window ``W`` of the series ``x`` (n,) float64, n >= 2.

    ``rho(t) = C(t) / C(0)`` with ``C(t) = sum_{i < n - t} d_i d_{i + t}``
    over the deviations ``d = x - mean``; ``tau(W) = 1/2 + sum_{t=1}^{W}
    rho(t)``, and ``W`` is the smallest lag with ``W >= c tau(W)`` (n - 1
    when none is). A series whose deviations square to exactly zero gives
    ``C(0) = 0``, ``tau = 0`` and ``W = 0``: the caller says it has no
    variance.

    Returns ``(mean, c0, tau, window)``. The deviations are scratch from ``buf``.
    """
    d = buf.empty(x.shape[0])
    return _sokal_window_into(x, c, d)


@njit(cache=True)
def _sokal_window_into(x, c, d):
    """The work of :func:`sokal_window`; ``d`` (n,) is scratch for the deviations.

    Each lag costs one pass over the series and the loop stops at the
    window: O(n W) work, no autocovariance past the lag that is needed.
    """
    n = x.shape[0]
    total = 0.0
    for i in range(n):
        total += x[i]
    mean = total / n
    c0 = 0.0
    for i in range(n):
        d[i] = x[i] - mean
        c0 += d[i] * d[i]
    if not c0 > 0.0:
        return mean, c0, 0.0, np.int64(0)
    tau = 0.5
    for w in range(1, n):
        s = 0.0
        for i in range(n - w):
            s += d[i] * d[i + w]
        tau += s / c0
        if w >= c * tau:
            return mean, c0, tau, np.int64(w)
    # with the mean subtracted the autocorrelations of all lags sum to -1/2, so tau(n - 1) is zero up to
    # rounding and the last lag closes the window: this return is reached only if rounding leaves
    # c tau(n - 1) above n - 1
    return mean, c0, tau, np.int64(n - 1)
