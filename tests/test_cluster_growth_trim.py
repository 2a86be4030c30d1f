"""Cluster growth leaves out of its frontier the neighbours that can no longer join (until a member lies half a
box side from the seed, where images must be compared): the clusters are those of the plain nearest-first rule
with the whole frontier, in clusters that wrap the box as well."""
import numpy as np
import pytest

import granograph as gg
from force_networks import generated, lattice_network, reference_growth


# m small against N': clusters that leave neighbours out and then grow on past half a box side from their
# seed (the small tori and n64-m30: every cluster; n128-m60: most), or not (n128-m24); m near N': clusters
# that wrap the box
CASES = [(lambda: lattice_network(6, 6, wheels=0), 10), (lambda: lattice_network(8, 8, wheels=0), 20),
         (lambda: lattice_network(8, 8, wheels=0), 60), (lambda: generated(0.9, n=64), 30),
         (lambda: generated(0.84), 60), (lambda: generated(0.9), 24)]


@pytest.mark.parametrize("make, m", CASES, ids=["torus6-m10", "torus8-m20", "torus8-m60", "n64-m30", "n128-m60",
                                                "n128-m24"])
def test_every_grown_cluster_follows_the_rule_with_its_whole_frontier(make, m):
    net = make()
    cs = gg.sample_clusters(net, m)
    for c, seed in zip(cs, np.flatnonzero(~net.rattlers)):
        ref = reference_growth(net, int(seed), m)
        assert c.grains.tolist() == [g for g, _ in ref]
        assert c.images.tolist() == [list(t) for _, t in ref]


@pytest.mark.parametrize("make, m", CASES[:2] + CASES[3:4], ids=["torus6-m10", "torus8-m20", "n64-m30"])
def test_disjoint_clusters_follow_the_rule_over_the_grains_left(make, m):
    net = make()
    cs = gg.sample_clusters(net, m, rng=3, method="disjoint")
    assert len(cs) >= 1
    taken = set()
    for c in cs:
        # a seed that failed took no grain, so each cluster depends only on the clusters before it
        ref = reference_growth(net, int(c.grains[0]), m, frozenset(taken))
        assert c.grains.tolist() == [g for g, _ in ref]
        assert c.images.tolist() == [list(t) for _, t in ref]
        taken.update(c.grains.tolist())
