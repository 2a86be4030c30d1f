"""Sums over clusters: ``Sigma_A`` by boundary sums, ``Gamma_m``, ``kappa_m``, areas and tile areas (DESIGN §6, §7).

A cluster's stress ``Sigma_A = sum_{i in A} sigma_i`` equals a sum over the
voids on its boundary only:

    Sigma_A = sum_{boundary voids mu} [sum_{i in A touching mu} (p_a - p_b)] (x) h_mu

(p_a, p_b: the contact points of i before and after mu, counterclockwise
around i). The bulk sum and the boundary sum agree to round-off plus the
closure error; adding a constant to all heights changes no boundary sum.

Every function takes a :class:`~granograph.ClusterSet` (summed in the
kernels without a Python loop over clusters) or a sequence of
:class:`~granograph.Cluster`. Conventions: ``docs/conventions.md``.
"""
from __future__ import annotations

import numpy as np

from .._kernels.clusters import boundary_groups, boundary_stresses, boundary_tile_areas, contact_virials
from ..errors import ValidationError
from ..heights import HeightField
from ..stress import grain_stresses
from .values import Cluster, ClusterSet, _cells, _clusters_of

__all__ = ["cluster_stresses", "cluster_gamma", "cluster_kappa", "cluster_areas", "cluster_tile_areas",
           "BOUNDARY_RULES"]

#: How a contact crossing the cluster boundary counts in Gamma_m.
BOUNDARY_RULES = ("half", "full", "drop")


def _as_set(heights: HeightField, clusters) -> ClusterSet:
    if not isinstance(heights, HeightField):
        raise ValidationError(f"expected a HeightField, got {type(heights).__name__}")
    return _clusters_of(heights.voids.network, clusters, "height field")


def cluster_areas(cells, clusters) -> np.ndarray:
    """Area of every cluster, the sum of its members' grain-cell areas, (K,) (length^2).

    Parameters
    ----------
    cells : VoidGraph or GrainCells
        Pass the GrainCells (``grain_cells(voids)``) to reuse them over many calls.
    clusters : ClusterSet or sequence of Cluster

    Examples
    --------
    >>> import granograph as gg, numpy as np
    >>> x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(4) for i in range(4)])
    >>> net = gg.contacts(gg.Packing(x, [0.505] * 16, gg.Box(4.0, 2 * 3 ** 0.5)))
    >>> cells = gg.grain_cells(gg.void_graph(net))
    >>> parts = gg.sample_clusters(net, 4, seeds=[0, 5])
    >>> np.round(gg.cluster_areas(cells, parts) / (3 ** 0.5 / 2), 9).tolist()
    [4.0, 4.0]
    """
    cells = _cells(cells)
    cs = _clusters_of(cells.voids.network, clusters, "cells")
    if len(cs) == 0:
        return np.zeros(0)
    return np.add.reduceat(cells.areas[cs.members], cs.offsets[:-1])


def _boundary_args(heights: HeightField, cs: ClusterSet):
    v = heights.voids
    pk = v.network.packing
    return ((cs.offsets, cs.members, cs.images), _corners(v), v.void_sizes, _field(heights), pk.positions,
            (pk.box.lx, pk.box.ly, pk.box.periodic))


def _corners(v):
    """The corner arrays of a VoidGraph as the cluster kernels take them (granograph._kernels.clusters)."""
    return v.rotation_ptr, v.rotation, v.rotation_next, v.void_of, v.corner_images, v.half_points


def _graph(v):
    """The contact graph of a VoidGraph in rotation order, as the cluster kernels take it."""
    return v.rotation_ptr, v.rotation, v.half_grains, v.half_shifts


def _field(heights: HeightField):
    """The heights and the two jump vectors as the cluster kernels take them."""
    return heights.heights, heights.jumps[0].copy(), heights.jumps[1].copy()


def cluster_stresses(heights: HeightField, clusters, method: str = "boundary") -> np.ndarray:
    """``Sigma_A`` of many clusters, (K, 2, 2) (force x length; compression positive).

    Parameters
    ----------
    heights : HeightField
    clusters : ClusterSet or sequence of Cluster
        All of the network of ``heights``.
    method : {"boundary", "bulk"}
        ``"boundary"``: the sum over boundary voids of ``(sum p_a - p_b) (x) h``.
        ``"bulk"``: the sum of the members' grain stresses from forces,
        ``sum_{i in A} sum_j d_ij (x) f_ij``.

    Examples
    --------
    >>> import granograph as gg, numpy as np
    >>> net = gg.contacts(gg.fixed_phi(n=64, phi=0.9, rng=1))
    >>> h = gg.height_field(gg.void_graph(net))
    >>> cs = gg.sample_clusters(net, 10, seeds=5, rng=0)
    >>> s = gg.cluster_stresses(h, cs)
    >>> s.shape, bool(np.allclose(s, gg.cluster_stresses(h, cs, "bulk"), rtol=0, atol=1e-9 * np.abs(s).max()))
    ((5, 2, 2), True)
    """
    cs = _as_set(heights, clusters)
    if method not in ("boundary", "bulk"):
        raise ValidationError(f"method must be 'boundary' or 'bulk', got {method!r}")
    if len(cs) == 0:
        return np.zeros((0, 2, 2))
    if method == "bulk":
        sig = grain_stresses(heights.voids.network)[cs.members]
        return np.add.reduceat(sig, cs.offsets[:-1], axis=0)
    return boundary_stresses(*_boundary_args(heights, cs))


def cluster_kappa(heights: HeightField, clusters) -> np.ndarray:
    """``kappa_m = det Sigma_A`` of every cluster, (K,) (force^2 x length^2).

    The second invariant of the cluster stress (DESIGN §7), with ``Sigma_A``
    by the boundary sum (:func:`cluster_stresses`):
    ``kappa = Sigma_xx Sigma_yy - Sigma_xy Sigma_yx``.

    Parameters
    ----------
    heights : HeightField
    clusters : ClusterSet or sequence of Cluster

    Examples
    --------
    >>> import granograph as gg, numpy as np
    >>> x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(6) for i in range(6)])
    >>> net = gg.contacts(gg.Packing(x, [0.505] * 36, gg.Box(6.0, 3 * 3 ** 0.5)), "linear-spring")
    >>> h = gg.height_field(gg.void_graph(net))
    >>> cs = gg.sample_clusters(net, 7)
    >>> k = gg.cluster_kappa(h, cs)
    >>> bool(np.allclose(k, np.linalg.det(gg.cluster_stresses(h, cs, "bulk"))))
    True
    """
    s = cluster_stresses(heights, clusters, "boundary")
    return s[:, 0, 0] * s[:, 1, 1] - s[:, 0, 1] * s[:, 1, 0]


def cluster_tile_areas(heights: HeightField, clusters, method: str = "boundary") -> np.ndarray:
    """Force-tile area ``A_m`` of every cluster: the signed area of its members' force tiles, (K,) (force^2).

    Each grain's tile is the polygon of the heights of its voids
    (:meth:`HeightField.tiles`); its edges are the forces the grain exerts.
    Neighbouring tiles share the edge of their contact, so the members' tiles
    of a repulsive frictionless cluster tile a region of the height plane
    whose outline runs through the heights of the cluster's boundary voids:

        A_m = 1/2 sum over contacts c leaving the cluster of h_before(c) x h_after(c)

    (``h_before``, ``h_after``: the heights of the void copies before and
    after c counterclockwise around its member, ``a x b = a_x b_y - a_y b_x``).
    A contact inside the cluster is crossed once from each side between the
    same two void copies, so it drops out, and so do the heights of the
    internal voids. The periodic images are explicit: the copy of a void
    moved by ``I`` box vectors has height ``h + I . (H_x, H_y)``
    (:func:`granograph.expected_jumps`); a cluster that meets one void in two
    images sees both copies. The sum does not change when a constant is added
    to every height (the forces on the cluster's boundary add up to zero).

    Frictional networks: the tiles still close (each grain is in force
    balance) and still share their contact edges, but with tangential forces
    a tile's edges need not turn counterclockwise, so tiles may be
    non-convex, self-intersecting and overlap their neighbours. ``A_m`` is
    then the signed area, the integral over the height plane of the winding
    number of the cluster's outline (each tile's shoelace, summed), which is
    what both methods compute; it is additive over a partition, but it is
    not the area of a region and a single tile may have a negative one. For
    frictionless repulsive forces every tile is convex and counterclockwise
    and ``A_m`` is a plain area, > 0.

    Over a partition of a periodic packing the areas add up to the area of
    one period of the tiling, ``H_x x H_y = det(Sigma) / (Lx Ly)``.

    Parameters
    ----------
    heights : HeightField
    clusters : ClusterSet or sequence of Cluster
    method : {"boundary", "tiles"}
        ``"boundary"``: the sum over the contacts leaving the cluster (the
        boundary voids' heights alone); ``"tiles"``: the sum of the members'
        tile areas (:attr:`HeightField.tile_areas`). They agree to round-off.

    Examples
    --------
    >>> import granograph as gg, numpy as np
    >>> h = gg.height_field(gg.void_graph(gg.contacts(gg.fixed_phi(n=64, phi=0.9, rng=1))))
    >>> cs = gg.sample_clusters(h.voids.network, 10, seeds=5, rng=0)
    >>> a = gg.cluster_tile_areas(h, cs)
    >>> bool(np.all(a > 0)), bool(np.allclose(a, gg.cluster_tile_areas(h, cs, "tiles"), rtol=1e-10, atol=0))
    (True, True)
    """
    cs = _as_set(heights, clusters)
    if method not in ("boundary", "tiles"):
        raise ValidationError(f"method must be 'boundary' or 'tiles', got {method!r}")
    if len(cs) == 0:
        return np.zeros(0)
    if method == "tiles":
        return np.add.reduceat(heights.tile_areas[cs.members], cs.offsets[:-1])
    v = heights.voids
    return boundary_tile_areas((cs.offsets, cs.members, cs.images), _graph(v), (v.void_of, v.corner_images),
                               _field(heights), v.network.n_grains)


def cluster_gamma(heights: HeightField, clusters, boundary: str = "half") -> np.ndarray:
    """``Gamma_m`` of every cluster, (K,) (force x length).

    Parameters
    ----------
    heights : HeightField
    clusters : ClusterSet or sequence of Cluster
    boundary : {"half", "full", "drop"}
        How a contact crossing the cluster boundary counts (internal contacts
        always give ``r_ij |f|``, or ``b_ij . f_ij`` with friction):

        - ``"half"`` (default, DESIGN §6): ``|d_ij| |f|``, the half that belongs
          to the member grain; then ``Gamma_m = trace(Sigma_A)``, computed from
          the boundary sum over the cluster's boundary voids (the trace of
          :func:`cluster_stresses`, bit for bit);
        - ``"full"``: the whole ``r_ij |f|``;
        - ``"drop"``: nothing.

    Examples
    --------
    >>> import granograph as gg, numpy as np
    >>> x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(6) for i in range(6)])
    >>> pk = gg.Packing(x, [0.505] * 36, gg.Box(6.0, 3 * 3 ** 0.5))
    >>> net = gg.contacts(pk, "linear-spring")
    >>> h = gg.height_field(gg.void_graph(net))
    >>> g = gg.cluster_gamma(h, gg.sample_clusters(net, 7))
    >>> bool(np.allclose(g, g[0]))
    True
    """
    if boundary not in BOUNDARY_RULES:
        raise ValidationError(f"boundary must be one of {BOUNDARY_RULES}, got {boundary!r}")
    cs = _as_set(heights, clusters)
    if len(cs) == 0:
        return np.zeros(0)
    if boundary == "half":
        # the trace of the boundary kernel's Sigma_A, taken here: a trace-only kernel is slower
        # (docs/graphs.md, "Speed of clusters")
        s = boundary_stresses(*_boundary_args(heights, cs))
        return s[:, 0, 0] + s[:, 1, 1]
    v = heights.voids
    net = v.network
    parts = contact_virials((cs.offsets, cs.members, cs.images), _graph(v), v.half_points, v.half_forces,
                            net.packing.positions, net.n_grains)
    if boundary == "drop":
        return parts[:, 0].copy()
    return parts.sum(axis=1)


def _boundary_groups(heights: HeightField, cluster: Cluster):
    """One cluster's corners summed per void copy, as the boundary kernel groups them.

    Returns ``(voids, images, count, dp, height)``: per void copy that the
    cluster touches, its void, image, the number of the cluster's corners in
    it, their summed ``p_a - p_b`` and the copy's height. A copy is on the
    boundary when ``count`` is less than the void's size
    (:meth:`Cluster.boundary_voids`).
    """
    v = heights.voids
    _as_set(heights, [cluster])
    return boundary_groups((cluster.grains, cluster.images), _corners(v), _field(heights))
