"""make_ensemble: derived seeds, worker independence, resume after interruption."""
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import granograph as gg
from granograph.generate.ensemble import member_path, member_seed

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
        assert a == b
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
