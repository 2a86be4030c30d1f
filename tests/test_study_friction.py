"""The stress-ensemble study with friction (issue 25, part 5): ``reproduce_friction`` and
``granograph reproduce --friction`` end to end on a tiny scale, one group per friction coefficient, the
jamming-point fits, resuming, and the table column ``mu``."""
import json
import math
import os

import numpy as np
import pytest

import granograph as gg
from granograph.cli import main
from granograph.study import FRICTION_FIGURES, FrictionScale, jamming_points, reproduce_friction
from granograph.study import friction_scales
from granograph.study.friction_report import _line_fit

TINY = FrictionScale(n=(96,), mus=(0.0, 0.5), count=4, pressure_range=(2e-3, 1e-2), m=(8,), compress_steps=4000,
                     tail_stages=6, frictionless_steps=1000)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("friction")
    return out, reproduce_friction(TINY, out, progress=False)


def test_one_group_per_friction_coefficient(run):
    out, res = run
    groups = res["analysis"]["groups"]
    labels = sorted(g["group"] for g in groups)
    assert labels == ["frictional-jam N=96 linear-spring", "frictional-jam N=96 linear-spring mu=0.5"]
    for g in groups:  # near-jamming groups span the pressures (no phi in the key): b is fitted
        assert g["n_packings"] == 4 and isinstance(g["phi"], list) and "b" in g
    ens = gg.open_ensemble(os.path.join(out, "ensembles", "fric-mu0.5-N96"))
    assert np.all(ens.table["mu"] == 0.5)
    ref = gg.open_ensemble(os.path.join(out, "ensembles", "fric-mu0-N96"))
    assert np.isnan(ref.table["mu"]).all()  # mu = 0: frictionless networks


def test_jamming_points_and_the_report(run):
    out, res = run
    points = {p["mu"]: p for p in res["jamming"]}
    assert set(points) == {0.0, 0.5}
    ref, fric = points[0.0], points[0.5]
    assert ref["used"] == fric["used"] == 4 and ref["z_iso"] == 4.0
    # friction lowers the jamming point: z towards 3, phi below the frictionless one
    assert fric["z_j"] < ref["z_j"] and fric["phi_j"] < ref["phi_j"]
    assert 3.0 <= fric["z_iso"] < 4.0 and fric["pressure"][0] >= 2e-3 * 0.9
    with open(os.path.join(out, "results.json")) as fh:
        disk = json.load(fh)
    assert disk["parameters"]["mus"] == [0.0, 0.5] and len(disk["statistics"]) == 2
    report = open(os.path.join(out, "report.md")).read()
    for text in ("Jamming point of each friction coefficient", "What agrees and what does not", "Does b hold?",
                 "Shundyak", "Silbert"):
        assert text in report
    for kind in FRICTION_FIGURES:
        assert os.path.getsize(os.path.join(out, "figures", f"{kind}.png")) > 10_000, kind


def test_a_rerun_resumes_without_making_packings(run, tmp_path):
    out, res = run
    again = reproduce_friction(TINY, out, progress=False)
    assert all(v["made"] == 0 for v in again["generation"].values())
    assert again["jamming"] == res["jamming"]


def test_the_cli_runs_the_study_with_friction(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(friction_scales.FRICTION_SCALES, "quick", TINY)
    out = tmp_path / "cli"
    assert main(["reproduce", "--friction", "--scale", "quick", "-o", str(out), "--workers", "1", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "mu = 0.5" in text and "phi_J" in text and os.path.exists(out / "report.md")


def test_a_friction_only_scale_is_refused_without_friction(capsys):
    assert main(["reproduce", "--scale", "medium", "-o", "unused"]) != 0
    assert "--friction" in capsys.readouterr().err


def test_line_fit_recovers_a_line_and_its_errors():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.0, 40)
    hits = 0
    for _ in range(400):
        y = 0.84 + 0.5 * t + rng.normal(0.0, 0.01, t.size)
        y0, e0, c, ec = _line_fit(t, y)
        hits += abs(y0 - 0.84) <= e0
        assert abs(c - 0.5) < 6 * ec
    assert 0.6 <= hits / 400 <= 0.76  # the error bar covers about 68 %
    assert all(math.isnan(v) for v in _line_fit([1.0, 2.0], [1.0, 2.0]))


def test_scales_are_checked():
    with pytest.raises(gg.ValidationError, match="pressure_range"):
        FrictionScale(n=(64,), mus=(0.5,), count=2, pressure_range=(1e-2, 1e-3), m=(8,))
    with pytest.raises(gg.ValidationError, match="mus"):
        FrictionScale(n=(64,), mus=(-0.5,), count=2, pressure_range=(1e-3, 1e-2), m=(8,))
    with pytest.raises(gg.ValidationError, match="scale"):
        reproduce_friction("huge", "unused")
    assert jamming_points  # exported
