"""The stress-ensemble study in one call: :func:`reproduce` (``granograph reproduce``) and its figures.

:func:`reproduce` generates a near-jamming ensemble with the jamming protocol
over a range of Gamma_N and compressed ensembles at fixed phi, analyses them
(:func:`granograph.analyze`), draws the field's standard figures
(:func:`draw`, one per name of :data:`FIGURES`) as PNG and PDF, and writes
``results.json`` (every fitted number with its error, beside the study's)
and ``report.md``. Generation is resumable: a killed run picks up the
packings it had not finished.

Layout of the output folder::

    OUT/ensembles/jam-N512/packing-00000.npz ...   near jamming, Gamma_N log-spaced
    OUT/ensembles/phi0.95-N512/...                  fixed phi
    OUT/analysis/{results.json, packings.csv, alphas.csv, pairs.csv, histograms.csv}
    OUT/figures/{height_map, force_chains, ...}.{png, pdf}
    OUT/results.json, OUT/report.md
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np

from . import stats
from ._atomic import atomic_open
from ._parallel import check_engine, engine
from ._progress import format_seconds
from ._provenance import library_versions, machine
from .analysis import Analysis, analyze, format_table, group_bins
from .errors import ClosureWarning, ConvergenceError, InsufficientDataError, ValidationError

__all__ = ["reproduce", "draw", "draw_all", "save_figure", "load_analysis", "delta_alpha_across_m", "SCALES",
           "FIGURES", "STUDY", "Scale", "Calibration", "calibrate"]


#: Grains of the calibration packings of :func:`calibrate` (the scale's smallest N when that is smaller).
CALIBRATION_N = 256
#: Seconds per jammed packing grow as N^JAM_EXPONENT (the bisection's re-minimizations slow down with N).
#: The timings it was fitted to: docs/tutorial.md ("Where the cost model's numbers come from").
JAM_EXPONENT = 2.2
#: Seconds per fixed-phi packing (one minimization) grow as N^FIXED_PHI_EXPONENT (fitted as JAM_EXPONENT).
FIXED_PHI_EXPONENT = 1.5
#: File in reproduce's output folder that keeps the calibration of the machine that ran it.
CALIBRATION_FILE = "calibration.json"


@dataclass(frozen=True)
class Calibration:
    """Measured seconds per packing of a scale's two protocols at a small N on one machine (:func:`calibrate`).

    ``jam_seconds`` is the mean over jammed packings at the low, middle
    (geometric) and high target Gamma_N of the scale's range (a failed one
    counts with the time it took); ``fixed_phi_seconds`` the mean over one
    packing at each of the scale's phi; ``seconds`` what the calibration took
    in all, loading the compiled kernels included; ``machine`` names the
    machine (host, CPU, core count) and the granograph version.
    """

    n: int
    jam_seconds: float
    fixed_phi_seconds: float
    seconds: float
    machine: dict

    def to_dict(self) -> dict:
        return {"n": self.n, "jam_seconds": self.jam_seconds, "fixed_phi_seconds": self.fixed_phi_seconds,
                "seconds": self.seconds, "machine": dict(self.machine)}

    @classmethod
    def from_dict(cls, d: dict) -> "Calibration":
        return cls(int(d["n"]), float(d["jam_seconds"]), float(d["fixed_phi_seconds"]), float(d["seconds"]),
                   dict(d["machine"]))

    def describe(self) -> str:
        """``"jam 0.26 s, fixed-phi 0.015 s a packing at N = 256"``."""
        return (f"jam {self.jam_seconds:.2g} s, fixed-phi {self.fixed_phi_seconds:.2g} s a packing at "
                f"N = {self.n}")


@dataclass(frozen=True)
class Scale:
    """The ensembles of one scale of :func:`reproduce`."""

    n: tuple            # system sizes N
    jam_count: int      # near-jamming packings per N, Gamma_N log-spaced over gamma_range
    gamma_range: tuple  # (lo, hi) of the target Gamma_N
    phis: tuple         # fixed packing fractions
    phi_count: int      # packings per (phi, N)
    m: tuple            # cluster sizes
    seed: int = 2015

    def jobs(self) -> list:
        """``(name, protocol, count, n, params)`` of every ensemble, in the order :func:`reproduce` makes them."""
        out = []
        for n in self.n:
            out.append((f"jam-N{n}", "jam", self.jam_count, n, dict(target_gamma=self.gamma_range)))
            out += [(f"phi{phi:g}-N{n}", "fixed-phi", self.phi_count, n, dict(phi=phi)) for phi in self.phis]
        return out

    def packing_seconds(self, protocol: str, n: int, calibration: Calibration | None = None) -> float:
        """Expected seconds to make one packing of ``protocol`` at ``n`` grains, in one process.

        With a :class:`Calibration`: its measured cost at its N scaled by
        ``(n / N_cal)^x`` (x = :data:`JAM_EXPONENT` or
        :data:`FIXED_PHI_EXPONENT`). Without: a fixed model, 3 s a jammed
        packing and 0.5 s a fixed-phi one at N = 1024, scaled the same way
        (the timings behind it: docs/tutorial.md; only a calibration speaks
        for the machine at hand).
        """
        if protocol == "jam":
            base, n0, x = (3.0, 1024, JAM_EXPONENT) if calibration is None else \
                (calibration.jam_seconds, calibration.n, JAM_EXPONENT)
        else:
            base, n0, x = (0.5, 1024, FIXED_PHI_EXPONENT) if calibration is None else \
                (calibration.fixed_phi_seconds, calibration.n, FIXED_PHI_EXPONENT)
        return base * (n / n0) ** x

    def expected_seconds(self, workers: int, calibration: Calibration | None = None, todo: dict | None = None
                         ) -> float:
        """Expected wall time with ``workers`` processes.

        Generation: :meth:`packing_seconds` of every packing (only the
        ``todo[name]`` packings still to make of an ensemble, when given);
        the analysis at 0.04 s per packing and m at N = 1024, growing as N;
        both divided among ``min(workers, cores)``. Then the fits and the
        figures, which run in this process: 10 s and 0.3 s per (ensemble, m)
        group with a calibration, a flat 60 s without. Where these numbers
        come from: docs/tutorial.md ("Where the cost model's numbers come
        from").
        """
        gen = ana = 0.0
        jobs = self.jobs()
        for name, protocol, count, n, _ in jobs:
            made = count if todo is None else todo.get(name, count)
            gen += made * self.packing_seconds(protocol, n, calibration)
            ana += count * 0.04 * (n / 1024) * len(self.m)
        rest = 60.0 if calibration is None else 10.0 + 0.3 * len(jobs) * len(self.m)
        return (gen + ana) / max(1, min(workers, os.cpu_count() or 1)) + rest


def calibrate(scale: Scale, n: int | None = None) -> Calibration:
    """Time a few small packings of ``scale``'s protocols on this machine, for :meth:`Scale.expected_seconds`.

    One packing of each protocol at N = 16 first loads the compiled kernels
    (not timed); then three jammed packings at N = ``n`` (default
    :data:`CALIBRATION_N`, or the scale's smallest N if smaller), one at
    each of the low, middle and high target Gamma_N, and one fixed-phi
    packing at each of the scale's phi.
    """
    from .generate import fixed_phi, jam, member_seed

    n = min(CALIBRATION_N, min(scale.n)) if n is None else int(n)
    t0 = time.monotonic()
    fixed_phi(16, 0.9, rng=0)
    jam(16, target_gamma=1e-3, rng=0)
    lo, hi = scale.gamma_range
    targets = (lo, math.sqrt(lo * hi), hi)
    t = time.monotonic()
    for k, g in enumerate(targets):
        try:
            jam(n, target_gamma=g, rng=member_seed(scale.seed, k))
        except ConvergenceError:  # its time counts: failures are part of the cost
            pass
    t_jam = (time.monotonic() - t) / len(targets)
    t = time.monotonic()
    for k, phi in enumerate(scale.phis):
        try:
            fixed_phi(n, phi, rng=member_seed(scale.seed, k))
        except ConvergenceError:
            pass
    t_phi = (time.monotonic() - t) / max(1, len(scale.phis))
    return Calibration(n, t_jam, t_phi, time.monotonic() - t0, machine())


def _calibration(sc: Scale, out_dir: str):
    """``(calibration, reused)``: the one recorded in ``out_dir`` when this machine made it, else a new one."""
    path = os.path.join(out_dir, CALIBRATION_FILE)
    want = {"n": min(CALIBRATION_N, min(sc.n)), "gamma_range": list(sc.gamma_range), "phis": list(sc.phis)}
    try:
        with open(path) as fh:
            rec = json.load(fh)
        cal = Calibration.from_dict(rec)
        if rec.get("scale") == want and cal.machine == machine():
            return cal, True
    except (OSError, ValueError, KeyError, TypeError):
        pass
    cal = calibrate(sc)
    os.makedirs(out_dir, exist_ok=True)
    with atomic_open(path, "w") as fh:
        json.dump({**cal.to_dict(), "scale": want}, fh, indent=1)
    return cal, False


def _todo(d: str, count: int) -> int:
    """Packings of an ensemble folder still to make (files missing; a corrupt file counts as made)."""
    from .generate.ensemble import member_path

    return sum(not os.path.exists(member_path(d, k, count)) for k in range(count))


#: The scales of ``granograph reproduce --scale``.
SCALES = {
    "quick": Scale(n=(512,), jam_count=24, gamma_range=(1e-5, 1e-3), phis=(0.86, 0.88, 0.90, 0.925, 0.95, 1.0),
                   phi_count=6, m=(8, 24)),
    "paper": Scale(n=(1024, 4096), jam_count=64, gamma_range=(1e-5, 1e-3),
                   phis=(0.85, 0.875, 0.90, 0.925, 0.95, 0.975, 1.0), phi_count=24, m=(8, 24, 128)),
}

#: The reference study's numbers (Wu & Teitel 2015, bidisperse soft disks; DESIGN §7).
STUDY = {"a_jamming": 2.0, "a_phi095": 5.75, "z_phi095": 5.207, "b": 2.0}

#: Figure names of :func:`draw` and ``granograph plot KIND``.
FIGURES = ("height_map", "force_chains", "force_tiling", "distributions", "ratio_test", "rescaled", "collapse",
           "alpha_gamma", "a_z")


def _groups(analysis: Analysis, protocol=None, m=None):
    return [g for g in analysis.groups if (protocol is None or g.key[0] == protocol) and (m is None or g.m == m)]


def _jam_group(analysis, m=None):
    gs = [g for g in _groups(analysis, "jam", m) if g.n_packings > 1]
    if not gs:
        raise InsufficientDataError("no near-jamming (jam) group with two or more packings")
    return max(gs, key=lambda g: (g.n_packings, -g.m))


def _phi_group(analysis, phi=0.95, m=None):
    gs = [g for g in analysis.groups if g.key[0] != "jam" and (m is None or g.m == m)]
    if not gs:
        raise InsufficientDataError("no fixed-phi group")
    return min(gs, key=lambda g: (abs(g.phi - phi), g.m, -g.n_packings))


def _chain(analysis, row):
    from .heights import height_field
    from .voids import void_graph

    net = analysis.ensemble.network(row)
    voids = void_graph(net)
    with warnings.catch_warnings():  # near jamming the closure error is reported as the group's closure_error_max
        warnings.simplefilter("ignore", ClosureWarning)
        return net, voids, height_field(voids)


def _central_cluster(net, voids, m):
    from .clusters import sample_clusters

    pk = net.packing
    centre = np.asarray(pk.box.origin) + 0.5 * np.asarray(pk.box.lengths)
    d = np.linalg.norm(pk.positions - centre, axis=1)
    d[net.rattlers] = np.inf
    return sample_clusters(voids, m, seeds=[int(np.argmin(d))])[0]


def _pairs_to_show(g, count=3):
    """Up to ``count`` pairs of neighbours in Gamma_N from the middle of the group (one scale on one axis)."""
    if g.pairs.shape[0] == 0:
        raise InsufficientDataError(f"group {g.label} m={g.m} has no overlapping pair")
    rank = np.empty(g.gamma_n.size, np.int64)
    rank[np.argsort(g.gamma_n / g.n_nonrattlers, kind="stable")] = np.arange(g.gamma_n.size)
    centre = np.abs(rank[g.pairs].mean(axis=1) - (g.gamma_n.size - 1) / 2)
    # nearest neighbours first, then the pairs nearest the middle of the range
    order = np.lexsort((centre, np.abs(np.diff(rank[g.pairs], axis=1)[:, 0])))
    return [tuple(g.pairs[k]) for k in order[:count]]


def _pair_tests(analysis, g):
    s = analysis.samples[g.m]
    where = {int(r): k for k, r in enumerate(s.packings)}
    out = []
    for p, q in _pairs_to_show(g):
        kp, kq = where[int(g.rows[p])], where[int(g.rows[q])]
        gp, gq = s.gamma_of(kp), s.gamma_of(kq)
        edges = stats.shared_bins([gp, gq], bins=30)
        rt = stats.ratio_test(gp, gq, edges, blocks_p=s.blocks_of(kp), blocks_q=s.blocks_of(kq), rng=0)
        tilt = stats.delta_alpha_tilt(gp, gq, blocks_p=s.blocks_of(kp), blocks_q=s.blocks_of(kq))
        rs = stats.rescaling_test(gp, gq, edges, delta_alpha=tilt.delta_alpha)
        label = rf"$\Gamma_N$ {g.gamma_n[p]:.2g} / {g.gamma_n[q]:.2g}"
        out.append((rt, rs, label))
    return out


# the kinds of draw with one panel per group, side by side (drawn into a Figure, not into one Axes)
_MULTI_PANEL = ("collapse", "alpha_gamma")


def _pyplot_figure(figsize):
    """A new figure managed by pyplot (``plt.show()`` shows it), on whatever backend the caller's pyplot uses."""
    import matplotlib.pyplot as plt

    return plt.figure(figsize=figsize)


def _detached_figure(figsize):
    """A new figure that pyplot does not know: enough to save to a file, with no backend involved."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def draw(kind: str, analysis: Analysis, ax=None, *, fig=None):
    """Draw figure ``kind`` (a name of :data:`FIGURES`) of an analysis; returns the Figure.

    - ``height_map``: the packing nearest phi = 0.95 with its contact network,
      one central cluster of the smallest m, its boundary voids and height vectors;
    - ``force_chains``, ``force_tiling``: the same packing;
    - ``distributions``: P_{m,p}(Gamma_m) of packings spread over the
      near-jamming group (smallest m);
    - ``ratio_test``, ``rescaled``: three pairs of that group;
    - ``collapse``: P_m(x) of the near-jamming and the phi = 0.95 groups with their gamma laws
      (one panel each);
    - ``alpha_gamma``: alpha against Gamma_N with alpha = C + b N'/Gamma_N, one panel per m;
    - ``a_z``: a against <z> of every group, one series per m.

    With neither ``ax`` nor ``fig``, the figure is a new pyplot figure of the
    kind's size, so that ``plt.show()`` shows it (close it with
    ``plt.close(fig)``). The backend is never chosen here: that is the
    application's choice (``granograph plot`` and ``reproduce`` pick Agg).
    :func:`save_figure` draws and saves without pyplot.

    Parameters
    ----------
    kind : str
        A name of :data:`FIGURES`.
    analysis : Analysis
    ax : matplotlib Axes, optional
        Draw a one-panel kind (all but ``collapse`` and ``alpha_gamma``)
        into this Axes; the Figure returned is then ``ax.figure``.
    fig : matplotlib Figure or SubFigure, optional
        Draw into this figure instead: one new Axes, or for ``collapse``
        and ``alpha_gamma`` one Axes per panel in a row (then laid out with
        ``tight_layout`` when ``fig`` is a Figure without a layout engine).

    Returns
    -------
    matplotlib.figure.Figure or SubFigure
        The figure drawn on: ``ax.figure``, ``fig``, or the new one.

    Raises
    ------
    ValidationError
        An unknown kind; ``ax`` for a multi-panel kind; both ``ax`` and ``fig``.
    InsufficientDataError
        The analysis lacks the groups the figure needs.
    """
    return _draw(kind, analysis, ax, fig, _pyplot_figure)


def _draw(kind, analysis, ax, fig, new_figure):
    """:func:`draw`, with ``new_figure(figsize)`` making the figure when neither ``ax`` nor ``fig`` is given."""
    from . import plot

    if kind not in FIGURES:
        raise ValidationError(f"unknown figure {kind!r}; choose one of {', '.join(FIGURES)}")
    if ax is not None and fig is not None:
        raise ValidationError("give ax or fig, not both")
    if ax is not None and kind in _MULTI_PANEL:
        raise ValidationError(f"figure {kind!r} has one panel per group: pass fig= (a Figure or SubFigure), not ax")
    m0 = min(g.m for g in analysis.groups) if analysis.groups else None
    if m0 is None:
        raise InsufficientDataError("the analysis has no group")

    def one_axes(figsize):
        if ax is not None:
            return ax
        return (fig if fig is not None else new_figure(figsize)).add_subplot()

    def panels(count, figsize):
        target = fig if fig is not None else new_figure(figsize)
        return target, target.subplots(1, count, squeeze=False)[0]

    def laid_out(target):
        from matplotlib.figure import Figure

        if isinstance(target, Figure) and target.get_layout_engine() is None:
            target.tight_layout()
        return target

    if kind in ("height_map", "force_chains", "force_tiling"):
        if kind == "height_map":
            g = _phi_group(analysis, 0.95, m0)
            row = int(g.rows[0])
        else:  # force chains show best near jamming: the packing in the middle of the Gamma_N range
            try:
                g = _jam_group(analysis, m0)
                row = int(g.rows[np.argsort(g.gamma_n)[g.gamma_n.size // 2]])
            except InsufficientDataError:
                g = _phi_group(analysis, 0.95, m0)
                row = int(g.rows[0])
        net, voids, heights = _chain(analysis, row)
        ax = one_axes((7, 7))
        if kind == "height_map":
            plot.height_map(heights, _central_cluster(net, voids, max(m0, 8)), ax=ax)
        elif kind == "force_chains":
            plot.force_chains(net, ax=ax)
        else:
            plot.force_tiling(heights, ax=ax)
        title = f"{g.label}, " + rf"$\Gamma_N$ = {net.gamma:.3g}"
        ax.set_title(title + (f", m = {max(m0, 8)}" if kind == "height_map" else ""))
        return ax.figure
    if kind in ("distributions", "ratio_test", "rescaled"):
        g = _jam_group(analysis, m0)
        tests = None if kind == "distributions" else _pair_tests(analysis, g)
        ax = one_axes((7, 5))
        if kind == "distributions":
            s = analysis.samples[g.m]
            where = {int(r): k for k, r in enumerate(s.packings)}
            order = np.argsort(g.gamma_n)
            pick = order[np.unique(np.linspace(0, order.size - 1, min(6, order.size)).round().astype(int))]
            chosen = [s.gamma_of(where[int(g.rows[i])]) for i in pick]
            # the packings span decades of Gamma_N: log-spaced shared bins, so each gets its share of bins
            plot.gamma_distributions(chosen, labels=[rf"$\Gamma_N$ = {g.gamma_n[i]:.2g}" for i in pick], ax=ax,
                                     bins=group_bins(chosen, 60))
            ax.set_xscale("log")
        elif kind == "ratio_test":
            plot.ratio_test([t[0] for t in tests], labels=[t[2] for t in tests], ax=ax)
        else:
            plot.rescaled([t[1] for t in tests], labels=[t[2] for t in tests], ax=ax)
        ax.set_title(f"{g.label}, m = {g.m}")
        return ax.figure
    if kind == "collapse":
        groups = []
        for pick in (lambda: _jam_group(analysis, m0), lambda: _phi_group(analysis, 0.95, m0)):
            try:
                groups.append(pick())
            except InsufficientDataError:
                pass
        if not groups:
            raise InsufficientDataError("no group to collapse")
        for g in groups:
            if g.scaling_fit is None:
                raise InsufficientDataError(f"group {g.label} m={g.m} has no scaling fit")
        target, axs = panels(len(groups), (6.5 * len(groups), 5))
        for ax, g in zip(axs, groups):
            s = analysis.samples[g.m]
            where = {int(r): k for k, r in enumerate(s.packings)}
            xs = [s.x_of(where[int(r)]) for r in g.rows]
            plot.scaling_collapse(xs, g.scaling_fit, ax=ax, values=g.gamma_n if g.spans_gamma else None,
                                  value_label=r"$\Gamma_N$" if g.spans_gamma else None)
            ax.set_title(f"{g.label}, m = {g.m}: a = {g.a:.3g} ± {g.a_err:.2g}")
        return laid_out(target)
    if kind == "alpha_gamma":
        gs = [g for g in _groups(analysis, "jam") if g.spans_gamma and math.isfinite(g.b)]
        if not gs:
            raise InsufficientDataError("no near-jamming group spanning Gamma_N with a fitted b")
        target, axs = panels(len(gs), (6.5 * len(gs), 5))
        for ax, g in zip(axs, gs):
            plot.alpha_vs_gamma(g.gamma_n, g.alpha, g.alpha_err, g, n=g.n_nonrattlers, ax=ax)
            ax.set_title(f"{g.label}, m = {g.m}")
        return laid_out(target)
    # a_z
    gs = [g for g in analysis.groups if math.isfinite(g.a)]
    if not gs:
        raise InsufficientDataError("no group with a fitted a")
    ax = one_axes((7, 5))
    plot.a_vs_z([g.z for g in gs], [g.a for g in gs], [g.a_err for g in gs], [g.m for g in gs], ax=ax)
    ax.set_title("scaling-form a against the mean contact number")
    return ax.figure


# resolution of the PNG files of save_figure and draw_all, in dots per inch
_DPI = 130


def _save(fig, path) -> str:
    """Write ``fig`` to ``path`` atomically, in the format its extension names (``savefig.format`` without one)."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1]
    with atomic_open(path, "wb", suffix=ext) as fh:
        fig.savefig(fh, format=ext[1:].lower() or None, dpi=_DPI, bbox_inches="tight")
    return path


def save_figure(kind: str, analysis: Analysis, path) -> str:
    """Draw figure ``kind`` of :func:`draw` on a figure of its own and write it to ``path``; returns ``path``.

    The format is the one ``path``'s extension names (``.png``, ``.pdf``,
    ``.svg``, ...; PNG at 130 dots per inch; matplotlib's
    ``savefig.format``, PNG by default, without an extension). The figure is a
    :class:`matplotlib.figure.Figure` that pyplot never sees, so this needs
    no backend and leaves pyplot's figures and backend as they were. The
    file is replaced atomically: a failed or killed write leaves the old
    file, if any, as it was.
    """
    return _save(_draw(kind, analysis, None, None, _detached_figure), path)


def draw_all(analysis: Analysis, out_dir, kinds=FIGURES, formats=("png", "pdf"), progress=False) -> dict:
    """Every figure as PNG and PDF in ``out_dir``; returns name -> paths (or the reason it was left out).

    As :func:`save_figure`: figures that pyplot never sees (no backend
    needed), each file replaced atomically.
    """
    from ._progress import Progress

    os.makedirs(out_dir, exist_ok=True)
    done = {}
    bar = Progress(len(kinds), 0, progress, unit="figure", desc="figures")
    try:
        for kind in kinds:
            try:
                fig = _draw(kind, analysis, None, None, _detached_figure)
            except InsufficientDataError as exc:
                done[kind] = f"not drawn: {exc}"
                bar.update()
                continue
            done[kind] = [_save(fig, os.path.join(os.fspath(out_dir), f"{kind}.{fmt}")) for fmt in formats]
            bar.update()
    finally:
        bar.close()
    return done


def load_analysis(path, *, workers: int = 1, progress: bool = False) -> Analysis:
    """The analysis behind a folder: a reproduce output, an ``analyze -o`` folder, or packing folders.

    A folder with ``analysis/results.json`` (reproduce) or ``results.json``
    and ``packings.csv`` (``analyze -o``) is analysed again over the packing
    files its table lists, with the recorded m, method and boundary (the
    analysis is fast and exact, so figures never come from a stale copy).
    Any other folder is analysed as an ensemble with the default m.
    """
    import csv

    path = os.fspath(path)
    base = os.path.join(path, "analysis") if os.path.exists(os.path.join(path, "analysis", "results.json")) else path
    results = os.path.join(base, "results.json")
    table = os.path.join(base, "packings.csv")
    if os.path.exists(results) and os.path.exists(table):
        with open(results) as fh:
            rec = json.load(fh)
        with open(table, newline="") as fh:
            files = [row["file"] for row in csv.DictReader(fh)]
        ms = rec.get("m") or sorted({g["m"] for g in rec.get("groups", [])})
        return analyze(files, ms, method=rec.get("method", "grow"), boundary=rec.get("boundary", "half"),
                       workers=workers, progress=progress)
    if not os.path.isdir(path):
        raise ValidationError(f"no such folder: {path!r}")
    return analyze(path, workers=workers, progress=progress)


def _compare(analysis: Analysis) -> list:
    """Rows (quantity, study, ours, err, sigmas, where) of the report's table."""
    rows = []

    def add(what, study, value, err, where):
        sig = abs(value - study) / err if err and math.isfinite(err) and err > 0 else math.nan
        rows.append({"quantity": what, "study": study, "granograph": value, "error": err, "sigmas": sig,
                     "where": where})

    for g in _groups(analysis, "jam"):
        if math.isfinite(g.a):
            add(f"a near jamming (m = {g.m})", STUDY["a_jamming"], g.a, g.a_err, g.label)
        if g.spans_gamma and math.isfinite(g.b):
            add(f"b in alpha = C + b N'/Gamma_N (m = {g.m})", STUDY["b"], g.b, g.b_err, g.label)
    near = [g for g in analysis.groups if g.key[0] != "jam" and abs(g.phi - 0.95) < 5e-4]
    for g in near:
        if math.isfinite(g.a):
            add(f"a at phi = 0.95 (m = {g.m})", STUDY["a_phi095"], g.a, g.a_err, g.label)
    seen = set()
    for g in near:
        if g.label in seen:
            continue
        seen.add(g.label)
        z = analysis.ensemble.table["z"][g.rows]
        err = float(np.std(z, ddof=1) / np.sqrt(z.size)) if z.size > 1 else math.nan
        add("<z> at phi = 0.95", STUDY["z_phi095"], float(np.mean(z)), err, g.label)
    return rows


def delta_alpha_across_m(analysis: Analysis) -> list:
    """For each group and pair of cluster sizes: how well delta-alpha of common pairs agrees.

    Returns dicts with ``m1``, ``m2``, ``n_pairs``, ``chi2_dof`` (mean of
    ``(d1 - d2)^2 / (e1^2 + e2^2)``; about 1 or less when delta-alpha does
    not depend on m: the errors of one pair at two m are positively
    correlated, so the sum of variances overstates the variance of the
    difference) and ``within_2sigma`` (the fraction of pairs that agree
    within two such errors).
    """
    out = []
    by_label = {}
    for g in analysis.groups:
        by_label.setdefault(g.label, []).append(g)
    for label, gs in by_label.items():
        gs = sorted(gs, key=lambda g: g.m)
        for i in range(len(gs)):
            for j in range(i + 1, len(gs)):
                a, b = gs[i], gs[j]
                da = {(int(p), int(q)): (d, e) for (p, q), d, e in zip(a.pairs, a.delta_alpha, a.delta_alpha_err)}
                z = []
                for (p, q), d, e in zip(b.pairs, b.delta_alpha, b.delta_alpha_err):
                    for key, sign in (((int(p), int(q)), 1), ((int(q), int(p)), -1)):
                        if key in da:
                            d2, e2 = da[key]
                            z.append((sign * d2 - d) / math.hypot(e, e2))
                z = np.array(z)
                out.append({"group": label, "m1": a.m, "m2": b.m, "n_pairs": int(z.size),
                            "chi2_dof": float(np.mean(z ** 2)) if z.size else None,
                            "within_2sigma": float(np.mean(np.abs(z) < 2)) if z.size else None})
    return out


def _fmt(v, digits=4):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}g}"


def _report(scale_name, analysis, comparison, across_m, figures, params, seconds) -> str:
    lines = [f"# granograph reproduce — the stress-ensemble study ({scale_name} scale)", "",
             f"Run time {seconds:.0f} s. Packings: bidisperse 50:50 disks (diameters 1 and 1/1.4), soft-sphere "
             "potential, periodic square box. Near jamming: the jamming protocol at log-spaced target Gamma_N; "
             "compressed: fixed phi, FIRE-minimized. Gamma_m of clusters grown from every non-rattler seed "
             "(half rule for boundary contacts); errors from spatial blocks and packings (cluster-robust), "
             "never from the naive count of overlapping clusters.", "",
             "## Our numbers beside the study's", "",
             "| quantity | study | granograph | error | |diff| / error | group |", "|---|---:|---:|---:|---:|---|"]
    for r in comparison:
        lines.append(f"| {r['quantity']} | {r['study']:g} | {_fmt(r['granograph'])} | {_fmt(r['error'], 2)} | "
                     f"{_fmt(r['sigmas'], 2)} | {r['where']} |")
    lines += ["", "delta-alpha of the same pair at two cluster sizes (independent of m if the ensemble holds):", "",
              "| group | m1 | m2 | pairs | mean z^2 | within 2 sigma |", "|---|---:|---:|---:|---:|---:|"]
    for r in across_m:
        lines.append(f"| {r['group']} | {r['m1']} | {r['m2']} | {r['n_pairs']} | {_fmt(r['chi2_dof'], 3)} | "
                     f"{_fmt(r['within_2sigma'], 3)} |")
    lines += ["", "## All groups", "", "```", format_table(analysis.to_dict()), "```", "", "## Figures", ""]
    for kind, paths in figures.items():
        if isinstance(paths, str):
            lines.append(f"- {kind}: {paths}")
        else:
            lines += [f"### {kind}", "", f"![{kind}](figures/{kind}.png)", ""]
    lines += ["## Parameters and versions", "", "```", json.dumps(params, indent=1), "```", ""]
    return "\n".join(lines)


def reproduce(scale: str = "quick", out_dir="reproduce-out", *, workers: int = 1, executor=None,
              progress: bool = True, log=None) -> dict:
    """Generate, analyse, plot and tabulate the stress-ensemble study; returns the ``results.json`` object.

    Parameters
    ----------
    scale : {"quick", "paper"} or Scale
        :data:`SCALES`: ``quick`` (N = 512, a few packings per ensemble:
        a check that the pipeline holds) or ``paper`` (N = 1024 and 4096,
        enough packings for tight fits), or a :class:`Scale` of your own
        (run times on 2 cores: docs/analysis.md). The expected run time is
        printed first, from :func:`calibrate` on this machine (recorded in
        ``out_dir/calibration.json`` and reused by a resumed run on the same
        machine) and :meth:`Scale.expected_seconds`, and what is left after
        each ensemble.
    out_dir : path-like
        Output folder (see the module text); reused to resume.
    workers : int
        Processes for generation and analysis.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Generate and analyse there instead (``workers`` must stay 1), e.g. a
        dask cluster's ``client.get_executor()``; the same files and numbers.
    progress : bool
        Progress bars and step lines on stderr.
    log : callable, optional
        Receives one line of text per step (default: print to stderr when
        ``progress``).

    Returns
    -------
    dict
        ``analysis`` (the analyze object), ``comparison`` (our numbers beside
        the study's), ``delta_alpha_across_m``, ``figures``, ``parameters``,
        ``versions``, ``seconds``, ``estimate`` (``expected_seconds``, the
        ``calibration`` and whether it was ``calibration_reused``, the cost
        exponents, ``packings_to_make``, ``left_after`` each ensemble, and the
        ``seconds`` it really took).
    """
    if isinstance(scale, Scale):
        sc, scale = scale, "custom"
    elif scale in SCALES:
        sc = SCALES[scale]
    else:
        raise ValidationError(f"scale must be one of {', '.join(SCALES)} or a Scale, got {scale!r}")
    workers, executor = check_engine(workers, executor)
    from .generate import make_ensemble

    say = log or ((lambda text: print(text, file=sys.stderr, flush=True)) if progress else (lambda text: None))
    out_dir = os.fspath(out_dir)
    t0 = time.monotonic()
    cal, reused = _calibration(sc, out_dir)
    jobs = sc.jobs()
    dirs = [os.path.join(out_dir, "ensembles", name) for name, *_ in jobs]
    todo = {name: _todo(d, count) for (name, _, count, _, _), d in zip(jobs, dirs)}
    expected = sc.expected_seconds(workers, cal, todo)
    width = max(1, min(workers, os.cpu_count() or 1))
    tail = expected - sum(todo[name] * sc.packing_seconds(protocol, n, cal)
                          for name, protocol, _, n, _ in jobs) / width  # the analysis, fits and figures
    estimate = {"expected_seconds": expected, "workers": workers, "calibration": cal.to_dict(),
                "calibration_reused": reused, "jam_exponent": JAM_EXPONENT, "fixed_phi_exponent": FIXED_PHI_EXPONENT,
                "packings_to_make": sum(todo.values()), "left_after": {}}
    say(f"granograph reproduce --scale {scale}: expected run time about {expected / 60:.1f} min "
        f"with {workers} worker(s) (calibrated: {cal.describe()} on this machine, "
        f"{'recorded by an earlier run' if reused else f'measured in {cal.seconds:.1f} s'}; cost ~ "
        f"N^{JAM_EXPONENT:g} jammed, N^{FIXED_PHI_EXPONENT:g} fixed phi); output in {out_dir}")
    with engine(workers, executor) as ex:  # one local pool for every ensemble and the analysis
        failed = {}
        predicted_left = expected - tail
        predicted_done = spent = 0.0
        for (name, protocol, count, n, params), d in zip(jobs, dirs):
            say(f"ensemble {name}: {count} packings" + (f" ({todo[name]} to make)" if todo[name] < count else ""))
            t_job = time.monotonic()
            try:
                make_ensemble(protocol, count, d, seed=sc.seed, n=n, executor=ex, progress=progress, **params)
            except ConvergenceError as exc:  # the others are saved; analyze skips what is missing
                failed[name] = str(exc)
                say(f"  {exc}")
            job = todo[name] * sc.packing_seconds(protocol, n, cal) / width
            spent += time.monotonic() - t_job
            predicted_done += job
            predicted_left -= job
            # the rest as predicted, corrected by how the ensembles so far compared with their prediction
            ratio = spent / predicted_done if predicted_done >= 5.0 else 1.0
            left = max(0.0, predicted_left) * ratio + tail
            estimate["left_after"][name] = left
            say(f"  {format_seconds(time.monotonic() - t0)} elapsed, about {format_seconds(left)} left")
        say(f"analysing {len(dirs)} ensembles, m = {', '.join(map(str, sc.m))}")
        analysis = analyze(dirs, sc.m, executor=ex, progress=progress)
    analysis.write(os.path.join(out_dir, "analysis"))
    say("drawing the figures")
    figures = draw_all(analysis, os.path.join(out_dir, "figures"), progress=progress)
    comparison = _compare(analysis)
    across_m = delta_alpha_across_m(analysis)
    seconds = time.monotonic() - t0
    estimate["seconds"] = seconds
    params = {"scale": scale, "n": list(sc.n), "jam_count": sc.jam_count, "gamma_range": list(sc.gamma_range),
              "phis": list(sc.phis), "phi_count": sc.phi_count, "m": list(sc.m), "seed": sc.seed,
              "workers": workers, "potential": "soft-sphere", "failed_ensembles": failed}
    result = {"analysis": analysis.to_dict(), "study": STUDY, "comparison": comparison,
              "delta_alpha_across_m": across_m,
              "figures": {k: (v if isinstance(v, str) else [os.path.relpath(p, out_dir) for p in v])
                          for k, v in figures.items()},
              "parameters": params, "versions": library_versions(), "seconds": seconds, "estimate": estimate}
    _write_results(out_dir, result, _report(scale, analysis, comparison, across_m, figures, params, seconds))
    say(f"done in {seconds:.0f} s: {os.path.join(out_dir, 'report.md')}")
    return result


def _write_results(out_dir, result: dict, report: str) -> None:
    """``out_dir/results.json`` (strict JSON) and ``out_dir/report.md``, each replaced atomically.

    A write that fails or is killed half way leaves the file of an earlier
    run as it was, never a truncated one that a reader would take for a result.
    """
    with atomic_open(os.path.join(out_dir, "results.json"), "w") as fh:
        json.dump(_finite(result), fh, indent=1, allow_nan=False)
    with atomic_open(os.path.join(out_dir, "report.md"), "w") as fh:
        fh.write(report)


def _finite(obj):
    """``obj`` with NaN and infinities as None and numpy scalars as Python numbers (strict JSON)."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
