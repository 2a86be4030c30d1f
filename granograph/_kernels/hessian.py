"""Triplets of the pair Hessian of frictionless disks, and the overlapping pairs of a Verlet list.

For a central pair potential V(r) with r = |b|, b = x_j - x_i, n = b / r, the
2 x 2 block of d^2 V / dx_j dx_j is

    K = V''(r) n n^T + (V'(r) / r) (I - n n^T) = k n n^T - (f / r) (I - n n^T)

with k = V'' the contact stiffness and f = -V' > 0 the repulsive force
magnitude; the pair adds K to the blocks (i, i) and (j, j) and -K to (i, j)
and (j, i). Both harmonic potentials have V'' constant per pair: k = 1 /
sigma^2 (soft-sphere) or 1 (linear-spring).
"""
import numpy as np
from numba import njit, uint64

from .ddouble import dd_pair


@njit(cache=True, error_model="numpy")
def hessian_triplets(bi, bj, bx, by, stiffness, fmag, stressed):
    """COO triplets (row, col, value) of the Hessian of a list of contacts.

    Parameters
    ----------
    bi, bj : int64 (M,)
        Block rows of the two grains of every contact (row of dof 2 b + a,
        a = 0 for x, 1 for y); a negative block drops that grain's rows
        and columns (a grain held fixed).
    bx, by : float64 (M,)
        Branch vector b_ij of every contact.
    stiffness : float64 (M,)
        k = V''(r) of every contact.
    fmag : float64 (M,)
        Repulsive force magnitude f = -V'(r) of every contact.
    stressed : bool
        Include the tension term -(f / r)(I - n n^T) (False: the stiffness
        matrix k n n^T alone, whose null space is the floppy modes).

    Returns
    -------
    rows, cols : int64 (16 M,)
    vals : float64 (16 M,)
        Duplicates are meant to be summed (scipy's COO to CSR does); blocks of
        dropped grains are left out.
    n : int
        Number of valid triplets (the first ``n`` entries).
    """
    m = bi.shape[0]
    rows = np.empty(16 * m, np.int64)
    cols = np.empty(16 * m, np.int64)
    vals = np.empty(16 * m, np.float64)
    t = 0
    for c in range(m):
        r = np.sqrt(bx[c] * bx[c] + by[c] * by[c])
        nx = bx[c] / r
        ny = by[c] / r
        k = stiffness[c]
        g = fmag[c] / r if stressed else 0.0
        # K = (k + g) n n^T - g I
        kxx = (k + g) * nx * nx - g
        kxy = (k + g) * nx * ny
        kyy = (k + g) * ny * ny - g
        a = bi[c]
        b = bj[c]
        for s in range(4):
            # blocks (a, a), (b, b): +K; (a, b), (b, a): -K
            p = a if s == 0 or s == 2 else b
            q = a if s == 0 or s == 3 else b
            if p < 0 or q < 0:
                continue
            sign = 1.0 if s < 2 else -1.0
            rows[t] = 2 * p
            cols[t] = 2 * q
            vals[t] = sign * kxx
            rows[t + 1] = 2 * p
            cols[t + 1] = 2 * q + 1
            vals[t + 1] = sign * kxy
            rows[t + 2] = 2 * p + 1
            cols[t + 2] = 2 * q
            vals[t + 2] = sign * kxy
            rows[t + 3] = 2 * p + 1
            cols[t + 3] = 2 * q + 1
            vals[t + 3] = sign * kyy
            t += 4
    return rows, cols, vals, t


@njit(cache=True, error_model="numpy")
def overlapping_pairs(pos, pos_lo, radii, pairs, potential):
    """The pairs of a Verlet list that overlap (delta > 0), with branch vector, stiffness and force.

    The branch vector is formed as :func:`forces.list_forces` forms it,
    b_ij = (x_j + offset) - x_i, so the contact set is exactly the one the
    force evaluation sees. With ``pos_lo`` of shape (N, 2) the positions are
    double-double and the overlap is the one ``list_forces`` with ``pos_lo`` sees
    (``ddouble.dd_pair``: overlaps of 1e-16 that float64 positions cannot
    resolve count); ``pos_lo`` of shape (0, 2): float64. ``pairs = (first,
    second, offx, offy, sigma)`` is the pair list of :func:`forces.list_forces`
    (its ``sigma`` is not read: the contact distance is formed here from
    ``radii``).

    Returns
    -------
    ci, cj : int64 (K,)
        The two grains of every overlapping pair.
    bx, by : float64 (K,)
        The branch vector (from the high parts).
    stiffness, fmag : float64 (K,)
        k = 1 / sigma^2 (soft-sphere, code 0) or 1 (linear-spring), and
        f = k delta.
    """
    first, second, offx, offy, _ = pairs
    m = second.shape[0]
    dd = pos_lo.shape[0] == pos.shape[0]
    delta = np.empty(m, np.float64)
    count = 0
    for p in range(m):
        i = uint64(first[p])
        j = uint64(second[p])
        sig = radii[i] + radii[j]
        dx = (pos[j, 0] + offx[p]) - pos[i, 0]
        dy = (pos[j, 1] + offy[p]) - pos[i, 1]
        if dd and dx * dx + dy * dy < (sig + 1e-6) * (sig + 1e-6):
            # close enough for the low parts to matter: the overlap in double-double
            d = dd_pair((pos[i, 0], pos_lo[i, 0], pos[i, 1], pos_lo[i, 1]),
                        (pos[j, 0], pos_lo[j, 0], pos[j, 1], pos_lo[j, 1]), offx[p], offy[p], sig)[3]
        else:
            d = sig - np.sqrt(dx * dx + dy * dy)
        delta[p] = d
        count += np.int64(d > 0.0)
    ci = np.empty(count, np.int64)
    cj = np.empty(count, np.int64)
    bx = np.empty(count, np.float64)
    by = np.empty(count, np.float64)
    stiffness = np.empty(count, np.float64)
    fmag = np.empty(count, np.float64)
    t = 0
    for p in range(m):
        if not delta[p] > 0.0:
            continue
        i = uint64(first[p])
        j = uint64(second[p])
        sig = radii[i] + radii[j]
        k = 1.0 / (sig * sig) if potential == 0 else 1.0
        ci[t] = first[p]
        cj[t] = second[p]
        bx[t] = (pos[j, 0] + offx[p]) - pos[i, 0]
        by[t] = (pos[j, 1] + offy[p]) - pos[i, 1]
        stiffness[t] = k
        fmag[t] = k * delta[p]
        t += 1
    return ci, cj, bx, by, stiffness, fmag


@njit(cache=True, error_model="numpy")
def first_crossing(pos, radii, pairs, block, dx, t_min):
    """The smallest t in (t_min, 1] at which a pair of a Verlet list starts or stops overlapping
    along the straight step ``x + t dx``; 2.0 when none does.

    ``block[g]`` is the row of grain g's step in ``dx`` ((2 K,) as x0, y0,
    x1, ...), -1 for grains that stay put. For a pair with branch vector b
    and relative step d, the contact distance sigma is crossed where
    ``|b + t d|^2 = sigma^2``, a quadratic in t; roots at or below ``t_min``
    are the round-off of pairs already at zero overlap and are ignored.
    ``pairs = (first, second, offx, offy, sigma)`` is the pair list of
    :func:`forces.list_forces` (sigma is formed from ``radii`` here, its
    ``sigma`` is not read).
    """
    first, second, offx, offy, _ = pairs
    best = 2.0
    for p in range(second.shape[0]):
        i = uint64(first[p])
        j = uint64(second[p])
        bi = block[i]
        bj = block[j]
        if bi < 0 and bj < 0:
            continue
        dxi = dx[2 * bi] if bi >= 0 else 0.0
        dyi = dx[2 * bi + 1] if bi >= 0 else 0.0
        dxj = dx[2 * bj] if bj >= 0 else 0.0
        dyj = dx[2 * bj + 1] if bj >= 0 else 0.0
        ex = dxj - dxi
        ey = dyj - dyi
        a = ex * ex + ey * ey
        if a == 0.0:
            continue
        bx = (pos[j, 0] + offx[p]) - pos[i, 0]
        by = (pos[j, 1] + offy[p]) - pos[i, 1]
        sig = radii[i] + radii[j]
        c = bx * ex + by * ey
        s0 = bx * bx + by * by - sig * sig
        disc = c * c - a * s0
        if disc < 0.0:
            continue
        root = np.sqrt(disc)
        # the two roots, (-c - root) / a <= (-c + root) / a; the first one above t_min counts
        t1 = (-c - root) / a
        t2 = (-c + root) / a
        if t1 > t_min and t1 < best:
            best = t1
        elif t2 > t_min and t2 < best:
            best = t2
    return best
