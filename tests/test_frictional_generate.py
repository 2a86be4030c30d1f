"""Frictional packings from granograph's own generator (issue 25): the contact law, the protocols, and what
every packing must satisfy (balance of forces and torques, the Coulomb cone, generalized isostaticity, the
identities of the graph chain with tangential forces, round trips through the writers, reproducibility)."""
import os

import numpy as np
import pytest

import granograph as gg
from granograph._kernels.granular import pair_forces
from granograph.generate.granular import torque_residual

# short protocols: the law and the checks are the same as the default's, the compression is faster
FAST = dict(compress_steps=4000, tail_stages=6)


@pytest.fixture(scope="module")
def made():
    """Packings of both protocols: fixed phi at mu = 0.1 and 1.0, jammed at a pressure at mu = 0.5."""
    return {
        "phi mu=0.1": gg.frictional_fixed_phi(64, 0.84, 0.1, rng=3, **FAST),
        "phi mu=1.0": gg.frictional_fixed_phi(64, 0.84, 1.0, rng=4, numbering="drawn", aspect=1.5, **FAST),
        "jam mu=0.5": gg.frictional_jam(96, 0.5, target_pressure=2e-3, rng=5, **FAST),
    }


def _nets(made):
    return {k: gg.frictional_contacts(pk) for k, pk in made.items()}


def test_static_balance_of_forces_and_torques(made):
    for key, pk in made.items():
        net = gg.frictional_contacts(pk)
        m = pk.metadata
        assert m["status"] == "converged", key
        assert net.residual <= 1e-11 and torque_residual(net) <= 1e-11, key
        # the record is the network's own
        assert m["residual"] == net.residual and m["torque_residual"] == torque_residual(net)
        assert net.frictional and net.mu == m["mu"] and net.rattler_threshold == 2
        assert m["contact_law"]["name"] == "hooke/mass_velocity/linear_history"
        assert m["protocol"] in ("frictional-fixed-phi", "frictional-jam")


def test_every_contact_inside_its_coulomb_cone(made):
    for key, net in _nets(made).items():
        fn, ft = net.normal_forces, net.tangential_forces
        assert np.all(fn > 0), key
        assert np.all(np.abs(ft) <= net.mu * fn * (1 + 1e-12)), key
        assert np.any(np.abs(ft) > 1e-6 * fn), key  # the forces do carry tangential parts
        on = np.abs(ft[net.active]) >= net.mu * fn[net.active] * (1 - 1e-9)
        assert net.n_mobilised == int(on.sum()) == made[key].metadata["n_mobilised"]
        ratio = np.abs(ft[net.active][on]) / (net.mu * fn[net.active][on])
        assert np.all((ratio >= 1 - 1e-9) & (ratio <= 1 + 1e-12))


def test_jammed_by_the_generalized_isostatic_rule(made):
    for key, net in _nets(made).items():
        nn = net.n_nonrattlers
        rule = 2 * net.n_contacts - net.n_mobilised >= 3 * (nn - 1) + 2
        assert net.jammed == rule == made[key].metadata["jammed"], key
        assert rule, key
    loose = gg.frictional_fixed_phi(64, 0.70, 0.5, rng=1, phi_start=0.70, compress_steps=200, tail_stages=2)
    assert loose.metadata["status"] == "unjammed-no-contacts"
    assert loose.metadata["jammed"] is False and not gg.frictional_contacts(loose).jammed


def test_graph_chain_identities_with_tangential_forces(made):
    for key, net in _nets(made).items():
        h = gg.height_field(gg.void_graph(net))
        assert h.closure_error <= 1e-9, key
        clusters = gg.sample_clusters(net, m=12, rng=1)
        boundary = gg.cluster_stresses(h, clusters, "boundary")
        bulk = gg.cluster_stresses(h, clusters, "bulk")
        scale = 12 * np.abs(net.forces).max()
        np.testing.assert_allclose(boundary, bulk, rtol=0, atol=1e-9 * scale)
        # the grain stresses add up to the total contact stress, asymmetric part from the tangential forces
        np.testing.assert_allclose(gg.total_stress(net), net.stress, rtol=0, atol=1e-10 * np.abs(net.stress).max())
        cells = gg.grain_cells(gg.void_graph(net))
        assert abs(float(np.sum(cells.areas)) - net.packing.box.area) <= 1e-9 * net.packing.box.area


def test_written_and_read_back_unchanged(made, tmp_path):
    pk = made["phi mu=1.0"]
    net = gg.frictional_contacts(pk)
    for name, write, read in (("a.data", gg.io.write_lammps_data, gg.io.read_lammps_data),
                              ("a.dump", gg.io.write_lammps_dump, gg.io.read_lammps_dump)):
        path = os.fspath(tmp_path / name)
        write(pk, path)
        back = read(path)
        assert np.array_equal(back.positions, pk.positions) and np.array_equal(back.radii, pk.radii)
        assert (back.box.lx, back.box.ly) == (pk.box.lx, pk.box.ly)
        again = gg.frictional_contacts(back.replace(metadata=pk.metadata))
        assert np.array_equal(again.forces, net.forces) and np.array_equal(again.edges, net.edges)
    # the native file keeps the history: the same network
    path = os.fspath(tmp_path / "a.npz")
    pk.save(path)
    loaded = gg.frictional_contacts(gg.load(path))
    assert np.array_equal(loaded.forces, net.forces)
    # CSV keeps the forces and mu
    path = os.fspath(tmp_path / "a.csv")
    gg.io.write_csv(net, path)
    csv = gg.io.read_csv(path, contacts=gg.io.contacts_path_for(path))
    assert np.array_equal(csv.forces, net.forces) and csv.mu == net.mu and csv.jammed == net.jammed
    assert csv.n_mobilised == net.n_mobilised


def test_same_seed_same_packing_any_worker_count(made, tmp_path):
    again = gg.frictional_fixed_phi(64, 0.84, 0.1, rng=3, **FAST)
    first = made["phi mu=0.1"]
    assert np.array_equal(again.positions, first.positions)
    assert again.metadata_dict() == first.metadata_dict()
    one = gg.make_ensemble("frictional-fixed-phi", 2, tmp_path / "w1", seed=9, n=64, phi=0.84, mu=0.5, **FAST)
    two = gg.make_ensemble("frictional-fixed-phi", 2, tmp_path / "w2", seed=9, n=64, phi=0.84, mu=0.5, workers=2,
                           **FAST)
    for a, b in zip(one, two):
        pa, pb = gg.load(a), gg.load(b)
        assert np.array_equal(pa.positions, pb.positions)
        assert pa.metadata["tangential_history"] == pb.metadata["tangential_history"]
    # resume: the files are kept
    stamp = os.stat(one[0]).st_mtime_ns
    gg.make_ensemble("frictional-fixed-phi", 2, tmp_path / "w1", seed=9, n=64, phi=0.84, mu=0.5, **FAST)
    assert os.stat(one[0]).st_mtime_ns == stamp


@pytest.mark.parametrize("call, name", [
    (lambda: gg.frictional_fixed_phi(64, 0.84, -0.1, rng=1), "mu"),
    (lambda: gg.frictional_fixed_phi(64, -0.84, 0.1, rng=1), "phi"),
    (lambda: gg.frictional_fixed_phi(64, 0.84, 0.1, rng=1, kt=0), "kt"),
    (lambda: gg.frictional_fixed_phi(64, 0.84, 0.1, rng=1, dt=float("nan")), "dt"),
    (lambda: gg.frictional_fixed_phi(64, 0.84, 0.1, rng=1, compress_steps=0), "compress_steps"),
    (lambda: gg.frictional_fixed_phi(64, 0.84, 0.1, rng=1, tol=0), "tol"),
    (lambda: gg.frictional_fixed_phi(64, 0.84, 0.1, rng=1, numbering="x"), "numbering"),
    (lambda: gg.frictional_fixed_phi(6, 0.84, 0.1, rng=1), "n = 6"),
    (lambda: gg.frictional_jam(64, 0.1, target_pressure=0, rng=1), "target_pressure"),
    (lambda: gg.frictional_jam(64, 0.1, target_pressure=1e-3, window=1.5, rng=1), "window"),
    (lambda: gg.frictional_jam(64, 0.1, target_pressure=1e-3, max_iterations=0, rng=1), "max_iterations"),
    (lambda: gg.frictional_jam(64, 0.1, target_pressure=1e-3, phi_max=0.5, rng=1), "phi_max"),
])
def test_bad_parameters_name_themselves(call, name):
    with pytest.raises(gg.ValidationError, match=name):
        call()


def test_every_loop_has_a_budget_and_a_record():
    with pytest.raises(gg.ConvergenceError) as err:
        gg.frictional_fixed_phi(64, 0.84, 0.5, rng=1, max_relax_steps=100, check_every=50, **FAST)
    assert err.value.status == "max_steps"
    part = gg.frictional_fixed_phi(64, 0.84, 0.5, rng=1, max_relax_steps=100, check_every=50, strict=False, **FAST)
    m = part.metadata
    assert m["status"] == "max_steps" and m["stages"][-1]["status"] == "max_steps"
    assert m["stages"][-1]["steps"] == 100
    assert m["steps"] == sum(s["steps"] for s in m["stages"])
    kinds = [s["kind"] for s in m["stages"]]
    assert kinds[0] == "frictionless" and kinds[-1] == "relaxation" and kinds.count("compression") == 1 + 6 + 1
    with pytest.raises(gg.ConvergenceError) as err:
        gg.frictional_jam(64, 0.5, target_pressure=2e-3, rng=1, window=1e-6, max_iterations=2, **FAST)
    assert err.value.status == "max_iterations"
    with pytest.raises(gg.ConvergenceError, match="out of reach"):
        gg.frictional_jam(64, 0.5, target_pressure=1e3, rng=1, phi_max=0.82, **FAST)


def test_jam_lands_in_the_window_and_records_its_trials(made):
    pk = made["jam mu=0.5"]
    m = pk.metadata
    assert abs(m["pressure"] / 2e-3 - 1) <= 0.1 and m["pressure"] == gg.frictional_contacts(pk).pressure
    assert m["trials"][-1]["side"] == "window" and m["iterations"] == len(m["trials"])
    assert all(t["side"] != "window" for t in m["trials"][:-1])


def _two_disks(vt, omega=(0.0, 0.0)):
    """Disks 0 and 1 overlapping by 0.01 along x; disk 1 moving along +y (the tangent of the pair) at vt."""
    pos = np.array([[1.0, 1.0], [1.99, 1.0]])
    radii = np.array([0.5, 0.5])
    mass = np.pi * radii ** 2
    vel = np.array([[0.0, 0.0], [0.0, vt]])
    pairs = (np.array([0]), np.array([1]), np.array([0]), np.array([0]), np.array([1.0]), 10.0, 10.0)
    return pos, (vel, np.array(omega)), (radii, mass), pairs


def test_the_contact_law_against_its_equations():
    kn, kt, eta, xgt, mu = 1.0, 0.5, 0.5, 1.0, 0.3
    pos, motion, grains, pairs = _two_disks(1e-3)
    hist = np.zeros(1)
    force, torque = np.zeros((2, 2)), np.zeros(2)
    meff = grains[1][0] / 2
    dt = 0.05
    # sticking: xi grows by dt v_t a step, F_t = -kt xi - xgt eta meff v_t, on j along t = +y
    for step in range(1, 4):
        pair_forces(pos, motion, grains, pairs, hist, (kn, kt, eta, xgt, mu), dt, (force, torque))
        assert hist[0] == pytest.approx(step * dt * 1e-3, rel=1e-14)
        ft = -kt * hist[0] - xgt * eta * meff * 1e-3
        assert force[1] == pytest.approx([0.01, ft], rel=1e-13)
        np.testing.assert_allclose(force[0], -force[1], rtol=0, atol=0)
        # torque -a F_t on both, a = R - delta / 2
        np.testing.assert_allclose(torque, [-(0.5 - 0.005) * ft] * 2, rtol=1e-13)
    # sliding: the force sits on mu F_n and the spring is rescaled to match (Cundall-Strack)
    hist[0] = 1.0
    _, _, nslide, _ = pair_forces(pos, motion, grains, pairs, hist, (kn, kt, eta, xgt, mu), dt, (force, torque))
    assert nslide == 1 and force[1, 1] == pytest.approx(-mu * 0.01, rel=1e-14)
    assert hist[0] == pytest.approx((mu * 0.01 - xgt * eta * meff * 1e-3) / kt, rel=1e-13)
    # a rolling pair (R_i omega_i + R_j omega_j = (v_j - v_i) . t, LAMMPS's relative tangential velocity with
    # the full radii) does not load the spring
    pos, motion, grains, pairs = _two_disks(1e-3, omega=(1e-3, 1e-3))
    hist[0] = 0.0
    pair_forces(pos, motion, grains, pairs, hist, (kn, kt, eta, xgt, mu), dt, (force, torque))
    assert abs(hist[0]) <= 1e-18
    # apart: the history is dropped
    pairs = (np.array([0]), np.array([1]), np.array([0]), np.array([0]), np.array([0.98]), 10.0, 10.0)
    hist[0] = 0.5
    pair_forces(pos, motion, grains, pairs, hist, (kn, kt, eta, xgt, mu), dt, (force, torque))
    assert hist[0] == 0.0 and not force.any()


def test_history_survives_neighbour_list_rebuilds():
    # from one state, a thin skin rebuilds the list often, a thick one never: the same compression and
    # relaxation up to round-off, the history carried over every rebuild
    from granograph.generate.frictional import _compress, _relax
    from granograph.generate.granular import GranularState
    from granograph.generate.settings import ContactLaw, FrictionalSettings

    start = gg.relax(gg.generate.initial.initial(64, 0.80, 2, 1.4, 0.5, 1.0)[0], "linear-spring", tol=1e-8,
                     polish=False, strict=False)
    law = ContactLaw(0.5)
    runs = {}
    for skin in (0.05, 0.6):
        settings = FrictionalSettings(skin=skin, **FAST)
        state = GranularState.at_rest(start, law)
        stages = []
        target = gg.generate.initial.box_for(state.radii, 0.84, 1.0)
        _compress(state, (target.lx, target.ly), law, settings, stages)
        rec = _relax(state, law, settings, stages)
        assert rec["status"] == "converged"
        # every stage builds its list once at its start; the rebuilds in between carry the history over
        runs[skin] = (state, sum(s["builds"] for s in stages) - len(stages))
    (thin, n_thin), (thick, n_thick) = runs[0.05], runs[0.6]
    assert n_thin >= 4 and n_thick == 0
    np.testing.assert_allclose(thin.pos, thick.pos, rtol=0, atol=1e-6)
    assert np.array_equal(thin.keys, thick.keys) and thin.keys.size > 50
    np.testing.assert_allclose(thin.vals, thick.vals, rtol=0, atol=1e-6 * np.abs(thick.vals).max())


def test_a_packing_with_mobilised_contacts():
    """A long decelerating tail (30 halvings of the rate) leaves the contacts that slide during the
    compression on their Coulomb cone: a quarter of them mobilised in the static packing, balanced, counted by
    the generalized isostatic rule (with 6 tail stages they stick again inside the cone: here none is left)."""
    pk = gg.frictional_fixed_phi(64, 0.84, 0.1, rng=2, frictionless_steps=2000, compress_steps=20000,
                                 tail_stages=30, numbering="drawn")
    net = gg.frictional_contacts(pk)
    m = pk.metadata
    assert m["status"] == "converged" and net.residual <= 1e-11 and torque_residual(net) <= 1e-11
    act = net.active
    fn, ft = net.normal_forces[act], np.abs(net.tangential_forces[act])
    on = ft >= net.mu * fn * (1 - 1e-9)
    assert net.n_mobilised == int(on.sum()) == m["n_mobilised"] >= 0.15 * net.n_contacts
    assert np.all(ft <= net.mu * fn * (1 + 1e-12))
    assert m["n_sliding"] == 0  # on the cone, not beyond it: the static law did not have to scale them
    nn = net.n_nonrattlers
    assert net.jammed == (2 * net.n_contacts - net.n_mobilised >= 3 * (nn - 1) + 2)
    short = gg.frictional_fixed_phi(64, 0.84, 0.1, rng=2, frictionless_steps=2000, compress_steps=20000,
                                    tail_stages=6)
    assert short.metadata["n_mobilised"] < net.n_mobilised


def test_frictional_contacts_needs_the_history():
    with pytest.raises(gg.ValidationError, match="tangential history"):
        gg.frictional_contacts(gg.fixed_phi(64, 0.9, rng=1))


def test_cli_generate_frictional(tmp_path, capsys):
    from granograph.cli import main

    out = os.fspath(tmp_path / "f.npz")
    rc = main(["generate", "frictional", "--n", "64", "--phi", "0.84", "--mu", "0.5", "--seed", "3",
               "--compress-steps", "4000", "--tail-stages", "6", "-o", out])
    assert rc in (0, None)
    pk = gg.load(out)
    assert pk.metadata["protocol"] == "frictional-fixed-phi" and pk.metadata["seed"] == 3
    same = gg.frictional_fixed_phi(64, 0.84, 0.5, rng=3, **FAST)
    assert np.array_equal(pk.positions, same.positions)
    assert "n_mobilised=" in capsys.readouterr().out
    # the frictionless stage's length is a flag too, recorded with the dynamics
    out2 = os.fspath(tmp_path / "g.npz")
    assert main(["generate", "frictional", "--n", "64", "--phi", "0.84", "--mu", "0.5", "--seed", "3",
                 "--compress-steps", "4000", "--tail-stages", "6", "--frictionless-steps", "500",
                 "-o", out2]) in (0, None)
    assert gg.load(out2).metadata["dynamics"]["frictionless_steps"] == 500


def test_files_of_frictional_packings_are_read_with_their_friction(tmp_path):
    # an ensemble folder, info and analyze take a frictional packing's own forces, never its normal part alone
    d = tmp_path / "ens"
    gg.make_ensemble("frictional-fixed-phi", 3, d, seed=5, n=64, phi=0.86, mu=0.5, **FAST)
    ens = gg.open_ensemble(d)
    pk = gg.load(ens.files[0])
    want = gg.frictional_contacts(pk)
    net = ens.network(0)
    assert net.frictional and net.mu == 0.5 and net.forces.tobytes() == want.forces.tobytes()
    assert ens.table["gamma"][0] == want.gamma and ens.table["jammed"][0] == want.jammed
    info = gg.summarize(pk)
    assert info["mu"] == 0.5 and info["z"] == want.z
    with pytest.warns(UserWarning, match="frictional_contacts"):
        normal_only = gg.contacts(pk)
    assert not normal_only.frictional
    res = gg.analyze(d, m=[4])
    assert res.groups[0].n_packings == sum(ens.usable)


# ---- near jamming: the search leaves unjammed states, stale brackets, and the float64 floor -------------------

def test_jam_leaves_unjammed_states_by_doubling_steps():
    """At a low target the first relaxed state is unjammed (P = 0, no secant): the step is at least
    UNJAMMED_STEP and each next one at least twice the last, so the search reaches the jamming point in a
    few states instead of walking there by target / slope (the old search took 27 of its 30 states for 0.005
    in phi; at P = 7e-9, N = 1024, the doubling alone from target / slope took 22)."""
    from granograph.generate.frictional import UNJAMMED_STEP

    pk = gg.frictional_jam(64, 0.5, target_pressure=1e-4, rng=1, compress_steps=4000, tail_stages=10,
                           frictionless_steps=1000)
    m = pk.metadata
    assert m["status"] == "converged" and abs(m["pressure"] / 1e-4 - 1) <= 0.1
    phis = [t["phi"] for t in m["trials"]]
    unjammed = [k for k, t in enumerate(m["trials"]) if t["pressure"] == 0.0]
    assert len(unjammed) >= 3 and unjammed == list(range(len(unjammed)))
    steps = np.diff(phis[:len(unjammed) + 1])
    assert (steps > 0).all() and (steps[1:] >= 2 * steps[:-1] * (1 - 1e-9)).all()
    assert steps[0] >= UNJAMMED_STEP * (1 - 1e-9)
    assert m["iterations"] < m["search"]["max_iterations"]


def test_jam_drops_a_stale_end_of_its_bracket():
    """Friction makes P(phi) depend on the path: a state decompressed below the window and compressed
    back can stay below it at the phi of an earlier state above it. The search then drops that end of the
    bracket instead of bisecting towards it for ever (as N = 256, mu = 0.5, P = 1e-4, seed 1 did, ending
    with max_iterations)."""
    pk = gg.frictional_jam(128, 0.5, target_pressure=1e-4, rng=8, compress_steps=4000, tail_stages=10,
                           frictionless_steps=1000)
    m = pk.metadata
    assert m["status"] == "converged" and abs(m["pressure"] / 1e-4 - 1) <= 0.1
    trials = m["trials"]
    lowest_above = min(t["phi"] for t in trials if t["side"] == "above")
    # the accepted state lies beyond an earlier state that was above the window: that end was dropped
    assert m["stale_bracket_ends"] >= 1
    assert trials[-1]["side"] == "window" and trials[-1]["phi"] > lowest_above


def test_relaxation_stops_at_the_float64_floor_near_jamming():
    """Near jamming tol <|f|> is below the round-off of the net forces: the relaxation stops at the floor
    ``8 eps max(L) kn`` (recorded as ``atol``, ``floor_limited``) instead of creeping to its step limit."""
    pk = gg.frictional_jam(64, 0.5, target_pressure=1e-4, rng=1, compress_steps=4000, tail_stages=10,
                           frictionless_steps=1000)
    m = pk.metadata
    net = gg.frictional_contacts(pk)
    floor = 8 * np.finfo(float).eps * max(pk.box.lx, pk.box.ly)
    assert m["atol"] == pytest.approx(floor, rel=1e-12) and m["floor_limited"]
    assert m["dynamics"]["atol"] is None
    assert max(net.residual, torque_residual(net)) * net.mean_force <= floor
    assert 1e-11 * net.mean_force < floor  # the relative tolerance alone could not be met here
    high = gg.frictional_jam(64, 0.5, target_pressure=2e-2, rng=1, **FAST).metadata
    assert not high["floor_limited"] and high["residual"] <= 1e-11
    with pytest.raises(gg.ValidationError, match="atol"):
        gg.generate.FrictionalSettings(atol=-1.0)


def test_mu_zero_gives_a_frictionless_network():
    """At mu = 0 the Coulomb limit leaves no tangential force: the network is frictionless (rattlers with
    fewer than 3 contacts, the frictionless isostatic count), and its packing fraction and z are the
    frictionless jamming point's."""
    pk = gg.frictional_jam(128, 0.0, target_pressure=1e-3, rng=2, **FAST)
    net = gg.frictional_contacts(pk)
    assert not net.frictional and net.mu is None and net.rattler_threshold == 3
    assert np.abs(net.tangential_forces).max() <= 1e-12 * net.normal_forces.max()  # round-off of the projection
    assert pk.metadata["mu"] == 0.0 and pk.metadata["jammed"] and net.jammed
    assert net.n_contacts >= 2 * (net.n_nonrattlers - 1) + 1


def test_jam_searches_on_from_a_creeping_relaxation():
    """A relaxation that ends at its step limit (creeping) is not a result: the search steps on from it (from
    inside the window by at least CREEP_STEP towards the target) and relaxes again, at most CREEP_TRIALS
    times, counting them in ``creeping_trials``; past that it ends with the creeping status."""
    from granograph.generate.frictional import CREEP_TRIALS

    kw = dict(target_pressure=2e-3, rng=1, compress_steps=4000, tail_stages=6)
    pk = gg.frictional_jam(64, 0.5, max_relax_steps=13000, **kw)  # the first relaxation is cut short
    m = pk.metadata
    assert m["status"] == "converged" and m["creeping_trials"] == 1
    assert [t["status"] for t in m["trials"]] == ["max_steps", "converged"]
    # each step from a creeping state in the window moves the pressure by about half the window, towards 2e-3
    for a, b in zip(m["trials"], m["trials"][1:]):
        assert b["phi"] != a["phi"] and (b["phi"] - a["phi"]) * (2e-3 - a["pressure"]) > 0
        assert abs(b["pressure"] / 2e-3 - 1) <= 0.1
    net = gg.frictional_contacts(pk)
    assert max(net.residual, torque_residual(net)) <= max(1e-11, m["atol"] / net.mean_force)
    stuck = gg.frictional_jam(64, 0.5, max_relax_steps=3000, strict=False, **kw).metadata
    assert stuck["status"] == "max_steps" and stuck["creeping_trials"] == CREEP_TRIALS + 1
    with pytest.raises(gg.ConvergenceError) as err:
        gg.frictional_jam(64, 0.5, max_relax_steps=3000, **kw)
    assert err.value.status == "max_steps"
