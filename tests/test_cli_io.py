"""``granograph info`` and ``granograph convert`` on every format: detection, --format, contacts, errors."""
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import granograph as gg
from granograph import io
from granograph.cli import main

from conftest import DATA

pytestmark = pytest.mark.filterwarnings("ignore::granograph.errors.PrecisionWarning")

TAG = "N1024_phi0.95_s1"
DUMP = DATA / "lammps" / TAG / f"{TAG}.dump"
LOCAL = DATA / "lammps" / TAG / f"{TAG}_contacts.dump"
LOG = DATA / "lammps" / TAG / f"{TAG}.log"


def _pvir():
    return float(re.search(r"^FINAL pe_per_atom \S+ pvir (\S+)", LOG.read_text(), re.M).group(1))


def info(capsys, *argv):
    assert main(["info", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def fails(capsys, code, *argv):
    """Run the CLI expecting exit ``code``; return its one-line error message."""
    assert main([*map(str, argv)]) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("granograph: error: "), err
    return err.strip()


@pytest.mark.parametrize("ext", [".npz", ".csv", ".dump", ".data", ".gsd"])
def test_convert_then_info_on_every_format(tmp_path, capsys, ext):
    if ext == ".gsd":
        pytest.importorskip("gsd")
    out = tmp_path / ("p" + ext)
    assert main(["convert", str(DUMP), str(out), "--potential", "linear-spring"]) == 0
    got = info(capsys, out, "--potential", "linear-spring") if ext in (".dump", ".data") else info(capsys, out)
    ref = info(capsys, DUMP, "--potential", "linear-spring")
    for key in ("n", "n_contacts", "n_rattlers", "jammed", "potential"):
        assert got[key] == ref[key], key
    for key in ("gamma", "pressure", "energy_per_grain", "phi"):
        assert abs(got[key] - ref[key]) <= 1e-12 * abs(ref[key]), key
    assert abs(got["pressure"] - _pvir()) <= 1e-10 * _pvir()


def test_format_named_instead_of_detected(tmp_path, capsys):
    src = tmp_path / "grains.txt"
    io.write(io.read(DUMP, potential="linear-spring"), tmp_path / "g.csv")
    src.write_text((tmp_path / "g.csv").read_text())
    assert info(capsys, src, "--format", "csv")["n"] == 1024
    msg = fails(capsys, 1, "info", src, "--format", "lammps-dump")
    assert f"{src}:1:" in msg and "ITEM" in msg
    assert "unknown format" in fails(capsys, 2, "info", src, "--format", "xyz")


def test_lammps_contacts_through_the_cli(tmp_path, capsys):
    got = info(capsys, DUMP, "--contacts", LOCAL)
    assert got["n_contacts"] == 2676 and abs(got["pressure"] - _pvir()) <= 1e-10 * _pvir()
    # the network goes to CSV with its forces and comes back unchanged
    assert main(["convert", str(DUMP), str(tmp_path / "n.csv"), "--contacts", str(LOCAL)]) == 0
    back = info(capsys, tmp_path / "n.csv", "--contacts", tmp_path / "n.contacts.csv")
    assert back["n_contacts"] == 2676 and back["gamma"] == got["gamma"]


def test_pegs_through_the_cli(tmp_path, capsys):
    from test_io_pegs import balanced_patch, pegs_tables

    patch = balanced_patch()
    parts, adj = pegs_tables(*patch)
    (tmp_path / "c.txt").write_text(parts)
    (tmp_path / "a.txt").write_text(adj)
    got = info(capsys, tmp_path / "c.txt", "--contacts", tmp_path / "a.txt", "--scale", "0.01")
    assert got["n"] == 7 and got["n_contacts"] == 12 and got["box"]["periodic"] is False
    _, _, edges, f, *_ = patch
    pos = patch[0] * 0.01
    assert abs(got["gamma"] - np.einsum("ij,ij->", pos[edges[:, 1]] - pos[edges[:, 0]], f)) < 1e-12
    assert got["closure_error"] < 1e-10 and got["torque_residual"] < 1e-10 and got["euler"] == 2
    msg = fails(capsys, 1, "info", tmp_path / "c.txt", "--contacts", tmp_path / "c.txt")
    assert str(tmp_path / "c.txt") in msg


def test_errors_exit_codes_and_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.dump"
    bad.write_text(DUMP.read_text().replace("ITEM: NUMBER OF ATOMS\n1024", "ITEM: NUMBER OF ATOMS\n1025"))
    msg = fails(capsys, 1, "info", bad)
    assert f"{bad}:" in msg and "1024 of the 1025" in msg
    assert "no such file" in fails(capsys, 1, "info", tmp_path / "missing.csv")
    assert "do not apply" in fails(capsys, 2, "info", DUMP, "--scale", "2")
    assert "unknown potential" in fails(capsys, 2, "info", DUMP, "--potential", "hertz")
    assert "frame 5" in fails(capsys, 1, "info", DUMP, "--frame", "5")
    assert "cannot tell the output format" in fails(capsys, 2, "convert", DUMP, tmp_path / "out.xyz")
    assert "does not write" in fails(capsys, 2, "convert", DUMP, tmp_path / "out.txt", "--to", "pegs")
    pk = io.read(DUMP)
    for ext in (".npz", ".data"):
        io.write(pk, tmp_path / ("p" + ext))
        assert "take no contacts" in fails(capsys, 2, "info", tmp_path / ("p" + ext), "--contacts", LOCAL)
    with pytest.raises(SystemExit) as e:  # argparse usage error
        main(["info"])
    assert e.value.code == 2 and "required: file" in capsys.readouterr().err
    with pytest.raises(gg.FormatError):
        main(["--debug", "info", str(bad)])


def test_convert_options_reach_the_writers(tmp_path, capsys):
    out = tmp_path / "p.data"
    assert main(["convert", str(DUMP), str(out), "--out-atom-style", "atomic"]) == 0
    assert "Atoms # atomic" in out.read_text()
    pk = io.read(out)
    np.testing.assert_array_equal(pk.positions, io.read(DUMP).positions)
    assert main(["convert", str(DUMP), str(tmp_path / "p.csv"), "--contacts", str(LOCAL),
                 "--contacts-out", str(tmp_path / "forces.csv")]) == 0
    assert (tmp_path / "forces.csv").read_text().splitlines()[2] == "i,j,fx,fy,px,py,sx,sy"


def test_entry_point_in_a_subprocess(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("# box 4 4\nid,x,y,radius\n1,1.0,nan,0.5\n")
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    r = subprocess.run([sys.executable, "-m", "granograph", "info", str(bad)], capture_output=True, text=True,
                       env=env, timeout=120)
    assert r.returncode == 1
    assert r.stderr.strip() == f"granograph: error: {bad}:3: column 'y': expected a finite number, got 'nan'"
