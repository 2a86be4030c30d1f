"""Double-double primitives (granograph._kernels.ddouble) against exact rationals and mpmath."""
from fractions import Fraction as F

import mpmath
import numpy as np
from hypothesis import example, given, settings, strategies as st

from granograph._kernels import ddouble as dd
from granograph._kernels.forces import list_forces

finite = st.floats(min_value=-1e30, max_value=1e30, allow_nan=False, allow_infinity=False)
# products of these stay clear of underflow, where error-free transformations stop being exact
moderate = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False).filter(
    lambda x: x == 0.0 or abs(x) > 1e-60)


def _ulp_half_ok(hi, lo):
    return lo == 0.0 or abs(lo) <= np.spacing(abs(hi)) / 2


@settings(max_examples=300, deadline=None)
@given(finite, finite)
def test_two_sum_is_error_free(a, b):
    s, e = dd.two_sum(a, b)
    assert s == a + b
    assert F(s) + F(e) == F(a) + F(b)


@settings(max_examples=300, deadline=None)
@given(moderate, moderate)
def test_two_prod_is_error_free(a, b):
    p, e = dd.two_prod(a, b)
    assert p == a * b
    assert F(p) + F(e) == F(a) * F(b)


@settings(max_examples=300, deadline=None)
@given(finite, finite)
def test_renorm_keeps_the_sum_and_normalises(hi, lo):
    h, l = dd.renorm(hi, lo)
    assert F(h) + F(l) == F(hi) + F(lo)
    assert _ulp_half_ok(h, l)
    # renormalising a normalised pair changes nothing
    assert dd.renorm(h, l) == (h, l)


def _rel(got_hi, got_lo, exact):
    err = abs(F(got_hi) + F(got_lo) - exact)
    return err / abs(exact) if exact != 0 else err


@settings(max_examples=300, deadline=None)
@given(moderate, moderate, moderate, moderate)
def test_dd_add_and_dd_add_f(a, b, c, d):
    ahi, alo = dd.renorm(a, b * 2.0 ** -60)
    bhi, blo = dd.renorm(c, d * 2.0 ** -60)
    exact = F(ahi) + F(alo) + F(bhi) + F(blo)
    hi, lo = dd.dd_add(ahi, alo, bhi, blo)
    assert _ulp_half_ok(hi, lo)
    # accurate sum: error bounded relative to the result (2^-104 and a margin)
    assert abs(F(hi) + F(lo) - exact) <= F(2) ** -100 * abs(exact) + F(2) ** -1074
    hi, lo = dd.dd_add_f(ahi, alo, c)
    exact = F(ahi) + F(alo) + F(c)
    assert _ulp_half_ok(hi, lo)
    # dd + float64: error bounded by the magnitude of the larger operand
    bound = F(2) ** -100 * (abs(F(ahi)) + abs(F(c))) + F(2) ** -1074
    assert abs(F(hi) + F(lo) - exact) <= bound


@settings(max_examples=300, deadline=None)
@given(moderate, moderate, moderate)
def test_two_sqr_and_dd_branch_are_exact_to_double_double(a, b, c):
    p, e = dd.two_sqr(a)
    assert p == a * a and F(p) + F(e) == F(a) * F(a)
    # branch component: (xj + lo_j + off) - (xi + lo_i), normalised, to within eps^2 of the operands
    xi, xil = dd.renorm(a, a * 2.0 ** -58)
    xj, xjl = dd.renorm(b, -b * 2.0 ** -57)
    hi, lo = dd.dd_branch(xi, xil, xj, xjl, c)
    exact = F(xj) + F(xjl) + F(c) - F(xi) - F(xil)
    assert lo == 0.0 or abs(lo) <= np.spacing(abs(hi)) / 2
    bound = F(2) ** -104 * (abs(F(xi)) + abs(F(xj)) + abs(F(c))) + F(2) ** -1074
    assert abs(F(hi) + F(lo) - exact) <= bound


def _mp_pair(xi, xil, yi, yil, xj, xjl, yj, yjl, offx, offy, sigma):
    with mpmath.workdps(50):
        m = mpmath.mpf
        bx = (m(xj) + m(xjl) + m(offx)) - (m(xi) + m(xil))
        by = (m(yj) + m(yjl) + m(offy)) - (m(yi) + m(yil))
        r = mpmath.sqrt(bx * bx + by * by)
        return bx / r, by / r, r, m(sigma) - r


unit = st.floats(min_value=0.0, max_value=1.0, exclude_max=True)


@settings(max_examples=200, deadline=None)
@given(unit, unit, unit, st.floats(min_value=-np.pi, max_value=np.pi),
       st.floats(min_value=-1.0, max_value=1.0), st.integers(-1, 1), st.integers(-1, 1))
# found by hypothesis: r off by 1.2 ulp, beyond the one ulp the docstring used to claim
@example(u=0.33035097104110056, v=0.5607923290734294, w=0.88, angle=1.5959379394957827, lo_scale=-0.5625,
         sx=-1, sy=-1)
def test_dd_pair_overlap_to_round_off(u, v, w, angle, lo_scale, sx, sy):
    # a pair at contact distance sigma minus an overlap of 1e-9 .. 1e-3 sigma,
    # placed across the periodic boundary by the image shift (sx, sy)
    length = 10.0
    sigma = 1.2
    depth = sigma * 10.0 ** (-9.0 + 6.0 * w)
    xi, yi = u * length, v * length
    xil, yil = dd.renorm(xi, lo_scale * np.spacing(xi) / 3)[1], lo_scale * np.spacing(yi) / 5
    dist = sigma - depth
    xj_t = xi + dist * np.cos(angle) - sx * length
    yj_t = yi + dist * np.sin(angle) - sy * length
    xj, xjl = dd.renorm(xj_t, -lo_scale * np.spacing(xj_t) / 7)
    yj, yjl = dd.renorm(yj_t, lo_scale * np.spacing(yj_t) / 9)
    offx, offy = sx * length, sy * length
    nx, ny, r, delta = dd.dd_pair((xi, xil, yi, yil), (xj, xjl, yj, yjl), offx, offy, sigma)
    enx, eny, er, edelta = _mp_pair(xi, xil, yi, yil, xj, xjl, yj, yjl, offx, offy, sigma)
    # a few roundings after the double-double part: sigma^2 - r^2, sigma + r, the division
    assert abs(mpmath.mpf(delta) - edelta) <= 2.0 ** -50 * abs(edelta)
    # r = sqrt(fl(fl(bx^2) + fl(by^2))) from the high parts of b: three roundings of u = 2^-53 each in
    # r^2 (b's high parts, the squares, the sum; the first counts twice) and one in the square root,
    # so |r - |b|| <= 3 u |b| to first order
    assert abs(mpmath.mpf(r) - er) <= 3.0 * 2.0 ** -53 * er
    assert abs(mpmath.mpf(nx) - enx) <= 2.0 ** -51
    assert abs(mpmath.mpf(ny) - eny) <= 2.0 ** -51


def test_list_forces_with_zero_lo_matches_float64():
    rng = np.random.default_rng(4)
    n = 40
    pos = rng.uniform(0.0, 5.0, (n, 2))
    radii = rng.choice([0.5, 0.7], n)
    first, second = (a.astype(np.int64) for a in np.triu_indices(n, 1))
    off = np.zeros(first.size)
    sigma = radii[first] + radii[second]
    out, out_dd = np.empty((n, 2)), np.empty((n, 2))
    ref = list_forces(pos, (first, second, off, off, sigma), 1, out)
    got = list_forces(pos, (first, second, off, off, sigma), 1, out_dd, np.zeros_like(pos))
    assert got[2] == ref[2] > 0
    np.testing.assert_allclose(got[:2] + got[3:], ref[:2] + ref[3:], rtol=1e-13)
    np.testing.assert_allclose(out_dd, out, rtol=1e-12, atol=1e-15)
