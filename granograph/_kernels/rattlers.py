"""Iterative rattler removal on a contact list."""
import numpy as np
from numba import njit

from .csr import scratch



def remove_rattlers(n, edges, threshold, buf=np):
    """Mark grains with fewer than ``threshold`` live contacts, iteratively.

    Parameters
    ----------
    n : int
        Number of grains.
    edges : int64 array (M, 2)
        Contact end points (read in place, any memory layout).
    threshold : int
        A grain with fewer live contacts than this is a rattler.

    Returns
    -------
    rattler : bool array (N,)
    live : bool array (M,)   contacts whose both grains are non-rattlers

    Outputs and scratch from ``buf``. The incidence
    lists are scratch of 32-bit contact numbers when they fit (half the memory
    traffic of their random writes).
    """
    m = edges.shape[0]
    rattler = buf.zeros(n, np.bool_)
    live = buf.empty(m, np.bool_)
    live[:] = True
    inc = buf.empty(2 * m, np.int32 if m < 2 ** 31 else np.int64)
    deg, start, fill, stack = scratch(buf, np.int64, n, n + 1, n, n)
    deg[:] = 0
    start[:] = 0
    _remove_rattlers_into(n, edges, threshold, (rattler, live), (inc, deg, start, fill, stack))
    return rattler, live


@njit(cache=True)
def _remove_rattlers_into(n, edges, threshold, out, scratch):
    """The work of :func:`remove_rattlers` into ``out = (rattler, live)``. ``scratch = (inc, deg, start,
    fill, stack)``: ``inc`` (2M,) is scratch space for the incidence lists, ``deg`` and ``start`` zeroed
    (N,) and (N + 1,), ``fill`` and ``stack`` (N,) scratch."""
    rattler, live = out
    inc, deg, start, fill, stack = scratch
    m = edges.shape[0]
    for c in range(m):
        deg[edges[c, 0]] += 1
        deg[edges[c, 1]] += 1
    # CSR of incident contacts
    for g in range(n):
        start[g + 1] = start[g] + deg[g]
    fill[:] = start[:n]
    for c in range(m):
        i = edges[c, 0]
        j = edges[c, 1]
        inc[fill[i]] = c
        fill[i] += 1
        inc[fill[j]] = c
        fill[j] += 1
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
                other = edges[c, 1] if edges[c, 0] == g else edges[c, 0]
                deg[other] -= 1
                if not rattler[other] and deg[other] < threshold:
                    rattler[other] = True
                    stack[top] = other
                    top += 1
