"""Clusters of grains and their stresses by boundary sums (DESIGN §6).

A cluster A is a connected set of grains of the contact graph, each with one
unwrapped image. Its stress ``Sigma_A = sum_{i in A} sigma_i`` equals a sum
over the voids on its boundary only:

    Sigma_A = sum_{boundary voids mu} [sum_{i in A touching mu} (p_a - p_b)] (x) h_mu

(p_a, p_b: the contact points of i before and after mu, counterclockwise
around i). The bulk sum and the boundary sum agree to round-off plus the
closure error; adding a constant to all heights changes no boundary sum.

Many clusters are a :class:`ClusterSet` (offsets + members + images, like a
CSR matrix), which indexes to one :class:`Cluster` on request.
Conventions: ``docs/conventions.md``.
"""
from __future__ import annotations

import operator
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import _pool
from ._kernels.clusters import (OK, OUT_OF_RANGE, RATTLER, boundary_groups, boundary_stresses, boundary_tile_areas,
                                check_members, contact_virials, grow_clusters)
from ._kernels.csr import group_by
from ._seeds import generator
from ._value import FrozenValue
from .contacts import ContactNetwork, _frozen, _ro
from .errors import ValidationError
from .heights import HeightField
from .packing import _int_array, _int_value
from .stress import GrainCells, grain_cells, grain_stresses
from .voids import VoidGraph

__all__ = ["Cluster", "ClusterSet", "sample_clusters", "cluster_stresses", "cluster_gamma", "cluster_kappa",
           "cluster_areas", "cluster_tile_areas", "BOUNDARY_RULES"]

#: How a contact crossing the cluster boundary counts in Gamma_m.
BOUNDARY_RULES = ("half", "full", "drop")


@dataclass(frozen=True, eq=False)
class Cluster(FrozenValue):
    """A connected set of grains with one unwrapped image each.

    Attributes
    ----------
    network : ContactNetwork
    grains : (m,) int64
        Member grains (non-rattlers, distinct), in the order they joined.
    images : (m, 2) int64
        Image of each member (its unwrapped position is ``x + image * L``);
        every internal contact joins consistent images.

    Build clusters with :func:`sample_clusters` (a :class:`ClusterSet`; its
    items are Clusters) or :meth:`Cluster.from_grains`.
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
    def _of_set(cls, network: ContactNetwork, grains: np.ndarray, images: np.ndarray) -> "Cluster":
        """One cluster of a ClusterSet: its read-only slices, which the set validated already."""
        c = object.__new__(cls)
        object.__setattr__(c, "network", network)
        object.__setattr__(c, "grains", grains)
        object.__setattr__(c, "images", images)
        return c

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
        _as_set(heights, [self])
        return boundary_groups(self.grains, self.images, v.rotation_ptr, v.rotation, v.rotation_next, v.void_of,
                               v.corner_images, v.half_points, heights.heights, heights.jumps[0].copy(),
                               heights.jumps[1].copy())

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


def _vector(a, name) -> int:
    """The length of a 1-D array_like ``a``, or a ValidationError naming ``name``."""
    shape = np.shape(a)
    if len(shape) != 1:
        raise ValidationError(f"{name} must be one-dimensional, got shape {shape}")
    return shape[0]


@dataclass(frozen=True, eq=False)
class ClusterSet(FrozenValue):
    """Many clusters of one contact network, as arrays (like a CSR matrix).

    Cluster ``k`` has the grains ``members[offsets[k]:offsets[k+1]]`` with
    the images ``images[offsets[k]:offsets[k+1]]``. The set behaves like a
    sequence of :class:`Cluster`: ``len(cs)``, ``cs[k]`` (a Cluster;
    negative ``k`` counts from the end), ``for c in cs``; ``cs[a:b]``,
    ``cs[mask]`` (bool, (K,)) and ``cs[idx]`` (int array) give ClusterSets.
    The functions of this module take it without a Python loop over clusters.

    Attributes
    ----------
    network : ContactNetwork
    offsets : (K+1,) int64
        ``offsets[0] = 0``, increasing (every cluster has at least one grain),
        ``offsets[K] = T``.
    members : (T,) int64
        Member grains, cluster after cluster, each cluster's in the order they
        joined (its seed first for :func:`sample_clusters`): non-rattlers,
        distinct within a cluster.
    images : (T, 2) int64
        Image of each member (unwrapped position ``x + image * L``).

    All three are validated once, on construction (vectorised); the clusters
    it hands out are not validated again. Build sets with
    :func:`sample_clusters`, :meth:`from_clusters` or :meth:`concat`.

    Raises
    ------
    ValidationError
        Offsets that do not run from 0 to T in increasing steps, a member out
        of range, a rattler, or a grain twice in one cluster (the message
        names the cluster and the grain).

    Examples
    --------
    >>> import granograph as gg, numpy as np
    >>> x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(4) for i in range(4)])
    >>> net = gg.contacts(gg.Packing(x, [0.505] * 16, gg.Box(4.0, 2 * 3 ** 0.5)))
    >>> cs = gg.ClusterSet(net, [0, 2, 5], [0, 1, 4, 5, 6], np.zeros((5, 2), int))
    >>> len(cs), cs.sizes.tolist(), cs.seeds.tolist(), cs[-1].grains.tolist()
    (2, [2, 3], [0, 4], [4, 5, 6])
    >>> cs[[1, 0]].members.tolist()
    [4, 5, 6, 0, 1]
    """

    network: ContactNetwork
    offsets: np.ndarray
    members: np.ndarray
    images: np.ndarray

    def __post_init__(self):
        net = self.network
        if not isinstance(net, ContactNetwork):
            raise ValidationError(f"ClusterSet.network must be a ContactNetwork, got {type(net).__name__}")
        off = _ro(self.offsets, np.int64, "offsets", (_vector(self.offsets, "offsets"),))
        mem = _ro(self.members, np.int64, "members", (_vector(self.members, "members"),))
        if off.size == 0 or off[0] != 0 or off[-1] != mem.size or np.any(off[1:] <= off[:-1]):
            raise ValidationError(f"offsets must increase from 0 to len(members) = {mem.size} (every cluster "
                                  f"has at least one grain), got {_head(off)}")
        img = _ro(self.images, np.int64, "images", (mem.size, 2))
        status, k, g = check_members(off, mem, net.rattlers, net.n_grains)
        if status != OK:
            what = {OUT_OF_RANGE: f"is out of range 0..{net.n_grains - 1}", RATTLER: "is a rattler"}
            raise ValidationError(f"cluster {k}: grain {g} " + what.get(status, "appears twice (members must be "
                                                                        "distinct within a cluster)"))
        object.__setattr__(self, "offsets", off)
        object.__setattr__(self, "members", mem)
        object.__setattr__(self, "images", img)

    @classmethod
    def from_clusters(cls, clusters, network: ContactNetwork | None = None) -> "ClusterSet":
        """The set of a sequence of :class:`Cluster` of one network, in order.

        Parameters
        ----------
        clusters : iterable of Cluster
        network : ContactNetwork, optional
            Needed for an empty sequence; otherwise, when given, the clusters
            must belong to it.

        Raises
        ------
        ValidationError
            An item that is not a Cluster, clusters of different networks, or
            an empty sequence without ``network``.
        """
        items = list(clusters)
        network = _one_network(items, Cluster, "clusters", network)
        sizes = np.fromiter((c.grains.size for c in items), np.int64, len(items))
        members = np.concatenate([c.grains for c in items]) if items else np.zeros(0, np.int64)
        images = np.concatenate([c.images for c in items]) if items else np.zeros((0, 2), np.int64)
        return cls(network, _frozen(_offsets(sizes)), _frozen(members), _frozen(images))

    @classmethod
    def concat(cls, sets, network: ContactNetwork | None = None) -> "ClusterSet":
        """The clusters of several ClusterSets of one network, one set after the other.

        ``network`` is needed for an empty sequence of sets (as in :meth:`from_clusters`).
        """
        sets = list(sets)
        network = _one_network(sets, ClusterSet, "cluster sets", network)
        if not sets:
            return cls(network, np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros((0, 2), np.int64))
        sizes = np.concatenate([s.sizes for s in sets])
        return cls(network, _frozen(_offsets(sizes)), _frozen(np.concatenate([s.members for s in sets])),
                   _frozen(np.concatenate([s.images for s in sets])))

    def __len__(self) -> int:
        return self.offsets.size - 1

    def __iter__(self):
        off = self.offsets.tolist()
        for a, b in zip(off[:-1], off[1:]):
            yield Cluster._of_set(self.network, self.members[a:b], self.images[a:b])

    def __getitem__(self, key):
        """``cs[k]``: a Cluster; ``cs[slice]``, ``cs[bool (K,)]``, ``cs[int array]``: a ClusterSet.

        Raises IndexError for an index out of range or a mask of the wrong
        length, TypeError for other keys (as a list and numpy do).
        """
        n = len(self)
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            k = operator.index(key)
            if not -n <= k < n:
                raise IndexError(f"cluster index {k} out of range for {n} clusters")
            k %= n
            a, b = self.offsets[k], self.offsets[k + 1]
            return Cluster._of_set(self.network, self.members[a:b], self.images[a:b])
        if isinstance(key, slice):
            start, stop, step = key.indices(n)
            if step == 1:  # contiguous: views of the arrays, offsets rebased
                stop = max(start, stop)
                a, b = self.offsets[start], self.offsets[stop]
                return ClusterSet(self.network, _frozen(self.offsets[start:stop + 1] - a), self.members[a:b],
                                  self.images[a:b])
            return self._take(np.arange(start, stop, step, dtype=np.int64))
        idx = np.asarray(key)
        if idx.ndim != 1 or not (idx.dtype.kind in "biu" or idx.size == 0):
            raise TypeError("a ClusterSet is indexed by an integer, a slice, a bool mask or a 1-D integer array, "
                            f"got {type(key).__name__}")
        if idx.dtype == bool:
            if idx.size != n:
                raise IndexError(f"boolean index of length {idx.size} for {n} clusters")
            return self._take(np.flatnonzero(idx))
        idx = idx.astype(np.int64)
        if idx.size and (idx.min() < -n or idx.max() >= n):
            bad = idx[(idx < -n) | (idx >= n)][0]
            raise IndexError(f"cluster index {bad} out of range for {n} clusters")
        return self._take(np.where(idx < 0, idx + n, idx))

    def _take(self, idx: np.ndarray) -> "ClusterSet":
        """The clusters ``idx`` (valid, non-negative), in that order."""
        sizes = self.sizes[idx]
        off = _offsets(sizes)
        # member q of the new set is member q - off[k] + offsets[idx[k]] of the old one
        at = np.repeat(self.offsets[idx] - off[:-1], sizes) + np.arange(off[-1], dtype=np.int64)
        return ClusterSet(self.network, _frozen(off), _frozen(self.members[at]), _frozen(self.images[at]))

    @cached_property
    def sizes(self) -> np.ndarray:
        """Grains per cluster, (K,) int64."""
        return _frozen(np.diff(self.offsets))

    @property
    def m(self) -> int:
        """The common number of grains per cluster.

        Raises
        ------
        ValidationError
            When the clusters differ in size (the message names the sizes;
            use :attr:`sizes`) or the set is empty.
        """
        if len(self) == 0:
            raise ValidationError("an empty ClusterSet has no cluster size m")
        lo, hi = int(self.sizes.min()), int(self.sizes.max())
        if lo != hi:
            raise ValidationError(f"the clusters differ in size (sizes {_head(np.unique(self.sizes))}): no common m; "
                                  "use ClusterSet.sizes")
        return lo

    @property
    def seeds(self) -> np.ndarray:
        """First member of every cluster (its seed, for :func:`sample_clusters`), (K,) int64."""
        return _frozen(self.members[self.offsets[:-1]])

    @property
    def positions(self) -> np.ndarray:
        """Unwrapped centres of all members, ``x + image * L``, (T, 2) float64 (length units)."""
        pk = self.network.packing
        return _frozen(pk.positions[self.members] + self.images * pk.box.lengths)

    @cached_property
    def centroids(self) -> np.ndarray:
        """Mean unwrapped member position of every cluster, (K, 2) float64 (length units).

        ``c_k = (1 / m_k) sum_{i in k} (x_i + t_i L)``; may lie outside the
        box (wrap it for a block label).
        """
        if len(self) == 0:
            return _frozen(np.zeros((0, 2)))
        return _frozen(np.add.reduceat(self.positions, self.offsets[:-1], axis=0) / self.sizes[:, None])

    def __repr__(self):
        n = len(self)
        if n == 0:
            return "ClusterSet(n_clusters=0)"
        lo, hi = int(self.sizes.min()), int(self.sizes.max())
        return f"ClusterSet(n_clusters={n}, m={lo})" if lo == hi else f"ClusterSet(n_clusters={n}, m={lo}..{hi})"


def _one_network(items, kind, what: str, network):
    """The network that all ``items`` (each a ``kind``) belong to: ``network`` if given, else theirs.

    Raises
    ------
    ValidationError
        An item of another type, items of different networks, or no item and no network.
    """
    for c in items:
        if not isinstance(c, kind):
            raise ValidationError(f"expected {kind.__name__} objects, got {type(c).__name__}")
    if network is None:
        if not items:
            raise ValidationError(f"an empty sequence of {what} needs network=")
        network = items[0].network
    if any(c.network is not network for c in items):
        raise ValidationError(f"the {what} belong to different contact networks")
    return network


def _head(a, k: int = 10) -> str:
    """The first ``k`` values of ``a`` as a list, with '...' when there are more."""
    a = np.asarray(a).tolist()
    return str(a[:k])[:-1] + ", ...]" if len(a) > k else str(a)


def _offsets(sizes: np.ndarray) -> np.ndarray:
    """``[0, cumsum(sizes)]``, (K+1,) int64."""
    off = np.zeros(sizes.size + 1, np.int64)
    np.cumsum(sizes, out=off[1:])
    return off


def _cells(cells) -> GrainCells:
    if isinstance(cells, VoidGraph):
        return grain_cells(cells)
    if isinstance(cells, GrainCells):
        return cells
    raise ValidationError(f"expected a VoidGraph or GrainCells, got {type(cells).__name__}")


def _clusters_of(net: ContactNetwork, clusters, what: str) -> ClusterSet:
    """``clusters`` (a ClusterSet or a sequence of Cluster) as a ClusterSet of ``net``.

    ``what`` names the object ``net`` came from, for the error message.
    """
    if isinstance(clusters, ClusterSet):
        cs = clusters
    else:
        items = list(clusters)
        cs = ClusterSet.from_clusters(items, network=None if items else net)
    if cs.network is not net:
        raise ValidationError(f"clusters and {what} belong to different contact networks")
    return cs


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
    return (cs.offsets, cs.members, cs.images, v.rotation_ptr, v.rotation, v.rotation_next, v.void_of,
            v.corner_images, v.void_sizes, v.half_points, heights.heights, heights.jumps[0].copy(),
            heights.jumps[1].copy(), pk.positions, pk.box.lx, pk.box.ly, pk.box.periodic)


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
        All of the network of ``heights``.
    method : {"boundary", "tiles"}
        ``"boundary"``: the sum over the contacts leaving the cluster (the
        boundary voids' heights alone); ``"tiles"``: the sum of the members'
        tile areas (:attr:`HeightField.tile_areas`). They agree to round-off.

    Examples
    --------
    >>> import granograph as gg, numpy as np
    >>> net = gg.contacts(gg.fixed_phi(n=64, phi=0.9, rng=1))
    >>> h = gg.height_field(gg.void_graph(net))
    >>> cs = gg.sample_clusters(net, 10, seeds=5, rng=0)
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
    return boundary_tile_areas(cs.offsets, cs.members, cs.images, v.rotation_ptr, v.rotation, v.half_grains,
                               v.half_shifts, v.void_of, v.corner_images, heights.heights, heights.jumps[0].copy(),
                               heights.jumps[1].copy(), v.network.n_grains)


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
        # the trace of the boundary kernel's Sigma_A, taken here: the kernel compiled into a trace-only
        # caller runs about a third slower than called on its own
        s = boundary_stresses(*_boundary_args(heights, cs))
        return s[:, 0, 0] + s[:, 1, 1]
    v = heights.voids
    net = v.network
    parts = contact_virials(cs.offsets, cs.members, cs.images, v.rotation_ptr, v.rotation, v.half_grains,
                            v.half_shifts, v.half_points, v.half_forces, net.packing.positions, net.n_grains)
    if boundary == "drop":
        return parts[:, 0].copy()
    return parts.sum(axis=1)


def sample_clusters(net, m: int, rng=None, seeds=None, method: str = "grow") -> ClusterSet:
    """Compact, contact-connected m-grain clusters (DESIGN §6).

    Parameters
    ----------
    net : ContactNetwork or VoidGraph
        A VoidGraph reuses its rotation system (a little faster).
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
        neighbour of the cluster nearest (unwrapped distance) to the seed
        (equal distances: the lower grain index first).
        ``"disjoint"``: the same growth restricted to grains no earlier
        cluster took, seeds in random order: non-overlapping clusters for
        independent samples (seeds that cannot reach m grains give none).

    Returns
    -------
    ClusterSet
        One cluster per seed (``"grow"``, in seed order) or per successful
        seed (``"disjoint"``), members in the order they joined.

    Raises
    ------
    ValidationError
        ``m`` or ``seeds`` out of range, an unknown method, or (``"grow"``) a
        seed whose part of the network has fewer than m grains.

    Examples
    --------
    >>> import granograph as gg
    >>> net = gg.contacts(gg.fixed_phi(n=64, phi=0.9, rng=1))
    >>> cs = gg.sample_clusters(net, 8)
    >>> len(cs) == net.n_nonrattlers, cs.m, cs.centroids.shape
    (True, 8, (64, 2))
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
    gen = generator(rng)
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
    members = _pool.empty((s.size, m), np.int64)
    images = _pool.empty((s.size, m, 2), np.int64)
    ok = grow_clusters(np.ascontiguousarray(s, dtype=np.int64), m, ptr, rot, hg, hs, pk.positions, pk.box.lx,
                       pk.box.ly, net.n_grains, method == "disjoint", members, images)
    if method == "grow" and not ok.all():
        bad = s[~ok]
        raise ValidationError(f"seed grain(s) {bad[:10].tolist()} reach fewer than m = {m} grains "
                              "(the contact network is disconnected)")
    if not ok.all():
        members, images = members[ok], images[ok]
    k = members.shape[0]
    return ClusterSet(net, _frozen(np.arange(0, (k + 1) * m, m, dtype=np.int64)), _frozen(members.reshape(-1)),
                      _frozen(images.reshape(-1, 2)))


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
