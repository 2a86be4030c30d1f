"""The jamming protocol's search (granograph.generate.jamming.jam): contract, record, steps."""
import numpy as np
import pytest

import granograph as gg
from granograph.generate.jamming import _End, _next_phi


@pytest.mark.parametrize("potential, n, target, seed", [
    ("soft-sphere", 64, 1e-3, 1), ("soft-sphere", 128, 1e-4, 2), ("soft-sphere", 256, 1e-3, 3),
    ("linear-spring", 64, 1e-4, 4), ("linear-spring", 128, 1e-3, 5), ("linear-spring", 256, 1e-4, 6),
])
def test_result_contract(potential, n, target, seed):
    pk = gg.jam(n, target_gamma=target, rng=seed, potential=potential)
    m = pk.metadata
    net = gg.contacts(pk, potential)
    # jammed, in the window, converged to tol (or the float64 floor) in the numbering returned
    assert net.jammed and m["status"] == "converged"
    assert abs(net.gamma / target - 1.0) <= 0.1 and m["gamma"] == net.gamma
    nf = net.net_forces()
    assert np.max(np.hypot(nf[:, 0], nf[:, 1])) <= max(m["tol"] * net.mean_force, m["atol"])
    # the record adds up: every minimization is one entry, the last one the final, in the window
    trials = m["trials"]
    assert m["force_evaluations"] == sum(t["force_evaluations"] for t in trials)
    assert m["steps"] == sum(t["steps"] for t in trials)
    assert m["force_evaluation_equivalents"] == pytest.approx(sum(t["force_evaluation_equivalents"] for t in trials))
    assert m["force_evaluation_equivalents"] >= m["force_evaluations"]
    assert m["newton_solves"] == sum(t["newton_solves"] for t in trials)
    assert m["iterations"] == sum(t["kind"] == "search" for t in trials)
    assert trials[-1]["kind"] == "final" and trials[-1]["side"] == "window" and trials[-1]["gamma"] == net.gamma
    assert trials[-2]["side"] == "window" and trials[-2]["jammed"]
    assert m["wall_time"] > 0.0
    assert "early_stop" not in m["protocol_params"] and not any("early" in t for t in trials)


def test_trials_record_the_chain_of_starts():
    pk = gg.jam(256, target_gamma=1e-4, rng=2)
    trials = pk.metadata["trials"]
    assert trials[0]["start"] == "random" and trials[0]["from_phi"] is None
    ends = []
    for i, t in enumerate(trials):
        if i:
            assert t["start"] in ("last", "jammed", "response")
            if t["start"] == "last":
                # each trial goes on from the state the previous one ended in (rescaled to its phi)
                assert t["from_phi"][0] == trials[i - 1]["phi"]
            elif t["start"] == "jammed":
                # after a collapse of the bracket: the last jammed state above the window
                assert any(e == t["from_phi"][0] and s == "above" for e, s, _ in ends)
            else:
                # a decompression from a jammed minimum above the window (converged, not stopped early)
                assert t["phi"] < t["from_phi"][0]
                assert any(e == t["from_phi"][0] and s == "above" and m for e, s, m in ends)
        ends.append((t["phi"], t["side"], t["jammed"] and t["status"] == "converged"))
    assert {t["start"] for t in trials[1:]} >= {"last", "response"}


def test_same_seed_same_packing():
    a = gg.jam(96, target_gamma=1e-4, rng=7)
    b = gg.jam(96, target_gamma=1e-4, rng=7)
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.box == b.box and a.radii.tobytes() == b.radii.tobytes()
    ma, mb = a.metadata_dict(), b.metadata_dict()
    assert ma.pop("wall_time") > 0 and mb.pop("wall_time") > 0
    assert ma == mb


def test_targets_down_to_1e_7_and_the_resolution_floor():
    # the search runs in float64 FIRE, which must resolve the overlaps (one unit in the last place of the
    # positions per contact: Gamma_N >= N eps max(L)); the minimizer's double-double polish takes the
    # accepted packing to the relative tolerance below where float64 positions stop
    pk = gg.jam(128, target_gamma=1e-7, rng=1)
    net = gg.contacts(pk)
    assert net.jammed and abs(net.gamma / 1e-7 - 1) <= 0.1
    assert net.residual <= 1e-12
    floor = 128 * np.finfo(np.float64).eps * pk.box.lx
    with pytest.raises(gg.ValidationError, match="float64 resolution"):
        gg.jam(128, target_gamma=0.5 * floor, rng=1)


def test_early_stop_is_gone():
    # measured slower and off by default, it was removed (docs/generate.md, "What the early stops bought")
    with pytest.raises(TypeError, match="early_stop"):
        gg.jam(64, target_gamma=1e-3, rng=1, early_stop=False)


def test_next_phi_compresses_then_aims_then_stays_inside_the_bracket():
    # below the window only: compress by 0.01, 0.02, 0.04 ... (capped at 0.32)
    assert _next_phi(None, _End(0.84, 0.0, None, True), [], 1e-4, 0, 1) == pytest.approx(0.85)
    assert _next_phi(None, _End(0.84, 0.0, None, True), [], 1e-4, 0, 9) == pytest.approx(0.84 + 0.32)
    # one jammed point above: aim along Gamma ~ (phi - phi_J) with phi_J 0.02 below
    hi = _End(0.86, 1e-3, None, True)
    assert _next_phi(hi, None, [(0.86, 1e-3)], 1e-4, 1, 0) == pytest.approx(0.86 - 0.9e-3 / (1e-3 / 0.02))
    # a secant through two jammed minima
    pts = [(0.87, 2e-3), (0.86, 1e-3)]
    assert _next_phi(hi, None, pts, 1e-4, 1, 0) == pytest.approx(0.86 - 0.9e-3 / 0.1)
    # inside a bracket the guess is kept 2 % of its width from either end, and one end moving thrice bisects
    lo = _End(0.85, 0.0, None, True)
    phi = _next_phi(hi, lo, pts, 1e-9, 1, 0)
    assert phi == pytest.approx(0.85 + 0.02 * 0.01)
    assert _next_phi(hi, lo, pts, 1e-4, 3, 0) == pytest.approx(0.855)
