"""analyze on real packings: the scaling fit and its errors, delta-alpha across m, alpha(Gamma_N), skips, outputs."""
import csv
import json
import math

import numpy as np
import pytest

import granograph as gg
from granograph.analysis import X_NOTE, group_key


@pytest.fixture(scope="module")
def dense(tmp_path_factory):
    """12 independent fixed-phi packings, N = 1024 at phi = 0.95."""
    d = tmp_path_factory.mktemp("dense")
    gg.make_ensemble("fixed-phi", 12, d, seed=5, n=1024, phi=0.95, workers=2)
    return gg.analyze(d, m=[8, 24])


@pytest.fixture(scope="module")
def jammed(tmp_path_factory):
    """Near-jamming packings spanning Gamma_N = 1e-3 .. 4e-3 (N = 256)."""
    d = tmp_path_factory.mktemp("jam")
    gg.make_ensemble("jam", 10, d, seed=2, n=256, target_gamma=(1e-3, 4e-3), workers=2)
    return gg.analyze(d, m=[8, 24])


def test_one_group_per_m_with_the_scaling_fit(dense):
    assert [(g.label, g.m, g.n_packings) for g in dense.groups] == [
        ("fixed-phi N=1024 phi=0.95 soft-sphere", 8, 12), ("fixed-phi N=1024 phi=0.95 soft-sphere", 24, 12)]
    for g in dense.groups:
        assert 4.0 < g.a < 8.0 and 0 < g.a_err < 0.5 and 0 <= g.gof < 0.2
        assert 5.0 < g.z < 5.5 and g.phi == pytest.approx(0.95)
        assert not g.spans_gamma and math.isnan(g.b)


def test_error_of_a_for_one_packing_matches_the_spread_over_packings(dense):
    for g in dense.groups:
        ok = np.isfinite(g.a_p)
        assert ok.sum() >= 10
        spread = np.std(g.a_p[ok], ddof=1)
        typical = np.sqrt(np.mean(g.a_p_err[ok] ** 2))
        assert 1 / 1.5 <= spread / typical <= 1.5, (g.m, spread, typical)


def test_alphas_of_one_phi_agree_with_the_scaling_form(dense):
    # same phi: every packing should have alpha = a N'/Gamma_N within errors (pairs and joint fits alike)
    for g in dense.groups:
        anchor = g.a * g.n_nonrattlers / g.gamma_n
        for alpha, err in ((g.alpha, g.alpha_err), (g.alpha_joint, g.alpha_joint_err)):
            ok = np.isfinite(alpha)
            assert ok.sum() >= 10
            z = (alpha[ok] - anchor[ok]) / np.hypot(err[ok], g.a_err * anchor[ok] / g.a)
            assert np.mean(np.abs(z) < 2.5) >= 0.8


def test_delta_alpha_of_a_pair_does_not_depend_on_m(jammed):
    g8, g24 = jammed.groups
    d8 = {tuple(sorted(p)): (d, e) for p, d, e in zip(g8.pairs.tolist(), g8.delta_alpha, g8.delta_alpha_err)}
    common = 0
    for p, d, e in zip(g24.pairs.tolist(), g24.delta_alpha, g24.delta_alpha_err):
        key = tuple(sorted(p))
        if key not in d8:
            continue
        sign = 1 if tuple(p) in [tuple(q) for q in g8.pairs.tolist()] else -1
        d_other, e_other = d8[key]
        common += 1
        assert abs(d - sign * d_other) < 3 * math.hypot(e, e_other), (p, d, d_other)
    assert common >= 5


def test_alpha_of_gamma_n_near_jamming(jammed):
    for g in jammed.groups:
        assert g.spans_gamma and g.n_packings == 10
        assert 1.0 < g.a < 3.0
        assert abs(g.b - 2.0) < 4 * g.b_err + 0.5 and g.b_err > 0
        assert math.isfinite(g.C) and math.isfinite(g.b_joint)
        d = g.to_dict()
        for k in ("b", "b_err", "C", "C_err", "gamma_n_range"):
            assert k in d


def test_skips_are_counted_and_groups_of_one_do_not_crash(tmp_path):
    gg.make_ensemble("fixed-phi", 2, tmp_path, seed=1, n=128, phi=0.92)
    gg.fixed_phi(128, 0.97, rng=4).save(tmp_path / "lonely.npz")
    (tmp_path / "broken.npz").write_bytes(b"PK\x03\x04 garbage")
    loose = gg.Packing(np.random.default_rng(0).uniform(0, 20, (16, 2)), [0.3] * 16, gg.Box(20.0, 20.0))
    loose.save(tmp_path / "loose.npz")
    res = gg.analyze(tmp_path, m=[8])
    d = res.to_dict()
    assert d["packings"] == {"total": 5, "used": 3, "skipped": 2, "reasons": {"unjammed": 1, "unreadable": 1}}
    by_label = {g["group"]: g for g in d["groups"]}
    lonely = by_label["fixed-phi N=128 phi=0.97 soft-sphere"]
    assert lonely["n_packings"] == 1 and lonely["skipped"] == {"alpha fits": 1} and lonely["a"] is not None
    pair = by_label["fixed-phi N=128 phi=0.92 soft-sphere"]
    assert pair["n_packings"] == 2 and pair["n_pairs"] == 1
    json.dumps(d, allow_nan=False)


def test_outputs(tmp_path, dense):
    paths = dense.write(tmp_path)
    names = sorted(p.split("/")[-1] for p in paths)
    assert names == ["alphas.csv", "deviatoric.csv", "histograms.csv", "packings.csv", "pairs.csv", "results.json"]
    assert json.loads((tmp_path / "results.json").read_text()) == json.loads(json.dumps(dense.to_dict()))
    alphas = list(csv.DictReader(open(tmp_path / "alphas.csv")))
    assert len(alphas) == 24 and {r["m"] for r in alphas} == {"8", "24"} and all(r["closure_error"] for r in alphas)
    pk = list(csv.DictReader(open(tmp_path / "packings.csv")))
    assert len(pk) == 12 and all(r["group"] for r in pk)
    hist = list(csv.DictReader(open(tmp_path / "histograms.csv")))
    for var in ("gamma", "x"):
        rows = [r for r in hist if r["variable"] == var and r["m"] == "8"]
        per_file = {}
        for r in rows:
            per_file[r["file"]] = per_file.get(r["file"], 0) + int(r["count"])
        # every cluster is counted once: the shared bins cover all samples
        assert sorted(per_file.values()) == sorted(np.diff(dense.samples[8].offsets).tolist())
    assert dense.to_dict()["x"] == X_NOTE


def test_a_write_that_fails_leaves_every_file_as_it_was(tmp_path, dense, monkeypatch):
    from granograph.analysis import output

    dense.write(tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    rows = output._histogram_rows

    def rows_then_a_failure(analysis):
        yield from list(rows(analysis))[:3]
        raise RuntimeError("disk full")

    monkeypatch.setattr(output, "_histogram_rows", rows_then_a_failure)
    with pytest.raises(RuntimeError, match="disk full"):
        dense.write(tmp_path)  # histograms.csv fails after its header and three rows
    # no truncated file and no temporary one left behind
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    monkeypatch.undo()
    # results.json: the JSON encoder fails half-way through the object
    monkeypatch.setattr(gg.Analysis, "to_dict", lambda self: {"total": 1, "a": math.nan})
    with pytest.raises(ValueError, match="JSON"):
        dense.write(tmp_path)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_group_key():
    t = {"protocol": np.array(["jam", "fixed-phi", ""], object), "n": np.array([256.0, 256.0, 100.0]),
         "potential": np.array(["soft-sphere"] * 3, object), "phi": np.array([0.84, 0.9500004, 0.8])}
    assert group_key(t, 0) == ("jam", "soft-sphere", 256)
    assert group_key(t, 1) == ("fixed-phi", "soft-sphere", 256, 0.95)
    assert group_key(t, 2) == ("imported", "soft-sphere", 100, 0.8)


def test_bad_arguments(tmp_path):
    with pytest.raises(gg.ValidationError, match="neighbours"):
        gg.analyze(tmp_path, neighbours=0)
    with pytest.raises(gg.ValidationError, match="no packing files"):
        gg.analyze(tmp_path)


def test_clusters_that_tile_the_packing_have_mean_x_equal_to_m():
    # a relaxed, perturbed triangular crystal tiled by runs of 4 neighbours along its rows
    rows, cols, m = 12, 12, 4
    rng = np.random.default_rng(8)
    x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(rows) for i in range(cols)], float)
    x += rng.normal(0.0, 0.01, x.shape)
    pk = gg.relax(gg.Packing(x, rng.uniform(0.51, 0.53, rows * cols), gg.Box(float(cols), rows * 3 ** 0.5 / 2)))
    net = gg.contacts(pk)
    assert net.n_rattlers == 0
    h = gg.height_field(gg.void_graph(net))
    tiles = gg.ClusterSet.from_clusters([gg.Cluster.from_grains(net, j * cols + np.arange(k, k + m))
                                         for j in range(rows) for k in range(0, cols, m)])
    gamma_n = np.trace(gg.total_stress(net))
    gamma_m = gg.cluster_gamma(h, tiles)
    assert gamma_m.sum() == pytest.approx(gamma_n, rel=1e-12)
    xs = gg.stats.scaling_x(gamma_m, net.n_nonrattlers, gamma_n)
    assert xs.mean() == pytest.approx(m, rel=1e-12) and xs.std() > 0.01


def test_group_bins_are_log_spaced_over_decades_and_count_every_sample():
    from granograph.analysis import group_bins

    rng = np.random.default_rng(3)
    spread = [rng.gamma(9.0, s, 500) for s in (1e-7, 1e-6, 1e-5)]
    edges = group_bins(spread, 30)
    assert edges.size == 31 and np.allclose(np.diff(np.log(edges)), np.log(edges[1] / edges[0]))
    counts = gg.stats.histograms(spread, edges).counts
    assert counts.sum(axis=1).tolist() == [500, 500, 500] and (counts > 0).sum(axis=1).min() >= 8
    narrow = [rng.gamma(9.0, 1.0, 500) for _ in range(2)]
    np.testing.assert_array_equal(group_bins(narrow, 30), gg.stats.shared_bins(narrow, bins=30))
