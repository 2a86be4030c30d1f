"""granograph.stats scaling form: scaling_x and the gamma-law fit (recovery, coverage, blocks, errors)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import stats as sps
from stats_synthetic import coverage, gamma_samples

from granograph.errors import InsufficientDataError, ValidationError
from granograph.stats import GammaLawFit, fit_gamma_law, scaling_x


def law(rng, m, a, n, block=None):
    """x ~ gamma law of the scaling form: shape m a + 1, rate a."""
    return gamma_samples(rng, m * a + 1, a, n, block=block)


@pytest.mark.parametrize("m, a", [(4, 2.0), (16, 5.75), (24, 2.0), (1, 5.75)])
def test_gamma_law_recovers_a_with_coverage(m, a):
    # 400 data sets: binomial sd 0.023, tolerance 0.07
    rng = np.random.default_rng(30 + m)
    fits = [fit_gamma_law(law(rng, m, a, 400)[0], m) for _ in range(400)]
    est = np.array([f.a for f in fits])
    err = np.array([f.a_err for f in fits])
    assert abs(coverage(est, err, a) - 0.683) < 0.07
    assert abs(est.mean() - a) < 3 * err.mean() / np.sqrt(400)
    # the observed information matches the spread of the estimates
    assert 0.85 < est.std() / err.mean() < 1.15


def test_gamma_law_correlated_needs_blocks():
    # 200 blocks of 20 samples sharing half their gamma component
    rng = np.random.default_rng(40)
    m, a = 8, 2.0
    est, err, err_iid = [], [], []
    for _ in range(300):
        x, blocks = law(rng, m, a, 4000, block=20)
        fit = fit_gamma_law(x, m, blocks=blocks)
        est.append(fit.a)
        err.append(fit.a_err)
        err_iid.append(fit_gamma_law(x, m).a_err)
    # 300 data sets: tolerance 0.08
    assert abs(coverage(est, err, a) - 0.683) < 0.08
    assert coverage(est, err_iid, a) < 0.45


def test_gamma_law_blocks_of_one_reproduce_the_information_error():
    rng = np.random.default_rng(41)
    x = law(rng, 6, 3.0, 20000)[0]
    iid = fit_gamma_law(x, 6)
    own = fit_gamma_law(x, 6, blocks=np.arange(x.size))
    assert own.a == iid.a
    # sandwich and observed information agree when the model holds and the samples are independent
    assert abs(own.a_err / iid.a_err - 1) < 0.05


def test_gamma_law_fields_pdf_and_gof():
    rng = np.random.default_rng(42)
    m, a = 8, 2.0
    x = law(rng, m, a, 5000)[0]
    fit = fit_gamma_law(x, m)
    assert isinstance(fit, GammaLawFit) and fit.m == 8.0 and fit.n == 5000 and fit.shape == m * fit.a + 1
    grid = np.linspace(1e-6, 60, 20001)
    assert abs(np.trapezoid(fit.pdf(grid), grid) - 1) < 1e-6
    assert np.allclose(fit.pdf(grid), sps.gamma.pdf(grid, m * fit.a + 1, scale=1 / fit.a))
    assert np.isclose(fit.loglik, sps.gamma.logpdf(x, m * fit.a + 1, scale=1 / fit.a).sum(), rtol=1e-10)
    assert np.isclose(fit.gof, sps.kstest(x, fit.cdf).statistic, rtol=1e-9)
    assert fit.gof < 1.6 / np.sqrt(x.size)
    # the MLE maximises the likelihood
    for da in (-0.01, 0.01):
        b = fit.a + da
        assert sps.gamma.logpdf(x, m * b + 1, scale=1 / b).sum() < fit.loglik
    # samples that are not of the form: the best gamma law of this m still misses them
    wrong = fit_gamma_law(rng.lognormal(np.log(8.0), 0.6, 5000), m)
    assert wrong.gof > 5 * fit.gof
    lo, hi = fit.confidence_interval()
    assert lo < fit.a < hi and np.isclose(hi - lo, 2 * fit.a_err, rtol=1e-3)


@settings(max_examples=30)
@given(st.floats(0.5, 64), st.floats(0.3, 20), st.integers(0, 2**32 - 1))
def test_gamma_law_score_vanishes_at_the_fit(m, a, seed):
    x = law(np.random.default_rng(seed), m, a, 300)[0]
    fit = fit_gamma_law(x, m)
    from scipy.special import digamma

    s = m * np.log(fit.a) + (m * fit.a + 1) / fit.a + m * np.log(x).mean() - x.mean() - m * digamma(m * fit.a + 1)
    assert abs(s) < 1e-8 * max(1.0, x.mean())
    assert fit.a > 0 and fit.a_err > 0


def test_scaling_x():
    assert scaling_x([0.5, 1.0], 100, 50.0).tolist() == [1.0, 2.0]
    x = scaling_x(np.ones((2, 3)), [10, 20, 30], 5.0)
    assert x.shape == (2, 3) and x[1].tolist() == [2.0, 4.0, 6.0]
    # clusters of m grains that tile the packing: their Gamma_m add up to Gamma_N, so mean x = m
    rng = np.random.default_rng(43)
    n, m = 1200, 24
    gamma_m = rng.gamma(5.0, 1.0, n // m)
    assert np.isclose(scaling_x(gamma_m, n, gamma_m.sum()).mean(), m)
    with pytest.raises(ValidationError, match="gamma_n"):
        scaling_x([1.0], 10, 0.0)
    with pytest.raises(ValidationError, match="n_nonrattlers"):
        scaling_x([1.0], -1, 1.0)
    with pytest.raises(ValidationError, match="gamma_m"):
        scaling_x([np.nan], 10, 1.0)
    with pytest.raises(ValidationError, match="broadcast"):
        scaling_x([1.0, 2.0], [1, 2, 3], 1.0)


def test_gamma_law_errors():
    rng = np.random.default_rng(44)
    x = law(rng, 4, 2.0, 100)[0]
    with pytest.raises(ValidationError, match="x"):
        fit_gamma_law(np.append(x, 0.0), 4)
    with pytest.raises(ValidationError, match="x"):
        fit_gamma_law(np.append(x, np.nan), 4)
    with pytest.raises(ValidationError, match="m"):
        fit_gamma_law(x, 0)
    with pytest.raises(ValidationError, match="m"):
        fit_gamma_law(x, "four")
    with pytest.raises(ValidationError, match="blocks"):
        fit_gamma_law(x, 4, blocks=np.zeros(3, int))
    with pytest.raises(InsufficientDataError):
        fit_gamma_law([], 4)
    with pytest.raises(InsufficientDataError, match="3"):
        fit_gamma_law([1.0, 2.0], 4)
    with pytest.raises(InsufficientDataError, match="equal"):
        fit_gamma_law(np.full(10, 3.0), 4)
    with pytest.raises(InsufficientDataError, match="block"):
        fit_gamma_law(x, 4, blocks=np.zeros(100, int))
