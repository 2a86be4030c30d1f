"""The polish budget of relax and the "auto" precision rule (granograph/generate/minimize.py, issue 22)."""
import warnings

import numpy as np
import pytest
import scipy.sparse.linalg

import granograph as gg
from granograph.generate import minimize, newton
from test_polish import _Garbage   # a factorization whose solves return nonsense: every polish stops short


def _peer_start(n=256, phi=0.95, seed=1):
    """The peer benchmark's start (../shared/peers/system.py): small grains first, uniform positions."""
    radii = np.where(np.arange(n) < n // 2, 0.5 / 1.4, 0.5)
    species = (np.arange(n) >= n // 2).astype(np.int64)
    side = float(np.sqrt(np.sum(np.pi * radii**2) / phi))
    pos = np.random.default_rng(seed).uniform(0.0, side, size=(n, 2))
    return gg.Packing(pos, radii, gg.Box(side, side), species, {"potential": "linear-spring"})


def _relax(start, **kwargs):
    return gg.relax(start, "linear-spring", tol=0.0, strict=False, **kwargs)


def test_auto_costs_what_float64_costs_where_float64_reaches_atol():
    # issue 22: an atol near (below 1.5 x) the float64 floor, tol = 0. float64 reaches it in 3 solves; auto used
    # to swap it for the double-double floor (1e-29, out of reach of any net force) and went round FIRE <->
    # Newton 160 times (648 solves here, 650-1300 at N = 4096), until the FIRE tolerance underflowed to 0
    start = _peer_start()
    atol = 2e-14
    assert atol <= 1.5 * minimize.default_atol(start.box, start.radii, "linear-spring")
    f64 = _relax(start, atol=atol, precision="float64")
    auto = _relax(start, atol=atol)
    for pk in (f64, auto):
        assert pk.metadata["status"] == "converged" and pk.metadata["fmax"] <= atol
    assert auto.metadata["newton_solves"] <= 2 * f64.metadata["newton_solves"]
    assert auto.metadata["minimizer"]["newton_fallbacks"] == 0 and auto.precision == "float64"
    assert auto.metadata["atol"] == atol
    rec = auto.metadata["polish"]
    assert rec["budget"] == minimize.polish_budget()
    assert rec["budget"]["solves"] == minimize.POLISH_MAX_SOLVES
    assert rec["budget"]["fallbacks"] == minimize.POLISH_MAX_FALLBACKS
    assert rec["newton_solves"] == auto.metadata["newton_solves"] and rec["stopped"] == "reached"
    assert rec["precision"] == "float64" and rec["requested_precision"] == "auto"


def test_auto_goes_to_double_double_promptly_below_the_float64_floor():
    start = _peer_start()
    f64 = _relax(start, atol=1e-14, precision="float64")
    auto = _relax(start, atol=1e-16)
    assert auto.metadata["status"] == "converged" and auto.precision == "double-double"
    assert auto.metadata["fmax"] <= 1e-16 and gg.contacts(auto).residual <= 1e-14
    assert auto.metadata["newton_solves"] <= f64.metadata["newton_solves"] + 6
    assert auto.metadata["polish"]["stopped"] == "reached in double-double"


@pytest.mark.parametrize("precision, atol, stopped", [("auto", 1e-19, "double-double"), ("float64", 1e-17, "float64")])
def test_a_tolerance_no_precision_reaches_stops_at_the_floor_with_a_warning(precision, atol, stopped):
    start = _peer_start()
    with pytest.warns(gg.PrecisionWarning, match="precision-floor"):
        pk = gg.relax(start, "linear-spring", tol=0.0, atol=atol, precision=precision)   # strict: no raise
    m = pk.metadata
    assert m["status"] == "precision-floor" and m["fmax"] > atol
    assert m["newton_solves"] <= 20 and m["minimizer"]["newton_fallbacks"] == 0
    assert m["polish"]["stopped"].startswith(stopped)
    # the best balance that precision allows is kept
    assert m["fmax"] <= (1e-15 if precision == "auto" else 1e-13)
    assert pk.precision == ("double-double" if precision == "auto" else "float64")


def test_fire_newton_rounds_have_a_budget(monkeypatch):
    # the rounds' FIRE tolerance falls 100-fold a round down to tol: with tol = 1e-30 that was 13 rounds, each
    # with a float64 and a double-double polish
    monkeypatch.setattr(scipy.sparse.linalg, "splu", _Garbage)
    pk = gg.relax(_peer_start(), "linear-spring", tol=1e-30, strict=False)
    m = pk.metadata
    assert m["minimizer"]["newton_fallbacks"] == minimize.POLISH_MAX_FALLBACKS
    assert m["polish"]["stopped"].startswith("fallback budget")
    assert m["minimizer"]["newton_outcome"] == "FIRE" and pk.precision == "float64"
    # FIRE alone finished: at the float64 floor, which is the atol that applies to float64 positions
    assert m["status"] == "converged" and m["fmax"] <= m["atol"]


def test_newton_solves_have_a_budget(monkeypatch):
    monkeypatch.setattr(newton, "POLISH_MAX_SOLVES", 1)
    pk = _relax(_peer_start(), atol=1e-13)
    m = pk.metadata
    assert m["newton_solves"] == 1 and m["polish"]["budget"]["solves"] == 1
    assert m["polish"]["stopped"].startswith("solve budget")
    # FIRE alone finished, to its own stopping rule
    assert m["status"] == "converged" and m["minimizer"]["newton_outcome"] == "FIRE" and m["fmax"] <= 1e-13


def test_ordinary_tolerances_are_unchanged():
    # the default (tol = 1e-12, atol the float64 floor): float64 where it suffices, no warning
    start = _peer_start()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pk = gg.relax(start, "linear-spring")
    m = pk.metadata
    assert m["status"] == "converged" and m["polish"]["stopped"] in ("reached", "reached in double-double")
    assert gg.contacts(pk).residual <= 1e-12


def test_a_spent_budget_keeps_the_precision_asked_for(monkeypatch):
    monkeypatch.setattr(newton, "POLISH_MAX_SOLVES", 1)
    pk = _relax(_peer_start(), atol=1e-13, precision="double-double")
    assert pk.precision == "double-double" and pk.metadata["polish"]["stopped"].startswith("solve budget")
    assert pk.metadata["newton_solves"] == 1
