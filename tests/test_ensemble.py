"""make_ensemble: derived seeds, worker independence, resume after interruption."""
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import granograph as gg
from granograph.generate.ensemble import member_path, member_seed, member_target

PARAMS = dict(n=64, phi=0.9)


def _load_all(paths):
    return [gg.load(p) for p in paths]


def test_member_seed_is_a_pure_function_of_seed_and_index():
    seeds = [member_seed(3, k) for k in range(50)]
    assert len(set(seeds)) == 50 and all(0 <= s < 2**64 for s in seeds)
    assert seeds == [member_seed(3, k) for k in range(50)]
    assert member_seed(4, 0) != member_seed(3, 0)


def test_members_are_the_single_packings_of_their_seeds(tmp_path):
    paths = gg.make_ensemble("fixed-phi", 3, tmp_path, seed=5, **PARAMS)
    assert [os.path.basename(p) for p in paths] == ["packing-00000.npz", "packing-00001.npz", "packing-00002.npz"]
    for k, pk in enumerate(_load_all(paths)):
        assert pk.metadata["seed"] == member_seed(5, k)
        rec = pk.metadata["ensemble"]
        assert (rec["protocol"], rec["seed"], rec["index"]) == ("fixed-phi", 5, k)
        assert rec["params"]["n"] == 64 and rec["params"]["phi"] == 0.9
        assert rec["params"]["potential"] == "soft-sphere" and rec["params"]["fire"] == gg.FireParams().to_dict()
        alone = gg.fixed_phi(rng=member_seed(5, k), **PARAMS)
        assert np.array_equal(alone.positions, pk.positions)


def test_one_and_two_workers_give_identical_files(tmp_path):
    one = gg.make_ensemble("jam", 3, tmp_path / "w1", seed=2, n=64, target_gamma=1e-2)
    two = gg.make_ensemble("jam", 3, tmp_path / "w2", seed=2, workers=2, n=64, target_gamma=1e-2)
    for a, b in zip(_load_all(one), _load_all(two)):
        assert a.replace(metadata={"wall_time": 0.0}) == b.replace(metadata={"wall_time": 0.0})  # jam's clock
        assert gg.contacts(a).jammed


def test_resume_count_2_then_4_equals_uninterrupted(tmp_path):
    full = gg.make_ensemble("fixed-phi", 4, tmp_path / "full", seed=9, **PARAMS)
    part = tmp_path / "part"
    gg.make_ensemble("fixed-phi", 2, part, seed=9, **PARAMS)
    first = os.stat(member_path(part, 0, 4)).st_mtime_ns
    resumed = gg.make_ensemble("fixed-phi", 4, part, seed=9, **PARAMS)
    assert os.stat(resumed[0]).st_mtime_ns == first  # finished files are skipped, not rewritten
    assert _load_all(full) == _load_all(resumed)


def test_truncated_or_missing_member_is_redone(tmp_path):
    paths = gg.make_ensemble("fixed-phi", 3, tmp_path, seed=1, **PARAMS)
    good = _load_all(paths)
    data = open(paths[1], "rb").read()
    with open(paths[1], "wb") as fh:
        fh.write(data[: len(data) // 2])
    with pytest.raises(gg.FormatError):
        gg.load(paths[1])
    os.unlink(paths[2])
    again = gg.make_ensemble("fixed-phi", 3, tmp_path, seed=1, **PARAMS)
    assert _load_all(again) == good


def test_other_ensemble_in_the_folder_is_refused(tmp_path):
    gg.make_ensemble("fixed-phi", 2, tmp_path, seed=1, **PARAMS)
    with pytest.raises(gg.ValidationError, match="another ensemble"):
        gg.make_ensemble("fixed-phi", 2, tmp_path, seed=1, n=64, phi=0.91)
    with pytest.raises(gg.ValidationError, match="another ensemble"):
        gg.make_ensemble("fixed-phi", 2, tmp_path, seed=2, **PARAMS)


def test_failed_members_are_reported_and_the_rest_kept(tmp_path):
    with pytest.raises(gg.ConvergenceError, match=r"2 of 2 packings failed.*max_steps"):
        gg.make_ensemble("fixed-phi", 2, tmp_path, seed=1, n=64, phi=0.95, max_steps=5)
    assert not os.path.exists(member_path(tmp_path, 0, 2))


@pytest.mark.parametrize("kwargs, match", [
    (dict(protocol="anneal", count=2), "unknown protocol"),
    (dict(protocol="fixed-phi", count=0), "count"),
    (dict(protocol="fixed-phi", count=2, seed=-1), "seed"),
    (dict(protocol="fixed-phi", count=2, workers=0), "workers"),
    (dict(protocol="fixed-phi", count=2, rng=3), "rng"),
    (dict(protocol="fixed-phi", count=2, target_gamma=1e-3), "bad parameters"),
    (dict(protocol="fixed-phi", count=2, phi=-0.5), "phi"),
    (dict(protocol="fixed-phi", count=2, workers=2, phi=float("nan")), "phi"),
])
def test_bad_input(tmp_path, kwargs, match):
    args = dict(PARAMS, seed=1, out_dir=tmp_path)
    args.update(kwargs)
    with pytest.raises(gg.ValidationError, match=match):
        gg.make_ensemble(**args)


def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    # a CLI ensemble is killed (SIGKILL) after its first file; the rerun finishes it, and the files equal
    # those of an uninterrupted library run
    count, n = 8, 256
    cmd = [sys.executable, "-m", "granograph", "generate", "fixed-phi", "--n", str(n), "--phi", "0.95",
           "--seed", "4", "--count", str(count), "--out-dir", str(tmp_path / "cli"), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first = member_path(tmp_path / "cli", 0, count)
    deadline = time.monotonic() + 60
    while not os.path.exists(first) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    proc.kill()
    proc.wait()
    done = [p for p in os.listdir(tmp_path / "cli") if p.startswith("packing-")]
    assert 1 <= len(done) < count  # the kill really interrupted the run
    for name in done:
        gg.load(tmp_path / "cli" / name)  # what is there is complete
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    ref = gg.make_ensemble("fixed-phi", count, tmp_path / "lib", seed=4, n=n, phi=0.95)
    cli = [gg.load(member_path(tmp_path / "cli", k, count)) for k in range(count)]
    assert [a.positions.tobytes() for a in cli] == [b.positions.tobytes() for b in _load_all(ref)]
    assert cli == _load_all(ref)


# ---- ensembles spanning a range of targets -----------------------------------------------------------------

JAM = dict(n=64)


def test_range_members_are_jammed_at_log_spaced_targets(tmp_path):
    lo, hi = 1e-4, 1e-2
    paths = gg.make_ensemble("jam", 3, tmp_path, seed=6, target_gamma=(lo, hi), **JAM)
    want = [1e-4, 1e-3, 1e-2]  # lo (hi / lo)^(k / 2)
    for k, pk in enumerate(_load_all(paths)):
        meta = pk.metadata_dict()
        rec, target = meta["ensemble"], meta["protocol_params"]["target_gamma"]
        assert rec["params"]["target_gamma"] == [lo, hi] and rec["params"]["target_pressure"] is None
        assert rec["target"] == {"name": "target_gamma", "value": target}
        assert target == pytest.approx(want[k], rel=1e-14)
        assert abs(pk.metadata["gamma"] / want[k] - 1) <= 0.1 and gg.contacts(pk).jammed
        assert pk.metadata["protocol_params"]["target_pressure"] is None
    # the member is the single packing jam makes at its own target and seed
    member = gg.load(paths[1])
    alone = gg.jam(target_gamma=member.metadata["protocol_params"]["target_gamma"], rng=member_seed(6, 1), **JAM)
    clock = {"wall_time": 0.0}  # jam's clock is the one thing that differs
    assert member.replace(metadata=clock) == alone.replace(metadata={"ensemble": member.metadata_dict()["ensemble"],
                                                                     **clock})


def test_pressure_range_and_a_single_member(tmp_path):
    paths = gg.make_ensemble("jam", 2, tmp_path / "two", seed=1, target_pressure=[2e-4, 8e-4], **JAM)
    got = [gg.load(p).metadata["protocol_params"]["target_pressure"] for p in paths]
    assert got == pytest.approx([2e-4, 8e-4], rel=1e-14)
    assert [gg.load(p).metadata["ensemble"]["target"]["name"] for p in paths] == ["target_pressure"] * 2
    one = gg.make_ensemble("jam", 1, tmp_path / "one", seed=1, target_gamma=np.array([1e-3, 1e-2]), **JAM)
    rec = gg.load(one[0]).metadata_dict()["ensemble"]
    assert rec["target"]["value"] == 1e-3 and rec["params"]["target_gamma"] == [1e-3, 1e-2]


@settings(max_examples=50, deadline=None)
@given(st.floats(1e-12, 1e3), st.floats(1.0, 1e6), st.integers(2, 200))
def test_member_targets_are_log_spaced(lo, ratio, count):
    hi = lo * ratio
    t = np.array([member_target(lo, hi, k, count) for k in range(count)])
    assert t[0] == lo and t[-1] == pytest.approx(hi, rel=1e-12)
    np.testing.assert_allclose(np.diff(np.log(t)), np.log(ratio) / (count - 1), rtol=1e-9, atol=1e-12)
    assert member_target(lo, hi, 0, 1) == lo


def test_range_resume_and_another_range(tmp_path):
    args = dict(seed=3, target_gamma=(1e-3, 1e-2), **JAM)
    gg.make_ensemble("jam", 2, tmp_path, **args)
    stamps = [os.stat(member_path(tmp_path, k, 2)).st_mtime_ns for k in range(2)]
    gg.make_ensemble("jam", 2, tmp_path, **args)  # resumes: both finished, nothing rewritten
    assert [os.stat(member_path(tmp_path, k, 2)).st_mtime_ns for k in range(2)] == stamps
    for other in [dict(args, target_gamma=(1e-3, 2e-2)), dict(args, target_gamma=1e-3)]:
        with pytest.raises(gg.ValidationError, match="another ensemble"):
            gg.make_ensemble("jam", 2, tmp_path, **other)
    # the same range with another count is another ensemble too: member 1's target moves
    with pytest.raises(gg.ValidationError, match=r"packing-00001.*another ensemble"):
        gg.make_ensemble("jam", 3, tmp_path, **args)


@pytest.mark.parametrize("kwargs, match", [
    (dict(target_gamma=(1e-3,)), "target_gamma range must be two numbers"),
    (dict(target_gamma=(1e-3, 1e-2, 1e-1)), "target_gamma range must be two numbers"),
    (dict(target_gamma=(1e-3, 1e-5)), "target_gamma range needs lo <= hi"),
    (dict(target_gamma=(0.0, 1e-3)), "target_gamma range lo"),
    (dict(target_gamma=(1e-3, float("inf"))), "target_gamma range hi"),
    (dict(target_pressure=("a", 1e-3)), "target_pressure range lo"),
    (dict(target_gamma=(1e-3, 1e-2), target_pressure=(1e-4, 1e-3)), "only one"),
])
def test_bad_ranges_are_refused_before_any_file(tmp_path, kwargs, match):
    with pytest.raises(gg.ValidationError, match=match):
        gg.make_ensemble("jam", 2, tmp_path / "d", seed=1, **JAM, **kwargs)
    assert not (tmp_path / "d").exists()
    with pytest.raises(gg.ValidationError, match="bad parameters"):
        gg.make_ensemble("fixed-phi", 2, tmp_path / "f", seed=1, n=64, phi=0.9, target_gamma=(1e-3, 1e-2))


def _stored_params(path, change):
    pk = gg.load(path)
    meta = pk.metadata_dict()
    change(meta["ensemble"]["params"])
    pk.replace(metadata=meta).save(path)
    return os.path.getmtime(path)


def test_resume_accepts_files_made_before_a_protocol_gained_a_keyword(tmp_path):
    # a file from before jam had numbering ran as its default: resuming with the default keeps it,
    # asking for another value is another ensemble
    paths = gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3)
    before = _stored_params(paths[0], lambda p: p.pop("numbering"))
    gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3)
    assert os.path.getmtime(paths[0]) == before and not (tmp_path / ".corrupt").exists()
    with pytest.raises(gg.ValidationError, match="another ensemble"):
        gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3, numbering="drawn")


def _stored_restarts(path, used):
    pk = gg.load(path)
    meta = pk.metadata_dict()
    meta["search_restarts"] = used
    pk.replace(metadata=meta).save(path)


def test_max_restarts_is_a_budget_not_an_identity(tmp_path):
    # a packing that used r restarts is what jam gives for every max_restarts >= r: a member made under another
    # max_restarts (or before the keyword existed) stays one when it used no more than is asked now
    paths = gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3)
    before = _stored_params(paths[0], lambda p: p.update(max_restarts=8))
    gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3)
    before = _stored_params(paths[1], lambda p: p.pop("max_restarts"))
    gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3, max_restarts=2)
    assert os.path.getmtime(paths[1]) == before and not (tmp_path / ".corrupt").exists()
    _stored_restarts(paths[0], 5)
    gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3, max_restarts=5)
    with pytest.raises(gg.ValidationError, match="another ensemble"):
        gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3, max_restarts=4)


def test_resume_accepts_files_made_with_a_keyword_since_removed(tmp_path):
    # jam's early_stop is gone; a file made with early_stop=False (its default, what jam does now) is a member,
    # one made with early_stop=True belongs to another ensemble
    paths = gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3)
    before = _stored_params(paths[0], lambda p: p.update(early_stop=False))
    gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3)
    assert os.path.getmtime(paths[0]) == before and not (tmp_path / ".corrupt").exists()
    _stored_params(paths[0], lambda p: p.update(early_stop=True))
    with pytest.raises(gg.ValidationError, match="another ensemble"):
        gg.make_ensemble("jam", 2, tmp_path, 1, n=64, target_gamma=1e-3)
    with pytest.raises(gg.ValidationError, match="bad parameters"):
        gg.make_ensemble("jam", 2, tmp_path / "x", 1, n=64, target_gamma=1e-3, early_stop=True)


