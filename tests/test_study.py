"""The study: every figure drawn from a small ensemble (what is on the axes), reproduce end to end, the plot CLI."""
import json
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import granograph as gg  # noqa: E402
from granograph.cli import main  # noqa: E402
from granograph.study import FIGURES, STUDY, Scale, delta_alpha_across_m, draw, reproduce  # noqa: E402
from granograph._provenance import machine  # noqa: E402

TINY = Scale(n=(128,), jam_count=8, gamma_range=(1e-4, 1e-3), phis=(0.9, 0.95), phi_count=3, m=(6, 12), seed=3)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    res = reproduce(TINY, out, workers=1, progress=False)
    return out, res


@pytest.fixture(scope="module")
def analysis(run):
    return gg.study.load_analysis(run[0])


def _artist(ax, gid):
    return next(a for a in ax.get_children() if a.get_gid() == gid)


def test_reproduce_writes_results_report_and_figures(run):
    out, res = run
    on_disk = json.loads((out / "results.json").read_text())
    assert on_disk["study"] == STUDY and on_disk["parameters"]["m"] == [6, 12]
    assert {g["m"] for g in on_disk["analysis"]["groups"]} == {6, 12}
    quantities = [r["quantity"] for r in on_disk["comparison"]]
    assert "a near jamming (m = 6)" in quantities and "a at phi = 0.95 (m = 12)" in quantities
    assert "<z> at phi = 0.95" in quantities and "b in alpha = C + b N'/Gamma_N (m = 6)" in quantities
    for kind in FIGURES:
        assert (out / "figures" / f"{kind}.png").stat().st_size > 1000, kind
        assert (out / "figures" / f"{kind}.pdf").stat().st_size > 1000, kind
    report = (out / "report.md").read_text()
    assert "| a at phi = 0.95 (m = 6) | 5.75 |" in report and "![ratio_test](figures/ratio_test.png)" in report
    assert "granograph" in on_disk["versions"] and on_disk["seconds"] > 0
    # resumable: a second run makes no packing again and gives the same numbers
    again = reproduce(TINY, out, workers=1, progress=False)
    assert again["comparison"] == res["comparison"]


def test_height_map_and_graph_figures(analysis):
    fig = draw("height_map", analysis)
    ax = fig.axes[0]
    assert ax.get_xlabel() and _artist(ax, "heights") is not None and _artist(ax, "cluster") is not None
    plt.close(fig)
    for kind in ("force_chains", "force_tiling"):
        fig = draw(kind, analysis)
        ax = fig.axes[0]
        assert ax.collections and ax.get_xlabel() and "Gamma_N" in ax.get_title()
        plt.close(fig)


def test_distribution_ratio_and_rescaling_figures(analysis):
    fig = draw("distributions", analysis)
    ax = fig.axes[0]
    assert ax.get_xscale() == ax.get_yscale() == "log" and len(ax.get_lines()) == 6
    assert "Gamma_m" in ax.get_xlabel()
    plt.close(fig)
    fig = draw("ratio_test", analysis)
    ax = fig.axes[0]
    assert len(ax.containers) >= 1 and "r_{pq}" in ax.get_ylabel()
    # each pair's fitted line goes through the origin
    fits = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2]
    assert fits and all(abs(ln.get_ydata()[0]) < 1e-12 for ln in fits if ln.get_xdata()[0] == 0)
    plt.close(fig)
    fig = draw("rescaled", analysis)
    assert fig.axes[0].get_yscale() == "log" and len(fig.axes[0].get_lines()) >= 2
    plt.close(fig)


def test_collapse_alpha_and_a_z_figures(analysis):
    fig = draw("collapse", analysis)
    assert len([a for a in fig.axes if a.get_xlabel()]) == 2  # near jamming and phi = 0.95 (plus a colour bar)
    for ax in fig.axes:
        if ax.get_xlabel().startswith("$x"):
            assert ax.get_yscale() == "log" and any("gamma law" in (ln.get_label() or "") for ln in ax.get_lines())
    plt.close(fig)
    fig = draw("alpha_gamma", analysis)
    jam = [g for g in analysis.groups if g.key[0] == "jam"]
    assert len(fig.axes) == len(jam) == 2
    for ax, g in zip(fig.axes, jam):
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
        line = [ln for ln in ax.get_lines() if "b$" in ln.get_label() or "b =" in ln.get_label() or "$b$" in ln.get_label()]
        assert line, [ln.get_label() for ln in ax.get_lines()]
        x, y = line[0].get_data()
        assert np.allclose(y, g.C + g.b * np.mean(g.n_nonrattlers) / x)
    plt.close(fig)
    fig = draw("a_z", analysis)
    ax = fig.axes[0]
    assert len(ax.containers) == 2 and ax.get_xlabel() == r"$\langle z \rangle$"
    zs = sorted({round(g.z, 9) for g in analysis.groups})
    lo, hi = ax.get_xlim()
    assert lo <= zs[0] and hi >= zs[-1]
    plt.close(fig)


def test_delta_alpha_across_m_is_reported(analysis):
    rows = delta_alpha_across_m(analysis)
    jam = [r for r in rows if r["group"].startswith("jam")]
    assert jam and jam[0]["m1"] == 6 and jam[0]["m2"] == 12 and jam[0]["n_pairs"] >= 3
    assert math.isfinite(jam[0]["chi2_dof"])


def test_bad_arguments(analysis, tmp_path):
    with pytest.raises(gg.ValidationError, match="unknown figure"):
        draw("pie", analysis)
    with pytest.raises(gg.ValidationError, match="scale"):
        reproduce("huge", tmp_path)


def test_plot_cli(run, tmp_path, capsys):
    out = tmp_path / "a_z.png"
    assert main(["plot", "a_z", str(run[0]), "-o", str(out)]) == 0
    assert out.stat().st_size > 1000
    with pytest.raises(SystemExit) as exc:
        main(["plot", "pie", str(run[0]), "-o", str(out)])
    assert exc.value.code == 2
    assert main(["plot", "a_z", str(tmp_path / "missing"), "-o", str(out)]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_reproduce_records_its_calibrated_estimate(run):
    out, res = run
    est = json.loads((out / "results.json").read_text())["estimate"]
    assert est["calibration"]["n"] == 128 and est["calibration"]["jam_seconds"] > 0  # TINY's N, below 256
    assert est["expected_seconds"] > 10 and set(est["left_after"]) == {name for name, *_ in TINY.jobs()}
    assert json.loads((out / "calibration.json").read_text())["machine"] == est["calibration"]["machine"]
    assert res["estimate"]["calibration_reused"] is False


class _Stop(Exception):
    pass


def _estimate_line(monkeypatch, tmp_path, jam_seconds, calls):
    def fake_calibrate(scale, n=None):
        calls.append(scale)
        return gg.study.Calibration(128, jam_seconds, jam_seconds / 10, 0.5, machine())

    def stop(*args, **kwargs):
        raise _Stop

    monkeypatch.setattr(gg.study, "calibrate", fake_calibrate)
    monkeypatch.setattr(gg.generate, "make_ensemble", stop)
    lines = []
    with pytest.raises(_Stop):
        reproduce(TINY, tmp_path, workers=1, log=lines.append)
    return lines[0]


def test_the_expected_run_time_comes_from_the_calibration(monkeypatch, tmp_path):
    calls = []
    line = _estimate_line(monkeypatch, tmp_path / "a", 100.0, calls)
    # 8 jammed packings of 100 s and 6 fixed-phi ones of 10 s at N = 128, the analysis, the fits and figures
    cal = gg.study.Calibration(128, 100.0, 10.0, 0.5, {})
    assert abs(TINY.expected_seconds(1, cal) - 860 - 14 * 0.04 * 0.125 * 2 - (10 + 0.3 * 3 * 2)) < 1e-9
    assert f"expected run time about {TINY.expected_seconds(1, cal) / 60:.1f} min with 1 worker(s)" in line
    assert "(calibrated: jam 1e+02 s, fixed-phi 10 s a packing at N = 128 on this machine, measured in 0.5 s" in line
    twice = _estimate_line(monkeypatch, tmp_path / "b", 200.0, calls)
    assert f"about {TINY.expected_seconds(1, gg.study.Calibration(128, 200.0, 20.0, 0.5, {})) / 60:.1f} min" in twice
    assert len(calls) == 2
    # a resumed run on the same machine reuses the recorded calibration; another machine's is measured again
    assert "recorded by an earlier run" in _estimate_line(monkeypatch, tmp_path / "a", 100.0, calls)
    assert len(calls) == 2
    rec = json.loads((tmp_path / "a" / "calibration.json").read_text())
    rec["machine"]["host"] = "elsewhere"
    (tmp_path / "a" / "calibration.json").write_text(json.dumps(rec))
    assert "measured in" in _estimate_line(monkeypatch, tmp_path / "a", 100.0, calls) and len(calls) == 3


def test_expected_seconds_without_a_calibration_is_the_fixed_model():
    sc = gg.study.SCALES["paper"]
    assert 80 * 60 < sc.expected_seconds(1) < 95 * 60  # the per-packing costs measured on a 2-core VM
    fast = gg.study.Calibration(1024, 3.0, 0.5, 1.0, {})
    # the same per-packing costs; the fits and figures: 60 s flat, or 10 s and 0.3 s a group when calibrated
    assert sc.expected_seconds(1, fast) - (10 + 0.3 * 16 * 3) == pytest.approx(sc.expected_seconds(1) - 60)
