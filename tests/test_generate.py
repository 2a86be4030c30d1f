"""Generators: FIRE kernels, relax, fixed_phi and jam (granograph.generate)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import granograph as gg
from granograph._kernels.cells import pairs_within
from granograph._kernels.forces import list_forces
from granograph._kernels.neighbors import build_pair_list
from granograph.generate.protocols import bidisperse

POTENTIALS = ("soft-sphere", "linear-spring")


def _balanced(pk):
    """Largest net force from a fresh contact search, and the target the minimizer promised."""
    net = gg.contacts(pk)
    nf = net.net_forces()
    fmax = float(np.max(np.hypot(nf[:, 0], nf[:, 1])))
    return net, fmax, max(pk.metadata["tol"] * net.mean_force, pk.metadata["atol"])


def _random_packing(n, phi, seed, aspect=1.0, potential="soft-sphere"):
    radii, species = bidisperse(n)
    area = float(np.sum(np.pi * radii**2) / phi)
    ly = math.sqrt(area / aspect)
    box = gg.Box(aspect * ly, ly)
    pos = np.random.default_rng(seed).uniform(0, [box.lx, box.ly], (n, 2))
    return gg.Packing(pos, radii, box, species, {"potential": potential})


# ---- kernels against the reference implementation in contacts.py -------------------------------

@pytest.mark.parametrize("potential", POTENTIALS)
@pytest.mark.parametrize("n, aspect", [(200, 1.0), (200, 2.5), (12, 1.0)])
def test_kernel_forces_match_contacts(potential, n, aspect):
    # unminimized random state: many overlaps of every size; small n takes the all-pairs path
    pk = _random_packing(n, 0.9, 5, aspect, potential)
    pos = pk.positions.copy()
    ref = np.empty_like(pos)
    _, first, second, offx, offy, sigma = build_pair_list(pos, pk.radii, pk.box.lx, pk.box.ly, 0.3, ref)
    np.testing.assert_array_equal(sigma, pk.radii[first] + pk.radii[second])
    out = np.empty_like(pos)
    code = gg.POTENTIALS[potential]
    energy, sum_f, nc, gamma = list_forces(pos, (first, second, offx, offy, sigma), code, out)
    net = gg.contacts(pk, potential)
    np.testing.assert_allclose(out, net.net_forces(), rtol=0, atol=1e-13)
    assert nc == net.edges.shape[0]
    assert energy == pytest.approx(net.energy, rel=1e-12)
    assert gamma == pytest.approx(float(np.sum(net.distances * net.normal_forces)), rel=1e-12)
    assert sum_f == pytest.approx(float(np.sum(net.normal_forces)), rel=1e-12)


@pytest.mark.parametrize("n, aspect", [(300, 1.0), (300, 0.4), (10, 1.0)])
def test_neighbor_list_holds_every_pair_within_skin(n, aspect):
    pk = _random_packing(n, 0.8, 9, aspect)
    pos = pk.positions.copy()
    ref = np.empty_like(pos)
    skin = 0.3
    start, _, nbr, _, _, _ = build_pair_list(pos, pk.radii, pk.box.lx, pk.box.ly, skin, ref)
    ci, cj, _, _ = pairs_within(pos, pk.radii, pk.box.lx, pk.box.ly, True, skin)
    got = set()
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            got.add((min(i, nbr[k]), max(i, nbr[k])))
    assert len(got) == start[n]  # no pair listed twice
    assert got == set(zip(ci.tolist(), cj.tolist()))


@pytest.mark.parametrize("n", [300, 10])
def test_flat_pair_list_is_the_csr_list(n):
    # the FIRE loop runs over (first, second) pairs: first must be the CSR row of each pair
    pk = _random_packing(n, 0.9, 4)
    pos = pk.positions.copy()
    ref = np.empty_like(pos)
    start, first, second, offx, offy, sigma = build_pair_list(pos, pk.radii, pk.box.lx, pk.box.ly, 0.3, ref)
    assert np.array_equal(first, np.repeat(np.arange(n), np.diff(start)))
    out = np.empty_like(pos)
    energy, _, nc, _ = list_forces(pos, (first, second, offx, offy, sigma), 0, out)
    net = gg.contacts(pk, "soft-sphere")
    np.testing.assert_allclose(out, net.net_forces(), rtol=0, atol=1e-13)
    assert nc == net.edges.shape[0] and energy == pytest.approx(net.energy, rel=1e-12)


# ---- fixed_phi / relax -------------------------------------------------------------------------

@pytest.mark.parametrize("potential", POTENTIALS)
@pytest.mark.parametrize("aspect", [1.0, 2.0, 0.5])
def test_fixed_phi_force_balance_and_recorded_residual(tmp_path, potential, aspect):
    pk = gg.fixed_phi(128, 0.92, rng=3, potential=potential, aspect=aspect)
    m = pk.metadata
    assert m["status"] == "converged" and m["potential"] == potential and m["protocol"] == "fixed-phi"
    assert pk.box.lx / pk.box.ly == pytest.approx(aspect, rel=1e-14)
    assert pk.phi == pytest.approx(0.92, rel=1e-13)
    net, fmax, target = _balanced(pk)
    assert fmax <= target and net.jammed
    assert m["fmax"] == fmax
    # the residual is what the metadata says, also after a round trip through the file
    pk.save(tmp_path / "p.npz")
    back = gg.load(tmp_path / "p.npz")
    assert back == pk
    assert gg.contacts(back).residual == m["residual"]
    assert gg.contacts(back).gamma == m["gamma"]
    assert m["energy_per_grain"] == gg.contacts(back).energy / pk.n
    # every grain inside the box
    assert np.all(pk.positions >= 0) and np.all(pk.positions < pk.box.lengths)


def test_potentials_give_different_minima_with_their_own_forces():
    soft = gg.fixed_phi(96, 0.95, rng=4, potential="soft-sphere")
    lin = gg.fixed_phi(96, 0.95, rng=4, potential="linear-spring")
    assert not np.array_equal(soft.positions, lin.positions)
    # each is balanced under its own potential, and not under the other one
    assert gg.contacts(soft, "soft-sphere").residual < 1e-10
    assert gg.contacts(lin, "linear-spring").residual < 1e-10
    assert gg.contacts(soft, "linear-spring").residual > 1e-6
    assert gg.contacts(lin, "soft-sphere").residual > 1e-6


def test_minimum_is_stable_against_small_displacements():
    pk = gg.fixed_phi(64, 0.93, rng=8)
    e0 = gg.contacts(pk).energy
    rng = np.random.default_rng(0)
    for _ in range(5):
        moved = pk.replace(positions=pk.positions + 1e-6 * rng.standard_normal(pk.positions.shape))
        assert gg.contacts(moved).energy > e0


def test_same_seed_same_arrays_other_seed_other_arrays():
    a = gg.fixed_phi(80, 0.9, rng=11)
    b = gg.fixed_phi(80, 0.9, rng=11)
    c = gg.fixed_phi(80, 0.9, rng=12)
    assert a == b and a.metadata["seed"] == 11
    assert not np.array_equal(a.positions, c.positions)
    # a seed drawn from fresh entropy is recorded and makes the packing again
    d = gg.fixed_phi(80, 0.9)
    assert gg.fixed_phi(80, 0.9, rng=d.metadata["seed"]) == d


def test_initial_state_is_the_peer_convention():
    # first the small grains, then the large; positions default_rng(seed).uniform(0, L, (n, 2))
    pk = gg.fixed_phi(64, 0.5, rng=2, max_steps=1, strict=False, numbering="drawn")
    radii, species = bidisperse(64)
    assert species.tolist() == [0] * 32 + [1] * 32
    np.testing.assert_array_equal(pk.radii, radii)
    L = math.sqrt(np.sum(np.pi * radii**2) / 0.5)
    start = np.random.default_rng(2).uniform(0.0, L, size=(64, 2))
    assert pk.box.lx == pytest.approx(L, rel=1e-15)
    assert np.max(np.abs(pk.positions - start)) < 0.2  # at most one FIRE step away


@pytest.mark.parametrize("make", [lambda **k: gg.fixed_phi(96, 0.9, rng=4, **k),
                                  lambda **k: gg.jam(64, target_gamma=1e-2, rng=5, **k)])
def test_default_numbering_is_the_drawn_packing_along_a_hilbert_curve(make):
    drawn = make(numbering="drawn")
    pk = make()
    assert pk.metadata["protocol_params"]["numbering"] == "hilbert"
    assert drawn.metadata["protocol_params"]["numbering"] == "drawn"
    resorted, order = drawn.spatially_sorted()
    # the same minimization, rows permuted: positions, radii and species move together
    np.testing.assert_array_equal(pk.positions, resorted.positions)
    np.testing.assert_array_equal(pk.radii, drawn.radii[order])
    np.testing.assert_array_equal(pk.species, drawn.species[order])
    assert pk.box == drawn.box
    assert gg.contacts(pk).gamma == pytest.approx(gg.contacts(drawn).gamma, rel=1e-12)
    # neighbours are close in the numbering: contacts join grains much closer in index than at random
    e = gg.contacts(pk).edges
    assert np.median(e[:, 1] - e[:, 0]) < pk.n / 8
    assert pk.spatially_sorted()[1].tolist() == list(range(pk.n))


def test_bad_numbering_is_named():
    with pytest.raises(gg.ValidationError, match="numbering"):
        gg.fixed_phi(16, 0.5, rng=1, numbering="random")


def test_below_jamming_is_kept_and_flagged():
    pk = gg.fixed_phi(64, 0.6, rng=1)
    assert pk.metadata["status"] == "unjammed-zero-energy"
    net = gg.contacts(pk)
    assert not net.jammed
    assert net.energy <= 1e-30 * pk.n


def test_step_limit_raises_or_flags():
    with pytest.raises(gg.ConvergenceError) as err:
        gg.fixed_phi(64, 0.95, rng=1, max_steps=20)
    assert err.value.status == "max_steps" and "max_steps" in str(err.value)
    pk = gg.fixed_phi(64, 0.95, rng=1, max_steps=20, strict=False)
    assert pk.metadata["status"] == "max_steps" and pk.metadata["steps"] == 20
    assert pk.metadata["residual"] == gg.contacts(pk).residual > 1e-6


def test_stall_is_reported():
    pk = gg.fixed_phi(64, 0.95, rng=1, stall_steps=1, strict=False)
    assert pk.metadata["status"] == "stalled"
    with pytest.raises(gg.ConvergenceError, match="stalled"):
        gg.fixed_phi(64, 0.95, rng=1, stall_steps=1)


def test_relax_resumes_from_any_packing():
    loose = gg.fixed_phi(64, 0.95, rng=6, max_steps=50, strict=False)
    done = gg.relax(loose)
    assert done.metadata["status"] == "converged"
    assert done.metadata["protocol"] == "fixed-phi"  # provenance of the start is kept
    net, fmax, target = _balanced(done)
    assert fmax <= target


def test_minimizer_record_documents_fire():
    pk = gg.fixed_phi(64, 0.9, rng=1, fire=gg.FireParams(dt_max=0.3))
    rec = pk.metadata["minimizer"]
    assert rec["method"].startswith("FIRE 2.0")
    assert rec["dt_max"] == 0.3 and rec["dt_start"] == 0.1 and rec["n_delay"] == 20
    assert pk.metadata["force_evaluations"] >= pk.metadata["steps"] > 0
    assert pk.metadata["granograph_version"] == gg.__version__


@settings(max_examples=8, deadline=None)
@given(n=st.integers(40, 120), phi=st.floats(0.86, 1.05), aspect=st.floats(0.5, 2.0),
       potential=st.sampled_from(POTENTIALS), seed=st.integers(0, 2**32))
def test_fixed_phi_property(n, phi, aspect, potential, seed):
    pk = gg.fixed_phi(n, phi, rng=seed, potential=potential, aspect=aspect)
    assert pk.metadata["status"] in ("converged", "unjammed-zero-energy")
    if pk.metadata["status"] == "converged":
        _, fmax, target = _balanced(pk)
        assert fmax <= target


@pytest.mark.parametrize("kwargs, match", [
    (dict(n=0, phi=0.9), "n must be"),
    (dict(n=-5, phi=0.9), "n must be"),
    (dict(n=2.5, phi=0.9), "n must be"),
    (dict(n=True, phi=0.9), "n must be"),
    (dict(n=64, phi=0.0), "phi"),
    (dict(n=64, phi=-0.3), "phi"),
    (dict(n=64, phi=float("nan")), "phi"),
    (dict(n=64, phi=float("inf")), "phi"),
    (dict(n=64, phi="dense"), "phi"),
    (dict(n=64, phi=0.9, potential="lennard-jones"), "potential"),
    (dict(n=64, phi=0.9, aspect=0.0), "aspect"),
    (dict(n=64, phi=0.9, size_ratio=0.5), "size_ratio"),
    (dict(n=64, phi=0.9, fraction_small=1.5), "fraction_small"),
    (dict(n=64, phi=0.9, tol=-1.0), "tol"),
    (dict(n=64, phi=0.9, tol=float("nan")), "tol"),
    (dict(n=64, phi=0.9, max_steps=0), "max_steps"),
    (dict(n=64, phi=0.9, skin=0.0), "skin"),
    (dict(n=64, phi=0.9, energy_floor=-1.0), "energy_floor"),
    (dict(n=64, phi=0.9, energy_floor="low"), "energy_floor"),
    (dict(n=64, phi=0.9, energy_floor=None), "energy_floor"),
    (dict(n=64, phi=0.9, rng=-1), "seed"),
    (dict(n=64, phi=0.9, rng="x"), "rng"),
    (dict(n=3, phi=0.9), "smaller than twice"),
])
def test_fixed_phi_bad_input(kwargs, match):
    with pytest.raises(gg.ValidationError, match=match):
        gg.fixed_phi(**kwargs)


def test_fire_params_validation():
    with pytest.raises(gg.ValidationError, match="dt_max"):
        gg.FireParams(dt_max=float("nan"))
    with pytest.raises(gg.ValidationError, match="dt_min <= dt_start"):
        gg.FireParams(dt_start=1.0)
    with pytest.raises(gg.ValidationError, match="f_alpha"):
        gg.FireParams(f_alpha=1.0)
    with pytest.raises(gg.ValidationError, match="open box|periodic"):
        pk = gg.Packing([[0.0, 0.0], [0.9, 0.0]], [0.5, 0.5], gg.Box(6.0, 6.0, periodic=False))
        gg.relax(pk)


# ---- jam -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("potential, aspect", [("soft-sphere", 1.0), ("linear-spring", 0.5)])
def test_jam_hits_the_gamma_window(potential, aspect):
    pk = gg.jam(96, target_gamma=1e-3, rng=2, potential=potential, aspect=aspect)
    m = pk.metadata
    net = gg.contacts(pk)
    assert net.jammed and m["status"] == "converged" and m["protocol"] == "jam"
    assert 0.9e-3 <= net.gamma <= 1.1e-3
    assert m["gamma"] == net.gamma and m["residual"] == net.residual
    assert m["phi_j"] == pk.phi and 0.8 < pk.phi < 0.9
    _, fmax, target = _balanced(pk)
    assert fmax <= target
    assert m["force_evaluations"] >= m["steps"] and m["iterations"] >= 1


def test_jam_target_pressure_and_narrow_window():
    pk = gg.jam(64, target_pressure=2e-4, rng=5, window=0.02)
    net = gg.contacts(pk)
    assert net.jammed
    assert abs(net.pressure / 2e-4 - 1.0) <= 0.02
    assert pk.metadata["protocol_params"]["target_pressure"] == 2e-4


def test_jam_is_deterministic():
    a, b = (gg.jam(64, target_gamma=1e-2, rng=1) for _ in range(2))
    # equal but for the wall time the metadata records
    assert a.replace(metadata={"wall_time": 0.0}) == b.replace(metadata={"wall_time": 0.0})


def test_jam_unreachable_targets():
    with pytest.raises(gg.ConvergenceError, match="out of reach"):
        gg.jam(64, target_gamma=1e4, rng=3)
    with pytest.raises(gg.ValidationError, match="float64 resolution"):
        gg.jam(64, target_gamma=1e-300, rng=3)
    with pytest.raises(gg.ConvergenceError, match="widen the window"):
        # below what one unit in the last place of phi can resolve (~5e-12 of Gamma_N here); 1e-9 is reached
        # now that the trials' Gamma_N are polished to their last digits
        gg.jam(64, target_gamma=1e-3, rng=3, window=1e-14)


@pytest.mark.parametrize("kwargs, match", [
    (dict(), "exactly one"),
    (dict(target_gamma=1e-3, target_pressure=1e-4), "exactly one"),
    (dict(target_gamma=-1e-3), "target_gamma"),
    (dict(target_gamma=float("nan")), "target_gamma"),
    (dict(target_pressure=0.0), "target_pressure"),
    (dict(target_gamma=1e-3, window=1.5), "window"),
    (dict(target_gamma=1e-3, max_iterations=0), "max_iterations"),
    (dict(target_gamma=1e-3, phi_max=0.5), "phi_max"),
])
def test_jam_bad_input(kwargs, match):
    with pytest.raises(gg.ValidationError, match=match):
        gg.jam(64, rng=1, **kwargs)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_jam_near_jamming_for_several_seeds(seed):
    # Gamma_N = 1e-5 at N = 128: overlaps ~1e-8, where decompression makes packings unjam and rearrange
    pk = gg.jam(128, target_gamma=1e-5, rng=seed)
    net = gg.contacts(pk)
    assert net.jammed and abs(net.gamma / 1e-5 - 1) <= 0.1 and pk.metadata["status"] == "converged"
