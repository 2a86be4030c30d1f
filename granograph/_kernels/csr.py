"""Polygon areas over CSR segments (rows grouped by ``ptr``)."""
import numpy as np
from numba import njit


def scratch(buf, dtype, *sizes):
    """Views of one uninitialised ``dtype`` array from ``buf.empty``, of the given lengths, in order.

    ``buf`` is the caller's allocator (anything with numpy's ``empty``, numpy
    itself by default in the kernels). One allocation instead of several.

    Examples
    --------
    >>> import numpy as np
    >>> [a.shape for a in scratch(np, np.int64, 3, 2)]
    [(3,), (2,)]
    """
    whole = buf.empty(int(sum(sizes)), dtype)
    out = []
    a = 0
    for s in sizes:
        out.append(whole[a:a + s])
        a += s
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


@njit(cache=True)
def flatnonzero(mask, out):
    """``numpy.flatnonzero(mask)`` written into ``out`` (as long as the number of true entries)."""
    k = 0
    for r in range(mask.shape[0]):
        if mask[r]:
            out[k] = r
            k += 1
    return out


@njit(cache=True)
def group_by(n_groups, key):
    """Stable counting sort of the rows by ``key`` (values in ``0 .. n_groups - 1``).

    Returns ``(start (n_groups + 1,), order (R,))``: the rows of group g are
    ``order[start[g]:start[g + 1]]``, in their original order.
    """
    start = np.zeros(n_groups + 1, np.int64)
    order = np.empty(key.shape[0], np.int64)
    group_by_into(n_groups, key, start, order, np.empty(n_groups, np.int64))
    return start, order


@njit(cache=True)
def group_by_into(n_groups, key, start, order, fill):
    """:func:`group_by` into given arrays (``start`` zeroed, ``order`` of R rows, ``fill`` (n_groups,) scratch).

    Callers on large inputs pass scratch from their allocator (see
    :func:`scratch`): memory they may reuse, where numba's runtime would ask
    the system for fresh pages.
    """
    for r in range(key.shape[0]):
        start[key[r] + 1] += 1
    for g in range(n_groups):
        start[g + 1] += start[g]
    fill[:] = start[:n_groups]
    for r in range(key.shape[0]):
        order[fill[key[r]]] = r
        fill[key[r]] += 1
