"""The figures of the study with friction (:data:`FRICTION_FIGURES`), one function per figure, each drawing
into a Figure or SubFigure it is given and returning it; :func:`draw_friction_figures` writes them all.

- ``friction_jamming``: z, phi and the mobilised contacts per non-rattler against the pressure, one series
  per mu, with the extrapolated jamming points and the generalized isostatic z;
- ``friction_alpha``: alpha against Gamma_N with alpha = C + b N'/Gamma_N, one panel per mu (smallest m);
- ``friction_collapse``: P_m(x) of every packing with the fitted gamma law, one panel per mu (smallest m);
- ``friction_a_m``: a against m, one series per mu, with the frictionless values of docs/physics.md.
"""
from __future__ import annotations

import math
import os

import numpy as np

from ..errors import InsufficientDataError
from .friction_report import FRICTIONLESS_NEAR_JAMMING, _mu_of_group, jamming_points, packing_states

__all__ = ["FRICTION_FIGURES", "draw_friction", "draw_friction_figures"]

#: Figure names of :func:`draw_friction`.
FRICTION_FIGURES = ("friction_jamming", "friction_alpha", "friction_collapse", "friction_a_m")

_SIZES = {"friction_jamming": (15, 4.6), "friction_alpha": None, "friction_collapse": None, "friction_a_m": (6.5, 4.8)}


def _colours(mus):
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    top = max(len(mus) - 1, 1)
    return {mu: cmap(0.85 * k / top) for k, mu in enumerate(sorted(mus))}


def _near_jamming_groups(analysis, m=None):
    gs = [g for g in analysis.groups if g.key[0] == "frictional-jam" and (m is None or g.m == m)]
    out = []
    for g in gs:
        mu = _mu_of_group(g, analysis)
        if mu is not None:
            out.append((mu, g))
    out.sort(key=lambda t: (t[0], t[1].key[2], t[1].m))
    if not out:
        raise InsufficientDataError("no frictional-jam group")
    return out


def _jamming(analysis, fig):
    states = [s for s in packing_states(analysis) if s["usable"] and s["mu"] is not None]
    if not states:
        raise InsufficientDataError("no usable frictional packing")
    points = {(p["mu"], p["n"]): p for p in jamming_points(analysis) if p.get("used")}
    mus = sorted({s["mu"] for s in states})
    colour = _colours(mus)
    axs = fig.subplots(1, 3)
    for (mu, n), p in points.items():
        mine = [s for s in states if s["mu"] == mu and s["n"] == n]
        pr = np.array([s["pressure"] for s in mine])
        order = np.argsort(pr)
        pr = pr[order]
        z = np.array([s["z"] for s in mine])[order]
        phi = np.array([s["phi"] for s in mine])[order]
        nm = np.array([float(s["n_mobilised"] or 0) / s["n_nonrattlers"] for s in mine])[order]
        c = colour[mu]
        label = rf"$\mu$ = {mu:g}, N = {n}"
        axs[0].plot(pr, z, "o", color=c, ms=4, label=label)
        axs[0].axhline(p["z_iso"], color=c, ls=":", lw=1)
        axs[0].plot([pr[0] * 0.3], [p["z_j"]], "<", color=c, ms=7)
        axs[1].plot(pr, phi, "o", color=c, ms=4, label=label)
        axs[1].plot([pr[0] * 0.3], [p["phi_j"]], "<", color=c, ms=7)
        if mu > 0:
            axs[2].plot(pr, nm, "o", color=c, ms=4, label=label)
    axs[0].set_ylabel(r"$z$ (non-rattlers)")
    axs[0].set_title(r"contact number; dotted: $z_{iso} = 3 + n_m/N'$ (4 at $\mu$ = 0)")
    axs[1].set_ylabel(r"$\phi$")
    axs[1].set_title(r"packing fraction; $\triangleleft$: extrapolated to $P \to 0$")
    axs[2].set_ylabel(r"mobilised contacts per non-rattler $n_m / N'$")
    axs[2].set_title("mobilised contacts")
    for ax in axs:
        ax.set_xscale("log")
        ax.set_xlabel(r"pressure $P / k_n$")
    axs[0].legend(fontsize=8)
    return fig


def _alpha(analysis, fig):
    from .. import plot

    m0 = min(g.m for g in analysis.groups)
    gs = [(mu, g) for mu, g in _near_jamming_groups(analysis, m0) if g.spans_gamma and math.isfinite(g.b)]
    if not gs:
        raise InsufficientDataError("no frictional-jam group spanning Gamma_N with a fitted b")
    axs = fig.subplots(1, len(gs), squeeze=False)[0]
    for ax, (mu, g) in zip(axs, gs):
        plot.alpha_vs_gamma(g.gamma_n, g.alpha, g.alpha_err, g, n=g.n_nonrattlers, ax=ax)
        ax.set_title(rf"$\mu$ = {mu:g}, N = {g.key[2]}, m = {g.m}: b = {g.b:.3g} ± {g.b_err:.2g}")
    return fig


def _collapse(analysis, fig):
    from .. import plot

    m0 = min(g.m for g in analysis.groups)
    gs = [(mu, g) for mu, g in _near_jamming_groups(analysis, m0) if g.scaling_fit is not None]
    if not gs:
        raise InsufficientDataError("no frictional-jam group with a scaling fit")
    axs = fig.subplots(1, len(gs), squeeze=False)[0]
    for ax, (mu, g) in zip(axs, gs):
        s = analysis.samples[g.m]
        where = {int(r): k for k, r in enumerate(s.packings)}
        xs = [s.x_of(where[int(r)]) for r in g.rows]
        plot.scaling_collapse(xs, g.scaling_fit, ax=ax, values=g.gamma_n if g.spans_gamma else None,
                              value_label=r"$\Gamma_N$" if g.spans_gamma else None, legend=False)
        ax.set_title(rf"$\mu$ = {mu:g}, N = {g.key[2]}, m = {g.m}: a = {g.a:.3g} ± {g.a_err:.2g}")
    return fig


def _a_m(analysis, fig):
    gs = [(mu, g) for mu, g in _near_jamming_groups(analysis) if math.isfinite(g.a)]
    if not gs:
        raise InsufficientDataError("no frictional-jam group with a fitted a")
    ax = fig.add_subplot()
    colour = _colours({mu for mu, _ in gs})
    for mu in sorted({mu for mu, _ in gs}):
        for n in sorted({g.key[2] for m_, g in gs if m_ == mu}):
            mine = sorted([g for m_, g in gs if m_ == mu and g.key[2] == n], key=lambda g: g.m)
            ax.errorbar([g.m for g in mine], [g.a for g in mine], [g.a_err for g in mine], fmt="o-", ms=4,
                        capsize=2, color=colour[mu], label=rf"$\mu$ = {mu:g}, N = {n}")
    ref = FRICTIONLESS_NEAR_JAMMING["a"]
    ax.errorbar(list(ref), [v[0] for v in ref.values()], [v[1] for v in ref.values()], fmt="s--", color="0.5",
                ms=4, capsize=2, label="soft-sphere, no friction, N = 4096")
    ax.axhline(2.0, color="k", lw=0.8, ls=":", label="the study: a = 2")
    ax.set_xscale("log")
    ax.set_xlabel("cluster size m")
    ax.set_ylabel("a of P_m(x) = C x^(m a) exp(-a x)")
    ax.set_title("scaling-form a near jamming, by friction coefficient")
    ax.legend(fontsize=8)
    return fig


_DRAW = {"friction_jamming": _jamming, "friction_alpha": _alpha, "friction_collapse": _collapse,
         "friction_a_m": _a_m}


def draw_friction(kind: str, analysis, fig=None):
    """Draw figure ``kind`` (a name of :data:`FRICTION_FIGURES`) of a frictional analysis into ``fig``.

    ``fig``: a matplotlib Figure or SubFigure (default: a new pyplot figure, so that ``plt.show()`` shows
    it; the backend is never chosen here). Returns the figure.

    Raises
    ------
    ValidationError
        An unknown kind.
    InsufficientDataError
        The analysis lacks the frictional groups the figure needs.
    """
    from ..errors import ValidationError

    if kind not in _DRAW:
        raise ValidationError(f"unknown figure {kind!r}; choose one of {', '.join(FRICTION_FIGURES)}")
    if fig is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=_figsize(kind, analysis), layout="constrained")
    return _DRAW[kind](analysis, fig)


def _figsize(kind, analysis):
    size = _SIZES[kind]
    if size is not None:
        return size
    try:
        count = len({mu for mu, _ in _near_jamming_groups(analysis)})
    except InsufficientDataError:
        count = 1
    return (5.0 * max(count, 1), 4.4)


def draw_friction_figures(analysis, out_dir, kinds=FRICTION_FIGURES, formats=("png", "pdf")) -> dict:
    """Every figure of :data:`FRICTION_FIGURES` in ``out_dir`` (figures pyplot never sees, written atomically);
    returns name -> paths, or the reason a figure was left out."""
    from .figures import _detached_figure, _save

    os.makedirs(out_dir, exist_ok=True)
    done = {}
    for kind in kinds:
        fig = _detached_figure(_figsize(kind, analysis))
        fig.set_layout_engine("constrained")
        try:
            _DRAW[kind](analysis, fig)
        except InsufficientDataError as exc:
            done[kind] = f"not drawn: {exc}"
            continue
        # drawn once, written in every format
        done[kind] = [_save(fig, os.path.join(os.fspath(out_dir), f"{kind}.{fmt}")) for fmt in formats]
    return done
