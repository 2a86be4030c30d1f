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

This package re-exports, so that ``granograph.clusters.X`` keeps working, the
names of its three modules, one concept each:

- :mod:`~granograph.clusters.values`: the value types, :class:`Cluster` and :class:`ClusterSet`;
- :mod:`~granograph.clusters.sampling`: :func:`sample_clusters`, which grows them;
- :mod:`~granograph.clusters.sums`: the sums over them, :func:`cluster_stresses`,
  :func:`cluster_gamma` (:data:`BOUNDARY_RULES`), :func:`cluster_kappa`,
  :func:`cluster_areas`, :func:`cluster_tile_areas`.
"""
from .sampling import sample_clusters
from .sums import BOUNDARY_RULES, cluster_areas, cluster_gamma, cluster_kappa, cluster_stresses, cluster_tile_areas
from .values import Cluster, ClusterSet

__all__ = ["Cluster", "ClusterSet", "sample_clusters", "cluster_stresses", "cluster_gamma", "cluster_kappa",
           "cluster_areas", "cluster_tile_areas", "BOUNDARY_RULES"]
