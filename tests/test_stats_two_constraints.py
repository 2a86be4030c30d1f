"""Two constraints (Gamma_m and the tile area A_m): estimators recover (alpha, alpha_A) with honest errors, and the
model test picks one constraint or two as the data have them (issue 14 part 2)."""
import numpy as np
import pytest

from granograph.errors import InsufficientDataError, ValidationError
from granograph.stats import alphas_joint, alphas_joint_area, constraint_test, delta_alpha_tilt, delta_alphas_tilt
from stats_synthetic import coverage, two_constraint_samples

PAIR = ((1.5, 2.5), (1.0, 2.0))  # (alpha, alpha_A) of p and q: delta = (0.5, 0.5)


def _pair_replicas(reps, n, block, seed):
    """Replicas of a pair; the shared part U dominates, so G and A are strongly correlated (about 0.8)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(reps):
        gp, ap, lp = two_constraint_samples(rng, *PAIR[0], n, block=block, shapes=(8.0, 2.0, 2.0))
        gq, aq, lq = two_constraint_samples(rng, *PAIR[1], n, block=block, shapes=(8.0, 2.0, 2.0))
        out.append((gp, gq, ap, aq, lp, lq))
    return out


@pytest.mark.parametrize("block", [None, 15])
def test_pair_recovers_both_tilts_with_honest_coverage(block):
    est = [delta_alphas_tilt(gp, gq, ap, aq, blocks_p=lp, blocks_q=lq)
           for gp, gq, ap, aq, lp, lq in _pair_replicas(200, 1500, block, 7 if block else 8)]
    d = np.array([e.delta_alpha for e in est])
    da = np.array([e.delta_alpha_A for e in est])
    # unbiased: the mean over replicas within 4 standard errors of that mean
    for vals, errs in ((d, [e.delta_alpha_err for e in est]), (da, [e.delta_alpha_A_err for e in est])):
        assert abs(vals.mean() - 0.5) < 4 * np.std(vals) / np.sqrt(vals.size)
        assert 0.6 <= coverage(vals, errs, 0.5) <= 0.76
    # G and A are correlated, so are the two estimates: the covariance says so, with the sign the replicas show
    r = np.corrcoef(d, da)[0, 1]
    rho = np.mean([e.cov[0, 1] / (e.delta_alpha_err * e.delta_alpha_A_err) for e in est])
    assert abs(r - rho) < 0.15 and abs(rho) > 0.2


def test_pair_ignoring_blocks_undercovers():
    # the same correlated samples with every sample its own block: errors too small, coverage far below 0.68
    est = [delta_alphas_tilt(gp, gq, ap, aq) for gp, gq, ap, aq, _, _ in _pair_replicas(100, 1500, 15, 9)]
    assert coverage([e.delta_alpha_A for e in est], [e.delta_alpha_A_err for e in est], 0.5) < 0.55


def test_pair_without_area_is_the_one_constraint_tilt():
    # A that carries no information (an independent covariate): delta_alpha_A ~ 0 and delta_alpha as before
    rng = np.random.default_rng(3)
    gp, gq = rng.gamma(6.0, 1 / 2.0, 4000), rng.gamma(6.0, 1 / 1.5, 4000)
    ap, aq = rng.gamma(5.0, 1.0, 4000), rng.gamma(5.0, 1.0, 4000)
    two = delta_alphas_tilt(gp, gq, ap, aq)
    one = delta_alpha_tilt(gp, gq)
    assert abs(two.delta_alpha_A) < 4 * two.delta_alpha_A_err
    assert abs(two.delta_alpha - one.delta_alpha) < 0.3 * one.delta_alpha_err
    lo, hi = two.confidence_interval(0.95, which="area")
    assert lo < two.delta_alpha_A < hi and hi - lo == pytest.approx(2 * 1.959964 * two.delta_alpha_A_err, rel=1e-5)


def test_joint_of_two_packings_is_the_pair_fit():
    rng = np.random.default_rng(11)
    gp, ap, lp = two_constraint_samples(rng, *PAIR[0], 3000, block=20)
    gq, aq, lq = two_constraint_samples(rng, *PAIR[1], 3000, block=20)
    pair = delta_alphas_tilt(gp, gq, ap, aq, blocks_p=lp, blocks_q=lq)
    joint = alphas_joint_area([gq, gp], [aq, ap], blocks=[lq, lp])
    assert joint.alpha[1] == pytest.approx(pair.delta_alpha, rel=1e-7)
    assert joint.alpha_A[1] == pytest.approx(pair.delta_alpha_A, rel=1e-7)
    assert joint.err[1] == pytest.approx(pair.delta_alpha_err, rel=1e-6)
    assert joint.alpha_A_err[1] == pytest.approx(pair.delta_alpha_A_err, rel=1e-6)
    assert joint.cov[1, 3] == pytest.approx(pair.cov[0, 1], rel=1e-6)
    assert joint.alpha[0] == joint.alpha_A[0] == 0.0 and joint.reference == 0


@pytest.mark.parametrize("block", [None, 15])
def test_joint_recovers_known_alphas_with_honest_coverage(block):
    truth = np.array([(1.0, 2.0), (1.2, 2.4), (1.4, 1.7)])
    rng = np.random.default_rng(21 if block else 22)
    z = []
    for _ in range(60):
        draws = [two_constraint_samples(rng, a, b, 1500, block=block) for a, b in truth]
        res = alphas_joint_area([d[0] for d in draws], [d[1] for d in draws],
                                blocks=None if block is None else [d[2] for d in draws])
        z.append(np.concatenate([(res.alpha[1:] - (truth[1:, 0] - truth[0, 0])) / res.err[1:],
                                 (res.alpha_A[1:] - (truth[1:, 1] - truth[0, 1])) / res.alpha_A_err[1:]]))
    z = np.array(z)
    assert 0.6 <= np.mean(np.abs(z) < 1) <= 0.76
    assert np.all(np.abs(z.mean(axis=0)) < 4 / np.sqrt(z.shape[0]))  # no bias beyond the noise of 60 means


def _group(rng, alphas, alpha_a, n, block):
    """Samples of one group: one alpha_A for all (one constraint) when ``alpha_a`` is a number."""
    a_a = np.broadcast_to(alpha_a, len(alphas))
    draws = [two_constraint_samples(rng, a, b, n, block=block) for a, b in zip(alphas, a_a)]
    return [d[0] for d in draws], [d[1] for d in draws], None if block is None else [d[2] for d in draws]


def test_model_test_picks_one_constraint_when_the_data_have_one():
    rng = np.random.default_rng(5)
    p_values, preferred, lr_reject = [], [], []
    for _ in range(40):
        g, a, b = _group(rng, [1.0, 1.3, 1.6], 2.0, 1500, 15)
        t = constraint_test(g, a, blocks=b)
        assert t.dof == 2 and t.n_used == 4500 and t.loglik_two >= t.loglik_one - 1e-9
        p_values.append(t.p_value)
        preferred.append(t.preferred)
        lr_reject.append(t.lr > 5.991)  # the naive LR at 5 %, as if the samples were independent
    p_values = np.array(p_values)
    # the robust Wald test holds its level under block correlation; the naive LR does not
    assert np.mean(p_values < 0.05) <= 0.15
    assert preferred.count("gamma") >= 36
    assert np.mean(lr_reject) > np.mean(p_values < 0.05)


def test_model_test_picks_two_constraints_when_the_data_have_two():
    rng = np.random.default_rng(6)
    for _ in range(5):
        g, a, b = _group(rng, [1.0, 1.3, 1.6], [2.0, 2.6, 1.6], 1500, 15)
        t = constraint_test(g, a, blocks=b)
        assert t.preferred == "gamma,area" and t.p_value < 1e-4
        assert t.aic_diff < 0 and t.bic_diff < 0


def test_one_constraint_fit_inside_the_test_is_alphas_joint():
    rng = np.random.default_rng(8)
    g, a, b = _group(rng, [1.0, 1.2], 2.0, 2000, 20)
    t = constraint_test(g, a, blocks=b)
    one = alphas_joint(g, blocks=b)
    two = alphas_joint_area(g, a, blocks=b)
    assert t.loglik_two == two.loglik
    # the AIC/BIC differences follow from the two log-likelihoods and the P - 1 extra parameters
    assert t.aic_diff == pytest.approx(2 * 1 - 2 * (t.loglik_two - t.loglik_one))
    assert t.bic_diff == pytest.approx(np.log(4000) - 2 * (t.loglik_two - t.loglik_one))
    assert np.isfinite(one.alpha).all()


def test_bad_arguments():
    rng = np.random.default_rng(0)
    g = [rng.gamma(4, 1, 100), rng.gamma(4, 1, 100)]
    with pytest.raises(ValidationError, match="areas"):
        alphas_joint_area(g, [g[0]])
    with pytest.raises(ValidationError, match="areas\\[1\\]"):
        alphas_joint_area(g, [g[0], g[1][:50]])
    with pytest.raises(ValidationError, match="ap"):
        delta_alphas_tilt(g[0], g[1], g[0][:10], g[1])
    with pytest.raises(ValidationError, match="level"):
        constraint_test(g, g, level=1.5)
    with pytest.raises(InsufficientDataError):
        alphas_joint_area(g[:1], g[:1])
    with pytest.raises(InsufficientDataError, match="overlap"):
        delta_alphas_tilt(g[0], g[1] + 100.0, g[0], g[1])
    res = delta_alphas_tilt(g[0], g[1], g[1], g[0])
    with pytest.raises(ValidationError, match="which"):
        res.confidence_interval(which="kappa")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    import granograph as gg

    d = tmp_path_factory.mktemp("two")
    gg.make_ensemble("fixed-phi", 3, d, seed=2, n=256, phi=0.92)
    return d


def test_analyze_reports_the_two_constraint_fits_as_the_estimators_give_them(folder):
    import granograph as gg
    from granograph.ensemble import open_ensemble

    ens = open_ensemble(folder)
    one = gg.analyze(ens, m=[8]).to_dict()
    assert "model_test" not in one["groups"][0] and one["constraints"] == "gamma"
    res = gg.analyze(ens, m=[8], constraints="area, gamma")
    d = res.to_dict()
    g = d["groups"][0]
    assert d["constraints"] == g["constraints"] == "gamma,area"
    s = res.samples[8]
    k = {int(r): i for i, r in enumerate(s.packings)}
    blocks = [s.blocks_of(i) for i in range(len(s))]
    # every pair's tilts are delta_alphas_tilt of the samples of the two packings
    pa = g["pairs_area"]
    assert len(pa["pairs"]) == g["n_pairs"] == 3
    for (rp, rq), d_a, d_aa in zip(pa["pairs"], pa["delta_alpha"], pa["delta_alpha_A"]):
        p, q = k[rp], k[rq]
        ref = delta_alphas_tilt(s.gamma_of(p), s.gamma_of(q), s.area_of(p), s.area_of(q), blocks_p=blocks[p],
                                blocks_q=blocks[q])
        assert d_a == pytest.approx(ref.delta_alpha, rel=1e-12) and d_aa == pytest.approx(ref.delta_alpha_A, rel=1e-12)
    # the model test is constraint_test of the group (packings in order of Gamma_N / N')
    order = np.argsort(s.gamma_n / s.n_nonrattlers, kind="stable")
    t = constraint_test([s.gamma_of(i) for i in order], [s.area_of(i) for i in order],
                        blocks=[blocks[i] for i in order], level=0.01)
    mt = g["model_test"]
    assert mt["statistic"] == pytest.approx(t.statistic, rel=1e-10) and mt["preferred"] == t.preferred
    assert set(mt) == {"statistic", "dof", "p_value", "lr", "aic_diff", "bic_diff", "preferred", "level",
                       "n_packings", "n_used"}
    # alpha_A in the gauge of the reference packing, from pairs and jointly
    aa = g["alpha_A"]
    ref_at = aa["rows"].index(aa["reference"])
    assert aa["joint"][ref_at] == aa["pairs"][ref_at] == 0.0 and aa["joint_err"][ref_at] == 0.0
    assert all(v is not None for v in aa["joint"] + aa["pairs"])


def test_cli_constraints_flag(folder, capsys):
    from granograph.cli import main

    assert main(["analyze", str(folder), "--m", "8", "--json", "--quiet", "--constraints", "gamma,area"]) == 0
    g = __import__("json").loads(capsys.readouterr().out)["groups"][0]
    assert g["model_test"]["preferred"] in ("gamma", "gamma,area") and g["alpha_A"]["rows"]
    # the text table shows the test's verdict and p-value per group
    assert main(["analyze", str(folder), "--m", "8", "--quiet", "--constraints", "gamma,area"]) == 0
    text = capsys.readouterr().out
    head, row = text.splitlines()[:2]
    assert "constraints (p)" in head
    assert row.rstrip().endswith(f"{g['model_test']['preferred']} ({g['model_test']['p_value']:.2g})")
    assert main(["analyze", str(folder), "--m", "8", "--quiet"]) == 0
    assert "constraints (p)" not in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["analyze", str(folder), "--constraints", "area"])


def test_constraints_argument():
    from granograph.analysis import constraints_arg

    assert constraints_arg("gamma") == "gamma" and constraints_arg(" area ,gamma") == "gamma,area"
    for bad in ("area", "gamma,gamma", "gamma,kappa", ["gamma"], ""):
        with pytest.raises(ValidationError, match="constraints"):
            constraints_arg(bad)


def test_results_are_read_only_values_that_travel():
    import copy
    import pickle

    rng = np.random.default_rng(12)
    g, a, b = _group(rng, [1.0, 1.3], [2.0, 2.4], 1000, 10)
    t = constraint_test(g, a, blocks=b)
    pair = delta_alphas_tilt(g[1], g[0], a[1], a[0], blocks_p=b[1], blocks_q=b[0])
    for value in (pair, t.fit, t):
        for back in (pickle.loads(pickle.dumps(value)), copy.deepcopy(value)):
            assert type(back) is type(value) and back == value
    for arr in (pair.cov, t.fit.alpha, t.fit.cov, t.fit.connected):
        assert not arr.flags.writeable
