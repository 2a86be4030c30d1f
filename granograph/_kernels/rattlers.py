"""Iterative rattler removal on a contact list."""
import numpy as np
from numba import njit


def remove_rattlers(n, ci, cj, threshold):
    """Mark grains with fewer than ``threshold`` live contacts, iteratively.

    Parameters
    ----------
    n : int
        Number of grains.
    ci, cj : int64 arrays (M,)
        Contact end points.
    threshold : int
        A grain with fewer live contacts than this is a rattler.

    Returns
    -------
    rattler : bool array (N,)
    live : bool array (M,)   contacts whose both grains are non-rattlers

    Outputs allocated by numpy (huge pages for large arrays).
    """
    m = ci.shape[0]
    rattler = np.zeros(n, np.bool_)
    live = np.ones(m, np.bool_)
    inc = np.empty(2 * m, np.int64)
    _remove_rattlers_into(n, ci, cj, threshold, rattler, live, inc)
    return rattler, live


@njit(cache=True)
def _remove_rattlers_into(n, ci, cj, threshold, rattler, live, inc):
    """The work of :func:`remove_rattlers`; ``inc`` (2M,) is scratch space for the incidence lists."""
    m = ci.shape[0]
    deg = np.zeros(n, np.int64)
    for c in range(m):
        deg[ci[c]] += 1
        deg[cj[c]] += 1
    # CSR of incident contacts
    start = np.zeros(n + 1, np.int64)
    for g in range(n):
        start[g + 1] = start[g] + deg[g]
    fill = start[:n].copy()
    for c in range(m):
        inc[fill[ci[c]]] = c
        fill[ci[c]] += 1
        inc[fill[cj[c]]] = c
        fill[cj[c]] += 1
    stack = np.empty(n, np.int64)
    top = 0
    for g in range(n):
        if deg[g] < threshold:
            rattler[g] = True
            stack[top] = g
            top += 1
    while top > 0:
        top -= 1
        g = stack[top]
        for a in range(start[g], start[g + 1]):
            c = inc[a]
            if live[c]:
                live[c] = False
                other = cj[c] if ci[c] == g else ci[c]
                deg[other] -= 1
                if not rattler[other] and deg[other] < threshold:
                    rattler[other] = True
                    stack[top] = other
                    top += 1
