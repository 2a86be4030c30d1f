"""``granograph analyze``: the table, --json keys, -o tables, and one-line errors."""
import json

import pytest

import granograph as gg
from granograph.cli import main


@pytest.fixture(scope="module")
def ens(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli-ens")
    gg.make_ensemble("fixed-phi", 3, d, seed=3, n=128, phi=0.93)
    return d


def test_json_object_has_the_documented_keys(ens, capsys, tmp_path):
    assert main(["analyze", str(ens), "--m", "8", "16", "--json", "-o", str(tmp_path / "out"), "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["packings"]) >= {"used", "skipped", "reasons"} and out["packings"]["used"] == 3
    assert [g["m"] for g in out["groups"]] == [8, 16]
    for g in out["groups"]:
        assert {"phi", "z", "m", "a", "a_err", "gof", "n_packings"} <= set(g)
        assert g["n_packings"] == 3 and g["phi"] == pytest.approx(0.93)
    assert "non-rattlers" in out["x"]
    assert json.loads((tmp_path / "out" / "results.json").read_text()) == out
    for name in ("packings.csv", "alphas.csv", "pairs.csv", "histograms.csv"):
        assert (tmp_path / "out" / name).stat().st_size > 0


def test_table_names_the_groups_and_the_skips(ens, capsys):
    assert main(["analyze", str(ens), "--m", "8", "--quiet", "--method", "disjoint", "--boundary", "full"]) == 0
    text = capsys.readouterr().out
    assert "fixed-phi N=128 phi=0.93" in text and "packings: 3 used, 0 skipped" in text and "non-rattlers" in text


@pytest.mark.parametrize("argv, code, word", [
    (["analyze", "/nonexistent/folder"], 2, "no such folder"),
    (["analyze", "{ens}", "--m", "0"], 2, "m must be"),
    (["analyze", "{ens}", "--workers", "0"], 2, "workers"),
    (["analyze", "{ens}", "--method", "window"], 2, "invalid choice"),
])
def test_errors_are_one_line(ens, capsys, argv, code, word):
    argv = [a.format(ens=ens) for a in argv]
    if "window" in argv:  # argparse rejects the choice itself
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == code
    else:
        assert main(argv) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and word in err, err
