"""granograph.stats group estimators: alphas_joint, alphas_from_pairs, fit_alpha_gamma.

Synthetic model as in test_stats_pairs: G ~ Gamma(k + 1, rate alpha_p). Coverage tolerances are about 3
binomial standard deviations of the number of data sets (stated per test); every data set is seeded.
"""
import numpy as np
import pytest
from stats_synthetic import coverage, gamma_samples

from granograph.errors import InsufficientDataError, ValidationError
from granograph.stats import alphas_from_pairs, alphas_joint, delta_alpha_tilt, fit_alpha_gamma

K = 6.0
ALPHA = np.array([1.0, 1.15, 1.3, 1.45])


def group(rng, n, alpha=ALPHA, block=None):
    drawn = [gamma_samples(rng, K + 1, a, n, block=block) for a in alpha]
    return [d[0] for d in drawn], (None if block is None else [d[1] for d in drawn])


def test_joint_coverage_iid():
    # 300 data sets x 3 non-reference alphas; the 900 intervals are not all independent: tolerance 0.06
    rng = np.random.default_rng(20)
    est, err = [], []
    for _ in range(300):
        res = alphas_joint(group(rng, 300)[0])
        assert res.reference == 0 and res.alpha[0] == 0 and res.err[0] == 0 and res.connected.all()
        est.append(res.alpha[1:])
        err.append(res.err[1:])
    est, err = np.array(est), np.array(err)
    truth = (ALPHA - ALPHA[0])[1:]
    assert abs(coverage(est, err, truth) - 0.683) < 0.06
    assert np.all(np.abs(est.mean(axis=0) - truth) < 3 * err.mean(axis=0) / np.sqrt(300))


def test_joint_coverage_correlated_needs_blocks():
    rng = np.random.default_rng(21)
    est, err, err_iid = [], [], []
    for _ in range(300):
        samples, blocks = group(rng, 1200, alpha=ALPHA[:3], block=20)
        res = alphas_joint(samples, blocks=blocks)
        est.append(res.alpha[1:])
        err.append(res.err[1:])
        err_iid.append(alphas_joint(samples).err[1:])
    truth = (ALPHA - ALPHA[0])[1:3]
    # 300 data sets x 2 alphas (60 blocks per packing): tolerance 0.07
    assert abs(coverage(est, err, truth) - 0.683) < 0.07
    assert coverage(est, err_iid, truth) < 0.45


def test_joint_with_two_packings_is_the_tilt():
    rng = np.random.default_rng(22)
    (gq, gp), (bq, bp) = group(rng, 600, alpha=[1.1, 1.4], block=10)
    joint = alphas_joint([gq, gp], blocks=[bq, bp])
    tilt = delta_alpha_tilt(gp, gq, blocks_p=bp, blocks_q=bq)
    assert np.isclose(joint.alpha[1], tilt.delta_alpha, rtol=1e-9)
    assert np.isclose(joint.err[1], tilt.delta_alpha_err, rtol=1e-9)
    assert np.isclose(joint.cov[1, 1], joint.err[1] ** 2) and joint.cov[0].tolist() == [0.0, 0.0]


def test_joint_and_pairs_agree():
    rng = np.random.default_rng(23)
    alpha = np.linspace(1.0, 1.6, 7)
    samples, blocks = group(rng, 1500, alpha=alpha, block=15)
    joint = alphas_joint(samples, blocks=blocks)
    pairs = [(p, p - 1) for p in range(1, 7)] + [(p, p - 2) for p in range(2, 7)]
    fits = [delta_alpha_tilt(samples[p], samples[q], blocks_p=blocks[p], blocks_q=blocks[q]) for p, q in pairs]
    chain = alphas_from_pairs(7, pairs, [f.delta_alpha for f in fits], [f.delta_alpha_err for f in fits])
    assert chain.method == "pairs" and joint.method == "joint" and chain.reference == joint.reference == 0
    assert np.all(np.abs(chain.alpha - joint.alpha)[1:] < joint.err[1:])
    assert np.all(np.abs(joint.alpha - (alpha - alpha[0]))[1:] < 3 * joint.err[1:])
    assert np.allclose(chain.err[1:], joint.err[1:], rtol=0.5)


def test_joint_many_packings():
    # the size the analysis meets: 64 packings of 1000 samples (vectorised Newton; no timing asserted)
    rng = np.random.default_rng(24)
    alpha = np.linspace(1.0, 2.0, 64)
    res = alphas_joint(group(rng, 1000, alpha=alpha)[0])
    z = (res.alpha - (alpha - alpha[0]))[1:] / res.err[1:]
    assert np.all(np.isfinite(z)) and np.mean(z**2) < 2.0
    assert np.allclose(res.cov, res.cov.T) and np.all(np.linalg.eigvalsh(res.cov[1:, 1:]) > 0)


def test_joint_drops_and_flags_separated_packings():
    rng = np.random.default_rng(25)
    samples = group(rng, 300)[0]
    far = rng.uniform(100.0, 101.0, 300)  # overlaps no other packing
    res = alphas_joint([far] + samples)
    assert res.connected.tolist() == [False, True, True, True, True] and res.reference == 1
    assert np.isnan(res.alpha[0]) and np.isnan(res.err[0]) and np.isnan(res.cov[0]).all()
    alone = alphas_joint(samples)
    assert np.allclose(res.alpha[1:], alone.alpha) and np.allclose(res.cov[1:, 1:], alone.cov)
    # two overlapping pairs that do not overlap each other: the larger (first on ties) is fitted
    lo1, lo2 = rng.uniform(0, 1, 200), rng.uniform(0.5, 1.5, 200)
    hi1, hi2, hi3 = rng.uniform(10, 11, 200), rng.uniform(10.5, 11.5, 200), rng.uniform(10.2, 11.2, 200)
    assert alphas_joint([lo1, lo2, hi1, hi2, hi3]).connected.tolist() == [False, False, True, True, True]
    assert alphas_joint([lo1, hi1, lo2, hi2]).connected.tolist() == [True, False, True, False]
    with pytest.raises(InsufficientDataError, match="overlap"):
        alphas_joint([lo1, hi1])


def test_joint_errors():
    rng = np.random.default_rng(26)
    samples = group(rng, 100)[0]
    with pytest.raises(InsufficientDataError, match="one packing"):
        alphas_joint(samples[:1])
    with pytest.raises(InsufficientDataError):
        alphas_joint([])
    with pytest.raises(InsufficientDataError, match="empty"):
        alphas_joint([samples[0], []])
    with pytest.raises(InsufficientDataError, match="block"):
        alphas_joint(samples, blocks=[np.zeros(100, int)] * 4)
    bad = samples[1].copy()
    bad[0] = np.nan
    with pytest.raises(ValidationError, match=r"samples\[1\]"):
        alphas_joint([samples[0], bad])
    with pytest.raises(ValidationError, match="blocks"):
        alphas_joint(samples, blocks=[np.zeros(100, int)] * 3)
    with pytest.raises(ValidationError, match=r"blocks\[2\]"):
        alphas_joint(samples, blocks=[np.arange(100)] * 2 + [np.arange(99)] + [np.arange(100)])


def test_pairs_exact_and_gauge():
    truth = np.array([0.0, 0.3, -0.2, 0.5])
    pairs = np.array([[1, 0], [2, 1], [3, 2], [3, 0]])
    delta = truth[pairs[:, 0]] - truth[pairs[:, 1]]
    res = alphas_from_pairs(4, pairs, delta, np.full(4, 0.1))
    assert np.allclose(res.alpha, truth) and res.reference == 0 and res.connected.all()
    # a ring of 4 with equal errors: var(alpha_2 - alpha_0) = 0.01 (two paths of two edges in parallel)
    assert np.isclose(res.cov[2, 2], 0.01) and res.err[0] == 0
    # swapping a pair's order and sign changes nothing
    flipped = alphas_from_pairs(4, pairs[:, ::-1], -delta, np.full(4, 0.1))
    assert np.allclose(flipped.alpha, res.alpha) and np.allclose(flipped.cov, res.cov)


def test_pairs_largest_component_and_reference():
    res = alphas_from_pairs(6, [[1, 0], [3, 2], [4, 3], [5, 4]], [1.0, 1.0, 1.0, 1.0], [0.1] * 4)
    assert res.connected.tolist() == [False, False, True, True, True, True] and res.reference == 2
    assert np.allclose(res.alpha[2:], [0.0, 1.0, 2.0, 3.0]) and np.isnan(res.alpha[:2]).all()
    with pytest.raises(InsufficientDataError):
        alphas_from_pairs(3, np.zeros((0, 2), int), [], [])


def test_pairs_coverage_independent_and_correlated_deltas():
    rng = np.random.default_rng(27)
    truth = np.array([0.0, 0.4, 0.9, 1.1, 1.7])
    pairs = np.array([[1, 0], [2, 1], [3, 2], [4, 3], [2, 0], [4, 2], [3, 1]])
    diff = truth[pairs[:, 0]] - truth[pairs[:, 1]]
    err = rng.uniform(0.05, 0.2, len(pairs))
    a = rng.normal(size=(len(pairs), len(pairs))) * 0.05
    delta_cov = np.diag(err**2) + a @ a.T
    est, sd, est_c, sd_c = [], [], [], []
    for _ in range(1000):
        res = alphas_from_pairs(5, pairs, diff + err * rng.normal(size=len(pairs)), err)
        est.append(res.alpha[1:])
        sd.append(res.err[1:])
        res = alphas_from_pairs(5, pairs, rng.multivariate_normal(diff, delta_cov), np.sqrt(np.diag(delta_cov)),
                                delta_cov=delta_cov)
        est_c.append(res.alpha[1:])
        sd_c.append(res.err[1:])
    # 1000 data sets x 4 alphas: tolerance 0.04
    assert abs(coverage(est, sd, truth[1:]) - 0.683) < 0.04
    assert abs(coverage(est_c, sd_c, truth[1:]) - 0.683) < 0.04


def test_pairs_errors():
    with pytest.raises(ValidationError, match="pairs"):
        alphas_from_pairs(3, [[0, 3]], [1.0], [0.1])
    with pytest.raises(ValidationError, match="pairs"):
        alphas_from_pairs(3, [[1, 1]], [1.0], [0.1])
    with pytest.raises(ValidationError, match="pairs"):
        alphas_from_pairs(3, [0, 1, 2], [1.0], [0.1])
    with pytest.raises(ValidationError, match="delta"):
        alphas_from_pairs(3, [[0, 1]], [1.0, 2.0], [0.1])
    with pytest.raises(ValidationError, match="err"):
        alphas_from_pairs(3, [[0, 1]], [1.0], [0.0])
    with pytest.raises(ValidationError, match="delta"):
        alphas_from_pairs(3, [[0, 1]], [np.nan], [0.1])
    with pytest.raises(ValidationError, match="delta_cov"):
        alphas_from_pairs(3, [[0, 1]], [1.0], [0.1], delta_cov=[[-1.0]])
    with pytest.raises(ValidationError, match="n_packings"):
        alphas_from_pairs(0, [[0, 1]], [1.0], [0.1])


def _eos_data(rng, p=8, c0=0.3, b0=0.8):
    n = np.full(p, 1000.0)
    gamma_n = rng.uniform(200.0, 2000.0, p)
    u = n / gamma_n
    a = rng.normal(size=(p, p)) * 0.01
    cov = np.diag(rng.uniform(0.02, 0.05, p) ** 2) + a @ a.T
    alpha = rng.multivariate_normal(c0 + b0 * u, cov)
    # the estimators report alpha in the gauge alpha[0] = 0, with the covariance of that gauge
    to_gauge = np.eye(p) - np.eye(p)[[0] * p]
    anchor_err = np.full(p, 0.05)
    anchor = c0 + b0 * u + anchor_err * rng.normal(size=p)
    return alpha - alpha[0], to_gauge @ cov @ to_gauge.T, n, gamma_n, anchor, anchor_err


def test_alpha_gamma_recovers_b_and_c_with_coverage():
    rng = np.random.default_rng(28)
    b, b_err, c, c_err, c2, c2_err = [], [], [], [], [], []
    for _ in range(1000):
        alpha, cov, n, gn, anchor, anchor_err = _eos_data(rng)
        fit = fit_alpha_gamma(alpha, cov, n, gn, anchor=anchor, anchor_err=anchor_err)
        b.append(fit.b)
        b_err.append(fit.b_err)
        c.append(fit.C)
        c_err.append(fit.C_err)
        scatter = fit_alpha_gamma(alpha, cov, n, gn, anchor=anchor)
        c2.append(scatter.C)
        c2_err.append(scatter.C_err)
    # 1000 data sets: tolerance 0.045
    assert abs(coverage(b, b_err, 0.8) - 0.683) < 0.045
    assert abs(coverage(c, c_err, 0.3) - 0.683) < 0.045
    # C_err from the scatter of the anchors (7 degrees of freedom): a little wider tolerance
    assert abs(coverage(c2, c2_err, 0.3) - 0.683) < 0.06


def test_alpha_gamma_is_gauge_free_and_anchors_alpha():
    rng = np.random.default_rng(29)
    alpha, cov, n, gn, anchor, anchor_err = _eos_data(rng)
    fit = fit_alpha_gamma(alpha, cov, n, gn, anchor=anchor, anchor_err=anchor_err)
    # another gauge: alpha[3] = 0, its covariance transformed accordingly
    to3 = np.eye(8) - np.eye(8)[[3] * 8]
    other = fit_alpha_gamma(to3 @ alpha, to3 @ cov @ to3.T, n, gn, anchor=anchor, anchor_err=anchor_err)
    for name in ("b", "b_err", "C", "C_err", "chi2"):
        assert np.isclose(getattr(fit, name), getattr(other, name), rtol=1e-9), name
    assert np.allclose(fit.alpha, other.alpha)
    # the anchored alpha: weighted mean of alpha - anchor is 0
    assert abs(np.mean(fit.alpha - anchor)) < 1e-12
    assert np.allclose(fit.u, n / gn) and fit.dof == 6 and fit.used.all()
    bare = fit_alpha_gamma(alpha, cov, n, gn)
    assert np.isnan(bare.C) and np.isnan(bare.C_err) and np.allclose(bare.alpha, alpha) and bare.b == fit.b
    # NaN alphas (packings outside the connected set) and NaN anchors are left out
    alpha2 = alpha.copy()
    alpha2[5] = np.nan
    cov2 = cov.copy()
    cov2[5, :] = cov2[:, 5] = np.nan
    anchor2 = anchor.copy()
    anchor2[2] = np.nan
    part = fit_alpha_gamma(alpha2, cov2, n, gn, anchor=anchor2)
    assert part.used.tolist() == [True] * 5 + [False] + [True] * 2 and np.isnan(part.alpha[5])
    keep = [0, 1, 3, 4, 6, 7]
    assert abs(np.mean(part.alpha[keep] - anchor[keep])) < 1e-12
    assert np.isnan(fit_alpha_gamma(alpha, cov, n, gn, anchor=np.full(8, np.nan)).C)


def test_alpha_gamma_errors():
    alpha = np.array([0.0, 0.5, 1.0])
    cov = np.diag([0.0, 0.01, 0.01])
    n, gn = np.full(3, 100.0), np.array([100.0, 50.0, 25.0])
    with pytest.raises(InsufficientDataError):
        fit_alpha_gamma([0.0, np.nan, np.nan], cov, n, gn)
    with pytest.raises(InsufficientDataError, match="same"):
        fit_alpha_gamma(alpha, cov, n, np.full(3, 50.0))
    with pytest.raises(ValidationError, match="cov"):
        fit_alpha_gamma(alpha, np.eye(2), n, gn)
    with pytest.raises(ValidationError, match="positive definite"):
        fit_alpha_gamma(alpha, np.zeros((3, 3)), n, gn)
    with pytest.raises(ValidationError, match="gamma_n"):
        fit_alpha_gamma(alpha, cov, n, [1.0, 0.0, 1.0])
    with pytest.raises(ValidationError, match="n must"):
        fit_alpha_gamma(alpha, cov, [1.0, 2.0], gn)
    with pytest.raises(ValidationError, match="anchor"):
        fit_alpha_gamma(alpha, cov, n, gn, anchor=[1.0])
    with pytest.raises(ValidationError, match="anchor_err"):
        fit_alpha_gamma(alpha, cov, n, gn, anchor=[1.0, 2.0, 3.0], anchor_err=[0.1, -0.1, 0.1])
