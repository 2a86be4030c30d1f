"""The restart rule of jam (issue 22): a configuration that cannot reach the window is abandoned, and the
search goes on from a fresh start drawn from the packing's own random stream."""
import hashlib

import numpy as np
import pytest

import granograph as gg
from granograph.generate import jamming
from granograph.generate.jamming import _abandon, _branch_slope, _Configuration, _End


def _digest(pk):
    return hashlib.sha256(pk.positions.tobytes() + pk.box.lengths.tobytes()).hexdigest()


def _state(hi, lo, points, **kw):
    s = _Configuration(hi=hi, lo=lo, jammed_points=list(points))
    for k, v in kw.items():
        setattr(s, k, v)
    return s


# the configuration of issue 22 (N = 1024, seed member_seed(200, 6)) in numbers: a jammed branch of slope ~730
# per unit phi, a minimum at Gamma_N 3.3e-4 above the window, the lower end of the bracket 5.5e-8 below it
HI = _End(0.8425395954, 3.306e-4, None, True)
POINTS = [(0.84253965, 3.705e-4), (0.8425395954, 3.306e-4)]


def test_jump_across_the_window_abandons_the_configuration():
    lo = _End(0.8425395405, 0.0, None, True)   # a minimum, unjammed, just below the jammed branch's end
    reason = _abandon(_state(HI, lo, POINTS), False, 1.1e-4, 60)
    assert reason is not None and reason[0] == "jump"
    assert "0.8425395954" in reason[1] and "0.8425395405" in reason[1]


def test_a_continuous_branch_is_not_a_jump():
    # the branch continued linearly reaches zero inside the bracket: phi_J lies between the ends
    slope = _branch_slope(POINTS)
    lo = _End(HI.phi - 2.0 * HI.value / slope, 0.0, None, True)
    assert _abandon(_state(HI, lo, POINTS), False, 1.1e-4, 60) is None


def test_a_stalled_lower_end_is_no_evidence_of_a_jump():
    lo = _End(0.8425395405, 0.0, None, False)  # stalled: perhaps still creeping down the branch
    assert _abandon(_state(HI, lo, POINTS), False, 1.1e-4, 60) is None


def test_an_unconverged_upper_end_is_no_evidence_of_a_jump():
    hi = HI._replace(minimum=False)
    lo = _End(0.8425395405, 0.0, None, True)
    assert _abandon(_state(hi, lo, POINTS), False, 1.1e-4, 60) is None


def test_stalls_collapses_and_the_budget_abandon_in_turn():
    assert _abandon(_state(None, None, [], stalls=jamming.STALLED_TRIALS), False, 1.1e-4, 60)[0] == "stalls"
    assert _abandon(_state(None, None, [], stalls=jamming.STALLED_TRIALS - 1), False, 1.1e-4, 60) is None
    assert _abandon(_state(None, None, [], trials=60), False, 1.1e-4, 60)[0] == "budget"
    assert _abandon(_state(None, None, [], trials=59), False, 1.1e-4, 60) is None
    many = jamming.MAX_COLLAPSES + 1
    assert _abandon(_state(None, None, [], collapses=many), True, 1.1e-4, 60)[0] == "collapse"
    # a collapse within the allowance is handled inside the configuration (lo forgotten)
    assert _abandon(_state(None, None, [], collapses=many - 1), True, 1.1e-4, 60) is None


def test_branch_slope_is_the_secant_through_distinct_minima():
    assert _branch_slope([]) is None and _branch_slope([(0.85, 1.0)]) is None
    assert _branch_slope([(0.85, 1.0), (0.85 * (1 + 1e-12), 2.0)]) is None   # not clearly different
    assert _branch_slope([(0.84, 2.0), (0.85, 1.0)]) is None                   # not positive
    assert _branch_slope([(0.84, 1.0), (0.85, 2.0)]) == pytest.approx(100.0)


@pytest.fixture(scope="module")
def forced():
    """A search whose configurations may use 7 minimizations: the first one runs out (it needs 9), the next
    one reaches the window."""
    return gg.jam(64, target_gamma=1e-4, rng=16, max_iterations=7)


def test_a_configuration_that_runs_out_is_restarted_and_recorded(forced):
    m = forced.metadata
    net = gg.contacts(forced)
    assert net.jammed and abs(net.gamma / 1e-4 - 1.0) <= 0.1 and m["status"] == "converged"
    assert m["search_restarts"] >= 1 and len(m["restart_log"]) == m["search_restarts"]
    trials = m["trials"]
    for k, r in enumerate(m["restart_log"]):
        assert r["reason"] in ("jump", "stalls", "collapse", "budget")
        last = trials[r["trial"]]
        assert last["configuration"] == k and last["phi"] > 0
        # the next trial is the fresh start of the next configuration, at phi_start
        assert trials[r["trial"] + 1]["start"] == "restart" and trials[r["trial"] + 1]["configuration"] == k + 1
        assert trials[r["trial"] + 1]["phi"] == pytest.approx(0.86)
        assert r["force_evaluation_equivalents"] > 0
    # every minimization is counted once, over all configurations
    assert m["force_evaluation_equivalents"] == pytest.approx(sum(t["force_evaluation_equivalents"] for t in trials))
    assert m["iterations"] == sum(t["kind"] == "search" for t in trials)
    assert sum(r["force_evaluation_equivalents"] for r in m["restart_log"]) < m["force_evaluation_equivalents"]
    assert m["protocol_params"]["max_restarts"] == jamming.MAX_RESTARTS


def test_restarts_are_deterministic_from_the_seed(forced):
    again = gg.jam(64, target_gamma=1e-4, rng=16, max_iterations=7)
    assert _digest(again) == _digest(forced)
    assert again.metadata["restart_log"] == forced.metadata["restart_log"]
    # a Generator in the same state gives the same packing: the restarts draw from the stream of the first start
    from_gen = gg.jam(64, target_gamma=1e-4, rng=np.random.default_rng(16), max_iterations=7)
    assert _digest(from_gen) == _digest(forced)


def test_max_restarts_decides_only_whether_the_call_fails(forced):
    # the restarts are drawn in one order from the seed: r restarts give the same packing under any
    # max_restarts >= r, and max_restarts = r - 1 fails naming the last reason
    r = forced.metadata["search_restarts"]
    exact = gg.jam(64, target_gamma=1e-4, rng=16, max_iterations=7, max_restarts=r)
    assert _digest(exact) == _digest(forced)
    with pytest.raises(gg.ConvergenceError, match=f"from {r} configurations.*raise max_restarts"):
        gg.jam(64, target_gamma=1e-4, rng=16, max_iterations=7, max_restarts=r - 1)


def test_restarts_do_not_depend_on_the_worker_count(tmp_path):
    params = dict(n=64, target_gamma=1e-4, max_iterations=7)
    one = gg.make_ensemble("jam", 3, tmp_path / "one", seed=7, workers=1, **params)
    two = gg.make_ensemble("jam", 3, tmp_path / "two", seed=7, workers=2, **params)
    a = [gg.load(p) for p in one]
    b = [gg.load(p) for p in two]
    assert any(p.metadata["search_restarts"] for p in a)
    assert [_digest(p) for p in a] == [_digest(p) for p in b]
    assert [p.metadata["restart_log"] for p in a] == [p.metadata["restart_log"] for p in b]


def test_out_of_restarts_is_one_clear_error():
    with pytest.raises(gg.ConvergenceError, match=r"from 1 configurations.*max_restarts"):
        gg.jam(64, target_gamma=1e-4, rng=11, max_iterations=1, max_restarts=0)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3", None])
def test_max_restarts_is_validated(bad):
    with pytest.raises(gg.ValidationError, match="max_restarts"):
        gg.jam(64, target_gamma=1e-3, rng=1, max_restarts=bad)


def test_out_of_reach_is_still_an_error_and_says_so():
    with pytest.raises(gg.ConvergenceError, match="out of reach"):
        gg.jam(64, target_gamma=1e6, rng=1, phi_max=0.9)


def test_the_configuration_that_gave_up_before_now_restarts():
    # Before the restart rule this seed gave up after 60 minimizations ("not reached in 60 minimizations"):
    # twice its jammed branch ends above the window while the minimum just below it is unjammed (the
    # network rearranges), the small cousin of issue 22's N = 1024, Gamma_N = 1e-4 case
    pk = gg.jam(256, target_gamma=1e-6, rng=167)
    m = pk.metadata
    net = gg.contacts(pk)
    assert net.jammed and abs(net.gamma / 1e-6 - 1.0) <= 0.1
    assert m["search_restarts"] >= 1 and {r["reason"] for r in m["restart_log"]} <= {"jump", "stalls", "collapse", "budget"}
    assert m["iterations"] < 60
