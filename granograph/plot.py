"""Figures of a packing's graphs: force chains, grain cells, force tiling.

Every function draws on ``ax`` (a new figure's axes when None), returns the
Axes and never calls ``plt.show()``; matplotlib is imported only when a
function is called.
"""
from __future__ import annotations

import numpy as np

from .contacts import ContactNetwork
from .errors import ValidationError
from .heights import HeightField
from .stress import GrainCells

__all__ = ["force_chains", "grain_cells", "force_tiling"]


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.figure().add_subplot()
    return ax


def _box_outline(ax, box):
    x0, y0 = box.origin
    ax.plot([x0, x0 + box.lx, x0 + box.lx, x0, x0], [y0, y0, y0 + box.ly, y0 + box.ly, y0], "k--", lw=0.8)
    ax.set_aspect("equal")
    ax.autoscale_view()


def _need(value, kind, name):
    if not isinstance(value, kind):
        raise ValidationError(f"{name} needs a {kind.__name__}, got {type(value).__name__}")


def force_chains(net: ContactNetwork, ax=None, *, width: float = 4.0, color="firebrick"):
    """Grains as disks (rattlers light grey) and each contact as a line of width proportional to |f_n|.

    Parameters
    ----------
    net : ContactNetwork
    ax : matplotlib Axes, optional
    width : float
        Line width (points) of the largest normal force (4).
    color : matplotlib colour of the force lines.

    Returns
    -------
    matplotlib Axes, with one PatchCollection (grains) and one LineCollection
    (contacts, in ``net.edges`` order).
    """
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle

    _need(net, ContactNetwork, "force_chains")
    ax = _axes(ax)
    pk = net.packing
    x = pk.wrapped() if pk.box.periodic else pk.positions
    face = np.where(net.rattlers[:, None], [0.95, 0.95, 0.95, 1.0], [0.85, 0.88, 0.95, 1.0])
    ax.add_collection(PatchCollection([Circle(c, r) for c, r in zip(x, pk.radii)], facecolor=face,
                                      edgecolor="0.6", linewidth=0.3))
    start = x[net.edges[:, 0]]
    f = np.abs(net.normal_forces)
    top = float(f.max()) if f.size else 1.0
    ax.add_collection(LineCollection(np.stack([start, start + net.branches], axis=1),
                                     linewidths=width * f / (top if top > 0 else 1.0), colors=color))
    _box_outline(ax, pk.box)
    return ax


def grain_cells(cells: GrainCells, ax=None, *, color="navy"):
    """The grain cells (contact points and void centres in turn), outlined.

    Returns
    -------
    matplotlib Axes, with one PolyCollection of the non-rattlers' cells.
    """
    from matplotlib.collections import PolyCollection

    _need(cells, GrainCells, "grain_cells")
    ax = _axes(ax)
    grains = np.flatnonzero(np.diff(cells.ptr) > 0)
    ax.add_collection(PolyCollection([cells.polygon(g) for g in grains], facecolor="none", edgecolor=color,
                                     linewidth=0.4))
    _box_outline(ax, cells.voids.network.packing.box)
    return ax


def force_tiling(heights: HeightField, ax=None, *, cmap="viridis", colorbar: bool = True):
    """The force tiling (Maxwell–Cremona reciprocal figure), tiles coloured by area.

    Each grain's tile is the polygon of the heights of its voids; its edges
    are the grain's contact forces.

    Returns
    -------
    matplotlib Axes, with one PolyCollection of the non-rattlers' tiles.
    """
    from matplotlib.collections import PolyCollection

    _need(heights, HeightField, "force_tiling")
    ax = _axes(ax)
    ptr, xy = heights.tiles()
    grains = np.flatnonzero(np.diff(ptr) > 0)
    pc = PolyCollection([xy[ptr[g]:ptr[g + 1]] for g in grains], array=heights.tile_areas[grains], cmap=cmap,
                        edgecolor="k", linewidth=0.2)
    ax.add_collection(pc)
    ax.autoscale_view()
    ax.set_aspect("equal")
    if colorbar:
        ax.figure.colorbar(pc, ax=ax, label="tile area (force$^2$)")
    return ax
