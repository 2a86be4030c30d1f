"""The study's figures: :func:`draw`, :func:`save_figure` and :func:`draw_all`, one per name of :data:`FIGURES`.

Each figure picks its groups and packings of an analysis and draws them with
:mod:`granograph.plot`. Nothing here picks a backend: :func:`draw` draws into
an Axes or Figure of the caller's (or a new pyplot figure), :func:`save_figure`
and :func:`draw_all` into figures that pyplot never sees, written atomically.
A new figure is a name in :data:`FIGURES` and its branch in ``_draw``.
"""
from __future__ import annotations

import math
import os
import warnings

import numpy as np

from .. import stats
from .._atomic import atomic_open
from ..analysis import Analysis, group_bins
from ..errors import ClosureWarning, InsufficientDataError, ValidationError
from .groups import _groups, _jam_group, _phi_group

__all__ = ["draw", "save_figure", "draw_all", "FIGURES"]

#: Figure names of :func:`draw` and ``granograph plot KIND``.
FIGURES = ("height_map", "force_chains", "force_tiling", "distributions", "ratio_test", "rescaled", "collapse",
           "alpha_gamma", "a_z")


def _chain(analysis, row):
    from ..heights import height_field
    from ..voids import void_graph

    net = analysis.ensemble.network(row)
    voids = void_graph(net)
    with warnings.catch_warnings():  # near jamming the closure error is reported as the group's closure_error_max
        warnings.simplefilter("ignore", ClosureWarning)
        return net, voids, height_field(voids)


def _central_cluster(net, voids, m):
    from ..clusters import sample_clusters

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
    from .. import plot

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


def save_drawn(draw_on, path, figsize=(6.4, 4.8)) -> str:
    """Call ``draw_on(fig)`` on a new figure that pyplot never sees and write it to ``path``, as :func:`save_figure`."""
    fig = _detached_figure(figsize)
    fig.set_layout_engine("constrained")
    draw_on(fig)
    return _save(fig, path)


def draw_all(analysis: Analysis, out_dir, kinds=FIGURES, formats=("png", "pdf"), progress=False) -> dict:
    """Every figure as PNG and PDF in ``out_dir``; returns name -> paths (or the reason it was left out).

    As :func:`save_figure`: figures that pyplot never sees (no backend
    needed), each file replaced atomically.
    """
    from .._progress import Progress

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
