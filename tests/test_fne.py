"""The force network ensemble: constraints of every sample, uniformity on a known polytope, diagnostics, CLI."""
import csv
import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy import stats
from scipy.signal import lfilter

import granograph as gg
from granograph._kernels.fne import coordinate_steps
from granograph.cli import main
from granograph.fne import (effective_sample_size, force_polytope, integrated_autocorrelation_time,
                            sample_force_network_ensemble)
from granograph.fne.polytope import _equilibrium_matrix


@pytest.fixture(scope="module")
def net64():
    return gg.contacts(gg.fixed_phi(64, 0.95, rng=3))


def _lattice():
    """A 3 x 3 square lattice: the forces of each of its 3 rows and 3 columns are equal (6 chain forces)."""
    x = [[i, j] for j in range(3) for i in range(3)]
    return gg.contacts(gg.Packing(x, [0.505] * 9, gg.Box(3.0, 3.0)))


def _chains(net):
    """Contact indices (into the polytope's contacts) of each row and column chain of the lattice."""
    n = net.normals[np.flatnonzero(net.active)]
    y = net.packing.positions[net.edges[np.flatnonzero(net.active), 0], 1]
    x = net.packing.positions[net.edges[np.flatnonzero(net.active), 0], 0]
    horizontal = np.abs(n[:, 0]) > 0.5
    return ([np.flatnonzero(horizontal & (y == v)) for v in range(3)]
            + [np.flatnonzero(~horizontal & (x == v)) for v in range(3)])


# ---- every sample satisfies the constraints --------------------------------------

@pytest.mark.parametrize("method", ["coordinate", "hit-and-run"])
def test_every_sample_is_repulsive_balanced_with_the_prescribed_gamma(net64, method):
    gamma = 2.5 * net64.gamma  # not the real one: the samples must carry the prescribed virial
    s = sample_force_network_ensemble(net64, 40, gamma=gamma, rng=5, thin=2, burn_in=10, method=method)
    p = s.polytope
    fbar = p.mean_force
    assert s.forces.shape == (40, net64.n_contacts)
    assert s.forces.min() >= -1e-12 * fbar
    np.testing.assert_allclose(s.forces @ p.lengths, gamma, rtol=1e-12)
    a = _equilibrium_matrix(net64, p.contacts)
    assert np.abs(s.forces @ a.T).max() <= 1e-12 * fbar
    # the samples differ from each other and from the real forces
    assert np.ptp(s.forces, axis=0).min() > 0
    for k in (0, 17, 39):
        sample = s.network(k)
        assert sample.residual <= 1e-12
        assert abs(sample.gamma / gamma - 1) <= 1e-12
        assert not sample.frictional and sample.potential is None
        np.testing.assert_array_equal(sample.rattlers, net64.rattlers)
        np.testing.assert_array_equal(sample.active, net64.active)
        np.testing.assert_allclose(sample.normal_forces[p.contacts], s.forces[k], rtol=0, atol=1e-15 * fbar)
        assert sample.packing.metadata["forces"] == "force-network-ensemble"


@settings(max_examples=25, deadline=None)
@given(gamma=st.floats(1e-8, 1e4), seed=st.integers(0, 2**32), method=st.sampled_from(["coordinate", "hit-and-run"]),
       thin=st.integers(1, 3))
def test_constraints_hold_for_any_gamma_and_seed(gamma, seed, method, thin):
    net = _lattice()
    s = sample_force_network_ensemble(net, 30, gamma=gamma, rng=seed, thin=thin, burn_in=1, method=method)
    p = s.polytope
    assert s.forces.min() >= -1e-12 * p.mean_force
    np.testing.assert_allclose(s.forces @ p.lengths, gamma, rtol=1e-12)
    assert np.abs(s.forces @ _equilibrium_matrix(net, p.contacts).T).max() <= 1e-12 * p.mean_force


def test_the_same_seed_gives_the_same_chain(net64):
    a = sample_force_network_ensemble(net64, 5, rng=11, burn_in=3)
    b = sample_force_network_ensemble(a.polytope, 5, rng=11, burn_in=3)
    c = sample_force_network_ensemble(a.polytope, 5, rng=12, burn_in=3)
    np.testing.assert_array_equal(a.forces, b.forces)
    assert not np.array_equal(a.forces, c.forces)


def test_the_polytope_of_the_lattice_is_a_five_simplex():
    net = _lattice()
    p = force_polytope(net)
    assert (p.n_contacts, p.rank, p.dimension, p.start_kind) == (18, 12, 5, "real")
    np.testing.assert_allclose(p.basis @ p.basis.T, np.eye(5), atol=1e-13)
    a = _equilibrium_matrix(net, p.contacts)
    assert np.abs(a @ p.basis.T).max() < 1e-13 and np.abs(p.basis @ p.lengths).max() < 1e-13
    assert np.abs(p.basis @ p.particular).max() < 1e-13 * p.mean_force
    assert p.lengths @ p.particular == pytest.approx(p.gamma, rel=1e-14)


# ---- the samples are uniform on the polytope ----------------------------------------

def _run(p, n, thin, rng, squeeze=1.0):
    """The coordinate chain by hand; ``squeeze < 1`` picks the point on the middle part of each chord only (biased)."""
    d = p.dimension
    f = p.start.copy()
    y = p.basis @ (f - p.particular)
    where = np.empty(thin * d)
    out = np.empty((n, p.n_contacts))
    for k in range(n):
        u = 0.5 + squeeze * (rng.random(thin * d) - 0.5)
        coordinate_steps(f, y, p.basis, rng.integers(0, d, thin * d), u, where)
        out[k] = f
    return out


def _chain_pvalues(p, forces, chains):
    # uniform on the simplex {g >= 0, 3 sum_k g_k = gamma} of the 6 chain forces: 3 g_k / gamma ~ Beta(1, 5)
    beta = stats.beta(1, 5).cdf
    return [stats.kstest(forces[:, chain[0]] * 3 / p.gamma, beta).pvalue for chain in chains]


@pytest.mark.parametrize("method", ["coordinate", "hit-and-run"])
def test_marginals_on_the_simplex_are_exact(method):
    net = _lattice()
    s = sample_force_network_ensemble(net, 1500, rng=2, thin=10, burn_in=20, method=method)
    chains = _chains(net)
    assert sorted(len(c) for c in chains) == [3] * 6
    for chain in chains:  # each chain's contacts carry one force
        np.testing.assert_allclose(np.ptp(s.forces[:, chain], axis=1), 0.0, atol=1e-14 * s.polytope.mean_force)
    # thinned by 10 sweeps the samples are nearly independent (tau about 1), as KS assumes
    assert np.nanmax(s.tau) < 2.0
    assert min(_chain_pvalues(s.polytope, s.forces, chains)) > 1e-3


def test_a_biased_chain_fails_the_same_test():
    net = _lattice()
    p = force_polytope(net)
    chains = _chains(net)
    fair = _run(p, 1500, 10, np.random.default_rng(2))
    biased = _run(p, 1500, 10, np.random.default_rng(2), squeeze=0.5)
    assert min(_chain_pvalues(p, fair, chains)) > 1e-3
    assert max(_chain_pvalues(p, biased, chains)) < 1e-6


# ---- starts, refusals, parameters ---------------------------------------------------

def test_zero_force_contacts_start_inside():
    # the lattice with one row unloaded (exact zeros): balanced, on a face of the polytope
    net = _lattice()
    act = np.flatnonzero(net.active)
    chains = _chains(net)
    f = net.forces.copy()
    f[act[chains[0]]] = 0.0
    zeroed = gg.ContactNetwork.from_forces(net.packing, net.edges, f, net.shifts, net.contact_points, frictional=False)
    p = force_polytope(zeroed)
    assert p.start_kind == "mixed" and p.start.min() > 1e-3 * p.mean_force
    assert abs(p.lengths @ p.start / p.gamma - 1) < 1e-13
    s = sample_force_network_ensemble(p, 20, rng=1, burn_in=2)
    assert s.forces.min() >= -1e-12 * p.mean_force


def test_refusals_name_the_problem(net64):
    pk = gg.Packing([[0, 0], [0.9, 0], [0, 0.9], [0.9, 0.9]], [0.5] * 4, gg.Box(5.0, 5.0))
    e = [[0, 1], [0, 2], [1, 3], [2, 3]]
    frictional = gg.ContactNetwork.from_forces(pk, e, [[1.0, 0.2], [-0.2, 1.0], [-0.5, 1.0], [1.0, 0.5]], mu=0.3)
    with pytest.raises(gg.ValidationError, match="frictionless"):
        force_polytope(frictional)
    with pytest.raises(gg.ValidationError, match="gamma"):
        force_polytope(net64, gamma=-1.0)
    with pytest.raises(gg.ValidationError, match="method"):
        sample_force_network_ensemble(net64, 3, method="metropolis")
    with pytest.raises(gg.ValidationError, match="n_samples"):
        sample_force_network_ensemble(net64, 0)
    with pytest.raises(gg.ValidationError, match="thin"):
        sample_force_network_ensemble(net64, 3, thin=0)
    with pytest.raises(gg.ValidationError, match="gamma"):
        sample_force_network_ensemble(force_polytope(net64), 3, gamma=1.0)


def test_an_isostatic_network_is_refused():
    # a triangle of three grains in an open box: its only balanced force set is zero, without loads
    pk = gg.Packing([[0, 0], [0.9, 0], [0.45, 0.78]], [0.5] * 3, gg.Box(5.0, 5.0, periodic=False))
    net = gg.ContactNetwork.from_forces(pk, [[0, 1], [0, 2], [1, 2]], [[1.0, 0], [0.5, 0.866], [-0.5, 0.866]],
                                        frictional=False, rattler_threshold=2)
    with pytest.raises(gg.ValidationError, match="virial|isostatic|interior"):
        force_polytope(net)


# ---- diagnostics ----------------------------------------------------------------------

def test_autocorrelation_time_of_an_ar1_chain():
    phi = 0.9
    noise = np.random.default_rng(7).normal(size=(400_000, 2))
    x = lfilter([1.0], [1.0, -phi], noise, axis=0)
    tau = integrated_autocorrelation_time(x)
    expected = (1 + phi) / (1 - phi)  # 19
    np.testing.assert_allclose(tau, expected, rtol=0.1)
    assert effective_sample_size(x[:, 0]) == pytest.approx(400_000 / integrated_autocorrelation_time(x[:, 0]))
    # white noise: tau about 1; a constant series has none
    assert integrated_autocorrelation_time(noise[:, 0]) == pytest.approx(1.0, abs=0.05)
    assert np.isnan(integrated_autocorrelation_time(np.ones(100)))
    with pytest.raises(gg.InsufficientDataError):
        integrated_autocorrelation_time([1.0])


def test_cluster_observables_are_gamma_m_of_the_samples(net64):
    s = sample_force_network_ensemble(net64, 3, rng=4, burn_in=2)
    cols = [k for k, name in enumerate(s.observables) if name.startswith("x[")]
    seeds = [int(s.observables[k][2:-1]) for k in cols]
    assert len(cols) == 4
    for k in range(3):
        sample = s.network(k)
        cs = gg.sample_clusters(sample, 8, seeds=seeds)  # the growth rule reads only the geometry
        g = gg.cluster_gamma(gg.height_field(gg.void_graph(sample)), cs)
        np.testing.assert_allclose(s.values[k, cols], sample.n_nonrattlers * g / sample.gamma, rtol=1e-10)
    np.testing.assert_allclose(s.values[:, 0], s.forces.max(axis=1) / s.polytope.mean_force)
    d = s.diagnostics()
    json.dumps(d, allow_nan=False)
    assert d["acceptance"] == 1.0 and d["steps"] == s.steps == 3 * s.polytope.dimension
    assert set(d["tau"]) == set(s.observables)
    assert np.isnan(s.tau).all() and d["min_ess"] is None and not d["reliable"]  # 3 samples: no tau
    long = sample_force_network_ensemble(_lattice(), 400, rng=1, thin=5).diagnostics()
    assert long["reliable"] and long["min_ess"] > 100


# ---- the command line ---------------------------------------------------------------

def test_cli_writes_force_sets_that_analyze_reads(tmp_path, capsys):
    pk = gg.fixed_phi(64, 0.95, rng=3)
    pk.save(tmp_path / "pk.npz")
    real = gg.contacts(pk)
    gamma = 3.0 * real.gamma
    out = tmp_path / "fne"
    argv = ["fne", str(tmp_path / "pk.npz"), "--samples", "4", "-o", str(out), "--seed", "1", "--thin", "3",
            "--burn-in", "5", "--gamma", repr(gamma), "--json"]
    assert main(argv) == 0
    diag = json.loads(capsys.readouterr().out)
    assert json.loads((out / "pk_fne.json").read_text()) == diag
    assert diag["samples"] == 4 and diag["gamma"] == gamma and diag["seed"] == 1
    # the files hold the chain's forces: the library call with the same seed gives them
    lib = sample_force_network_ensemble(real, 4, gamma=gamma, rng=1, thin=3, burn_in=5)
    ens = gg.open_ensemble(out)
    assert len(ens) == 4 and ens.usable.all()
    for k in range(4):
        np.testing.assert_allclose(ens.network(k).normal_forces[lib.polytope.contacts], lib.forces[k],
                                   rtol=1e-12, atol=1e-14 * lib.polytope.mean_force)
    assert main(["analyze", str(out), "--m", "8", "--json", "-o", str(tmp_path / "res"), "--quiet"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["packings"]["used"] == 4
    with open(tmp_path / "res" / "packings.csv") as fh:
        rows = list(csv.DictReader(fh))
    # analyze saw the sampled virial, three times the overlaps' one
    np.testing.assert_allclose([float(r["gamma"]) for r in rows], gamma, rtol=1e-12)
    assert all(float(r["residual"]) < 1e-12 for r in rows)


def test_samples_travel_read_only(net64):
    import copy
    import pickle

    s = sample_force_network_ensemble(net64, 4, rng=3, burn_in=2)
    for value in (s, pickle.loads(pickle.dumps(s)), copy.deepcopy(s)):
        assert value == s
        for a in (value.forces, value.values, value.tau, value.ess, value.polytope.basis, value.polytope.start):
            assert not a.flags.writeable
    with pytest.raises(gg.ValidationError, match="k must be"):
        s.network(4)
    assert s.network(-1) == s.network(3)


def test_cli_errors_are_one_line(tmp_path, capsys):
    gg.fixed_phi(64, 0.95, rng=3).save(tmp_path / "pk.npz")
    assert main(["fne", str(tmp_path / "pk.npz"), "--samples", "0", "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "n_samples" in err
    assert not (tmp_path / "o").exists()
    argv = ["fne", str(tmp_path / "pk.npz"), "--samples", "2", "-o", str(tmp_path / "o"), "--burn-in", "1",
            "--thin", "1"]
    assert main(argv) == 0
    capsys.readouterr()
    assert main(argv) == 2  # a second run would mix its samples with the first's
    assert "already holds force sets of pk" in capsys.readouterr().err
