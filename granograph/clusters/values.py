"""The value types of clusters: :class:`Cluster` and :class:`ClusterSet` (DESIGN §6).

A :class:`Cluster` is a connected set of grains of the contact graph, each
with one unwrapped image. Many clusters are a :class:`ClusterSet` (offsets +
members + images, like a CSR matrix), which indexes to one Cluster on request.
Both are validated once, on construction.

The machinery that fills and reads them lives beside this module:
:mod:`granograph.clusters.sampling` grows them (:func:`~granograph.sample_clusters`),
:mod:`granograph.clusters.sums` sums over them (``Sigma_A``, ``Gamma_m``,
``kappa_m``, areas, tile areas); a Cluster's ``stress``, ``gamma`` and
``area`` call those. Conventions: ``docs/conventions.md``.
"""
from __future__ import annotations

import operator
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .._kernels.clusters import OK, OUT_OF_RANGE, RATTLER, check_members
from .._value import FrozenValue
from ..contacts import ContactNetwork, _frozen, _ro
from ..errors import ValidationError
from ..heights import HeightField
from ..packing import _int_array
from ..stress import GrainCells, grain_cells
from ..voids import VoidGraph

__all__ = ["Cluster", "ClusterSet"]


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
        from .sums import cluster_stresses

        return cluster_stresses(heights, [self], method)[0]

    def mean_stress(self, heights: HeightField, method: str = "boundary") -> np.ndarray:
        """``sigma_A = Sigma_A / A`` with A the area of the cluster's grain cells, (2, 2)."""
        return self.stress(heights, method) / self.area(heights.voids)

    def gamma(self, heights: HeightField, boundary: str = "half") -> float:
        """``Gamma_A`` (see :func:`~granograph.cluster_gamma`)."""
        from .sums import cluster_gamma

        return float(cluster_gamma(heights, [self], boundary)[0])

    def area(self, cells) -> float:
        """Sum of the members' grain-cell areas (``cells``: a VoidGraph, or its GrainCells to reuse them)."""
        from .sums import cluster_areas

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
        """The cluster's corners summed per void copy: ``(voids, images, count, dp, height)``."""
        from .sums import _boundary_groups

        return _boundary_groups(heights, self)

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
    The sums of :mod:`granograph.clusters` take it without a Python loop over clusters.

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

