"""Force-tile areas of clusters (issue 14 part 1): the boundary formula equals the sum of the member tiles."""
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import granograph as gg
from force_networks import frictional_lattice, frictional_patch, generated, lattice_network, loaded_patch


def _heights(net):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", gg.ClosureWarning)
        return gg.height_field(gg.void_graph(net))


@pytest.fixture(scope="module")
def jammed():
    net = generated(0.92, 128)
    return net, _heights(net)


def _partition(net, m, rng):
    """A disjoint cover of the non-rattlers: disjoint m-grain clusters, then every grain left as its own cluster."""
    parts = gg.sample_clusters(net, m, rng=rng, method="disjoint")
    left = np.setdiff1d(np.flatnonzero(~net.rattlers), parts.members)
    singles = gg.ClusterSet(net, np.arange(left.size + 1), left, np.zeros((left.size, 2), np.int64))
    return gg.ClusterSet.concat([parts, singles])


def _one_period(h, box):
    """Area of one period of the tiling, H_x x H_y, and what the total stress says it is, det(Sigma) / (Lx Ly)."""
    hx, hy = h.jumps
    return hx[0] * hy[1] - hx[1] * hy[0], np.linalg.det(np.asarray(h.network.stress)) / (box.lx * box.ly)


@pytest.mark.parametrize("m", [1, 2, 7, 24, 64])
def test_boundary_equals_member_tiles_on_a_jammed_packing(jammed, m):
    net, h = jammed
    cs = gg.sample_clusters(net, m)
    a = gg.cluster_tile_areas(h, cs)
    tiles = gg.cluster_tile_areas(h, cs, "tiles")
    assert a.shape == (len(cs),)
    np.testing.assert_allclose(a, tiles, rtol=1e-11, atol=0)
    # repulsive frictionless forces: convex counterclockwise tiles, so a plain positive area
    assert np.all(a > 0)
    # the tiles method is the members' tile areas summed, cluster by cluster
    first = cs[0]
    assert tiles[0] == pytest.approx(h.tile_areas[first.grains].sum(), rel=1e-13)


def test_partition_adds_up_to_one_period_of_the_tiling(jammed):
    net, h = jammed
    total, predicted = _one_period(h, net.packing.box)
    assert total == pytest.approx(predicted, rel=1e-10)
    for m, rng in ((5, 0), (16, 3)):
        cover = _partition(net, m, rng)
        assert np.array_equal(np.sort(cover.members), np.flatnonzero(~net.rattlers))
        assert gg.cluster_tile_areas(h, cover).sum() == pytest.approx(total, rel=1e-11)


def test_gauge_invariant_and_a_wrapping_cluster_is_the_whole_period():
    net = lattice_network(6, 6, rng=2, wheels=4, stress=(1.3, 0.7, 0.2))
    h = _heights(net)
    cs = gg.sample_clusters(net, 9)
    a = gg.cluster_tile_areas(h, cs)
    shifted = gg.cluster_tile_areas(h.shifted([37.0, -12.5]), cs)
    np.testing.assert_allclose(shifted, a, rtol=1e-11, atol=0)
    # all 36 grains: the cluster wraps the torus, and its tiles fill one period of the tiling
    whole = gg.cluster_tile_areas(h, gg.sample_clusters(net, 36, seeds=[0]))
    assert whole[0] == pytest.approx(_one_period(h, net.packing.box)[1], rel=1e-11)


def test_a_cluster_reaching_a_grain_in_two_images_counts_both_copies():
    # a 4 x 4 lattice: m = 12 clusters from every seed reach across the box, so some member meets a void (and
    # its neighbour) at two images; the boundary sum must still equal the tiles of the members at their images
    net = lattice_network(4, 4, rng=5, wheels=3, stress=(1.0, 0.6, -0.2))
    h = _heights(net)
    cs = gg.sample_clusters(net, 12)
    np.testing.assert_allclose(gg.cluster_tile_areas(h, cs), gg.cluster_tile_areas(h, cs, "tiles"),
                               rtol=1e-11, atol=1e-14)


@st.composite
def balanced(draw):
    """Force-balanced networks, frictionless or frictional, periodic or open with external loads."""
    kind = draw(st.sampled_from(["lattice", "frictional lattice", "patch", "frictional patch"]))
    seed = draw(st.integers(0, 2**16))
    if kind == "patch":
        return loaded_patch(draw(st.integers(2, 4)))
    if kind == "frictional patch":
        return frictional_patch(draw(st.integers(2, 4)), rng=seed)
    stress = draw(st.tuples(st.floats(0.2, 2.0), st.floats(0.2, 2.0), st.floats(-0.3, 0.3)))
    if kind == "frictional lattice":
        return frictional_lattice(6, 6, rng=seed, amplitude=0.3, stress=stress)
    return lattice_network(6, 6, rng=seed, wheels=draw(st.integers(0, 8)), stress=stress)


@settings(max_examples=30, deadline=None)
@given(balanced(), st.floats(0.05, 0.9), st.integers(0, 2**16))
def test_boundary_equals_tiles_on_balanced_networks_frictional_or_not(net, fraction, rng):
    h = _heights(net)
    m = max(1, int(fraction * net.n_nonrattlers))
    cs = gg.sample_clusters(net, m, rng=rng, method="grow")
    a = gg.cluster_tile_areas(h, cs)
    scale = m * np.abs(net.forces).max() ** 2
    np.testing.assert_allclose(a, gg.cluster_tile_areas(h, cs, "tiles"), rtol=0, atol=1e-11 * scale)
    # additive over a partition; on the torus the total is one period of the tiling, frictional forces too
    cover = _partition(net, m, rng)
    total = gg.cluster_tile_areas(h, cover).sum()
    assert total == pytest.approx(h.tile_areas.sum(), rel=1e-10, abs=1e-12 * scale)
    if net.packing.box.periodic:
        assert total == pytest.approx(_one_period(h, net.packing.box)[1], rel=1e-10, abs=1e-12 * scale)


def test_frictional_tiles_are_signed_areas():
    # strong tangential forces: some tiles turn clockwise in part; the sum is still the winding-number area
    net = frictional_lattice(6, 6, rng=1, amplitude=1.5)
    h = _heights(net)
    tiles = h.tile_areas
    cs = gg.sample_clusters(net, 1)
    np.testing.assert_allclose(gg.cluster_tile_areas(h, cs), tiles[cs.members], rtol=1e-11, atol=1e-13)
    assert tiles.min() < 0 < tiles.max()


def test_bad_arguments_and_empty_sets(jammed):
    net, h = jammed
    with pytest.raises(gg.ValidationError, match="method"):
        gg.cluster_tile_areas(h, gg.sample_clusters(net, 3, seeds=2, rng=0), method="bulk")
    with pytest.raises(gg.ValidationError, match="HeightField"):
        gg.cluster_tile_areas(net, [])
    assert gg.cluster_tile_areas(h, []).shape == (0,)
    other = _heights(lattice_network(4, 4))
    with pytest.raises(gg.ValidationError, match="different contact networks"):
        gg.cluster_tile_areas(other, gg.sample_clusters(net, 3, seeds=2, rng=0))
