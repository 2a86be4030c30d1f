"""Figures of the stress-ensemble statistics (DESIGN §7).

They take plain arrays or the result objects of :mod:`granograph.stats`,
read by field name (any object with those fields will do):
``Histograms(edges, counts, centers, widths, density, n)``,
``RatioTest(dgamma, r, r_err, slope, slope_err, delta_alpha, delta_alpha_err, n_points)``,
``Rescaling(delta_alpha, distance, reference, rescaled, edges)``,
``GammaLawFit(a, a_err, m, n, gof, loglik)`` with ``pdf(x)``, and
``AlphaGammaFit(b, b_err, C, C_err, u, alpha, ...)``.
Probability densities are drawn on log axes (they span decades); bins a log
axis cannot show (zero density) are left out.
"""
from __future__ import annotations

import numpy as np

from ..errors import ValidationError
from ..packing import _int_array
from ..stats import histograms, shared_bins
from ._common import CMAP, OKABE_ITO, axes, field, labels_for, positive, sequence, series_style, vector

__all__ = ["gamma_distributions", "ratio_test", "rescaled", "scaling_collapse", "alpha_vs_gamma", "a_vs_z"]

_G = r"$\Gamma_m$"


def _samples(samples, name: str) -> list:
    """A sequence of 1-D sample arrays, each finite and non-empty."""
    if isinstance(samples, np.ndarray) and samples.ndim == 1:
        samples = [samples]
    out = [vector(s, f"{name}[{k}]") for k, s in enumerate(sequence(samples, name))]
    for k, s in enumerate(out):
        if s.size == 0:
            raise ValidationError(f"{name}[{k}] is empty: nothing to draw")
    return out


def _binned(samples: list, bins):
    """Histograms of the samples on shared bins: ``granograph.stats.shared_bins(samples, bins)`` for an
    integer (equal-width bins over the pooled range, sparse tail bins merged), or the given edges."""
    if np.ndim(bins) == 0:
        return histograms(samples, shared_bins(samples, bins))
    return histograms(samples, vector(bins, "bins"))


def _legend(ax, **kw):
    ax.legend(fontsize="small", **({"loc": "best"} | kw))


def gamma_distributions(samples, labels=None, ax=None, *, bins=40, legend: bool = True):
    """P_{m,p}(Gamma_m) of several packings on shared bins, log y.

    Parameters
    ----------
    samples : sequence of (K_p,) arrays, or a Histograms result
        Gamma_m samples per packing (binned here on ``bins`` shared by all),
        or the ``density`` (P, B) and ``centers`` (B,) of a Histograms
        (:func:`granograph.stats.histograms`).
    labels : sequence of str, optional
        One per packing (default "1", "2", ...).
    ax : matplotlib Axes, optional
    bins : int or (B+1,) array
        Samples only: edges, or a number of bins for :func:`granograph.stats.shared_bins`
        (equal-width bins over the pooled range, sparse tail bins merged; 40).
    legend : bool

    Returns
    -------
    ax : matplotlib.axes.Axes
        One Line2D per packing (markers at the bin centres, in the order given), y on a log scale.

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> rng = np.random.default_rng(0)
    >>> g = [rng.gamma(6.0, 1 / a, 2000) for a in (1.0, 1.3)]
    >>> ax = gg.plot.gamma_distributions(g, labels=[r"$\\alpha$ = 1", r"$\\alpha$ = 1.3"])
    >>> len(ax.get_lines()), ax.get_yscale()
    (2, 'log')
    >>> plt.close(ax.figure)
    """
    ax = axes(ax)
    if hasattr(samples, "density"):
        density = np.asarray(field(samples, "density", "gamma_distributions"), np.float64)
        centers = vector(field(samples, "centers", "gamma_distributions"), "centers")
        if density.ndim != 2 or density.shape[1] != centers.size:
            raise ValidationError(f"Histograms.density must have shape (P, {centers.size}), got {density.shape}")
    else:
        hist = _binned(_samples(samples, "samples"), bins)
        density, centers = hist.density, hist.centers
    names = labels_for(labels, density.shape[0])
    for k, (d, name) in enumerate(zip(density, names)):
        ax.plot(centers, positive(d), lw=1.0, ms=4, label=name, **series_style(k))
    ax.set_yscale("log")
    ax.set_xlabel(_G)
    ax.set_ylabel(r"$P_{m,p}(\Gamma_m)$")
    if legend:
        _legend(ax, title="packing")
    return ax


def ratio_test(results, labels=None, ax=None, *, legend: bool = True):
    """r_pq against Gamma_m - Gamma'_m with error bars and the fitted line through the origin.

    ``r_pq = log[P_p(G) P_q(G') / (P_p(G') P_q(G))] = -delta_alpha_pq (G - G')``
    under the canonical hypothesis (DESIGN §7): the line has slope
    ``-delta_alpha``. One colour per pair.

    Parameters
    ----------
    results : RatioTest or sequence of RatioTest
        Fields ``dgamma (K,)``, ``r (K,)``, ``r_err (K,)``, ``slope``,
        ``delta_alpha``, ``delta_alpha_err``.
    labels : sequence of str, optional
        One per pair (default "1", "2", ...), e.g. ``"p=3, q=7"``.
    ax : matplotlib Axes, optional
    legend : bool

    Returns
    -------
    ax : matplotlib.axes.Axes
        Per pair one ErrorbarContainer (the points) and one Line2D from the origin to the largest ``dgamma``
        with slope ``slope``.

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> from types import SimpleNamespace
    >>> d = np.linspace(0.5, 5.0, 10)
    >>> res = SimpleNamespace(dgamma=d, r=-0.3 * d, r_err=0.1 + 0 * d, slope=-0.3, slope_err=0.02,
    ...                       delta_alpha=0.3, delta_alpha_err=0.02, n_points=10)
    >>> ax = gg.plot.ratio_test(res)
    >>> len(ax.containers), len(ax.get_lines()) >= 1
    (1, True)
    >>> plt.close(ax.figure)
    """
    items = sequence(results, "results")
    names = labels_for(labels, len(items))
    ax = axes(ax)
    for k, (res, name) in enumerate(zip(items, names)):
        d = vector(field(res, "dgamma", "ratio_test"), "dgamma")
        r = vector(field(res, "r", "ratio_test"), "r", d.size)
        err = vector(field(res, "r_err", "ratio_test"), "r_err", d.size, missing=True)  # NaN: no bar
        slope = float(field(res, "slope", "ratio_test"))
        da, da_err = float(field(res, "delta_alpha", "ratio_test")), float(field(res, "delta_alpha_err", "ratio_test"))
        st = series_style(k)
        crowded = d.size > 30  # every pair of bins is a point: thin, light bars keep the points readable
        bars = ax.errorbar(d, r, yerr=err, ls="none", ms=3 if crowded else 4, capsize=0 if crowded else 2,
                           elinewidth=0.6 if crowded else 0.8, color=st["color"], marker=st["marker"],
                           label=rf"{name}: $\delta\alpha$ = {da:.3g} $\pm$ {da_err:.2g}")
        if crowded:
            for b in bars.lines[2]:
                b.set_alpha(0.35)
        top = float(d.max()) if d.size else 0.0
        ax.plot([0.0, top], [0.0, slope * top], color=st["color"], lw=1.5)
    ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
    ax.set_xlabel(r"$\Gamma_m - \Gamma'_m$")
    ax.set_ylabel(r"$r_{pq}$")
    if legend:
        _legend(ax, title=r"pair; line: slope $-\delta\alpha$")
    return ax


def rescaled(results, labels=None, ax=None, *, legend: bool = True):
    """The rescaling test: P_q(G) exp(-delta_alpha G), renormalised, over the reference P_p(G); log y.

    Parameters
    ----------
    results : Rescaling or sequence of Rescaling
        Fields ``delta_alpha``, ``distance``, ``reference (B,)``,
        ``rescaled (B,)``, ``edges (B+1,)``.
    labels : sequence of str, optional
        One per pair.
    ax : matplotlib Axes, optional
    legend : bool

    Returns
    -------
    ax : matplotlib.axes.Axes
        Per pair two Line2D at the bin centres, the reference P_p (open markers, thin line) and the rescaled
        P_q (filled markers, no line), in that order.

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> from types import SimpleNamespace
    >>> e = np.linspace(0.0, 10.0, 21)
    >>> c = 0.5 * (e[1:] + e[:-1])
    >>> p = c ** 2 * np.exp(-c) / 2
    >>> ax = gg.plot.rescaled(SimpleNamespace(delta_alpha=0.4, distance=0.01, reference=p, rescaled=p, edges=e))
    >>> len(ax.get_lines()), ax.get_yscale()
    (2, 'log')
    >>> plt.close(ax.figure)
    """
    items = sequence(results, "results")
    names = labels_for(labels, len(items))
    ax = axes(ax)
    for k, (res, name) in enumerate(zip(items, names)):
        edges = vector(field(res, "edges", "rescaled"), "edges")
        c = 0.5 * (edges[1:] + edges[:-1])
        ref = vector(field(res, "reference", "rescaled"), "reference", c.size)
        res_q = vector(field(res, "rescaled", "rescaled"), "rescaled", c.size)
        da = float(field(res, "delta_alpha", "rescaled"))
        dist = float(field(res, "distance", "rescaled"))
        st = series_style(k)
        ax.plot(c, positive(ref), color=st["color"], marker=st["marker"], mfc="none", ms=6, lw=0.8,
                label=rf"{name}: reference $P_p$")
        ax.plot(c, positive(res_q), color=st["color"], marker=st["marker"], ls="none", ms=3.5,
                label=rf"{name}: $P_q\,e^{{-\delta\alpha\,\Gamma_m}}$, $\delta\alpha$ = {da:.3g}, distance {dist:.2g}")
    ax.set_yscale("log")
    ax.set_xlabel(_G)
    ax.set_ylabel(r"$P(\Gamma_m)$, renormalised")
    if legend:
        _legend(ax)
    return ax


def scaling_collapse(xs, fit, ax=None, *, bins=40, values=None, value_label=None, legend: bool = True):
    """P_m(x) of many packings against x = N' Gamma_m / Gamma_N, with the fitted gamma law; log y.

    The scaling form ``P_m(x) = C x^{m a} exp(-a x)`` (shape ``m a + 1``,
    rate ``a``; DESIGN §7) is drawn over the histograms of every packing on
    shared bins. N' is the non-rattler count of each packing.

    Parameters
    ----------
    xs : sequence of (K_p,) arrays
        x samples per packing (``granograph.stats.scaling_x``).
    fit : GammaLawFit
        Fields ``a``, ``a_err``, ``m`` and a method ``pdf(x)``.
    ax : matplotlib Axes, optional
    bins : int or (B+1,) array
        Edges, or a number of bins for :func:`granograph.stats.shared_bins` (40).
    values : (P,) array, optional
        A number per packing (e.g. Gamma_N or phi) to colour the histograms
        by (cividis, with a colour bar labelled ``value_label``; a log
        scale when the values are positive and span two decades); default:
        all one colour.
    value_label : str, optional
    legend : bool

    Returns
    -------
    ax : matplotlib.axes.Axes
        One thin Line2D per packing (points at the bin centres, in the order given), then the fitted law as
        a thick black Line2D over the pooled range of x.

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> from scipy import stats
    >>> from types import SimpleNamespace
    >>> m, a = 8, 2.0
    >>> rng = np.random.default_rng(1)
    >>> xs = [rng.gamma(m * a + 1, 1 / a, 3000) for _ in range(4)]
    >>> law = SimpleNamespace(a=a, a_err=0.02, m=m, pdf=stats.gamma(m * a + 1, scale=1 / a).pdf)
    >>> ax = gg.plot.scaling_collapse(xs, law)
    >>> len(ax.get_lines()), ax.get_yscale()
    (5, 'log')
    >>> plt.close(ax.figure)
    """
    from matplotlib.colors import LogNorm, Normalize

    s = _samples(xs, "xs")
    hist = _binned(s, bins)
    density, c, edges = hist.density, hist.centers, hist.edges
    a, a_err = float(field(fit, "a", "scaling_collapse")), float(field(fit, "a_err", "scaling_collapse"))
    m = float(field(fit, "m", "scaling_collapse"))
    pdf = field(fit, "pdf", "scaling_collapse")
    ax = axes(ax)
    if values is not None:
        val = vector(values, "values", len(s))
        import matplotlib

        cmap = matplotlib.colormaps[CMAP]
        # values spanning decades (Gamma_N, pressure) get a log colour scale
        span = val.min() > 0 and val.max() >= 100 * val.min()
        norm = (LogNorm if span else Normalize)(float(val.min()), float(val.max()))
        colours = [cmap(norm(v)) for v in val]
    else:
        colours = [OKABE_ITO[0]] * len(s)
    for k, (d, col) in enumerate(zip(density, colours)):
        ax.plot(c, positive(d), color=col, lw=0.6, marker=".", ms=3, alpha=0.6,
                label=f"{len(s)} packings" if k == 0 else None)
    grid = np.linspace(edges[0], edges[-1], 400)
    law = np.asarray(pdf(grid), np.float64)
    ax.plot(grid, positive(law), color="k", lw=2.0,
            label=rf"gamma law, $m$ = {m:g}, $a$ = {a:.3g} $\pm$ {a_err:.2g}")
    ax.set_yscale("log")
    # the law's far tail goes to 1e-300; keep the axis on the data
    shown = density[density > 0]
    if shown.size:
        ax.set_ylim(0.5 * shown.min(), 2.0 * max(shown.max(), np.nanmax(positive(law))))
    ax.set_xlabel(r"$x = N'\,\Gamma_m / \Gamma_N$  ($N'$: non-rattlers)")
    ax.set_ylabel(r"$P_m(x)$")
    if values is not None:
        from matplotlib.cm import ScalarMappable

        ax.figure.colorbar(ScalarMappable(norm, cmap), ax=ax, label=value_label)
    if legend:
        _legend(ax)
    return ax


def alpha_vs_gamma(gamma_n, alpha, alpha_err=None, fit=None, *, n=None, labels=None, ax=None,
                   legend: bool = True):
    """alpha against Gamma_N with the fit alpha = C + b N' / Gamma_N; log-log.

    ``alpha`` must be the anchored, absolute value (``AlphaGammaFit.alpha``
    after ``fit_alpha_gamma(..., anchor=...)``). A log axis cannot show
    alpha <= 0 (noise can push a small anchored alpha below zero): such
    packings, and NaN ones (outside the connected pairs), are left out and
    counted in the legend. Error bars that reach below zero run to the
    bottom of the axis.

    Parameters
    ----------
    gamma_n : (P,) array
        Gamma_N of each packing.
    alpha : (P,) array
        alpha of each packing (NaN allowed: not shown).
    alpha_err : (P,) array, optional
    fit : AlphaGammaFit, optional
        Fields ``b``, ``b_err``, ``C``, ``C_err``, and ``u (P,)`` =
        N'_p / Gamma_N,p. The line is drawn over the range of ``gamma_n``
        only, with N' the mean of ``n`` (default: of ``fit.u * gamma_n``).
    n : float or (P,) array, optional
        The non-rattler count N' used for the line.
    labels : str, optional
        Legend label of the points (default "packings").
    ax : matplotlib Axes, optional
    legend : bool

    Returns
    -------
    ax : matplotlib.axes.Axes
        One ErrorbarContainer (the packings shown) and, with a fit, one Line2D of the law.

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> from types import SimpleNamespace
    >>> g = np.geomspace(1e-4, 1e-1, 12)
    >>> al = 2.0 + 3.0 * 100 / g
    >>> fit = SimpleNamespace(b=3.0, b_err=0.1, C=2.0, C_err=0.5, u=100 / g, alpha=al)
    >>> ax = gg.plot.alpha_vs_gamma(g, al, 0.05 * al, fit)
    >>> ax.get_xscale(), ax.get_yscale(), len(ax.containers)
    ('log', 'log', 1)
    >>> plt.close(ax.figure)
    """
    g = vector(gamma_n, "gamma_n")
    if np.any(g <= 0):
        raise ValidationError("gamma_n must be positive (log axis)")
    al = vector(alpha, "alpha", g.size, missing=True)
    err = None if alpha_err is None else vector(alpha_err, "alpha_err", g.size, missing=True)
    ok = np.isfinite(al) & (al > 0)
    dropped = int(g.size - ok.sum())
    ax = axes(ax)
    name = "packings" if labels is None else str(labels)
    if dropped:
        name += rf" ({dropped} with $\alpha \leq 0$ or undefined not shown)"
    st = series_style(0)
    ax.errorbar(g[ok], al[ok], yerr=None if err is None else err[ok], ls="none", ms=4, capsize=2,
                elinewidth=0.8, color=st["color"], marker=st["marker"], label=name)
    if fit is not None:
        b, b_err = float(field(fit, "b", "alpha_vs_gamma")), float(field(fit, "b_err", "alpha_vs_gamma"))
        C, C_err = float(field(fit, "C", "alpha_vs_gamma")), float(field(fit, "C_err", "alpha_vs_gamma"))
        if not np.isfinite(C):
            raise ValidationError("fit.C is NaN (a fit without an anchor): the line needs absolute alphas")
        if n is None:
            u = vector(field(fit, "u", "alpha_vs_gamma"), "fit.u", g.size)
            count = float(np.mean(u * g))
        else:
            count = float(np.mean(vector(np.atleast_1d(n), "n")))
        if not ok.any():
            raise ValidationError("alpha has no positive value: nothing to draw the fit over")
        grid = np.geomspace(g[ok].min(), g[ok].max(), 200)
        ax.plot(grid, positive(C + b * count / grid), color="k", lw=1.5,
                label=(rf"$\alpha = C + b\,N'/\Gamma_N$: $b$ = {b:.3g} $\pm$ {b_err:.2g}, "
                       rf"$C$ = {C:.3g} $\pm$ {C_err:.2g}, $N'$ = {count:.0f}"))
    ax.set_xscale("log")
    ax.set_yscale("log", nonpositive="clip")
    ax.set_xlabel(r"$\Gamma_N$")
    ax.set_ylabel(r"$\alpha$")
    if legend:
        _legend(ax)
    return ax


def a_vs_z(z, a, a_err=None, m=None, ax=None, *, legend: bool = True):
    """The scaling-form parameter a against the mean contact number <z>, one series per cluster size m.

    Parameters
    ----------
    z : (K,) array, or (M, K) with ``a`` (M, K)
        <z> of each point.
    a : (K,) or (M, K) array
        a of each point; 2-D: row k is the series of cluster size ``m[k]``.
    a_err : array like ``a``, optional
    m : int, (K,) or (M,) int array
        Cluster size of each point (1-D ``a``) or of each row (2-D ``a``).
    ax : matplotlib Axes, optional
    legend : bool

    Returns
    -------
    ax : matplotlib.axes.Axes
        One ErrorbarContainer per m, in increasing m, points joined in increasing <z>.

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> z = np.tile(np.linspace(4.1, 5.5, 6), 2)
    >>> ax = gg.plot.a_vs_z(z, 1.5 * (z - 4.0) + 1, 0.05 + 0 * z, np.repeat([8, 16], 6))
    >>> [t.get_text() for t in ax.get_legend().get_texts()]
    ['$m$ = 8', '$m$ = 16']
    >>> plt.close(ax.figure)
    """
    if m is None:
        raise ValidationError("m is needed: the cluster size of each point or row")
    sizes = _int_array(m, "m")
    if np.ndim(a) == 2:
        a2 = np.asarray(a, np.float64)
        rows, cols = a2.shape
        if sizes.size != rows or sizes.ndim > 1:
            raise ValidationError(f"m must give one cluster size per row of a ({rows}), got shape {sizes.shape}")
        z2 = np.broadcast_to(z, (rows, cols)) if np.ndim(z) == 1 and np.size(z) == cols else np.asarray(z)
        if np.shape(z2) != a2.shape:
            raise ValidationError(f"z must have shape ({cols},) or {a2.shape}, got {np.shape(z)}")
        z, a, sizes = np.ravel(z2), a2.ravel(), np.repeat(sizes, cols)
        a_err = None if a_err is None else np.ravel(a_err)
    zv = vector(z, "z")
    av = vector(a, "a", zv.size)
    ev = None if a_err is None else vector(a_err, "a_err", zv.size, missing=True)
    mm = np.full(zv.size, int(sizes)) if sizes.ndim == 0 else sizes
    if mm.shape != zv.shape:
        raise ValidationError(f"m must be one integer or one per point ({zv.size}), got shape {sizes.shape}")
    ax = axes(ax)
    for k, size in enumerate(np.unique(mm)):
        sel = np.flatnonzero(mm == size)
        sel = sel[np.argsort(zv[sel], kind="stable")]
        st = series_style(k)
        ax.errorbar(zv[sel], av[sel], yerr=None if ev is None else ev[sel], ms=5, capsize=2, lw=1.0,
                    elinewidth=0.8, color=st["color"], marker=st["marker"], label=f"$m$ = {size}")
    ax.set_xlabel(r"$\langle z \rangle$")
    ax.set_ylabel(r"$a$")
    if legend:
        _legend(ax, title="cluster size")
    return ax
