"""Figures of one packing's graphs: force chains, grain cells, force tiling, a cluster's height map.

Lengths are in units of the large-grain diameter d, forces and heights in
the units of the packing's potential (``docs/conventions.md``).
"""
from __future__ import annotations

import numpy as np

from ..clusters import Cluster
from ..contacts import ContactNetwork
from ..errors import ValidationError
from ..heights import HeightField
from ..stress import GrainCells
from ._common import BOUNDARY, CLUSTER, CMAP, GRAIN, GRAIN_EDGE, HEIGHT, OKABE_ITO, RATTLER, axes, need

__all__ = ["force_chains", "grain_cells", "force_tiling", "height_map", "height_space"]

_X, _Y = r"$x\ /\ d$", r"$y\ /\ d$"
_HX, _HY = r"$h_x$ (force)", r"$h_y$ (force)"


def _box_outline(ax, box):
    x0, y0 = box.origin
    ax.plot([x0, x0 + box.lx, x0 + box.lx, x0, x0], [y0, y0, y0 + box.ly, y0 + box.ly, y0], "k--", lw=0.8)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel(_X)
    ax.set_ylabel(_Y)


def _force_widths(net: ContactNetwork, width: float) -> np.ndarray:
    """Line width of every contact: ``width`` for the largest |f_n|, proportional below."""
    f = np.abs(net.normal_forces)
    top = float(f.max()) if f.size else 0.0
    return width * f / (top if top > 0 else 1.0)


def force_chains(net: ContactNetwork, ax=None, *, width: float = 4.0, color=OKABE_ITO[6]):
    """Grains as disks (rattlers near white) and each contact as a line of width proportional to |f_n|.

    Parameters
    ----------
    net : ContactNetwork
    ax : matplotlib Axes, optional
        Drawn on a new figure when None.
    width : float
        Line width (points) of the largest normal force (4).
    color : matplotlib colour of the force lines (black).

    Returns
    -------
    ax : matplotlib.axes.Axes
        With one PatchCollection (grains, wrapped into a periodic box) and one LineCollection (contacts, in
        ``net.edges`` order); x and y in large diameters d.

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(4) for i in range(4)])
    >>> net = gg.contacts(gg.Packing(x, [0.505] * 16, gg.Box(4.0, 2 * 3 ** 0.5)))
    >>> ax = gg.plot.force_chains(net)
    >>> len(ax.collections[1].get_segments()) == net.n_contacts
    True
    >>> plt.close(ax.figure)
    """
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle

    need(net, ContactNetwork, "force_chains")
    ax = axes(ax)
    pk = net.packing
    x = pk.wrapped() if pk.box.periodic else pk.positions
    face = np.where(net.rattlers[:, None], _rgba(RATTLER), _rgba(GRAIN))
    ax.add_collection(PatchCollection([Circle(c, r) for c, r in zip(x, pk.radii)], facecolor=face,
                                      edgecolor=GRAIN_EDGE, linewidth=0.3))
    start = x[net.edges[:, 0]]
    ax.add_collection(LineCollection(np.stack([start, start + net.branches], axis=1),
                                     linewidths=_force_widths(net, width), colors=color))
    _box_outline(ax, pk.box)
    return ax


def _rgba(color):
    from matplotlib.colors import to_rgba

    return np.array(to_rgba(color))


def grain_cells(cells: GrainCells, ax=None, *, color=OKABE_ITO[0]):
    """The grain cells (contact points and void centres in turn), outlined; they tile the box.

    Parameters
    ----------
    cells : GrainCells
    ax : matplotlib Axes, optional
    color : matplotlib colour of the outlines (Okabe–Ito blue).

    Returns
    -------
    ax : matplotlib.axes.Axes
        With one PolyCollection of the non-rattlers' cells.

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(4) for i in range(4)])
    >>> cells = gg.grain_cells(gg.void_graph(gg.contacts(gg.Packing(x, [0.505] * 16, gg.Box(4.0, 2 * 3 ** 0.5)))))
    >>> ax = gg.plot.grain_cells(cells)
    >>> len(ax.collections[0].get_paths())
    16
    >>> plt.close(ax.figure)
    """
    from matplotlib.collections import PolyCollection

    need(cells, GrainCells, "grain_cells")
    ax = axes(ax)
    grains = np.flatnonzero(np.diff(cells.ptr) > 0)
    ax.add_collection(PolyCollection([cells.polygon(g) for g in grains], facecolor="none", edgecolor=color,
                                     linewidth=0.4))
    _box_outline(ax, cells.voids.network.packing.box)
    return ax


def force_tiling(heights: HeightField, ax=None, *, cmap=CMAP, colorbar: bool = True):
    """The force tiling (Maxwell–Cremona reciprocal figure), tiles coloured by area.

    Each grain's tile is the polygon of the heights of its voids; its edges
    are the grain's contact forces.

    Parameters
    ----------
    heights : HeightField
    ax : matplotlib Axes, optional
    cmap : matplotlib colour map of the tile areas ("cividis").
    colorbar : bool
        Add a colour bar of the tile areas.

    Returns
    -------
    ax : matplotlib.axes.Axes
        With one PolyCollection of the non-rattlers' tiles (its array: the tile areas, force^2); axes
        ``h_x``, ``h_y`` in force units.

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(4) for i in range(4)])
    >>> h = gg.height_field(gg.void_graph(gg.contacts(gg.Packing(x, [0.505] * 16, gg.Box(4.0, 2 * 3 ** 0.5)))))
    >>> ax = gg.plot.force_tiling(h)
    >>> ax.get_xlabel()
    '$h_x$ (force)'
    >>> plt.close(ax.figure)
    """
    from matplotlib.collections import PolyCollection

    need(heights, HeightField, "force_tiling")
    ax = axes(ax)
    ptr, xy = heights.tiles()
    grains = np.flatnonzero(np.diff(ptr) > 0)
    pc = PolyCollection([xy[ptr[g]:ptr[g + 1]] for g in grains], array=heights.tile_areas[grains], cmap=cmap,
                        edgecolor="k", linewidth=0.2)
    ax.add_collection(pc)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel(_HX)
    ax.set_ylabel(_HY)
    if colorbar:
        ax.figure.colorbar(pc, ax=ax, label="tile area (force$^2$)")
    return ax


# ---- one cluster: its boundary voids and their heights -----------------------

def _boundary(heights: HeightField, cluster: Cluster, gauge: str):
    """Boundary void copies of ``cluster``: void, centre (B, 2), dp (B, 2), height (B, 2), gauge offset (2,).

    ``dp`` is the sum over member grains touching the copy of ``p_a - p_b``;
    ``height`` the copy's height, less the offset the gauge chooses.
    """
    need(heights, HeightField, "the height map")
    need(cluster, Cluster, "the height map")
    if gauge not in ("mean", "origin"):
        raise ValidationError(f"gauge must be 'mean' or 'origin', got {gauge!r}")
    v = heights.voids
    void, img, count, dp, h = cluster._groups(heights)
    b = count < v.void_sizes[void]
    void, img, dp, h = void[b], img[b], dp[b], h[b]
    centre = v.centers[void] + img * v.network.packing.box.lengths
    offset = h.mean(axis=0) if gauge == "mean" and h.size else np.zeros(2)
    return void, centre, dp, h - offset, offset


def _copies(box, lo, hi, points):
    """Integer image shifts (S, 2) of the box that can bring some of ``points`` into the window [lo, hi]."""
    if not box.periodic:
        return np.zeros((1, 2), np.int64)
    L = box.lengths
    a = np.floor((lo - points.max(axis=0)) / L).astype(np.int64)
    b = np.ceil((hi - points.min(axis=0)) / L).astype(np.int64)
    sx, sy = np.meshgrid(np.arange(a[0], b[0] + 1), np.arange(a[1], b[1] + 1), indexing="ij")
    return np.stack([sx.ravel(), sy.ravel()], axis=1)


def height_map(heights: HeightField, cluster: Cluster, ax=None, *, pad: float = 1.0, height_scale=None,
               gauge: str = "mean", width: float = 3.0, legend: bool = True):
    """A cluster in its packing, with the heights of its boundary voids and the boundary vectors of the sum.

    Draws, in the cluster's unwrapped frame and zoomed on it: the grains
    (light grey; the cluster's members filled green), the contact network
    (black lines, width proportional to |f_n|), the centre of each boundary
    void copy mu (``VoidGraph.centers + image * L``), its height vector h_mu
    (vermillion arrow, scaled) and its boundary vector (blue arrow, true
    length)

        delta p_mu = sum over grains i of A touching mu of (p_a - p_b),

    p_a, p_b the contact points of i before and after mu, so that
    ``Sigma_A = sum_mu delta p_mu (x) h_mu`` (DESIGN §6).

    Parameters
    ----------
    heights : HeightField
    cluster : Cluster
        Of the network of ``heights``.
    ax : matplotlib Axes, optional
    pad : float
        Margin around the cluster's grains, in large diameters d (1).
    height_scale : float, optional
        Arrow length (d) per unit of height. Default: the longest height
        arrow is 1.5 d long.
    gauge : {"mean", "origin"}
        ``"mean"`` (default): heights drawn relative to their mean over the
        boundary voids, so the arrows show how they vary along the boundary;
        ``"origin"``: as stored (height 0 at the field's origin void). Both
        give the same boundary sum (the ``dp`` add up to zero).
    width : float
        Line width (points) of the largest contact force.
    legend : bool
        Add a legend (outside the axes, right; it gives the arrow scale of the heights).

    Returns
    -------
    ax : matplotlib.axes.Axes
        Artists by gid: ``"grains"``, ``"cluster"`` (members), ``"contacts"`` (LineCollection),
        ``"boundary voids"`` (their centres), ``"heights"`` and ``"boundary vectors"`` (Quiver, one arrow
        per boundary void copy, in the order of ``cluster.boundary_voids(heights)``).

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(6) for i in range(6)])
    >>> net = gg.contacts(gg.Packing(x, [0.505] * 36, gg.Box(6.0, 3 * 3 ** 0.5)))
    >>> h = gg.height_field(gg.void_graph(net))
    >>> c = gg.sample_clusters(net, 7, seeds=[14])[0]
    >>> ax = gg.plot.height_map(h, c)
    >>> q = next(a for a in ax.get_children() if a.get_gid() == "heights")
    >>> q.N == len(c.boundary_voids(h)[0])
    True
    >>> plt.close(ax.figure)
    """
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch

    void, centre, dp, h, _ = _boundary(heights, cluster, gauge)
    ax = axes(ax)
    net = cluster.network
    pk = net.packing
    member = cluster.positions
    rad = pk.radii[cluster.grains]
    lo = np.min(member - rad[:, None], axis=0) - pad
    hi = np.max(member + rad[:, None], axis=0) + pad
    reach = float(pk.radii.max())
    shifts = _copies(pk.box, lo - reach, hi + reach, pk.positions)

    disks, faces, segs, lw = [], [], [], []
    ends = net.branches
    wide = _force_widths(net, width)
    for s in shifts * pk.box.lengths:
        x = pk.positions + s
        near = np.all((x > lo - pk.radii[:, None]) & (x < hi + pk.radii[:, None]), axis=1)
        disks += [Circle(c, r) for c, r in zip(x[near], pk.radii[near])]
        faces += [RATTLER if r else GRAIN for r in net.rattlers[near]]
        a = x[net.edges[:, 0]]
        b = a + ends
        keep = np.all((a > lo) & (a < hi), axis=1) | np.all((b > lo) & (b < hi), axis=1)
        segs.append(np.stack([a[keep], b[keep]], axis=1))
        lw.append(wide[keep])
    grains = PatchCollection(disks, facecolor=faces, edgecolor=GRAIN_EDGE, linewidth=0.4, zorder=1)
    grains.set_gid("grains")
    ax.add_collection(grains)
    members = PatchCollection([Circle(c, r) for c, r in zip(member, rad)], facecolor=CLUSTER,
                              edgecolor="k", linewidth=0.6, zorder=2)
    members.set_gid("cluster")
    ax.add_collection(members)
    lines = LineCollection(np.concatenate(segs), linewidths=np.concatenate(lw), colors="k", zorder=3)
    lines.set_gid("contacts")
    ax.add_collection(lines)

    centres, = ax.plot(centre[:, 0], centre[:, 1], "o", ms=3.5, color="k", zorder=5)
    centres.set_gid("boundary voids")
    size = np.hypot(h[:, 0], h[:, 1])
    top = float(size.max()) if size.size else 0.0
    scale = float(height_scale) if height_scale is not None else (1.5 / top if top > 0 else 1.0)
    if not scale > 0 or not np.isfinite(scale):
        raise ValidationError(f"height_scale must be a positive number, got {height_scale!r}")
    arrow = {"angles": "xy", "scale_units": "xy", "width": 0.005, "headwidth": 4, "headlength": 5, "zorder": 6}
    qh = ax.quiver(centre[:, 0], centre[:, 1], h[:, 0], h[:, 1], color=HEIGHT, scale=1.0 / scale, **arrow)
    qh.set_gid("heights")
    qd = ax.quiver(centre[:, 0], centre[:, 1], dp[:, 0], dp[:, 1], color=BOUNDARY, scale=1.0, **arrow)
    qd.set_gid("boundary vectors")

    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel(_X)
    ax.set_ylabel(_Y)
    if legend:
        rel = r" $-\ \langle h\rangle$" if gauge == "mean" else ""
        handles = [Patch(facecolor=CLUSTER, edgecolor="k", label=f"cluster, $m$ = {cluster.m}"),
                   Line2D([], [], color="k", lw=1.5, label=r"contacts (width $\propto |f_n|$)"),
                   Line2D([], [], color="k", marker="o", ls="", ms=4, label=r"boundary void centre $v_\mu$"),
                   Line2D([], [], color=HEIGHT, lw=2,
                          label=rf"height $h_\mu${rel}" + "\n" + rf"(arrow length 1 $d$ = {1.0 / scale:.3g} force)"),
                   Line2D([], [], color=BOUNDARY, lw=2,
                          label=r"$\delta p_\mu = \sum_{i\in A}(p_a - p_b)$" + "\n(true length)")]
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                  fontsize="small", labelspacing=0.9)
    return ax


def height_space(heights: HeightField, cluster: Cluster, ax=None, *, gauge: str = "mean", legend: bool = True):
    """The cluster in height space: its members' force tiles and the heights of its boundary voids.

    The tiles of the members (each the polygon of the heights of its voids)
    tile a region of the force tiling whose corners on its outline are the
    boundary voids' heights h_mu; ``Sigma_A`` depends on those only.

    Parameters
    ----------
    heights : HeightField
    cluster : Cluster
    ax : matplotlib Axes, optional
    gauge : {"mean", "origin"}
        As in :func:`height_map` (use the same gauge to read the two side by side).
    legend : bool

    Returns
    -------
    ax : matplotlib.axes.Axes
        With a PolyCollection of the member tiles (gid ``"tiles"``, one per member) and the boundary heights
        (gid ``"boundary heights"``); axes ``h_x``, ``h_y`` in force units.

    Examples
    --------
    >>> import granograph as gg, numpy as np, matplotlib.pyplot as plt
    >>> x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(6) for i in range(6)])
    >>> net = gg.contacts(gg.Packing(x, [0.505] * 36, gg.Box(6.0, 3 * 3 ** 0.5)))
    >>> h = gg.height_field(gg.void_graph(net))
    >>> ax = gg.plot.height_space(h, gg.sample_clusters(net, 7, seeds=[14])[0])
    >>> len(next(a for a in ax.get_children() if a.get_gid() == "tiles").get_paths())
    7
    >>> plt.close(ax.figure)
    """
    from matplotlib.collections import PolyCollection

    _, _, _, h, offset = _boundary(heights, cluster, gauge)
    ax = axes(ax)
    ptr, xy = heights.tiles()
    jumps = heights.jumps
    polys = [xy[ptr[g]:ptr[g + 1]] + t @ jumps - offset for g, t in zip(cluster.grains, cluster.images)]
    tiles = PolyCollection(polys, facecolor=CLUSTER, edgecolor="k", linewidth=0.6, alpha=0.8,
                           label=f"member tiles ($m$ = {cluster.m})")
    tiles.set_gid("tiles")
    ax.add_collection(tiles)
    pts, = ax.plot(h[:, 0], h[:, 1], "o", ms=5, color=HEIGHT, label=r"boundary heights $h_\mu$", zorder=3)
    pts.set_gid("boundary heights")
    ax.autoscale_view()
    ax.set_aspect("equal")
    rel = r" $-\ \langle h\rangle$" if gauge == "mean" else ""
    ax.set_xlabel(r"$h_x$" + rel + " (force)")
    ax.set_ylabel(r"$h_y$" + rel + " (force)")
    if legend:
        ax.legend(loc="best", fontsize="small")
    return ax
