"""The study: every figure drawn from a small ensemble (what is on the axes), reproduce end to end, the plot CLI."""
import json
import math
import os
import subprocess
import sys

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
    assert main(["plot", "pie", str(run[0]), "-o", str(out)]) == 2  # bad usage: exit 2, one line naming the kinds
    assert "KIND one of height_map" in capsys.readouterr().err
    assert main(["plot", str(run[0]), "--kind", "a_z", "-o", str(out)]) == 0
    assert main(["plot", "a_z", str(tmp_path / "missing"), "-o", str(out)]) == 2
    assert "no such folder" in capsys.readouterr().err


ONE_PANEL = tuple(k for k in FIGURES if k not in ("collapse", "alpha_gamma"))


@pytest.mark.parametrize("kind", ONE_PANEL)
def test_a_one_panel_figure_draws_into_the_axes_it_is_given(analysis, kind):
    # an Axes of a Figure that pyplot never sees: no backend, no pyplot figure
    from matplotlib.figure import Figure

    open_before = plt.get_fignums()
    fig = Figure()
    ax = fig.add_subplot()
    assert draw(kind, analysis, ax=ax) is fig
    drawn = ax.collections + ax.lines + ax.patches
    assert fig.axes[0] is ax and drawn and all(a.axes is ax for a in drawn) and ax.get_title()
    assert plt.get_fignums() == open_before


def test_a_multi_panel_figure_draws_into_the_figure_it_is_given(analysis):
    from matplotlib.figure import Figure

    open_before = plt.get_fignums()
    for kind in ("collapse", "alpha_gamma"):
        fig = Figure(figsize=(12, 5))
        assert draw(kind, analysis, fig=fig) is fig
        panels = [a for a in fig.axes if a.get_label() != "<colorbar>"]
        assert panels and all(a.get_title() for a in panels)
        left, right = Figure().subfigures(1, 2)
        assert draw(kind, analysis, fig=right) is right and len(right.axes) == len(fig.axes) and not left.axes
        with pytest.raises(gg.ValidationError, match="pass fig"):
            draw(kind, analysis, ax=Figure().add_subplot())
    one = Figure()
    assert draw("a_z", analysis, fig=one) is one and len(one.axes) == 1
    with pytest.raises(gg.ValidationError, match="not both"):
        draw("a_z", analysis, ax=one.axes[0], fig=one)
    assert plt.get_fignums() == open_before


def test_drawing_and_saving_leave_the_backend_alone(run, tmp_path):
    # a user's backend (svg, set as a user would) stays: draw, save_figure and draw_all never call matplotlib.use
    code = "\n".join([
        "import sys, matplotlib",
        "from granograph import study",
        "assert matplotlib.get_backend() == 'svg'",
        "matplotlib.use = lambda *a, **k: sys.exit('matplotlib.use called')",
        f"a = study.load_analysis({str(run[0])!r})",
        "study.draw('a_z', a)",
        f"study.save_figure('ratio_test', a, {str(tmp_path / 'r.png')!r})",
        f"study.draw_all(a, {str(tmp_path / 'figs')!r}, kinds=('force_chains', 'collapse'), formats=('png',))",
        "import matplotlib.pyplot as plt",
        "print(matplotlib.get_backend(), len(plt.get_fignums()))",  # only draw's figure is pyplot's
    ])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "MPLBACKEND": "svg"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["svg", "1"]
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["collapse.png", "force_chains.png"]


def test_the_cli_picks_agg_before_pyplot_and_only_for_figures(tmp_path):
    code = "\n".join([
        "import sys",
        "from granograph.cli import main",
        f"assert main(['info', {str(tmp_path / 'missing.npz')!r}]) == 1",
        "print('matplotlib' in sys.modules)",  # a command without figures does not even import matplotlib
        f"assert main(['plot', 'a_z', {str(tmp_path / 'missing')!r}, '-o', 'x.png']) == 2",
        "import matplotlib",
        "print(matplotlib.get_backend().lower())",
    ])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "MPLBACKEND": "svg"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "agg"]


def test_reproduce_leaves_no_temporary_file(run):
    out = run[0]
    assert not [p for p in out.rglob("*") if p.name.startswith(".tmp-") or p.name.endswith(".tmp")]


class _FullDisk:
    """A file whose first write stores half its text, then fails as a full disk does."""

    def __init__(self, fh):
        self.fh = fh

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fh.close()

    def write(self, text):
        self.fh.write(text[: max(1, len(text) // 2)])
        self.fh.flush()
        raise OSError(28, "No space left on device")


def _disk_full_at(monkeypatch, nth):
    """The ``nth`` file opened by granograph's atomic writer fills the disk half way."""
    real, opened = os.fdopen, []

    def fdopen(fd, *args, **kwargs):
        opened.append(fd)
        fh = real(fd, *args, **kwargs)
        return _FullDisk(fh) if len(opened) == nth else fh

    from granograph import _atomic

    monkeypatch.setattr(_atomic.os, "fdopen", fdopen)


def test_results_and_report_are_replaced_atomically(tmp_path, monkeypatch):
    old = {"results.json": b'{\n "a": 1.0\n}', "report.md": b"# old report\n"}
    gg.study.report._write_results(tmp_path, {"a": 1.0}, "# old report\n")
    assert {p: (tmp_path / p).read_bytes() for p in old} == old
    new_result, new_report = {"a": 2.0, "b": [3.0] * 100}, "# new report\n" * 100
    # results.json fails half way: both files stay as they were, no partial file is left beside them
    with monkeypatch.context() as mp:
        _disk_full_at(mp, 1)
        with pytest.raises(OSError, match="No space"):
            gg.study.report._write_results(tmp_path, new_result, new_report)
    assert {p: (tmp_path / p).read_bytes() for p in old} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md", "results.json"]
    # report.md fails half way: the old report stays whole (results.json, written first, is the new one)
    with monkeypatch.context() as mp:
        _disk_full_at(mp, 2)
        with pytest.raises(OSError, match="No space"):
            gg.study.report._write_results(tmp_path, new_result, new_report)
    assert (tmp_path / "report.md").read_bytes() == old["report.md"]
    assert json.loads((tmp_path / "results.json").read_text()) == new_result
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md", "results.json"]
    gg.study.report._write_results(tmp_path, new_result, new_report)
    assert (tmp_path / "report.md").read_text() == new_report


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

    monkeypatch.setattr(gg.study.calibration, "calibrate", fake_calibrate)  # where reproduce reads it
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
