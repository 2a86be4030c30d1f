"""Reductions over CSR segments (rows grouped by ``ptr``)."""
import numpy as np
from numba import njit


@njit(cache=True)
def segment_sum(ptr, values):
    """Row sums of ``values`` (R, K) over the segments ``ptr`` (S+1,): (S, K).

    Empty segments give zero rows.
    """
    ns = ptr.shape[0] - 1
    k = values.shape[1]
    out = np.zeros((ns, k), np.float64)
    for s in range(ns):
        for r in range(ptr[s], ptr[s + 1]):
            for q in range(k):
                out[s, q] += values[r, q]
    return out


@njit(cache=True)
def cyclic_next(ptr):
    """Index of the next row within its segment, cyclically: (R,) int64."""
    ns = ptr.shape[0] - 1
    out = np.empty(ptr[ns], np.int64)
    for s in range(ns):
        a = ptr[s]
        b = ptr[s + 1]
        for r in range(a, b):
            out[r] = r + 1 if r + 1 < b else a
    return out


@njit(cache=True)
def shoelace(ptr, xy):
    """Signed areas (counterclockwise positive) of the polygons ``xy[ptr[s]:ptr[s+1]]``.

    Coordinates are taken relative to each polygon's first vertex, so large
    offsets cost no precision.
    """
    ns = ptr.shape[0] - 1
    out = np.zeros(ns, np.float64)
    for s in range(ns):
        a = ptr[s]
        b = ptr[s + 1]
        if b - a < 3:
            continue
        x0 = xy[a, 0]
        y0 = xy[a, 1]
        acc = 0.0
        for r in range(a, b):
            q = r + 1 if r + 1 < b else a
            acc += (xy[r, 0] - x0) * (xy[q, 1] - y0) - (xy[q, 0] - x0) * (xy[r, 1] - y0)
        out[s] = 0.5 * acc
    return out
