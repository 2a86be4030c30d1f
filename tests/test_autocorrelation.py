"""granograph.stats.autocorrelation on AR(1) series drawn from their own model (exact tau known), the coverage
of the block errors that decides block_length, the block labels (hypothesis), determinism and bad input."""
import copy
import functools
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher
from scipy.signal import lfilter

from granograph._kernels import autocorrelation as kernels
from granograph.errors import InsufficientDataError, ValidationError
from granograph.stats import (AutocorrelationTime, block_length, block_mean_error, integrated_autocorrelation_time,
                              time_blocks)
from granograph.stats.autocorrelation import BLOCK_TAUS

N = 2000
RHOS = [0.0, 0.5, 0.8, 0.95]


def ar1(rng, rho, n):
    """x_t = rho x_{t-1} + e_t (e standard normal), started in its stationary law: mean 0, no burn-in."""
    e = rng.normal(size=n)
    x0 = e[0] / math.sqrt(1.0 - rho * rho)
    if n == 1:
        return np.array([x0])
    rest, _ = lfilter([1.0], [1.0, -rho], e[1:], zi=[rho * x0])
    return np.concatenate([[x0], rest])


def true_tau(rho):
    return (1.0 + rho) / (2.0 * (1.0 - rho))


def reference_tau(x, c):
    """Sokal's window by the documented formula, in plain Python floats and the kernel's order of summation,
    after the documented exact scaling by a power of two (largest magnitude in [1/2, 1))."""
    n = len(x)
    _, e = math.frexp(max(abs(v) for v in x))
    x = [math.ldexp(v, -e) for v in x]
    total = 0.0
    for v in x:
        total += v
    mean = total / n
    d = [v - mean for v in x]
    c0 = 0.0
    for v in d:
        c0 += v * v
    tau = 0.5
    for w in range(1, n):
        s = 0.0
        for i in range(n - w):
            s += d[i] * d[i + w]
        tau += s / c0
        if w >= c * tau:
            return tau, w
    return tau, n - 1


# --- tau on AR(1) series, whose tau_int = (1 + rho) / (2 (1 - rho)) is exact

@pytest.mark.parametrize("rho", RHOS)
def test_ar1_tau_is_recovered_within_its_stated_error(rho):
    truth = true_tau(rho)
    fits = [integrated_autocorrelation_time(ar1(np.random.default_rng([11, round(100 * rho), s]), rho, N))
            for s in range(200)]
    est = np.array([a.tau for a in fits])
    err = np.array([a.tau_err for a in fits])
    # unbiased up to a few per cent (the window's truncation e^-c and the subtracted mean, both small)
    assert abs(est.mean() - truth) < 0.08 * truth
    # the estimates scatter by about the stated error: Madras & Sokal's formula is a little conservative
    # (measured: spread / error 0.73 - 1.0 over rho = 0 ... 0.95)
    assert 0.6 < est.std() / err.mean() < 1.2
    inside = np.mean(np.abs(est - truth) < err)
    assert 0.6 < inside < 0.92
    assert np.mean(np.abs(est - truth) < 2 * err) > 0.9
    # the window closes at c tau: W >= 5 tau, and the previous lag was not yet past it
    assert all(a.window >= 5.0 * a.tau and a.window - 1 < 5.0 * a.tau + 6.0 for a in fits)
    # n = 2000 is 100 true tau at rho = 0.95: an estimate above 40 (twice the truth) is flagged, rarely
    assert np.mean([a.reliable for a in fits]) > (0.9 if rho > 0.9 else 0.999)


def test_independent_frames_give_n_effective_near_n():
    fits = [integrated_autocorrelation_time(np.random.default_rng([3, s]).normal(size=N)) for s in range(50)]
    n_eff = np.array([a.n_effective for a in fits])
    assert np.all(n_eff <= N) and np.all(n_eff > 0.8 * N)
    assert abs(np.mean([a.tau for a in fits]) - 0.5) < 0.03
    assert all(a.n == N and a.reliable for a in fits)


def test_n_effective_is_n_over_two_tau_and_capped_at_n():
    a = integrated_autocorrelation_time(ar1(np.random.default_rng(5), 0.8, N))
    assert a.n_effective == pytest.approx(N / (2.0 * a.tau))
    # an alternating series is anticorrelated (tau < 1/2): not counted as more frames than it has
    alt = integrated_autocorrelation_time(np.tile([1.0, -1.0], 50) + 0.01 * np.random.default_rng(0).normal(size=100))
    assert alt.tau < 0.5 and alt.n_effective == 100.0


def test_short_correlated_runs_are_flagged_unreliable():
    # n = 300 frames of a series with tau = 19.5: fewer than 50 tau
    fits = [integrated_autocorrelation_time(ar1(np.random.default_rng([8, s]), 0.95, 300)) for s in range(20)]
    assert sum(not a.reliable for a in fits) >= 15
    assert all(a.reliable == (a.n >= 50 * a.tau and a.window < a.n - 1) for a in fits)


def test_tau_err_is_the_madras_sokal_formula():
    a = integrated_autocorrelation_time(ar1(np.random.default_rng(2), 0.5, 500))
    assert a.tau_err == pytest.approx(math.sqrt(2.0 * (2 * a.window + 1) / 500) * a.tau, rel=1e-15)


# --- the coverage of the block errors: what sets block_length = ceil(BLOCK_TAUS tau)

#: Runs per rho for the coverage (binomial spread 2.1 % at 68 %, 1.0 % at 95 %; 1.0 % and 0.5 % pooled).
COVERAGE_RUNS = 500
RULES = {"block_length": block_length, "2 tau": lambda tau: max(1, math.ceil(2.0 * tau))}


@functools.lru_cache(maxsize=None)
def _z(rho, rule):
    """|mean| / block error of COVERAGE_RUNS runs of N frames (true mean 0), blocks by ``RULES[rule]`` of tau
    estimated from each run itself."""
    z = []
    for s in range(COVERAGE_RUNS):
        x = ar1(np.random.default_rng([21, round(100 * rho), s]), rho, N)
        b = RULES[rule](integrated_autocorrelation_time(x).tau)
        z.append(abs(x.mean()) / block_mean_error(x, b))
    return np.array(z)


def _coverage(rhos, rule="block_length"):
    z = np.concatenate([_z(rho, rule) for rho in rhos])
    return float(np.mean(z < 1.0)), float(np.mean(z < 2.0))


@pytest.mark.parametrize("rho", RHOS)
def test_block_errors_have_nominal_coverage(rho):
    # measured with these seeds, within 1 / 2 errors: rho 0: 67.6 / 94.6 %, 0.5: 68.0 / 91.8 %,
    # 0.8: 63.2 / 93.6 %, 0.95: 66.4 / 92.0 % (pooled 66.3 / 93.0 %). Batch means over blocks of 10 tau underestimate the
    # variance by about 1/10; at rho = 0.95 a run of 2000 frames is ~100 tau, 10 blocks, and the error
    # of the error (a t law with 9 degrees of freedom) costs a few % more at 2 errors.
    one, two = _coverage([rho])
    assert 0.60 < one < 0.76
    assert 0.89 < two < 0.985


def test_block_errors_pooled_coverage():
    one, two = _coverage(RHOS)
    assert 0.635 < one < 0.72
    assert 0.915 < two < 0.97


def test_blocks_just_longer_than_tau_undercover():
    # blocks of 2 tau leave neighbouring blocks correlated, and the error comes out too small: measured
    # 55.9 / 87.0 % within 1 / 2 errors against 65.9 / 92.5 % for the rule, on the same runs (paired)
    correlated = [0.5, 0.8, 0.95]
    one, two = _coverage(correlated, "2 tau")
    one_rule, two_rule = _coverage(correlated)
    assert one < 0.6 < one_rule and one < one_rule - 0.05
    assert two < 0.9 < two_rule


def test_block_length_rule():
    assert BLOCK_TAUS == 10
    assert [block_length(t) for t in (0.5, 1.5, 4.5, 19.5, 0.01, 0.0, -3.0)] == [5, 15, 45, 195, 1, 1, 1]
    a = integrated_autocorrelation_time(ar1(np.random.default_rng(1), 0.5, 400))
    assert block_length(a) == block_length(a.tau) == math.ceil(10 * a.tau)
    assert isinstance(block_length(np.float64(2.25)), int)


# --- block labels and the batch-means error

@settings(max_examples=200, deadline=None)
@given(n=st.integers(0, 600), length=st.integers(1, 120))
def test_time_blocks_are_consecutive_blocks_of_at_least_length(n, length):
    lab = time_blocks(n, length)
    assert lab.dtype == np.int64 and lab.shape == (n,)
    if n == 0:
        return
    n_blocks = max(1, n // length)
    assert lab[0] == 0 and lab[-1] == n_blocks - 1
    assert set(np.diff(lab).tolist()) <= {0, 1}  # nondecreasing, no label skipped
    sizes = np.bincount(lab)
    assert sizes.size == n_blocks and sizes.sum() == n
    if n < length:
        assert n_blocks == 1
    else:
        assert np.all(sizes[:-1] == length) and length <= sizes[-1] < 2 * length


@settings(max_examples=100, deadline=None)
@given(x=arrays(np.float64, st.integers(2, 300), elements=st.floats(-1e3, 1e3)), length=st.integers(1, 40))
def test_block_mean_error_is_batch_means(x, length):
    if x.size < 2 * length:
        with pytest.raises(InsufficientDataError):
            block_mean_error(x, length)
        return
    err = block_mean_error(x, length)
    lab = time_blocks(x.size, length)
    sizes = np.bincount(lab)
    means = np.bincount(lab, weights=x) / sizes
    m = x.mean()
    expected = math.sqrt(np.sum(sizes * (means - m) ** 2) / (sizes.size - 1) / x.size)
    assert err == pytest.approx(expected, rel=1e-9, abs=1e-9)
    if x.size % length == 0:  # equal blocks: the textbook std(block means) / sqrt(n_blocks)
        assert err == pytest.approx(np.std(means, ddof=1) / math.sqrt(means.size), rel=1e-9, abs=1e-9)


def test_block_mean_error_examples():
    assert block_mean_error(np.repeat([1.0, 3.0], 5), 5) == 1.0
    assert block_mean_error(np.full(10, 2.5), 2) == 0.0
    # frame-by-frame blocks of independent frames: the plain standard error of the mean
    x = np.random.default_rng(4).normal(size=1000)
    assert block_mean_error(x, 1) == pytest.approx(x.std(ddof=1) / math.sqrt(1000))


# --- determinism: the window is a discrete outcome, summed in one fixed order

@settings(max_examples=60, deadline=None)
@given(x=arrays(np.float64, st.integers(4, 60), elements=st.floats(allow_nan=False, allow_infinity=False)),
       c=st.sampled_from([1.0, 4.0, 5.0, 6.5]))
def test_tau_is_the_documented_sum_to_the_last_bit(x, c):
    if np.all(x == x[0]):
        with pytest.raises(InsufficientDataError):
            integrated_autocorrelation_time(x, c=c)
        return
    a = integrated_autocorrelation_time(x, c=c)
    tau, w = reference_tau(x.tolist(), c)
    assert (a.tau, a.window) == (tau, w)


def test_same_answer_for_a_copy_and_for_the_series_reversed():
    x = ar1(np.random.default_rng(9), 0.8, N)
    a = integrated_autocorrelation_time(x)
    assert integrated_autocorrelation_time(x.copy()) == a
    assert integrated_autocorrelation_time(list(x)) == a
    # a strided view and a big-endian copy are the same series
    assert integrated_autocorrelation_time(np.repeat(x, 2)[::2]) == a
    assert integrated_autocorrelation_time(x.astype(">f8")) == a
    # reversed: the same products summed in the other order, so tau agrees up to rounding
    r = integrated_autocorrelation_time(x[::-1])
    assert r.window == a.window and r.tau == pytest.approx(a.tau, rel=1e-12)


def test_tau_is_scale_free_bit_for_bit():
    # scaling by powers of two is exact: the same window and tau, and no overflow of squares near 1e300
    # nor underflow near 1e-300
    x = ar1(np.random.default_rng(10), 0.5, 500)
    a = integrated_autocorrelation_time(x)
    for k in (-1000, -600, -3, 7, 600, 990):
        assert integrated_autocorrelation_time(np.ldexp(x, k)) == a
    assert integrated_autocorrelation_time(x * 1e300).window == a.window
    assert integrated_autocorrelation_time(x * 1e-300).tau == pytest.approx(a.tau, rel=1e-12)
    assert integrated_autocorrelation_time([1e300, -1e300, 1e300, -1e300, 0.0]).tau < 0.5


def test_the_kernel_is_compiled_without_fastmath():
    found = [v for v in vars(kernels).values() if isinstance(v, CPUDispatcher)]
    assert found
    for k in found:
        assert not k.targetoptions.get("fastmath"), f"{k.__name__} is compiled with fastmath"
        assert not isinstance(k._cache, NullCache), f"{k.__name__} is compiled without cache=True"


def test_result_is_a_frozen_value():
    a = integrated_autocorrelation_time(ar1(np.random.default_rng(6), 0.5, 300))
    assert isinstance(a, AutocorrelationTime)
    assert pickle.loads(pickle.dumps(a)) == a and copy.deepcopy(a) == a
    with pytest.raises(AttributeError):
        a.tau = 1.0
    assert isinstance(a.window, int) and isinstance(a.n, int) and isinstance(a.reliable, bool)


# --- bad input

def test_bad_input_errors():
    good = np.random.default_rng(0).normal(size=50)
    bad = good.copy()
    bad[7] = np.nan
    with pytest.raises(ValidationError, match=r"x must be finite; element 7"):
        integrated_autocorrelation_time(bad)
    bad[7] = np.inf
    with pytest.raises(ValidationError, match=r"\bx\b"):
        integrated_autocorrelation_time(bad)
    with pytest.raises(ValidationError, match=r"x must be 1-D"):
        integrated_autocorrelation_time(good.reshape(5, 10))
    with pytest.raises(ValidationError, match=r"\bx\b"):
        integrated_autocorrelation_time(["a", "b", "c", "d"])
    for c in (0.0, -1.0, np.nan, np.inf, "five", None, True):
        with pytest.raises(ValidationError, match=r"\bc\b"):
            integrated_autocorrelation_time(good, c=c)
    with pytest.raises(TypeError):
        integrated_autocorrelation_time(good, 5.0)  # c is keyword-only


@pytest.mark.parametrize("x", [[], [1.0], [1.0, 2.0, 3.0]])
def test_too_few_frames(x):
    with pytest.raises(InsufficientDataError, match="frames|empty"):
        integrated_autocorrelation_time(x)


@pytest.mark.parametrize("x", [np.full(100, 3.7), np.zeros(4), np.full(10, 0.1)])
def test_a_constant_series_has_no_autocorrelation_time(x):
    with pytest.raises(InsufficientDataError, match="constant"):
        integrated_autocorrelation_time(x)


def test_bad_block_arguments():
    for tau in (np.nan, np.inf, "x", None, True):
        with pytest.raises(ValidationError, match="tau"):
            block_length(tau)
    with pytest.raises(ValidationError, match=r"\bn\b"):
        time_blocks(-1, 3)
    with pytest.raises(ValidationError, match="length"):
        time_blocks(10, 0)
    with pytest.raises(ValidationError, match="length"):
        time_blocks(10, 2.5)
    with pytest.raises(ValidationError, match="length"):
        block_mean_error(np.ones(10), 0)
    with pytest.raises(ValidationError, match=r"x must be finite"):
        block_mean_error([1.0, np.nan, 2.0, 3.0], 1)
    with pytest.raises(InsufficientDataError, match="two blocks"):
        block_mean_error(np.arange(9.0), 5)
