"""The jamming protocol's search (granograph.generate.protocols.jam): contract, early stops, record."""
import numpy as np
import pytest

import granograph as gg
from granograph.generate import protocols
from granograph.generate.minimize import FireParams, check_settings, minimize_run
from granograph.generate.protocols import SIDE_MARGIN, _early_side, _scaled


@pytest.mark.parametrize("potential, n, target, seed, early_stop", [
    ("soft-sphere", 64, 1e-3, 1, False), ("soft-sphere", 128, 1e-4, 2, True), ("soft-sphere", 256, 1e-3, 3, False),
    ("linear-spring", 64, 1e-4, 4, True), ("linear-spring", 128, 1e-3, 5, False), ("linear-spring", 256, 1e-4, 6, True),
])
def test_result_contract(potential, n, target, seed, early_stop):
    pk = gg.jam(n, target_gamma=target, rng=seed, potential=potential, early_stop=early_stop)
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
    assert any(t["early"] for t in trials) if early_stop else not any(t["early"] for t in trials)
    assert m["protocol_params"]["early_stop"] is early_stop


def _stages_from(start, potential="soft-sphere"):
    """Minimize ``start`` through the protocol's stages; yields (run after each stage)."""
    potential, _, atol, max_steps, stall, skin = check_settings(
        start.box, start.radii, potential, 1e-12, None, 1_000_000, 20_000, 0.3)
    pk = start
    for tol in protocols.SEARCH_STAGES + (1e-6,):
        run = minimize_run(pk, potential, tol, atol, max_steps, stall, skin, 0.0, FireParams())
        yield run
        pk = run.packing


def test_early_side_never_misclassifies():
    # a jammed packing at Gamma_N ~ 1e-3, moved to several packing fractions around its own: at each stage
    # where the bound decides, the side must be the one the full minimization (to 1e-6) ends on
    base = gg.jam(128, target_gamma=1e-3, rng=11, numbering="drawn")
    g0, phi0 = base.metadata["gamma"], base.phi
    slope = 0.72 * 128                              # about dGamma/dphi near jamming, only to spread the starts
    decided = 0
    for g_start in (8e-3, 3e-3, 1.5e-3, 5e-4, 2e-4):
        start = _scaled(base, phi0 + (g_start - g0) / slope)
        runs = list(_stages_from(start))
        end = runs[-1].network
        assert runs[-1].status == "converged"
        lo, hi = 0.9 * 1e-3, 1.1 * 1e-3
        for run in runs[:-1]:
            if run.status != "converged" or not run.network.jammed:
                continue
            side = _early_side(run.network.gamma, run.network.residual, lo, hi)
            if side is None:
                continue
            decided += 1
            if side == "above":
                assert end.jammed and end.gamma > hi
            else:
                assert not end.jammed or end.gamma < lo
            if end.jammed:
                # and within the margin the bound claims
                assert abs(run.network.gamma - end.gamma) <= SIDE_MARGIN * run.network.residual * run.network.gamma
    assert decided >= 2


def test_early_side_rule():
    lo, hi = 0.9, 1.1
    assert _early_side(2.0, 1e-3, lo, hi) == "above"           # 2 (1 - 0.1) > 1.1
    assert _early_side(1.2, 1e-3, lo, hi) is None              # 1.2 (1 - 0.1) < 1.1: not sure yet
    assert _early_side(0.5, 1e-3, lo, hi) == "below"           # 0.5 (1 + 0.1) < 0.9
    assert _early_side(0.85, 1e-3, lo, hi) is None
    assert _early_side(1.0, 0.0, lo, hi) is None               # inside: never decided early
    assert _early_side(50.0, 1.0 / SIDE_MARGIN, lo, hi) is None  # a residual of 1/C decides nothing


def test_trials_record_the_chain_of_starts():
    pk = gg.jam(256, target_gamma=1e-4, rng=2, early_stop=True)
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
        ends.append((t["phi"], t["side"], t["jammed"] and t["status"] == "converged" and not t["early"]))
    # trials that ended early (side certain) are reused as starts, and none of them was in the window
    early = [i for i, t in enumerate(trials) if t["early"]]
    assert early
    for i in early:
        t = trials[i]
        assert t["jammed"] and t["side"] in ("above", "below") and t["kind"] == "search"
        assert _early_side(t["gamma"], t["residual"], 0.9e-4, 1.1e-4) == t["side"]
        assert trials[i + 1]["from_phi"][0] == t["phi"]


@pytest.mark.parametrize("early_stop", [False, True])
def test_same_seed_same_packing(early_stop):
    a = gg.jam(96, target_gamma=1e-4, rng=7, early_stop=early_stop)
    b = gg.jam(96, target_gamma=1e-4, rng=7, early_stop=early_stop)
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


def test_early_stop_must_be_a_bool():
    with pytest.raises(gg.ValidationError, match="early_stop"):
        gg.jam(64, target_gamma=1e-3, rng=1, early_stop="yes")
