"""granograph.stats pair estimators: ratio test, binned fit, tilt, rescaling (recovery, coverage, agreement, errors).

Synthetic model: Omega(G) = G^k, so G ~ Gamma(k + 1, rate alpha). Coverage is the fraction of data sets whose
1-sigma interval covers the true delta_alpha; 0.683 is the target. Tolerances are about 3 binomial standard
deviations of the number of data sets used (stated per test). Every data set is seeded: the tests are
deterministic.
"""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from stats_synthetic import coverage, gamma_samples

from granograph.errors import InsufficientDataError, ValidationError
from granograph.stats import delta_alpha_binned, delta_alpha_tilt, ratio_test, rescaling_test, shared_bins

K, AP, AQ = 5.0, 2.0, 1.5
DA = AP - AQ


def pair(rng, n, block=None):
    gp, bp = gamma_samples(rng, K + 1, AP, n, block=block)
    gq, bq = gamma_samples(rng, K + 1, AQ, n, block=block)
    return gp, gq, bp, bq


def test_tilt_coverage_iid():
    # 600 data sets: binomial sd of the coverage 0.019, tolerance 0.06
    rng = np.random.default_rng(10)
    fits = [delta_alpha_tilt(*pair(rng, 300)[:2]) for _ in range(600)]
    est = np.array([f.delta_alpha for f in fits])
    err = np.array([f.delta_alpha_err for f in fits])
    assert abs(coverage(est, err, DA) - 0.683) < 0.06
    assert abs(est.mean() - DA) < 3 * err.mean() / np.sqrt(600)


def test_tilt_coverage_correlated_needs_blocks():
    # blocks of 20 samples sharing half their gamma component: the iid error is ~3x too small
    rng = np.random.default_rng(11)
    est, err, err_iid = [], [], []
    for _ in range(300):
        gp, gq, bp, bq = pair(rng, 1000, block=20)
        f = delta_alpha_tilt(gp, gq, blocks_p=bp, blocks_q=bq)
        est.append(f.delta_alpha)
        err.append(f.delta_alpha_err)
        err_iid.append(delta_alpha_tilt(gp, gq).delta_alpha_err)
    # 300 data sets: sd 0.027, tolerance 0.08
    assert abs(coverage(est, err, DA) - 0.683) < 0.08
    assert coverage(est, err_iid, DA) < 0.45
    assert np.median(np.array(err) / np.array(err_iid)) > 2.0


def _bootstrap_coverage(fn, n_sets, block, seed):
    rng = np.random.default_rng(seed)
    est, err, err_iid = [], [], []
    for _ in range(n_sets):
        gp, gq, bp, bq = pair(rng, 1000, block=block)
        e = shared_bins([gp, gq], 20)
        f = fn(gp, gq, e, blocks_p=bp, blocks_q=bq, n_boot=100, rng=rng)
        est.append(f.delta_alpha)
        err.append(f.delta_alpha_err)
        if block is not None:
            err_iid.append(fn(gp, gq, e, n_boot=100, rng=rng).delta_alpha_err)
    return np.array(est), np.array(err), np.array(err_iid)


@pytest.mark.parametrize("fn", [delta_alpha_binned, ratio_test])
def test_bootstrap_estimators_coverage_iid(fn):
    # 250 data sets with 100 bootstrap replicates each: sd 0.029 plus the bootstrap's own noise; tolerance 0.09
    est, err, _ = _bootstrap_coverage(fn, 250, None, 12)
    assert abs(coverage(est, err, DA) - 0.683) < 0.09
    assert abs(est.mean() - DA) < 3 * err.mean() / np.sqrt(250)


@pytest.mark.parametrize("fn", [delta_alpha_binned, ratio_test])
def test_bootstrap_estimators_coverage_correlated_needs_blocks(fn):
    # 150 data sets: sd 0.038; tolerance 0.11; resampling single samples under-covers badly
    est, err, err_iid = _bootstrap_coverage(fn, 150, 20, 13)
    assert abs(coverage(est, err, DA) - 0.683) < 0.11
    assert coverage(est, err_iid, DA) < 0.45


def test_estimators_agree_on_the_same_data():
    rng = np.random.default_rng(14)
    for _ in range(8):
        gp, gq, bp, bq = pair(rng, 2000, block=10)
        e = shared_bins([gp, gq], 25)
        tilt = delta_alpha_tilt(gp, gq, blocks_p=bp, blocks_q=bq)
        binned = delta_alpha_binned(gp, gq, e, blocks_p=bp, blocks_q=bq, rng=rng)
        ratio = ratio_test(gp, gq, e, blocks_p=bp, blocks_q=bq, rng=rng)
        resc = rescaling_test(gp, gq, e)
        values = [tilt.delta_alpha, binned.delta_alpha, ratio.delta_alpha, resc.delta_alpha]
        errors = [tilt.delta_alpha_err, binned.delta_alpha_err, ratio.delta_alpha_err]
        # same data: the estimators agree well inside their errors; the binned fit and the tilt use the
        # same information (the tilt is its limit of narrow bins) and agree much more closely
        assert max(values) - min(values) < 1.5 * min(errors)
        assert abs(binned.delta_alpha - tilt.delta_alpha) < 0.25 * tilt.delta_alpha_err
        # and each covers the truth within 3 sigma
        assert all(abs(v - DA) < 3 * max(errors) for v in values)
        # the bootstrap and sandwich errors of different estimators agree to ~20 %
        assert max(errors) < 1.4 * min(errors)


def test_ratio_test_points():
    rng = np.random.default_rng(15)
    gp, gq, _, _ = pair(rng, 20000)
    e = shared_bins([gp, gq], 15)
    res = ratio_test(gp, gq, e, rng=1)
    assert res.n_points == res.dgamma.size == res.r.size == res.r_err.size == res.bins.shape[0]
    nb = np.unique(res.bins).size
    assert res.n_points == nb * (nb - 1) // 2
    assert np.all(res.dgamma > 0) and np.all(res.bins[:, 0] > res.bins[:, 1])
    assert res.delta_alpha == -res.slope and res.delta_alpha_err == res.slope_err
    # r = -delta_alpha dgamma within the per-point errors (for most points), and the exact r from the counts
    z = (res.r + DA * res.dgamma) / res.r_err
    assert np.mean(np.abs(z) < 2) > 0.85
    cp, cq = np.histogram(gp, e)[0], np.histogram(gq, e)[0]
    hi, lo = res.bins[:, 0], res.bins[:, 1]
    assert np.allclose(res.r, np.log(cp[hi] * cq[lo] / (cp[lo] * cq[hi])))
    for a in (res.dgamma, res.r, res.r_err, res.bins):
        assert not a.flags.writeable


def test_binned_intercept_is_the_log_density_ratio():
    # the exact log-density ratio: log(P_p/P_q)(G) = log(Z_q / Z_p) - DA G with Z = Gamma(k+1) / alpha^(k+1)
    rng = np.random.default_rng(16)
    gp, gq, _, _ = pair(rng, 50000)
    res = delta_alpha_binned(gp, gq, shared_bins([gp, gq], 30), rng=2, n_boot=50)
    assert abs(res.delta_alpha - DA) < 3 * res.delta_alpha_err
    assert abs(res.intercept - (K + 1) * np.log(AP / AQ)) < 0.05
    assert res.method == "binned" and res.n_used >= 20
    lo, hi = res.confidence_interval(0.6827)
    assert np.isclose(hi - lo, 2 * res.delta_alpha_err, rtol=1e-3)


def test_rescaling_distance_vanishes_at_the_truth():
    rng = np.random.default_rng(17)
    gp, gq, _, _ = pair(rng, 20000)
    e = shared_bins([gp, gq], 30)
    fit = rescaling_test(gp, gq, e)
    assert abs(fit.delta_alpha - DA) < 0.03
    at_truth = rescaling_test(gp, gq, e, delta_alpha=DA)
    untilted = rescaling_test(gp, gq, e, delta_alpha=0.0)
    assert fit.distance <= at_truth.distance + 1e-12 and at_truth.distance < 0.03
    assert untilted.distance > 5 * at_truth.distance
    # the fit is the minimum of the distance
    for d in fit.delta_alpha + np.array([-0.05, -0.01, 0.01, 0.05]):
        assert rescaling_test(gp, gq, e, delta_alpha=d).distance > fit.distance
    # delta_alpha = 0 gives q's own density; both integrate to 1 over the bins
    w = np.diff(e)
    assert np.allclose(untilted.rescaled, np.histogram(gq, e)[0] / (gq.size * w))
    assert np.isclose((fit.reference * w).sum(), 1.0) and np.isclose((fit.rescaled * w).sum(), 1.0)
    both = (np.histogram(gp, e)[0] > 0) & (np.histogram(gq, e)[0] > 0)
    assert fit.n_used == both.sum() and np.array_equal(fit.edges, e)


@settings(max_examples=25)
@given(st.floats(1e-4, 1e4), st.integers(0, 2**32 - 1))
def test_tilt_scales_with_units_and_flips_with_the_pair(scale, seed):
    rng = np.random.default_rng(seed)
    gp, gq, _, _ = pair(rng, 200)
    ref = delta_alpha_tilt(gp, gq)
    scaled = delta_alpha_tilt(scale * gp, scale * gq)
    assert np.isclose(scaled.delta_alpha * scale, ref.delta_alpha, rtol=1e-7, atol=1e-9)
    assert np.isclose(scaled.delta_alpha_err * scale, ref.delta_alpha_err, rtol=1e-6)
    flipped = delta_alpha_tilt(gq, gp)
    assert np.isclose(flipped.delta_alpha, -ref.delta_alpha, rtol=1e-7, atol=1e-9)
    assert np.isclose(flipped.delta_alpha_err, ref.delta_alpha_err, rtol=1e-6)
    assert ref.n_used == 400 and ref.method == "tilt"


def test_no_overlap_and_empty_bins_are_insufficient_data():
    rng = np.random.default_rng(18)
    gp, gq = rng.uniform(0, 1, 300), rng.uniform(2, 3, 300)
    e = shared_bins([gp, gq], 20)
    for call in (lambda: delta_alpha_tilt(gp, gq), lambda: delta_alpha_binned(gp, gq, e),
                 lambda: ratio_test(gp, gq, e), lambda: rescaling_test(gp, gq, e)):
        with pytest.raises(InsufficientDataError):
            call()
    # overlap in only two bins: too few for a line through the shared bins
    gp, gq = rng.uniform(0, 2, 300), rng.uniform(1, 3, 300)
    with pytest.raises(InsufficientDataError, match="bins"):
        delta_alpha_binned(gp, gq, [0, 1, 2, 3, 4, 5])
    with pytest.raises(InsufficientDataError, match="empty"):
        delta_alpha_tilt([], gq)
    with pytest.raises(InsufficientDataError, match="block"):
        delta_alpha_tilt(gp, gq, blocks_p=np.zeros(300, int))


def test_bad_arguments_are_validation_errors():
    rng = np.random.default_rng(19)
    gp, gq, _, _ = pair(rng, 200)
    e = shared_bins([gp, gq], 10)
    bad = gp.copy()
    bad[3] = np.nan
    with pytest.raises(ValidationError, match="gp"):
        delta_alpha_tilt(bad, gq)
    with pytest.raises(ValidationError, match="gq"):
        ratio_test(gp, np.inf * gq, e)
    with pytest.raises(ValidationError, match="n_boot"):
        delta_alpha_binned(gp, gq, e, n_boot=-5)
    with pytest.raises(ValidationError, match="blocks_q"):
        ratio_test(gp, gq, e, blocks_q=np.zeros(3, int))
    with pytest.raises(ValidationError, match="blocks_p"):
        delta_alpha_tilt(gp, gq, blocks_p=np.full(200, 0.5))
    with pytest.raises(ValidationError, match="edges"):
        ratio_test(gp, gq, [1.0])
    with pytest.raises(ValidationError, match="delta_alpha"):
        rescaling_test(gp, gq, e, delta_alpha=np.nan)
    with pytest.raises(ValidationError, match="gp"):
        delta_alpha_tilt(np.ones((3, 2)), gq)
