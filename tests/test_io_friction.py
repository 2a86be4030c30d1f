"""The friction coefficient through the readers: LAMMPS dump local and PeGS take ``mu``, CSV keeps it, and
``info --json --mu`` reports it with the frictional jammed check."""
import json
from pathlib import Path

import numpy as np
import pytest

import granograph as gg
from granograph import io
from granograph.cli import main
from test_io_pegs import balanced_patch, pegs_tables

GRANULAR = Path(__file__).parent / "data" / "lammps_granular"
COLUMNS = "fx=c_pl[3],fy=c_pl[4],ftx=c_pl[5],fty=c_pl[6]"


def _raw_ratios():
    """|f_t| / |f_n| of every contact of the granular run, straight from the dump local columns."""
    lines = (GRANULAR / "granular_contacts.dump").read_text().splitlines()
    first = max(k for k, line in enumerate(lines) if line.startswith("ITEM: ENTRIES")) + 1
    a = np.loadtxt(lines[first:])
    return np.hypot(a[:, 7], a[:, 8]) / np.hypot(a[:, 5], a[:, 6])


@pytest.mark.parametrize("mu", [0.3, 0.4, 0.47])
def test_lammps_granular_run_with_its_friction(mu):
    # the run used mu = 0.5 (gran/hooke/history); smaller values show which contacts a sliding rule would count
    net = io.read(GRANULAR / "granular.dump", contacts=GRANULAR / "granular_contacts.dump", columns=COLUMNS, mu=mu)
    assert net.mu == mu and net.frictional and net.n_contacts == _raw_ratios().size
    assert net.n_mobilised == int(np.count_nonzero(_raw_ratios() >= mu))
    nn, nc = net.n_nonrattlers, net.n_contacts
    assert net.jammed == (2 * nc - net.n_mobilised >= 3 * (nn - 1) + 2)


def test_mu_needs_the_contacts_file():
    with pytest.raises(gg.ValidationError, match="mu is the friction of the contact forces"):
        io.read(GRANULAR / "granular.dump", mu=0.5)
    with pytest.raises(gg.ValidationError, match="do not apply"):
        io.read(GRANULAR / "init.data", mu=0.5)
    with pytest.raises(gg.FormatError, match="mu must be finite and >= 0"):
        io.read(GRANULAR / "granular.dump", contacts=GRANULAR / "granular_contacts.dump", columns=COLUMNS, mu=-1)


def test_pegs_takes_mu(tmp_path):
    parts, adj = pegs_tables(*balanced_patch(tangential=0.15))
    (tmp_path / "c.txt").write_text(parts)
    (tmp_path / "a.txt").write_text(adj)
    plain = io.read_pegs(tmp_path / "c.txt", contacts=tmp_path / "a.txt")
    ratio = np.abs(plain.tangential_forces) / np.abs(plain.normal_forces)
    mu = float(np.median(ratio))
    net = io.read(tmp_path / "c.txt", contacts=tmp_path / "a.txt", mu=mu)
    assert plain.mu is None and plain.n_mobilised == 0
    assert net.mu == mu and net.n_mobilised == int(np.count_nonzero(ratio >= mu)) > 0
    with pytest.raises(gg.ValidationError, match="mu is the friction"):
        io.read_pegs(tmp_path / "c.txt", mu=0.5)


def test_csv_round_trip_keeps_mu(tmp_path):
    net = io.read(GRANULAR / "granular.dump", contacts=GRANULAR / "granular_contacts.dump", columns=COLUMNS, mu=0.4)
    io.write_csv(net, tmp_path / "g.csv")
    assert "# mu 0.4" in (tmp_path / "g.contacts.csv").read_text()
    back = io.read(tmp_path / "g.csv", contacts=tmp_path / "g.contacts.csv")
    assert back.mu == 0.4 and back.n_mobilised == net.n_mobilised == 2
    plain = io.read(GRANULAR / "granular.dump", contacts=GRANULAR / "granular_contacts.dump", columns=COLUMNS)
    io.write_csv(plain, tmp_path / "p.csv")
    assert "# mu" not in (tmp_path / "p.contacts.csv").read_text()
    assert io.read(tmp_path / "p.csv", contacts=tmp_path / "p.contacts.csv").mu is None
    text = (tmp_path / "g.contacts.csv").read_text().replace("# mu 0.4", "# mu lots")
    (tmp_path / "g.contacts.csv").write_text(text)
    with pytest.raises(gg.FormatError, match="mu: expected a number"):
        io.read(tmp_path / "g.csv", contacts=tmp_path / "g.contacts.csv")


def test_info_json_reports_mu(capsys):
    args = ["info", str(GRANULAR / "granular.dump"), "--contacts", str(GRANULAR / "granular_contacts.dump"),
            "--columns", COLUMNS, "--json"]
    assert main(args) == 0
    assert json.loads(capsys.readouterr().out)["mu"] is None
    assert main(args + ["--mu", "0.5"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["mu"] == 0.5 and info["jammed"] is True
    assert main(["info", str(GRANULAR / "granular.dump"), "--mu", "0.5"]) == 2
    assert "give the contacts file too" in capsys.readouterr().err
