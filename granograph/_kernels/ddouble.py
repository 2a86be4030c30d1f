"""Double-double arithmetic (private): error-free sums and products, and the pair geometry.

A double-double number is an unevaluated sum ``hi + lo`` of two float64 with
``|lo| <= ulp(hi) / 2``; it carries about 106 bits. The primitives are
Dekker's and Knuth's error-free transformations (``two_sum``,
``fast_two_sum``, ``two_prod`` with Veltkamp's split), written without
fused multiply-add so that they are exact on every machine numba targets
(numba compiles without ``fastmath`` here, so LLVM does not contract
``a * b + c``).

Where things are
----------------
- this module: ``two_sum``, ``fast_two_sum``, ``split``, ``two_prod``,
  ``renorm``, ``dd_add``, ``dd_add_f``, ``dd_mul``, ``dd_sqrt``, the branch
  component ``dd_branch``, the pair primitive ``dd_pair``, and two array
  kernels: ``renorm_into`` and ``wrap_dd_into`` (whole-box wrapping that keeps
  hi + lo);
- ``granograph._kernels.forces.list_forces_dd``: the double-double twin of
  ``list_forces`` (same signature plus ``pos_lo`` after ``pos``, same
  returns and branch vector convention), built on ``dd_pair``.

Why the overlap, not only the displacement, is formed in double-double:
near jamming delta = sigma - r is about 1e-7 sigma, and ``r = |b|`` rounded
to float64 already has an absolute error of eps r, 1e-9 of delta. So
``dd_pair`` forms b, r^2, r and delta in double-double and rounds once, at
the end.
"""
import numpy as np
from numba import njit

# Veltkamp's splitter for float64: 2^27 + 1 (53 = 26 + 27 bits)
_SPLITTER = 134217729.0


@njit(cache=True)
def two_sum(a, b):
    """s + e == a + b exactly, s = fl(a + b) (Knuth; no ordering of a and b needed)."""
    s = a + b
    bb = s - a
    e = (a - (s - bb)) + (b - bb)
    return s, e


@njit(cache=True)
def fast_two_sum(a, b):
    """s + e == a + b exactly, s = fl(a + b), provided |a| >= |b| or a == 0 (Dekker)."""
    s = a + b
    e = b - (s - a)
    return s, e


@njit(cache=True)
def split(a):
    """hi + lo == a with hi and lo of 26 significant bits each (Veltkamp), |a| < 2^996."""
    c = _SPLITTER * a
    hi = c - (c - a)
    return hi, a - hi


@njit(cache=True)
def two_prod(a, b):
    """p + e == a * b exactly, p = fl(a * b) (Dekker, without fma)."""
    p = a * b
    ahi, alo = split(a)
    bhi, blo = split(b)
    e = ((ahi * bhi - p) + ahi * blo + alo * bhi) + alo * blo
    return p, e


@njit(cache=True)
def renorm(hi, lo):
    """The same number hi + lo, exactly, as a normalised pair: |lo| <= ulp(hi) / 2."""
    return two_sum(hi, lo)


@njit(cache=True)
def dd_add(ahi, alo, bhi, blo):
    """(ahi + alo) + (bhi + blo) in double-double (the accurate sum: relative error ~ 2^-104)."""
    s, e = two_sum(ahi, bhi)
    t, f = two_sum(alo, blo)
    e += t
    s, e = fast_two_sum(s, e)
    e += f
    return fast_two_sum(s, e)


@njit(cache=True)
def dd_add_f(ahi, alo, b):
    """(ahi + alo) + b for a float64 b, in double-double (moves a position by a float64 step)."""
    s, e = two_sum(ahi, b)
    e += alo
    return fast_two_sum(s, e)


@njit(cache=True)
def dd_mul(ahi, alo, bhi, blo):
    """(ahi + alo) * (bhi + blo) in double-double (relative error ~ 2^-104)."""
    p, e = two_prod(ahi, bhi)
    e += ahi * blo + alo * bhi
    return fast_two_sum(p, e)


@njit(cache=True)
def dd_sqrt(hi, lo):
    """sqrt(hi + lo) in double-double for hi + lo >= 0: float64 root and one Newton correction.

    x = fl(sqrt(hi)), then x + ((hi + lo) - x^2) / (2 x), with x^2 formed
    exactly by ``two_prod`` (hi - p is exact by Sterbenz's lemma).
    """
    if hi <= 0.0:
        return 0.0, 0.0
    x = np.sqrt(hi)
    p, e = two_prod(x, x)
    corr = (((hi - p) - e) + lo) / (2.0 * x)
    return fast_two_sum(x, corr)


@njit(cache=True)
def dd_branch(xi_hi, xi_lo, xj_hi, xj_lo, off):
    """One component of the branch vector (x_j + off) - x_i in double-double (off a float64)."""
    t_hi, t_lo = dd_add_f(xj_hi, xj_lo, off)
    return dd_add(t_hi, t_lo, -xi_hi, -xi_lo)


@njit(cache=True)
def dd_pair(xi_hi, xi_lo, yi_hi, yi_lo, xj_hi, xj_lo, yj_hi, yj_lo, offx, offy, sigma):
    """Geometry of one pair from double-double positions: unit normal, distance and overlap.

    The branch vector b = (x_j + off) - x_i, with off = shift L exactly as
    float64, and r^2 = b . b, r = sqrt(r^2) and delta = sigma - r are all
    formed in double-double; only the results are rounded, once each.
    ``sigma`` is the pair's float64 contact distance fl(R_i + R_j), the
    same one the float64 path uses, so that both paths define one energy.

    Returns
    -------
    nx, ny : float64, the unit normal b / r (from i towards j)
    r : float64, |b| rounded
    delta : float64, sigma - r formed in double-double and rounded once
    """
    bx_hi, bx_lo = dd_branch(xi_hi, xi_lo, xj_hi, xj_lo, offx)
    by_hi, by_lo = dd_branch(yi_hi, yi_lo, yj_hi, yj_lo, offy)
    px_hi, px_lo = dd_mul(bx_hi, bx_lo, bx_hi, bx_lo)
    py_hi, py_lo = dd_mul(by_hi, by_lo, by_hi, by_lo)
    q_hi, q_lo = dd_add(px_hi, px_lo, py_hi, py_lo)
    r_hi, r_lo = dd_sqrt(q_hi, q_lo)
    d_hi, d_lo = dd_add_f(-r_hi, -r_lo, sigma)
    if r_hi > 0.0:
        nx = bx_hi / r_hi
        ny = by_hi / r_hi
    else:
        nx = 0.0
        ny = 0.0
    return nx, ny, r_hi, d_hi


@njit(cache=True)
def renorm_into(hi, lo):
    """Renormalise arrays of pairs in place: every ``(hi, lo)`` becomes ``two_sum(hi, lo)`` (same sum)."""
    h = hi.reshape(-1)
    l = lo.reshape(-1)
    for k in range(h.shape[0]):
        h[k], l[k] = two_sum(h[k], l[k])


@njit(cache=True)
def _below(ahi, alo, b):
    """Whether the double-double ahi + alo is below the float64 b (pairs normalised)."""
    return ahi < b or (ahi == b and alo < 0.0)


@njit(cache=True)
def _minus_multiple(hi, lo, k, length):
    """(hi + lo) - k length in double-double, with k length formed exactly by ``two_prod``."""
    p, pe = two_prod(k, length)
    s, e = two_sum(hi, -p)
    u, ue = two_sum(lo, -pe)
    return dd_add(s, e, u, ue)


@njit(cache=True)
def wrap_dd_into(hi, lo, ox, oy, lx, ly, out_hi, out_lo, wrap):
    """Double-double positions moved by whole box lengths into [o, o + L), and the image moved by.

    Per coordinate ``x = hi + lo``: k = floor((hi - o) / L) from the float64
    part, then x - k L formed in double-double (k L exact by ``two_prod``)
    and k corrected by one when the double-double comparison with o or o + L
    says so. The result is exact whenever x - k L is a double-double (always
    for k = 0, which leaves the pair as it is, and when |hi - o| >= L / 2,
    where hi - k L is exact by Sterbenz's lemma), else within 2^-104 L. The
    exact value lies in [o, o + L); its hi part can round onto o + L.
    ``wrap[g, d] = -k`` (so that ``wrapped = position + wrap L``). Returns
    whether any grain moved.
    """
    moved = False
    for g in range(hi.shape[0]):
        for d in range(2):
            length = lx if d == 0 else ly
            o = ox if d == 0 else oy
            h = hi[g, d]
            l = lo[g, d]
            k = np.floor((h - o) / length)
            if k != 0.0:
                h, l = _minus_multiple(hi[g, d], lo[g, d], k, length)
            # the float64 guess of k can be off by one at the edges: settle it in double-double
            if _below(h, l, o):
                k -= 1.0
                h, l = _minus_multiple(hi[g, d], lo[g, d], k, length)
            elif not _below(h, l, o + length):
                k += 1.0
                h, l = _minus_multiple(hi[g, d], lo[g, d], k, length)
            out_hi[g, d] = h
            out_lo[g, d] = l
            wrap[g, d] = np.int64(-k)
            if k != 0.0:
                moved = True
    return moved
