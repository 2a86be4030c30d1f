"""``granograph generate``: round trips, ensembles, errors and exit codes."""
import json
import subprocess
import sys

import pytest

import granograph as gg
from granograph.cli import main


def test_fixed_phi_round_trip(tmp_path, capsys):
    out = tmp_path / "p.npz"
    assert main(["generate", "fixed-phi", "--n", "128", "--phi", "0.95", "--seed", "1", "-o", str(out)]) == 0
    assert "status=converged" in capsys.readouterr().out
    pk = gg.load(out)
    assert pk == gg.fixed_phi(128, 0.95, rng=1)
    assert main(["info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["n"] == 128 and info["protocol"] == "fixed-phi" and info["seed"] == 1
    assert info["residual"] == pk.metadata["residual"] and info["jammed"]


def test_jam_round_trip_with_options(tmp_path, capsys):
    out = tmp_path / "j.npz"
    argv = ["generate", "jam", "--n", "64", "--target-pressure", "1e-4", "--seed", "2", "-o", str(out),
            "--potential", "linear-spring", "--aspect", "2", "--size-ratio", "1.3", "--fraction-small", "0.4",
            "--window", "0.05", "--quiet"]
    assert main(argv) == 0
    assert capsys.readouterr().out == ""
    pk = gg.load(out)
    net = gg.contacts(pk)
    assert net.jammed and abs(net.pressure / 1e-4 - 1) <= 0.05
    assert pk.metadata["potential"] == "linear-spring"
    assert pk.box.lx == pytest.approx(2 * pk.box.ly)
    assert sorted(set(pk.radii.tolist())) == pytest.approx([0.5 / 1.3, 0.5])
    assert int((pk.species == 0).sum()) == round(64 * 0.4)


def test_ensemble_round_trip_and_resume(tmp_path, capsys):
    argv = ["generate", "jam", "--n", "64", "--target-gamma", "1e-2", "--seed", "3", "--count", "3",
            "--out-dir", str(tmp_path / "e"), "--workers", "2"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "3/3" in err and "3 packings" in err
    files = sorted((tmp_path / "e").glob("packing-*.npz"))
    assert len(files) == 3
    ref = gg.make_ensemble("jam", 3, tmp_path / "lib", seed=3, n=64, target_gamma=1e-2)
    # the same packings, and the same ensemble record, as the library call
    for f, r in zip(files, ref):
        # the same but for jam's clock (metadata["wall_time"])
        assert gg.load(f).replace(metadata={"wall_time": 0.0}) == gg.load(r).replace(metadata={"wall_time": 0.0})
    assert main(argv) == 0  # resume: nothing left to do
    assert "3/3" in capsys.readouterr().err


@pytest.mark.parametrize("args, code, match", [
    (["generate", "fixed-phi", "--n", "0", "--phi", "0.9", "-o", "x.npz"], 2, "n must be"),
    (["generate", "fixed-phi", "--n", "64", "--phi", "-1", "-o", "x.npz"], 2, "phi must be"),
    (["generate", "fixed-phi", "--n", "64", "--phi", "nan", "-o", "x.npz"], 2, "phi must be"),
    (["generate", "fixed-phi", "--n", "64", "--phi", "abc", "-o", "x.npz"], 2, "invalid float"),
    (["generate", "fixed-phi", "--n", "64", "--phi", "0.9"], 2, "-o FILE"),
    (["generate", "fixed-phi", "--n", "64", "--phi", "0.9", "--count", "2", "--out-dir", "d"], 2, "--seed"),
    (["generate", "fixed-phi", "--n", "64", "--phi", "0.9", "--count", "2", "--seed", "1"], 2, "--out-dir"),
    (["generate", "fixed-phi", "--n", "64", "--phi", "0.9", "-o", "x.npz", "--potential", "lj"], 2, "invalid choice"),
    (["generate", "jam", "--n", "64", "-o", "x.npz"], 2, "target"),
    (["generate", "jam", "--n", "64", "--target-gamma", "1e-3", "--target-pressure", "1", "-o", "x.npz"], 2,
     "not allowed"),
    (["generate", "jam", "--n", "64", "--target-gamma", "1e4", "--seed", "1", "-o", "x.npz"], 1, "out of reach"),
    (["generate", "fixed-phi", "--n", "64", "--phi", "0.95", "--max-steps", "5", "-o", "x.npz"], 1, "max_steps"),
    (["generate", "fixed-phi", "--n", "64", "--phi", "0.9", "-o", "/nonexistent/dir/x.npz"], 1, "x.npz"),
    (["generate", "jam", "--n", "64", "--target-gamma", "1e-3:", "--seed", "1", "--count", "2", "--out-dir", "d"], 2,
     "--target-gamma must be a number or a range LO:HI"),
    (["generate", "jam", "--n", "64", "--target-gamma", "a:b", "--seed", "1", "--count", "2", "--out-dir", "d"], 2,
     "--target-gamma must be a number or a range LO:HI"),
    (["generate", "jam", "--n", "64", "--target-gamma", "1e-3:1e-5", "--seed", "1", "--count", "2", "--out-dir",
      "d"], 2, "--target-gamma range needs lo <= hi"),
])
def test_errors_are_one_line_with_exit_codes(tmp_path, args, code, match):
    r = subprocess.run([sys.executable, "-m", "granograph", *args], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == code, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("granograph: error:") and match in lines[0], r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("target, output, match", [
    ("1e-3:1e-2:1e-1", "ensemble", "--target-gamma must be a number or a range LO:HI"),
    ("abc", "one", "--target-gamma must be a number or a range LO:HI of two numbers, got 'abc'"),
    ("0:1e-3", "ensemble", "--target-gamma range lo must be finite and > 0"),
    ("1e-3:inf", "ensemble", "--target-gamma range hi must be finite and > 0"),
    ("1e-3:1e-2", "one", "--target-gamma range LO:HI makes an ensemble: give --count K --out-dir DIR"),
])
def test_target_range_errors(tmp_path, capsys, target, output, match):
    out = ["-o", str(tmp_path / "x.npz")] if output == "one" else ["--count", "2", "--out-dir", str(tmp_path / "d")]
    assert main(["generate", "jam", "--n", "64", "--target-gamma", target, "--seed", "1", *out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("granograph: error: ") and match in err[0]
    assert not list(tmp_path.iterdir())  # refused before anything was made
    # the same for --target-pressure, named as such
    assert main(["generate", "jam", "--n", "64", "--target-pressure", target, "--seed", "1", *out]) == 2
    assert match.replace("gamma", "pressure") in capsys.readouterr().err


def test_unreadable_existing_member_is_remade_by_the_cli(tmp_path, capsys):
    d = tmp_path / "e"
    argv = ["generate", "fixed-phi", "--n", "64", "--phi", "0.9", "--seed", "1", "--count", "2",
            "--out-dir", str(d), "--quiet"]
    assert main(argv) == 0
    first = (d / "packing-00000.npz").read_bytes()
    (d / "packing-00001.npz").write_bytes(b"PK\x03\x04 truncated")
    assert main(argv) == 0
    assert (d / "packing-00000.npz").read_bytes() == first
    gg.load(d / "packing-00001.npz")


def test_debug_shows_the_traceback(tmp_path):
    r = subprocess.run([sys.executable, "-m", "granograph", "--debug", "generate", "fixed-phi", "--n", "0",
                        "--phi", "0.9", "-o", "x.npz"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode != 0 and "Traceback" in r.stderr and "ValidationError" in r.stderr


def test_target_range_ensemble_matches_the_library(tmp_path, capsys):
    argv = ["generate", "jam", "--n", "64", "--target-gamma", "1e-4:1e-2", "--seed", "5", "--count", "3",
            "--out-dir", str(tmp_path / "cli"), "--quiet"]
    assert main(argv) == 0
    ref = gg.make_ensemble("jam", 3, tmp_path / "lib", seed=5, n=64, target_gamma=(1e-4, 1e-2))
    files = sorted((tmp_path / "cli").glob("packing-*.npz"))
    untimed = lambda p: gg.load(p).replace(metadata={"wall_time": 0.0})  # noqa: E731 (jam's clock aside)
    assert [untimed(f) for f in files] == [untimed(r) for r in ref]
    recs = [gg.load(f).metadata_dict()["ensemble"] for f in files]
    assert [r["params"]["target_gamma"] for r in recs] == [[1e-4, 1e-2]] * 3
    assert [r["target"]["value"] for r in recs] == pytest.approx([1e-4, 1e-3, 1e-2], rel=1e-14)
    assert main(argv) == 0  # resume: the same command finds every file finished
    other = argv[:5] + ["1e-4:2e-2"] + argv[6:]
    assert main(other) == 2 and "another ensemble" in capsys.readouterr().err
