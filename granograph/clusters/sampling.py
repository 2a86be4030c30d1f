"""Sampling clusters: compact, contact-connected m-grain clusters grown from seed grains (DESIGN §6).

:func:`sample_clusters` grows one cluster from every seed (or a partition
into disjoint clusters) in the growth kernel and returns them as one
:class:`~granograph.ClusterSet`. Which grain joins next follows one exact
rule, the same on every CPU (docs/graphs.md, "The tie rule").
"""
from __future__ import annotations

import numpy as np

from .. import _pool
from .._kernels.clusters import grow_clusters
from .._kernels.csr import group_by
from .._seeds import generator
from ..contacts import ContactNetwork, _frozen
from ..errors import ValidationError
from ..packing import _int_array, _int_value
from ..voids import VoidGraph
from .values import ClusterSet

__all__ = ["sample_clusters"]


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
    graph = _adjacency(net, voids)
    pk = net.packing
    members = _pool.empty((s.size, m), np.int64)
    images = _pool.empty((s.size, m, 2), np.int64)
    ok = grow_clusters(np.ascontiguousarray(s, dtype=np.int64), m, graph, pk.positions, (pk.box.lx, pk.box.ly),
                       net.n_grains, method == "disjoint", (members, images))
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
