"""The Newton polish of relax and its double-double continuation (granograph/generate/minimize.py)."""
import warnings

import numpy as np
import pytest
import scipy.sparse.linalg

import granograph as gg
from granograph.generate import minimize


def _start(n=256, phi=0.9, seed=4, steps=300):
    """A partly minimized state: FIRE stopped after ``steps`` steps (the same start for every variant)."""
    return gg.fixed_phi(n, phi, rng=seed, max_steps=steps, strict=False, numbering="drawn")


def _checks(pk, tol=1e-12):
    """Residual, closure and the grain-virial sum of a finished packing; no warning on the way."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        net = gg.contacts(pk)
        h = gg.height_field(gg.void_graph(net))
        sig = gg.grain_stresses(h)
    assert net.residual <= tol
    assert h.closure_error <= 1e-10
    assert np.trace(sig, axis1=1, axis2=2).sum() == pytest.approx(net.gamma, rel=1e-12)
    # Sigma_A of clusters from their boundary heights equals the sum of their grain stresses (bulk), up to
    # the force imbalance the tolerance allows
    cs = gg.sample_clusters(net, 8, rng=0, seeds=64)
    bulk, edge = gg.cluster_stresses(h, cs, "bulk"), gg.cluster_stresses(h, cs, "boundary")
    assert np.max(np.abs(bulk - edge)) <= max(1e-12, 10 * tol) * np.max(np.abs(bulk))
    return net


def test_polished_packing_meets_the_tolerance_and_identities():
    pk = gg.relax(_start())
    m = pk.metadata
    assert m["status"] == "converged" and m["minimizer"]["polish"] is True
    assert m["newton_solves"] >= 1 and m["minimizer"]["newton_outcome"] == "reached"
    # the polish's linear algebra is counted on top of the force evaluations
    assert m["force_evaluation_equivalents"] > m["force_evaluations"]
    # not needed here: float64, exactly as a packing without the field
    assert m["precision"] == "float64" and pk.positions_lo is None and pk.precision == "float64"
    net = _checks(pk)
    assert m["residual"] == net.residual


def test_polished_and_unpolished_runs_reach_the_same_network_and_forces():
    start = _start()
    a = gg.relax(start)
    b = gg.relax(start, polish=False)
    assert b.metadata["newton_solves"] == 0 and b.metadata["minimizer"]["newton_outcome"] == "off"
    assert b.metadata["force_evaluation_equivalents"] == b.metadata["force_evaluations"]
    na, nb = gg.contacts(a), gg.contacts(b)
    np.testing.assert_array_equal(na.edges, nb.edges)
    np.testing.assert_array_equal(na.shifts, nb.shifts)
    # both are minima to 1e-12 of the mean force: the forces agree to the tolerance times the conditioning
    assert np.max(np.abs(na.forces - nb.forces)) <= 1e-9 * na.mean_force
    assert a.metadata["steps"] < b.metadata["steps"]


class _Garbage:
    """A factorization whose solves return nonsense."""

    nnz = 1

    def __init__(self, *args, **kwargs):
        self.rng = np.random.default_rng(0)

    def solve(self, b):
        return self.rng.normal(scale=1e-2, size=b.shape)


def _singular(*args, **kwargs):
    raise RuntimeError("Factor is exactly singular")


@pytest.mark.parametrize("solver, reason", [(_Garbage, "max|F| did not fall"), (_singular, "singular Hessian")])
def test_failed_newton_steps_fall_back_to_fire(monkeypatch, solver, reason):
    monkeypatch.setattr(scipy.sparse.linalg, "splu", solver)
    pk = gg.relax(_start())
    m = pk.metadata
    assert m["status"] == "converged" and m["minimizer"]["newton_outcome"] == "FIRE"
    assert m["minimizer"]["newton_stop_reason"] == reason and m["minimizer"]["newton_fallbacks"] >= 1
    assert m["newton_solves"] == (0 if solver is _singular else m["newton_solves"]) and m["precision"] == "float64"
    # FIRE alone, in float64: today's rule, the relative tolerance or the float64 floor
    assert m["atol"] == minimize.default_atol(pk.box, pk.radii, "soft-sphere")
    net = _checks(pk, tol=max(1e-12, m["atol"] / gg.contacts(pk).mean_force))
    assert m["fmax"] <= max(1e-12 * net.mean_force, m["atol"])


def test_precision_choices():
    start = _start(64, 0.9, steps=200)
    dd = gg.relax(start, precision="double-double")
    assert dd.precision == "double-double" and dd.metadata["precision"] == "double-double"
    assert dd.metadata["minimizer"]["precision"] == "double-double"
    f64 = gg.relax(start, precision="float64")
    assert f64.positions_lo is None and f64.metadata["precision"] == "float64"
    # double-double positions give the same network, and forces no less balanced
    assert gg.contacts(dd).residual <= 1e-12 and gg.contacts(dd).n_contacts == gg.contacts(f64).n_contacts
    with pytest.raises(gg.ValidationError, match="precision"):
        gg.relax(start, precision="quad")
    with pytest.raises(gg.ValidationError, match="needs polish"):
        gg.relax(start, precision="double-double", polish=False)


def test_default_floor_follows_the_precision():
    box, radii = gg.Box(20.0, 20.0), np.array([0.5, 0.35])
    f64 = minimize.default_atol(box, radii, "soft-sphere")
    dd = minimize.default_atol(box, radii, "soft-sphere", "double-double")
    assert f64 == pytest.approx(8 * np.finfo(float).eps * 20.0 / 0.7 ** 2, rel=1e-15)
    assert dd == pytest.approx(f64 * np.finfo(float).eps, rel=1e-15)
    with pytest.raises(gg.ValidationError, match="precision"):
        minimize.default_atol(box, radii, "soft-sphere", "single")


@pytest.mark.parametrize("target", [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7])
def test_jammed_packings_balance_to_the_relative_tolerance_at_every_gamma(target):
    # float64 positions stop near 1e-13 absolute; 1e-12 of the mean force is below that from Gamma_N ~ 1e-2
    pk = gg.jam(256, target_gamma=target, rng=1)
    assert pk.precision == "double-double" and pk.metadata["precision"] == "double-double"
    assert pk.metadata["atol"] < 1e-25
    net = _checks(pk)
    assert net.jammed and abs(net.gamma / target - 1) <= 0.1


def test_relax_continues_in_double_double_near_jamming():
    jammed = gg.jam(256, target_gamma=1e-5, rng=3, numbering="drawn")
    # the same packing rounded to float64 and relaxed again: float64 alone stops at its floor
    start = jammed.replace(positions=jammed.positions)
    floor = gg.relax(start, precision="float64")
    assert floor.metadata["residual"] > 1e-10
    done = gg.relax(start)
    assert done.precision == "double-double"
    _checks(done)


@pytest.mark.parametrize("target, seed", [(1e-2, 2), (1e-5, 2), (1e-7, 3)])
def test_large_packings_balance_from_far_to_very_near_jamming(target, seed):
    # at 1e-7 the float64 floor is ~1e-3 of the mean force: the search's trials run in double-double too
    pk = gg.jam(1024, target_gamma=target, rng=seed)
    assert pk.precision == "double-double"
    assert _checks(pk).jammed


def test_fixed_phi_near_jamming_balances_in_double_double(tmp_path):
    pk = gg.fixed_phi(256, 0.845, rng=1)
    assert pk.metadata["status"] == "converged" and pk.precision == "double-double"
    assert pk.metadata["minimizer"]["newton_outcome"] == "reached in double-double"
    # saved and loaded, the low parts and the balance stay
    pk.save(tmp_path / "p.npz")
    back = gg.load(tmp_path / "p.npz")
    assert back == pk
    assert _checks(back).jammed
