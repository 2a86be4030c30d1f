"""Clusters of grains and their stresses by boundary sums (DESIGN §6).

A cluster A is a connected set of grains of the contact graph, each with one
unwrapped image. Its stress ``Sigma_A = sum_{i in A} sigma_i`` equals a sum
over the voids on its boundary only:

    Sigma_A = sum_{boundary voids mu} [sum_{i in A touching mu} (p_a - p_b)] (x) h_mu

(p_a, p_b: the contact points of i before and after mu, counterclockwise
around i). The bulk sum and the boundary sum agree to round-off plus the
closure error; adding a constant to all heights changes no boundary sum.
Conventions: ``docs/conventions.md``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels.clusters import IMAGE_RANGE, boundary_groups, boundary_stresses, contact_virials, grow_clusters
from ._kernels.csr import group_by
from .contacts import ContactNetwork, _ro
from .errors import ValidationError
from .heights import HeightField
from .packing import _int_array, _int_value
from .stress import GrainCells, grain_cells, grain_stresses
from .voids import VoidGraph

__all__ = ["Cluster", "sample_clusters", "cluster_stresses", "cluster_gamma", "cluster_areas", "BOUNDARY_RULES"]

#: How a contact crossing the cluster boundary counts in Gamma_m.
BOUNDARY_RULES = ("half", "full", "drop")


@dataclass(frozen=True, eq=False)
class Cluster:
    """A connected set of grains with one unwrapped image each.

    Attributes
    ----------
    network : ContactNetwork
    grains : (m,) int64
        Member grains (non-rattlers, distinct), in the order they joined.
    images : (m, 2) int64
        Image of each member (its unwrapped position is ``x + image * L``);
        every internal contact joins consistent images.

    Build clusters with :func:`sample_clusters` or :meth:`Cluster.from_grains`.
    """

    network: ContactNetwork
    grains: np.ndarray
    images: np.ndarray

    def __post_init__(self):
        if not isinstance(self.network, ContactNetwork):
            raise ValidationError("Cluster.network must be a ContactNetwork")
        g = _ro(self.grains, np.int64, "grains", (np.shape(self.grains)[0],))
        if g.size == 0:
            raise ValidationError("a cluster needs at least one grain")
        n = self.network.n_grains
        if g.min() < 0 or g.max() >= n:
            raise ValidationError(f"cluster grain index out of range 0..{n - 1}")
        if np.unique(g).size != g.size:
            raise ValidationError("cluster grains must be distinct")
        if np.any(self.network.rattlers[g]):
            raise ValidationError(f"rattlers cannot be cluster members: {g[self.network.rattlers[g]].tolist()[:10]}")
        object.__setattr__(self, "grains", g)
        object.__setattr__(self, "images", _ro(self.images, np.int64, "images", (g.size, 2)))

    @classmethod
    def from_grains(cls, network: ContactNetwork, grains) -> "Cluster":
        """The cluster of the given grains, images found by a walk over its contacts.

        Raises
        ------
        ValidationError
            If the grains are not connected by active contacts, or if the
            cluster wraps the periodic box (a grain reached in two images).
        """
        g = np.unique(_int_array(grains, "grains").reshape(-1))
        if g.size == 0 or g.min() < 0 or g.max() >= network.n_grains:
            raise ValidationError("cluster grains must be valid grain indices")
        inside = np.zeros(network.n_grains, bool)
        inside[g] = True
        act = network.active & inside[network.edges[:, 0]] & inside[network.edges[:, 1]]
        e, s = network.edges[act], network.shifts[act]
        img = {int(g[0]): (0, 0)}
        stack = [int(g[0])]
        adj: dict[int, list] = {}
        for (i, j), (sx, sy) in zip(e.tolist(), s.tolist()):
            adj.setdefault(i, []).append((j, sx, sy))
            adj.setdefault(j, []).append((i, -sx, -sy))
        while stack:
            a = stack.pop()
            ta = img[a]
            for b, sx, sy in adj.get(a, ()):
                tb = (ta[0] + sx, ta[1] + sy)
                if b not in img:
                    img[b] = tb
                    stack.append(b)
                elif img[b] != tb:
                    raise ValidationError(f"cluster wraps the periodic box: grain {b} is reached in two images")
        if len(img) != g.size:
            missing = sorted(set(g.tolist()) - set(img))
            raise ValidationError(f"cluster grains are not connected by contacts: {missing[:10]} cut off")
        return cls(network, g, np.array([img[int(k)] for k in g], np.int64))

    @classmethod
    def from_window(cls, network: ContactNetwork, window) -> "Cluster":
        """The non-rattler grains whose centres lie in a shapely geometry (a window on experimental data).

        Centres are taken as stored (wrapped into the box first when it is
        periodic). The grains must form one contact-connected set
        (:meth:`from_grains` raises otherwise).

        Parameters
        ----------
        network : ContactNetwork
        window : shapely geometry
            A Polygon, MultiPolygon, ... in the packing's coordinates.

        Raises
        ------
        ValidationError
            Not a shapely geometry, no grain inside, or the grains inside are
            not connected.
        """
        import shapely

        if not isinstance(window, shapely.Geometry):
            raise ValidationError(f"window must be a shapely geometry, got {type(window).__name__}")
        pk = network.packing
        x = pk.wrapped() if pk.box.periodic else pk.positions
        inside = shapely.contains_xy(window, x[:, 0], x[:, 1]) & ~network.rattlers
        if not inside.any():
            raise ValidationError("no non-rattler grain has its centre in the window")
        return cls.from_grains(network, np.flatnonzero(inside))

    @property
    def m(self) -> int:
        """Number of grains."""
        return int(self.grains.size)

    @property
    def positions(self) -> np.ndarray:
        """Unwrapped centres of the members, (m, 2)."""
        pk = self.network.packing
        return pk.positions[self.grains] + self.images * pk.box.lengths

    def stress(self, heights: HeightField, method: str = "boundary") -> np.ndarray:
        """``Sigma_A`` (2, 2): ``"boundary"`` sum over boundary voids (heights) or ``"bulk"`` sum of grain stresses from forces."""
        return cluster_stresses(heights, [self], method)[0]

    def mean_stress(self, heights: HeightField, method: str = "boundary") -> np.ndarray:
        """``sigma_A = Sigma_A / A`` with A the area of the cluster's grain cells, (2, 2)."""
        return self.stress(heights, method) / self.area(heights.voids)

    def gamma(self, heights: HeightField, boundary: str = "half") -> float:
        """``Gamma_A`` (see :func:`cluster_gamma`)."""
        return float(cluster_gamma(heights, [self], boundary)[0])

    def area(self, cells) -> float:
        """Sum of the members' grain-cell areas (``cells``: a VoidGraph, or its GrainCells to reuse them)."""
        return float(cluster_areas(cells, [self])[0])

    def boundary_voids(self, heights: HeightField):
        """The boundary voids of the cluster.

        Returns
        -------
        voids : (B,) int64
            Void indices.
        images : (B, 2) int64
            Which copy (relative to ``voids.centers``) borders the cluster.
        """
        v = heights.voids
        void, img, count, *_ = self._groups(heights)
        b = count < v.void_sizes[void]
        return void[b], img[b]

    def _groups(self, heights: HeightField):
        v = heights.voids
        _check_same(heights, [self])
        out = boundary_groups(self.grains, self.images, v.rotation_ptr, v.rotation, v.rotation_next, v.void_of,
                              v.corner_images, v.half_points,
                              np.ascontiguousarray(heights.corner_heights), heights.jumps[0].copy(),
                              heights.jumps[1].copy())
        _check_images(out[-1])
        return out[:-1]

    def to_shapely(self, cells):
        """The region of the cluster: the union of its members' grain cells (shapely geometry).

        ``cells``: a VoidGraph, or its GrainCells to reuse them. Coordinates
        are unwrapped (the members' images).
        """
        import shapely

        cells = _cells(cells)
        L = self.network.packing.box.lengths
        polys = [shapely.Polygon(cells.polygon(int(g)) + t * L) for g, t in zip(self.grains, self.images)]
        return shapely.union_all(polys)

    def __repr__(self):
        return f"Cluster(m={self.m}, seed={int(self.grains[0])})"


def _cells(cells) -> GrainCells:
    if isinstance(cells, VoidGraph):
        return grain_cells(cells)
    if isinstance(cells, GrainCells):
        return cells
    raise ValidationError(f"expected a VoidGraph or GrainCells, got {type(cells).__name__}")


def cluster_areas(cells, clusters) -> np.ndarray:
    """Area of every cluster, the sum of its members' grain-cell areas, (K,).

    Parameters
    ----------
    cells : VoidGraph or GrainCells
        Pass the GrainCells (``grain_cells(voids)``) to reuse them over many calls.
    clusters : sequence of Cluster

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
    clusters = list(clusters)
    _check_members(clusters, cells.voids.network, "cells")
    if not clusters:
        return np.zeros(0)
    cptr, members, _ = _pack(clusters)
    return np.add.reduceat(cells.areas[members], cptr[:-1])


def _check_members(clusters, net: ContactNetwork, what: str):
    """Raise unless every item is a Cluster of ``net`` (``what`` names the object ``net`` came from)."""
    for c in clusters:
        if not isinstance(c, Cluster):
            raise ValidationError(f"expected Cluster objects, got {type(c).__name__}")
        if c.network is not net:
            raise ValidationError(f"clusters and {what} belong to different contact networks")


def _check_same(heights: HeightField, clusters):
    if not isinstance(heights, HeightField):
        raise ValidationError(f"expected a HeightField, got {type(heights).__name__}")
    _check_members(clusters, heights.voids.network, "height field")


def _check_images(status):
    """Raise when a cluster kernel stopped on an image index out of its range."""
    if status == IMAGE_RANGE:
        raise ValidationError("cluster images too large (|image| >= 2048)")


def _pack(clusters):
    sizes = np.array([c.m for c in clusters], np.int64)
    cptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    members = np.concatenate([c.grains for c in clusters]) if clusters else np.zeros(0, np.int64)
    images = np.concatenate([c.images for c in clusters]) if clusters else np.zeros((0, 2), np.int64)
    return cptr, np.ascontiguousarray(members), np.ascontiguousarray(images)


def cluster_stresses(heights: HeightField, clusters, method: str = "boundary") -> np.ndarray:
    """``Sigma_A`` of many clusters, (K, 2, 2).

    Parameters
    ----------
    heights : HeightField
    clusters : sequence of Cluster
        All of the network of ``heights``.
    method : {"boundary", "bulk"}
        ``"boundary"``: the sum over boundary voids of ``(sum p_a - p_b) (x) h``.
        ``"bulk"``: the sum of the members' grain stresses from forces.
    """
    clusters = list(clusters)
    _check_same(heights, clusters)
    if not clusters:
        return np.zeros((0, 2, 2))
    cptr, members, images = _pack(clusters)
    v = heights.voids
    if method == "bulk":
        sig = grain_stresses(v.network)[members]
        return np.add.reduceat(sig, cptr[:-1], axis=0)
    if method != "boundary":
        raise ValidationError(f"method must be 'boundary' or 'bulk', got {method!r}")
    out, status = boundary_stresses(cptr, members, images, v.rotation_ptr, v.rotation, v.rotation_next, v.void_of,
                                    v.corner_images, v.void_sizes, v.half_points,
                                    np.ascontiguousarray(heights.corner_heights), heights.jumps[0].copy(),
                                    heights.jumps[1].copy())
    _check_images(status)
    return out


def cluster_gamma(heights: HeightField, clusters, boundary: str = "half") -> np.ndarray:
    """``Gamma_m`` of every cluster, (K,).

    Parameters
    ----------
    heights : HeightField
    clusters : sequence of Cluster
    boundary : {"half", "full", "drop"}
        How a contact crossing the cluster boundary counts (internal contacts
        always give ``r_ij |f|``, or ``b_ij . f_ij`` with friction):

        - ``"half"`` (default, DESIGN §6): ``|d_ij| |f|``, the half that belongs
          to the member grain; then ``Gamma_m = trace(Sigma_A)``, computed from
          the boundary sum over the cluster's boundary voids;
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
    clusters = list(clusters)
    _check_same(heights, clusters)
    if boundary == "half":
        s = cluster_stresses(heights, clusters, "boundary")
        return s[:, 0, 0] + s[:, 1, 1]
    if not clusters:
        return np.zeros(0)
    v = heights.voids
    net = v.network
    cptr, members, images = _pack(clusters)
    parts = contact_virials(cptr, members, images, v.rotation_ptr, v.rotation, v.half_grains, v.half_shifts,
                            v.half_points, v.half_forces, net.packing.positions, net.n_grains)
    if boundary == "drop":
        return parts[:, 0].copy()
    return parts.sum(axis=1)


def _rng(rng):
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(rng)


def sample_clusters(net, m: int, rng=None, seeds=None, method: str = "grow") -> list:
    """Compact, contact-connected m-grain clusters (DESIGN §6).

    Parameters
    ----------
    net : ContactNetwork or VoidGraph
    m : int
        Grains per cluster, ``1 <= m <= N'``.
    rng : int, numpy Generator or None
        Draws the seeds when ``seeds`` is an integer, and the seed order of
        ``method="disjoint"``.
    seeds : None, int or array_like of int
        None: every non-rattler is a seed. An integer k: k distinct random
        non-rattlers. An array: those grains.
    method : {"grow", "disjoint"}
        ``"grow"``: from each seed add, one at a time, the contact-graph
        neighbour of the cluster nearest (unwrapped distance) to the seed.
        ``"disjoint"``: the same growth restricted to grains no earlier
        cluster took, seeds in random order: non-overlapping clusters for
        independent samples (seeds that cannot reach m grains give none).

    Returns
    -------
    list of Cluster
    """
    if isinstance(net, VoidGraph):
        voids = net
        net = voids.network
    elif isinstance(net, ContactNetwork):
        voids = None
    else:
        raise ValidationError(f"sample_clusters needs a ContactNetwork, got {type(net).__name__}")
    if method not in ("grow", "disjoint"):
        raise ValidationError(f"method must be 'grow' or 'disjoint', got {method!r}")
    nonr = np.flatnonzero(~net.rattlers)
    m = _int_value(m, "m")
    if not 1 <= m <= nonr.size:
        raise ValidationError(f"m must be between 1 and N' = {nonr.size}, got {m}")
    gen = _rng(rng)
    if seeds is None:
        s = nonr
    elif np.ndim(seeds) == 0:
        k = _int_value(seeds, "seeds")
        if not 1 <= k <= nonr.size:
            raise ValidationError(f"seeds = {k} must be between 1 and N' = {nonr.size}")
        s = np.sort(gen.choice(nonr, size=k, replace=False))
    else:
        s = _int_array(seeds, "seeds").reshape(-1)
        if s.size and (s.min() < 0 or s.max() >= net.n_grains or np.any(net.rattlers[s])):
            raise ValidationError("seeds must be non-rattler grain indices")
    if method == "disjoint":
        s = gen.permutation(s)
    ptr, rot, hg, hs = _adjacency(net, voids)
    pk = net.packing
    ok, members, images = grow_clusters(np.ascontiguousarray(s, dtype=np.int64), m, ptr, rot, hg, hs,
                                        pk.positions, pk.box.lx, pk.box.ly, net.n_grains, method == "disjoint")
    if method == "grow" and not ok.all():
        bad = s[~ok]
        raise ValidationError(f"seed grain(s) {bad[:10].tolist()} reach fewer than m = {m} grains "
                              "(the contact network is disconnected)")
    return [Cluster(net, members[q], images[q]) for q in np.flatnonzero(ok)]


def _adjacency(net: ContactNetwork, voids):
    """CSR of the active contacts per grain as (ptr, half-edges, far grain of h ^ 1, shift)."""
    if voids is not None:
        return voids.rotation_ptr, voids.rotation, voids.half_grains, voids.half_shifts
    act = np.flatnonzero(net.active)
    e, s = net.edges[act], net.shifts[act]
    hg = np.empty(2 * act.size, np.int64)
    hg[0::2], hg[1::2] = e[:, 0], e[:, 1]
    hs = np.empty((2 * act.size, 2), np.int64)
    hs[0::2], hs[1::2] = s, -s
    ptr, rot = group_by(net.n_grains + 1, hg)
    return ptr, rot, hg, hs
