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
  ``two_sqr``, ``renorm``, ``dd_add``, ``dd_add_f``, the branch component
  ``dd_branch``, the pair primitive ``dd_pair``, and two array
  kernels: ``renorm_into`` and ``wrap_dd_into`` (whole-box wrapping that keeps
  hi + lo);
- ``granograph._kernels.forces.list_forces`` with ``pos_lo``: the
  double-double case of the force evaluation (same returns and branch
  vector convention), built on ``dd_pair``.

numba's cache does not follow an edit of this module into the kernels that
call it (``forces``, ``cells``, ``fire``): after changing it, delete their
cache files (``granograph/_kernels/__pycache__/<module>.*.nb?``) or they run
the old primitives.

Why the overlap, not only the displacement, is formed in double-double:
near jamming delta = sigma - r is about 1e-7 sigma, and ``r = |b|`` rounded
to float64 already has an absolute error of eps r, 1e-9 of delta. So
``dd_pair`` forms b and sigma^2 - r^2 in double-double and rounds the
overlap once, at the end (``docs/conventions.md``, Precision).
"""
import numpy as np
from numba import njit

# Veltkamp's splitter for float64: 2^27 + 1 (53 = 26 + 27 bits)
_SPLITTER = 134217729.0


@njit(cache=True, error_model="numpy")
def two_sum(a, b):
    """s + e == a + b exactly, s = fl(a + b) (Knuth; no ordering of a and b needed)."""
    s = a + b
    bb = s - a
    e = (a - (s - bb)) + (b - bb)
    return s, e


@njit(cache=True, error_model="numpy")
def fast_two_sum(a, b):
    """s + e == a + b exactly, s = fl(a + b), provided |a| >= |b| or a == 0 (Dekker)."""
    s = a + b
    e = b - (s - a)
    return s, e


@njit(cache=True, error_model="numpy")
def split(a):
    """hi + lo == a with hi and lo of 26 significant bits each (Veltkamp), |a| < 2^996."""
    c = _SPLITTER * a
    hi = c - (c - a)
    return hi, a - hi


@njit(cache=True, error_model="numpy")
def two_prod(a, b):
    """p + e == a * b exactly, p = fl(a * b) (Dekker, without fma)."""
    p = a * b
    ahi, alo = split(a)
    bhi, blo = split(b)
    e = ((ahi * bhi - p) + ahi * blo + alo * bhi) + alo * blo
    return p, e


@njit(cache=True, error_model="numpy")
def renorm(hi, lo):
    """The same number hi + lo, exactly, as a normalised pair: |lo| <= ulp(hi) / 2."""
    return two_sum(hi, lo)


@njit(cache=True, error_model="numpy")
def dd_add(ahi, alo, bhi, blo):
    """(ahi + alo) + (bhi + blo) in double-double (the accurate sum: relative error ~ 2^-104)."""
    s, e = two_sum(ahi, bhi)
    t, f = two_sum(alo, blo)
    e += t
    s, e = fast_two_sum(s, e)
    e += f
    return fast_two_sum(s, e)


@njit(cache=True, error_model="numpy")
def dd_add_f(ahi, alo, b):
    """(ahi + alo) + b for a float64 b, in double-double (moves a position by a float64 step)."""
    s, e = two_sum(ahi, b)
    e += alo
    return fast_two_sum(s, e)


@njit(cache=True, error_model="numpy")
def two_sqr(a):
    """p + e == a * a exactly, p = fl(a * a) (``two_prod`` with one split)."""
    p = a * a
    ahi, alo = split(a)
    e = ((ahi * ahi - p) + 2.0 * ahi * alo) + alo * alo
    return p, e


@njit(cache=True, error_model="numpy")
def dd_branch(xi_hi, xi_lo, xj_hi, xj_lo, off):
    """One component of the branch vector (x_j + off) - x_i as a normalised double-double (off a float64).

    (xj_hi - xi_hi) + off by two error-free sums; their errors and the low
    parts go to the low part, whose one rounding costs about eps^2 |x|.
    """
    s, e = two_sum(xj_hi, -xi_hi)
    t, f = two_sum(s, off)
    # two_sum, not fast_two_sum: for nearly coincident grains the low part can outgrow t
    return two_sum(t, (e + f) + (xj_lo - xi_lo))


@njit(cache=True, error_model="numpy")
def dd_pair(ci, cj, offx, offy, sigma):
    """Geometry of one pair from double-double positions: unit normal, distance and overlap.

    ``ci = (x_hi, x_lo, y_hi, y_lo)`` is the centre of grain i as two
    double-doubles (``x = x_hi + x_lo``), ``cj`` the same for grain j (its low
    parts may carry the rounding error of its image offset).

    The branch vector b = (x_j + off) - x_i, with off = shift L exactly as
    float64, is formed in double-double (:func:`dd_branch`); the overlap
    comes from the difference of squares,

        delta = sigma - r = (sigma^2 - r^2) / (sigma + r),

    with sigma^2 - r^2 formed from error-free squares and sums (its error is
    about eps^2 sigma^2, so delta carries about eps^2 sigma absolute error
    before its single rounding), which spares a double-double square root.
    ``sigma`` is the pair's float64 contact distance fl(R_i + R_j), the same
    one the float64 path uses, so that both paths define one energy.

    Returns
    -------
    nx, ny : float64, the unit normal b / r (from i towards j)
    r : float64, |b| from the high parts of b (relative error at most 3 eps / 2: the roundings of b,
        the squares, their sum and the square root)
    delta : float64, sigma - r, accurate to a few ulps of itself
    """
    xi_hi, xi_lo, yi_hi, yi_lo = ci
    xj_hi, xj_lo, yj_hi, yj_lo = cj
    bx, bxl = dd_branch(xi_hi, xi_lo, xj_hi, xj_lo, offx)
    by, byl = dd_branch(yi_hi, yi_lo, yj_hi, yj_lo, offy)
    px, ex = two_sqr(bx)
    py, ey = two_sqr(by)
    ss, es = two_sqr(sigma)
    u, ue = two_sum(ss, -px)
    v, ve = two_sum(u, -py)
    # sigma^2 - r^2 with r^2 = (bx + bxl)^2 + (by + byl)^2; the bxl^2 terms lie below eps^2 r^2
    d2 = v + (((ue + ve) + ((es - ex) - ey)) - 2.0 * (bx * bxl + by * byl))
    r = np.sqrt(px + py)
    delta = d2 / (sigma + r)
    if r > 0.0:
        inv = 1.0 / r
        return bx * inv, by * inv, r, delta
    return 0.0, 0.0, r, delta


@njit(cache=True, error_model="numpy")
def renorm_into(hi, lo):
    """Renormalise arrays of pairs in place: every ``(hi, lo)`` becomes ``two_sum(hi, lo)`` (same sum)."""
    h = hi.reshape(-1)
    l = lo.reshape(-1)
    for k in range(h.shape[0]):
        h[k], l[k] = two_sum(h[k], l[k])


@njit(cache=True, error_model="numpy")
def _below(ahi, alo, b):
    """Whether the double-double ahi + alo is below the float64 b (pairs normalised)."""
    return ahi < b or (ahi == b and alo < 0.0)


@njit(cache=True, error_model="numpy")
def _minus_multiple(hi, lo, k, length):
    """(hi + lo) - k length in double-double, with k length formed exactly by ``two_prod``."""
    p, pe = two_prod(k, length)
    s, e = two_sum(hi, -p)
    u, ue = two_sum(lo, -pe)
    return dd_add(s, e, u, ue)


@njit(cache=True, error_model="numpy")
def wrap_dd_into(hi, lo, origin, sides, out_hi, out_lo, wrap):
    """Double-double positions moved by whole box lengths into [o, o + L), and the image moved by.

    ``origin = (ox, oy)`` is the box corner o, ``sides = (lx, ly)`` the box lengths L; the results go to
    ``out_hi``, ``out_lo`` (N, 2) (they may be ``hi``, ``lo`` themselves) and ``wrap`` (N, 2) int64.

    Per coordinate ``x = hi + lo``: k = floor((hi - o) / L) from the float64
    part, then x - k L formed in double-double (k L exact by ``two_prod``)
    and k corrected by one when the double-double comparison with o or o + L
    says so. The result is exact whenever x - k L is a double-double: always
    for k = 0, which leaves the pair as it is, and when |k| L / 2 <= |hi| <=
    2 |k| L, where hi - k L is exact by Sterbenz's lemma (with the origin at
    0: every grain outside the box except those less than L / 2 below 0);
    else within 2^-104 L. The
    exact value lies in [o, o + L); its hi part can round onto o + L.
    ``wrap[g, d] = -k`` (so that ``wrapped = position + wrap L``). Returns
    whether any grain moved.
    """
    ox, oy = origin
    lx, ly = sides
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
