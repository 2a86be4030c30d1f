"""Double-double packings through the files: npz keeps the low part, one-double formats degrade and say so."""
import json
import warnings

import numpy as np
import pytest

import granograph as gg
from granograph.cli import main
from test_precision import _lattice


@pytest.mark.parametrize("name, fmt", [("p.dump", "lammps-dump"), ("p.csv", "csv"), ("p.data", "lammps-data"),
                                       ("p.gsd", "gsd")])
def test_one_double_formats_write_hi_plus_lo_rounded_and_warn_once(tmp_path, name, fmt):
    if fmt == "gsd":
        pytest.importorskip("gsd")
    pk = _lattice(4, 4)
    rounded = pk.positions  # renormalised: the nearest double to hi + lo
    path = tmp_path / name
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gg.io.write(pk, path)
    precision = [w for w in caught if issubclass(w.category, gg.PrecisionWarning)]
    assert len(precision) == 1 and "float64" in str(precision[0].message)
    back = gg.io.read(path, format=fmt, **({"type_radius": {1: 0.5}} if fmt == "lammps-data" else {}))
    assert back.precision == "float64" and back.positions_lo is None
    assert np.array_equal(back.positions, rounded)


def test_float64_packings_write_without_a_warning(tmp_path):
    pk = gg.Packing(_lattice(4, 4).positions, np.full(16, 0.5), _lattice(4, 4).box)
    with warnings.catch_warnings():
        warnings.simplefilter("error", gg.PrecisionWarning)
        gg.io.write(pk, tmp_path / "p.dump")


def test_npz_and_info_report_the_precision(tmp_path, capsys):
    pk = _lattice(4, 4)
    gg.io.write(pk, tmp_path / "p.npz")
    back = gg.io.read(tmp_path / "p.npz")
    assert back == pk and back.positions_lo.tobytes() == pk.positions_lo.tobytes()
    assert main(["info", str(tmp_path / "p.npz"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["precision"] == "double-double"
    gg.Packing(pk.positions, pk.radii, pk.box, metadata=pk.metadata).save(tmp_path / "f.npz")
    assert main(["info", str(tmp_path / "f.npz"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["precision"] == "float64"
