"""Deviatoric stress statistics (issue 14 part 3): the parts of Sigma_A, their law at fixed Gamma_m, and a
Gaussianity test that holds its level under block correlation."""
import numpy as np
import pytest
from scipy import stats as sps

import granograph as gg
from granograph.errors import InsufficientDataError, ValidationError
from granograph.stats import deviatoric, deviatoric_stats
from stats_synthetic import gamma_samples


def _rotation(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def test_parts_of_a_stress_and_how_they_rotate():
    rng = np.random.default_rng(0)
    sig = rng.normal(size=(50, 2, 2)) + 3 * np.eye(2)
    p = deviatoric(sig)
    sym = 0.5 * (sig + sig.transpose(0, 2, 1))
    half_trace = 0.5 * np.trace(sig, axis1=1, axis2=2)
    rebuilt = half_trace[:, None, None] * np.eye(2) + np.stack(
        [np.stack([p.normal_diff, p.shear], 1), np.stack([p.shear, -p.normal_diff], 1)], 1)
    np.testing.assert_allclose(rebuilt, sym, atol=1e-14)
    # the magnitude is half the difference of the principal values of the symmetric part
    ev = np.linalg.eigvalsh(sym)
    np.testing.assert_allclose(p.magnitude, 0.5 * (ev[:, 1] - ev[:, 0]), rtol=1e-12)
    # rotating the axes by theta rotates (normal_diff, shear) by 2 theta and leaves the magnitude
    theta = 0.37
    r = _rotation(theta)
    q = deviatoric(r @ sig @ r.T)
    c, s = np.cos(2 * theta), np.sin(2 * theta)
    np.testing.assert_allclose(q.normal_diff, c * p.normal_diff - s * p.shear, atol=1e-13)
    np.testing.assert_allclose(q.shear, s * p.normal_diff + c * p.shear, atol=1e-13)
    np.testing.assert_allclose(q.magnitude, p.magnitude, rtol=1e-12)
    assert deviatoric(np.eye(2)).shear.shape == (1,)
    with pytest.raises(ValidationError, match="shape"):
        deviatoric(np.zeros((3, 3)))


def _synthetic(rng, n, block, law="normal", share=0.5):
    """Gamma_m (correlated within blocks) and components whose scale grows with it, Gaussian or not at fixed G."""
    g, lab = gamma_samples(rng, 20.0, 1.0, n, block=block, share=share)
    draw = {"normal": rng.normal, "laplace": lambda size: rng.laplace(size=size) / np.sqrt(2)}[law]
    if block is None:
        e1, e2 = draw(size=n), rng.normal(size=n)
    else:  # correlated within blocks, still Gaussian (or Laplace) in the marginal at fixed G
        nb = n // block
        e1 = np.sqrt(share) * np.repeat(rng.normal(size=nb), block) + np.sqrt(1 - share) * rng.normal(size=n)
        if law == "laplace":
            e1 = draw(size=n)
        e2 = np.sqrt(share) * np.repeat(rng.normal(size=nb), block) + np.sqrt(1 - share) * rng.normal(size=n)
    return g, 0.1 * g * e1, 0.05 * g * e2, lab


def test_gaussian_components_pass_and_the_test_holds_its_level_under_block_correlation():
    # 1000 blocks of 20 samples sharing half their variance (the size of an analyze group); the test's chi-square
    # law is asymptotic, so it rejects a little more often than 5 % (about 8 %), far less than the iid test
    rng = np.random.default_rng(1)
    p_values, naive = [], []
    for _ in range(30):
        g, s, d, lab = _synthetic(rng, 20000, 20)
        res = deviatoric_stats(g, s, d, blocks=lab)
        p_values += [res.shear.p_value, res.normal_diff.p_value]
        naive.append(sps.normaltest(s / g).pvalue)  # the iid test on the same ratios: blind to the correlation
    p_values = np.array(p_values)
    assert np.mean(p_values < 0.05) <= 0.15
    assert np.mean(p_values < 0.01) <= 0.07
    assert np.mean(np.array(naive) < 0.05) > np.mean(p_values < 0.05)
    # independent samples: the iid case, one block per sample (dealt into 400 jackknife groups)
    g, s, d, _ = _synthetic(rng, 20000, None)
    res = deviatoric_stats(g, s, d)
    assert res.n_blocks == 20000 and res.shear.p_value > 1e-3 and res.normal_diff.p_value > 1e-3


@pytest.mark.parametrize("block", [None, 20])
def test_non_gaussian_components_fail(block):
    rng = np.random.default_rng(2)
    g, s, d, lab = _synthetic(rng, 20000, block, law="laplace")
    res = deviatoric_stats(g, s, d, blocks=lab)
    assert res.shear.p_value < 1e-4 and res.shear.kurtosis > 1.5
    assert res.normal_diff.p_value > 1e-4  # the other component is Gaussian
    assert abs(res.normal_diff.kurtosis) < 4 * res.normal_diff.kurtosis_err
    # a skewed component: the skewness says so
    skewed = 0.1 * g * (rng.gamma(4.0, 1.0, g.size) - 4.0) / 2.0
    res = deviatoric_stats(g, skewed, d, blocks=lab)
    assert res.shear.p_value < 1e-4 and res.shear.skewness > 4 * res.shear.skewness_err


def test_bins_means_variances_and_correlation():
    rng = np.random.default_rng(4)
    g, s, d, lab = _synthetic(rng, 20000, 20)
    res = deviatoric_stats(g, s + 0.3, d, blocks=lab, bins=10)
    assert res.edges.size == 11 and res.count.sum() == g.size and res.n_blocks == 1000
    assert np.all((res.bin_gamma > res.edges[:-1]) & (res.bin_gamma < res.edges[1:]))
    # the variances grow as (0.1 G)^2 and (0.05 G)^2 (up to the spread of G inside each bin)
    np.testing.assert_allclose(res.shear.bin_var / res.bin_gamma**2, 0.01, rtol=0.15)
    np.testing.assert_allclose(res.normal_diff.bin_var / res.bin_gamma**2, 0.0025, rtol=0.15)
    # means: 0.3 and 0 within the block-bootstrap errors, bin by bin and overall
    assert np.all(np.abs(res.shear.bin_mean - 0.3) < 4.5 * res.shear.bin_mean_err)
    assert abs(res.shear.mean - 0.3) < 4 * res.shear.mean_err
    assert abs(res.normal_diff.mean) < 4 * res.normal_diff.mean_err
    # the magnitude grows with Gamma_m: a clear positive correlation
    assert res.corr_magnitude > 0.2 and res.corr_magnitude_err < 0.05
    assert np.all(np.diff(res.bin_magnitude) > 0)


def test_bad_arguments():
    rng = np.random.default_rng(0)
    g = rng.gamma(20.0, 1.0, 1000)
    with pytest.raises(ValidationError, match="shear"):
        deviatoric_stats(g, g[:10], g)
    with pytest.raises(ValidationError, match="gamma"):
        deviatoric_stats(-g, g, g)
    with pytest.raises(InsufficientDataError, match="per bin"):
        deviatoric_stats(g[:100], g[:100], g[:100], bins=20)
    with pytest.raises(InsufficientDataError, match="block"):
        deviatoric_stats(g, g, g, blocks=np.zeros(1000, int))
    with pytest.raises(ValidationError, match="bins"):
        deviatoric_stats(g, g, g, bins=0)


@pytest.fixture(scope="module")
def ensemble(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dev")
    gg.make_ensemble("fixed-phi", 2, folder, seed=3, n=256, phi=0.92)
    return gg.open_ensemble(folder)


def test_samples_carry_area_and_deviatoric_parts_of_each_cluster(ensemble):
    s = ensemble.samples(8)
    net = ensemble.network(int(s.packings[0]))
    h = gg.height_field(gg.void_graph(net))
    cs = gg.sample_clusters(net, 8)
    p = deviatoric(gg.cluster_stresses(h, cs))
    np.testing.assert_allclose(s.shear_of(0), p.shear, rtol=0, atol=1e-12 * np.abs(s.gamma_of(0)).max())
    np.testing.assert_allclose(s.normal_diff_of(0), p.normal_diff, rtol=0, atol=1e-12 * np.abs(s.gamma_of(0)).max())
    np.testing.assert_allclose(s.area_of(0), gg.cluster_tile_areas(h, cs), rtol=1e-12)
    assert s.area.shape == s.shear.shape == s.normal_diff.shape == s.gamma.shape
    assert not s.area.flags.writeable and np.all(s.area > 0)


def test_isotropic_jammed_packings_have_no_mean_shear(ensemble):
    s = ensemble.samples(8)
    width = int(s.blocks.max()) + 1
    lab = np.concatenate([k * width + s.blocks_of(k) for k in range(len(s))])
    res = deviatoric_stats(s.gamma, s.shear, s.normal_diff, blocks=lab, bins=5)
    assert abs(res.shear.mean) < 4 * res.shear.mean_err
    assert abs(res.normal_diff.mean) < 4 * res.normal_diff.mean_err
    # the deviatoric spread is a fraction of Gamma_m, and both components carry about the same (isotropy)
    assert 0.5 < res.shear.sd / res.normal_diff.sd < 2.0
    assert np.all(np.sqrt(res.shear.bin_var) < res.bin_gamma)


def test_analyze_reports_the_deviatoric_statistics_and_writes_their_table(ensemble, tmp_path):
    import csv

    res = gg.analyze(ensemble, m=[8])
    g = res.to_dict()["groups"][0]
    s = res.samples[8]
    width = int(s.blocks.max()) + 1
    lab = np.concatenate([k * width + s.blocks_of(k) for k in range(len(s))])
    ref = deviatoric_stats(s.gamma, s.shear, s.normal_diff, blocks=lab, bins=10)
    dev = g["deviatoric"]
    assert dev["n_bins"] == 10 and dev["n_blocks"] == ref.n_blocks
    for name in ("shear", "normal_diff"):
        for key in ("mean", "mean_err", "skewness", "kurtosis", "p_value"):
            assert dev[name][key] == pytest.approx(getattr(getattr(ref, name), key), rel=1e-9, abs=1e-15)
    assert dev["corr_magnitude"] == pytest.approx(ref.corr_magnitude, rel=1e-9)
    res.write(tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "deviatoric.csv")))
    assert len(rows) == 10 and sum(int(r["count"]) for r in rows) == s.gamma.size
    np.testing.assert_allclose([float(r["shear_var"]) for r in rows], ref.shear.bin_var, rtol=1e-12)


def test_results_are_read_only_values_that_travel():
    import copy
    import pickle

    rng = np.random.default_rng(7)
    g, s, d, lab = _synthetic(rng, 2000, 20)
    res = deviatoric_stats(g, s, d, blocks=lab, bins=5)
    parts = deviatoric(rng.normal(size=(4, 2, 2)))
    for value in (res, res.shear, parts):
        for back in (pickle.loads(pickle.dumps(value)), copy.deepcopy(value)):
            assert type(back) is type(value) and back == value
    for arr in (res.edges, res.count, res.shear.bin_var, parts.magnitude):
        assert not arr.flags.writeable
