"""The linear response of a jammed packing to a dilation (the start of the jamming search's last trials)."""
import numpy as np
import pytest

import granograph as gg
from granograph.generate import jamming
from granograph.generate import response as response_mod
from granograph.generate.jamming import _scaled
from granograph.generate.response import dilation_response


@pytest.fixture(scope="module", params=["soft-sphere", "linear-spring"])
def jammed(request):
    pk = gg.jam(256, target_gamma=1e-3, rng=4, potential=request.param)
    return pk, request.param


def _halving_phi(pk, potential):
    """A packing fraction where Gamma_N is about half of pk's (slope from the affine stiffness)."""
    net = gg.contacts(pk, potential)
    sigma = pk.radii[net.edges].sum(axis=1)
    k = 1.0 / sigma ** 2 if potential == "soft-sphere" else np.ones_like(sigma)
    slope = 0.66 * float(np.sum(k * net.distances ** 2)) / (2.0 * pk.phi)
    return pk.phi - 0.5 * net.gamma / slope


def _two_sided_net_forces(old, new, potential):
    """Net forces of old's non-rattler contacts as two-sided springs at new's positions (minimum image)."""
    net = gg.contacts(old, potential)
    i, j = net.edges[net.active].T
    lengths = np.array([new.box.lx, new.box.ly])
    b = new.positions[j] - new.positions[i]
    b -= lengths * np.rint(b / lengths)
    r = np.hypot(b[:, 0], b[:, 1])
    sigma = old.radii[i] + old.radii[j]
    k = 1.0 / sigma ** 2 if potential == "soft-sphere" else 1.0
    f = k * (sigma - r)
    pair = (f / r)[:, None] * b
    out = np.zeros((old.n, 2))
    np.add.at(out, j, pair)
    np.add.at(out, i, -pair)
    return out, f, r, net.rattlers


def test_the_two_sided_network_balances_in_the_dilated_box(jammed):
    pk, potential = jammed
    phi = _halving_phi(pk, potential)
    # 1e-7: a few solves above the float64 floor of these forces (about 4e-9 of the mean here)
    r = dilation_response(pk, phi, potential, tol=1e-7)
    assert r is not None and r.newton_solves >= 1
    assert r.packing.phi == pytest.approx(phi, rel=1e-12)
    assert r.packing.box.lx == pytest.approx(pk.box.lx * np.sqrt(pk.phi / phi), rel=1e-14)
    forces, f, dist, rattlers = _two_sided_net_forces(pk, r.packing, potential)
    fmax = np.max(np.hypot(forces[~rattlers, 0], forces[~rattlers, 1]))
    assert fmax <= 2e-7 * np.mean(np.abs(f))
    assert r.residual <= 1e-7
    # near jamming halving Gamma_N opens no contact: every spring still pushes, and the
    # two-sided minimum carries about half the virial
    assert r.tension == 0 and np.all(f > 0)
    assert 0.3 < float(np.sum(f * dist)) / gg.contacts(pk, potential).gamma < 0.7
    # the cost is counted: one factorization and its solves, over the force evaluations
    assert r.force_evaluation_equivalents > r.force_evaluations >= r.newton_solves


def test_the_response_is_the_new_minimum_where_no_contact_changes(jammed):
    pk, potential = jammed
    phi = _halving_phi(pk, potential)
    r = dilation_response(pk, phi, potential)
    from_response = gg.relax(r.packing, potential, tol=1e-6, polish=False)
    from_affine = gg.relax(_scaled(pk, phi), potential, tol=1e-6, polish=False)
    a, b = gg.contacts(from_response, potential), gg.contacts(from_affine, potential)
    # the same minimum: the same contacts between non-rattlers and the same Gamma_N
    assert a.gamma == pytest.approx(b.gamma, rel=1e-5)
    assert a.active.sum() == b.active.sum() == gg.contacts(pk, potential).active.sum()
    # and FIRE is much closer to it from the response than from the affine dilation
    assert from_response.metadata["force_evaluations"] < 0.5 * from_affine.metadata["force_evaluations"]


def test_declines_what_is_not_a_linear_response(jammed, monkeypatch):
    pk, potential = jammed
    phi = _halving_phi(pk, potential)
    # a packing without a rigid network: nothing to respond
    loose = gg.fixed_phi(64, 0.5, rng=1, potential=potential)
    assert dilation_response(loose, 0.49, potential) is None
    # the network does not balance within the solves allowed
    monkeypatch.setattr(response_mod, "MAX_SOLVES", 0)
    assert dilation_response(pk, phi, potential) is None
    monkeypatch.undo()
    # grains that would move like a rearrangement
    monkeypatch.setattr(response_mod, "MAX_MOVE", 1e-12)
    assert dilation_response(pk, phi, potential) is None
    # a response declined after its factorization and solves still reports what they cost
    declined, cost = response_mod._dilation_response(pk, phi, potential)
    assert declined is None and cost["newton_solves"] >= 1
    assert cost["force_evaluation_equivalents"] > cost["force_evaluations"] >= 1


def test_jam_trials_start_from_the_response_and_count_its_cost(monkeypatch):
    made = []  # (declined, cost) of every response the search tried

    def logged(*args, **kwargs):
        response, cost = run(*args, **kwargs)
        made.append((response is None, cost))
        return response, cost

    run = jamming._dilation_response
    monkeypatch.setattr(jamming, "_dilation_response", logged)
    pk = gg.jam(256, target_gamma=1e-4, rng=2)
    trials = pk.metadata["trials"]
    # the search trials run FIRE alone here: their Newton solves are those of the responses, the declined
    # ones included (these ran to MAX_SOLVES before declining)
    assert any(declined and cost["newton_solves"] > 0 for declined, cost in made)
    assert sum(t["newton_solves"] for t in trials if t["kind"] == "search") == sum(
        cost["newton_solves"] for _, cost in made)
    used = [t for t in trials if t["start"] == "response"]
    assert used
    for t in used:
        # the response's own evaluations and linear algebra are in the trial's counts
        assert t["newton_solves"] >= 1 and t["force_evaluation_equivalents"] > t["force_evaluations"]
    assert pk.metadata["force_evaluation_equivalents"] == pytest.approx(
        sum(t["force_evaluation_equivalents"] for t in trials))
    net = gg.contacts(pk)
    assert net.jammed and abs(net.gamma / 1e-4 - 1) <= 0.1 and net.residual <= 1e-12


@pytest.mark.parametrize("kwargs, word", [
    ({"phi": 0.0}, "phi"), ({"phi": float("nan")}, "phi"), ({"phi": "dense"}, "phi"),
    ({"phi": 0.8, "tol": -1.0}, "tol"), ({"phi": 0.8, "atol": float("inf")}, "atol"),
    ({"phi": 0.8, "potential": "hertz"}, "hertz"),
])
def test_bad_arguments_raise_one_validation_error(jammed, kwargs, word):
    pk, potential = jammed
    args = {"potential": potential, **kwargs}
    phi = args.pop("phi")
    pot = args.pop("potential")
    with pytest.raises(gg.ValidationError, match=word):
        dilation_response(pk, phi, pot, **args)
    with pytest.raises(gg.ValidationError, match="Packing"):
        dilation_response(gg.contacts(pk), 0.8, potential)
