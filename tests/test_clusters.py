"""Clusters: sampling, images, bulk sum = boundary sum, gauge and origin, Gamma_m rules, wheel moves."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import granograph as gg
from force_networks import (PHIS, frictional_lattice, frictional_patch, generated, lattice_index, lattice_network,
                            loaded_patch, triangular_lattice, wheel_forces, reference_growth)


def _chain(net):
    v = gg.void_graph(net)
    return v, gg.height_field(v)


def _assert_bulk_equals_boundary(h, clusters, tol):
    b = gg.cluster_stresses(h, clusters, "boundary")
    k = gg.cluster_stresses(h, clusters, "bulk")
    assert b.shape == (len(clusters), 2, 2)
    assert np.abs(b - k).max() <= tol


@pytest.mark.parametrize("phi", PHIS)
@pytest.mark.parametrize("m", [1, 6, 30])
def test_generated_bulk_sum_equals_boundary_sum(phi, m):
    net = generated(phi)
    v, h = _chain(net)
    clusters = gg.sample_clusters(v, m)  # one cluster from every non-rattler seed
    assert len(clusters) == net.n_nonrattlers
    # round-off of the (large) heights plus the closure error; scale: mean force times a cluster size
    hmax = float(np.abs(h.heights).max()) + float(np.abs(h.jumps).max())
    size = np.sqrt(m)
    tol = (1e-13 * hmax / net.mean_force + 4 * size * h.closure_error) * net.mean_force * size
    _assert_bulk_equals_boundary(h, clusters, tol)


@pytest.mark.parametrize("phi", [0.84, 0.96])
def test_gauge_and_origin_change_no_boundary_sum(phi):
    net = generated(phi)
    v, h = _chain(net)
    clusters = gg.sample_clusters(net, 12, rng=3, seeds=20)
    base = gg.cluster_stresses(h, clusters)
    scale = float(np.abs(base).max())
    shifted = gg.cluster_stresses(h.shifted([3.0, -7.0]), clusters)
    np.testing.assert_allclose(shifted, base, atol=1e-11 * scale)
    other = gg.height_field(v, origin=v.n_voids - 1)
    np.testing.assert_allclose(gg.cluster_stresses(other, clusters), base, atol=1e-10 * scale)
    np.testing.assert_allclose(gg.cluster_gamma(other, clusters), gg.cluster_gamma(h, clusters),
                               atol=1e-10 * scale)


@pytest.mark.parametrize("make", [frictional_lattice, frictional_patch, loaded_patch], ids=["torus", "open", "loads"])
def test_hand_built_bulk_equals_boundary(make):
    net = make()
    v, h = _chain(net)
    for m in (1, 3, 7, 19):
        _assert_bulk_equals_boundary(h, gg.sample_clusters(net, m), 1e-12)


def test_cluster_of_every_grain_of_an_open_patch_feels_only_the_loads():
    net = loaded_patch(3)
    v, h = _chain(net)
    whole = gg.Cluster.from_grains(net, np.arange(net.n_grains))
    # its boundary voids are the boundary voids between the loads; Sigma = sum over loads (p_k - x) (x) (-F)...
    bv, _ = whole.boundary_voids(h)
    assert set(bv.tolist()) == set(v.boundary.tolist())
    np.testing.assert_allclose(whole.stress(h), whole.stress(h, "bulk"), atol=1e-12)
    np.testing.assert_allclose(whole.stress(h), gg.total_stress(net), atol=1e-12)
    # the region is the union of all cells
    assert whole.to_shapely(v).area == pytest.approx(gg.grain_cells(v).region_area, rel=1e-9)


def test_single_grain_cluster_is_the_grain():
    net = generated(0.92)
    v, h = _chain(net)
    g = int(np.flatnonzero(~net.rattlers)[5])
    c = gg.Cluster.from_grains(net, [g])
    z = v.rotation_ptr[g + 1] - v.rotation_ptr[g]
    bv, img = c.boundary_voids(h)
    assert bv.size == z and img.shape == (z, 2)
    assert set(bv.tolist()) == set(v.void_of[v.rotation[v.rotation_ptr[g]:v.rotation_ptr[g + 1]]].tolist())
    np.testing.assert_allclose(c.stress(h, "bulk"), gg.grain_stresses(net)[g], rtol=1e-15)
    cells = gg.grain_cells(v)
    assert c.area(v) == cells.areas[g]
    np.testing.assert_allclose(c.mean_stress(h), c.stress(h) / cells.areas[g])
    assert c.to_shapely(v).area == pytest.approx(cells.areas[g], rel=1e-12)


def test_gamma_rules_by_explicit_sums():
    net = generated(0.92)
    _, h = _chain(net)
    clusters = gg.sample_clusters(net, 9, rng=1, seeds=10)
    half = gg.cluster_gamma(h, clusters)
    full = gg.cluster_gamma(h, clusters, "full")
    drop = gg.cluster_gamma(h, clusters, "drop")
    fn = net.normal_forces
    r = net.distances
    d_ij = np.hypot(*net.lever_arms.T)
    d_ji = r - d_ij
    for k, c in enumerate(clusters):
        inside = np.zeros(net.n_grains, bool)
        inside[c.grains] = True
        a = net.active
        both = a & inside[net.edges[:, 0]] & inside[net.edges[:, 1]]
        only_i = a & inside[net.edges[:, 0]] & ~inside[net.edges[:, 1]]
        only_j = a & ~inside[net.edges[:, 0]] & inside[net.edges[:, 1]]
        internal = np.sum(r[both] * fn[both])
        boundary_half = np.sum(d_ij[only_i] * fn[only_i]) + np.sum(d_ji[only_j] * fn[only_j])
        boundary_full = np.sum(r[only_i | only_j] * fn[only_i | only_j])
        assert half[k] == pytest.approx(internal + boundary_half, rel=1e-9)
        assert full[k] == pytest.approx(internal + boundary_full, rel=1e-12)
        assert drop[k] == pytest.approx(internal, rel=1e-12)
        assert half[k] == pytest.approx(np.trace(c.stress(h, "bulk")), rel=1e-9)
        assert c.gamma(h) == pytest.approx(half[k])
    assert np.all(drop < half) and np.all(half < full)


def test_singleton_partition_adds_up_to_gamma_n():
    net = generated(0.88)
    _, h = _chain(net)
    singles = [gg.Cluster.from_grains(net, [g]) for g in np.flatnonzero(~net.rattlers)]
    assert gg.cluster_gamma(h, singles).sum() == pytest.approx(net.gamma, rel=1e-9)


def test_sampling_grow_and_disjoint():
    net = generated(0.92)
    v = gg.void_graph(net)
    grown = gg.sample_clusters(net, 15, rng=0, seeds=12)
    assert len(grown) == 12 and all(c.m == 15 for c in grown)
    # same clusters from the VoidGraph's rotation system
    again = gg.sample_clusters(v, 15, rng=0, seeds=12)
    assert [c.grains.tolist() for c in grown] == [c.grains.tolist() for c in again]
    box = net.packing.box
    for c in grown:
        # connected with consistent images: from_grains finds the same images up to a common shift
        ref = gg.Cluster.from_grains(net, c.grains)
        order = np.argsort(c.grains)
        d = c.images[order] - ref.images
        assert (d == d[0]).all()
        # compact: grains join in order of distance to the seed, so each member is a contact
        # neighbour of an earlier one
        x = c.positions
        assert np.all(np.hypot(*(x - x[0]).T) < 0.5 * min(box.lx, box.ly))
    parts = gg.sample_clusters(net, 8, rng=5, method="disjoint")
    members = np.concatenate([c.grains for c in parts])
    assert np.unique(members).size == members.size
    assert len(parts) >= net.n_nonrattlers // 8 // 2
    with pytest.raises(gg.ValidationError, match="between 1 and"):
        gg.sample_clusters(net, 0)
    with pytest.raises(gg.ValidationError, match="method"):
        gg.sample_clusters(net, 3, method="random")
    with pytest.raises(gg.ValidationError):
        gg.sample_clusters(net.packing, 3)


def test_cluster_validation():
    net = lattice_network(6, 6, wheels=0)
    with pytest.raises(gg.ValidationError, match="not connected"):
        gg.Cluster.from_grains(net, [0, 2])  # grains 0 and 2 do not touch
    with pytest.raises(gg.ValidationError, match="wraps"):
        gg.Cluster.from_grains(net, [lattice_index(c, 0, 6) for c in range(6)])  # a whole row closes around x
    with pytest.raises(gg.ValidationError, match="distinct"):
        gg.Cluster(net, [0, 0], [[0, 0], [0, 0]])
    _, h = _chain(net)
    other = lattice_network(6, 6, wheels=0)
    c = gg.Cluster.from_grains(other, [0, 1])
    with pytest.raises(gg.ValidationError, match="different contact networks"):
        gg.cluster_stresses(h, [c])
    with pytest.raises(gg.ValidationError, match="method"):
        gg.cluster_stresses(h, [gg.Cluster.from_grains(net, [0, 1])], "sideways")
    with pytest.raises(gg.ValidationError, match="boundary"):
        gg.cluster_gamma(h, [gg.Cluster.from_grains(net, [0, 1])], "twice")
    # grain indices, images, m and seeds are whole numbers: 1.5 is refused, not truncated
    for call, match in ((lambda: gg.Cluster.from_grains(net, [0, 1.5]), "grains"),
                        (lambda: gg.Cluster(net, [0], [[0.5, 0]]), "images"),
                        (lambda: gg.sample_clusters(net, 2.5), "m must be an integer"),
                        (lambda: gg.sample_clusters(net, 3, seeds=2.5), "seeds"),
                        (lambda: gg.sample_clusters(net, 3, seeds=[0.5]), "seeds"),
                        (lambda: gg.sample_clusters(net, 3, seeds=["a"]), "seeds")):
        with pytest.raises(gg.ValidationError, match=match):
            call()
    assert [c.grains.tolist() for c in gg.sample_clusters(net, 3.0, seeds=[0.0])] == \
        [c.grains.tolist() for c in gg.sample_clusters(net, 3, seeds=[0])]


def test_unbalanced_network_reports_the_mismatch():
    net = lattice_network(6, 6, rng=1)
    f = net.forces.copy()
    f[5] *= 1.05
    bad = gg.ContactNetwork.from_forces(net.packing, net.edges, f, net.shifts)
    v = gg.void_graph(bad)
    with pytest.warns(gg.ClosureWarning):
        h = gg.height_field(v)
    clusters = gg.sample_clusters(bad, 7)
    diff = np.abs(gg.cluster_stresses(h, clusters) - gg.cluster_stresses(h, clusters, "bulk")).max()
    # the identity fails by about the reported closure error, never silently more
    assert 0 < diff <= 10 * h.closure_error * bad.mean_force


# ---- wheel moves: a self-stress around one void leaves every enclosing cluster unchanged -------

_NX, _NY = 8, 8
_POS, _BOX, _EDGES, _SHIFTS = triangular_lattice(_NX, _NY)


@settings(max_examples=25, deadline=None)
@given(centre=st.integers(0, _NX * _NY - 1), amplitude=st.floats(-0.3, 0.3).filter(lambda a: abs(a) > 1e-3),
       m=st.integers(7, 40), seed=st.integers(0, 2**16))
def test_wheel_move_changes_no_enclosing_cluster(centre, amplitude, m, seed):
    net = lattice_network(_NX, _NY, rng=seed, wheels=3)
    df, wheel = wheel_forces(_POS, _BOX, net.edges, net.shifts, centre, amplitude)
    moved = gg.ContactNetwork.from_forces(net.packing, net.edges, net.forces + df, net.shifts)
    _, h0 = _chain(net)
    _, h1 = _chain(moved)
    # a compact cluster grown from the wheel's centre holds the whole wheel once m >= 7
    c0 = gg.sample_clusters(net, m, seeds=[centre])[0]
    c1 = gg.sample_clusters(moved, m, seeds=[centre])[0]
    assert set(wheel.tolist()) <= set(c0.grains.tolist())
    np.testing.assert_allclose(gg.cluster_stresses(h1, [c1]), gg.cluster_stresses(h0, [c0]), atol=1e-11)
    # ... while the centre grain alone feels it: sigma changes by amplitude * sum_j d (x) n = 1.5 amplitude I
    s0 = gg.cluster_stresses(h0, [gg.Cluster.from_grains(net, [centre])])[0]
    s1 = gg.cluster_stresses(h1, [gg.Cluster.from_grains(moved, [centre])])[0]
    np.testing.assert_allclose(s1 - s0, 1.5 * amplitude * np.eye(2), atol=1e-11)


def test_cluster_areas_and_windows():
    import shapely

    net = generated(0.96)
    v, h = _chain(net)
    cells = gg.grain_cells(v)
    parts = gg.sample_clusters(net, 10, rng=2, method="disjoint")
    areas = gg.cluster_areas(cells, parts)
    np.testing.assert_allclose(areas, [cells.areas[c.grains].sum() for c in parts], rtol=1e-14)
    assert areas.sum() <= net.packing.box.area * (1 + 1e-12)
    assert parts[0].area(cells) == parts[0].area(v) == areas[0]
    # a window in the middle of the box: the grains whose centres lie in it
    box = net.packing.box
    win = shapely.box(0.3 * box.lx, 0.3 * box.ly, 0.7 * box.lx, 0.7 * box.ly)
    c = gg.Cluster.from_window(net, win)
    x = net.packing.wrapped()
    want = np.flatnonzero((x[:, 0] > 0.3 * box.lx) & (x[:, 0] < 0.7 * box.lx) & (x[:, 1] > 0.3 * box.ly)
                          & (x[:, 1] < 0.7 * box.ly) & ~net.rattlers)
    assert sorted(c.grains.tolist()) == want.tolist()
    _assert_bulk_equals_boundary(h, [c], 1e-9 * np.abs(c.stress(h, "bulk")).max())
    # its region (the union of its cells) roughly covers the window
    assert abs(c.to_shapely(cells).area - win.area) < 0.25 * win.area
    with pytest.raises(gg.ValidationError, match="no non-rattler"):
        gg.Cluster.from_window(net, shapely.box(-5.0, -5.0, -4.0, -4.0))
    with pytest.raises(gg.ValidationError, match="shapely"):
        gg.Cluster.from_window(net, [(0, 0), (1, 0), (1, 1)])


@settings(max_examples=25, deadline=None)
@given(void=st.integers(0, 2 * _NX * _NY - 1),
       dh=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)).filter(lambda d: np.hypot(*d) > 1e-2),
       m=st.integers(7, 40), seed=st.integers(0, 2**16))
def test_height_move_of_one_void_changes_no_enclosing_cluster(void, dh, m, seed):
    """A self-stress around one void: raise that void's height by dh (the forces of its sides change by +-dh)."""
    dh = np.array(dh)
    net = lattice_network(_NX, _NY, rng=seed, wheels=2)
    v = gg.void_graph(net)
    a, b = v.edge_voids[: v.n_contacts].T
    f = net.forces.copy()
    f[v.contacts] += dh * (a == void)[:, None] - dh * (b == void)[:, None]
    moved = gg.ContactNetwork.from_forces(net.packing, net.edges, f, net.shifts)
    _, h0 = _chain(net)
    with pytest.warns(gg.ClosureWarning, match="torque"):
        _, h1 = _chain(moved)  # still force balanced, but the new forces are not central
    assert h1.closure_error < 1e-12
    grains = v.void_grains(void)
    g = int(grains[0])
    c0 = gg.sample_clusters(net, m, seeds=[g])[0]
    c1 = gg.sample_clusters(moved, m, seeds=[g])[0]
    assert set(grains.tolist()) <= set(c0.grains.tolist())
    np.testing.assert_allclose(gg.cluster_stresses(h1, [c1]), gg.cluster_stresses(h0, [c0]), atol=1e-11)
    np.testing.assert_allclose(gg.cluster_stresses(h1, [c1], "bulk"), gg.cluster_stresses(h0, [c0], "bulk"),
                               atol=1e-11)
    # the grain alone feels it: sigma_g changes by (p_a - p_b) (x) dh for its corner at the void
    corner = [h for h in v.rotation[v.rotation_ptr[g]:v.rotation_ptr[g + 1]] if v.void_of[h] == void][0]
    dp = v.half_points[corner] - v.half_points[v.rotation_next[corner]]
    s0 = gg.grain_stresses(net)[g]
    s1 = gg.grain_stresses(moved)[g]
    np.testing.assert_allclose(s1 - s0, np.outer(dp, dh), atol=1e-11)


# ---- ClusterSet: the clusters of one network as arrays ------------------------------------------


def _as_lists(clusters):
    return [(c.grains.tolist(), c.images.tolist()) for c in clusters]


def test_cluster_set_behaves_like_the_list_it_replaces():
    net = generated(0.92)
    cs = gg.sample_clusters(net, 9, rng=4, seeds=15)
    assert isinstance(cs, gg.ClusterSet) and len(cs) == 15 and cs.m == 9
    items = list(cs)
    assert all(isinstance(c, gg.Cluster) and c.network is net for c in items)
    # the list the set replaces: each cluster its slice of the arrays
    off = cs.offsets
    assert _as_lists(items) == [(cs.members[a:b].tolist(), cs.images[a:b].tolist()) for a, b in zip(off[:-1], off[1:])]
    assert _as_lists([cs[0], cs[-1], cs[14], cs[-15], cs[np.int64(3)]]) == _as_lists([items[0], items[-1], items[14],
                                                                                      items[0], items[3]])
    assert _as_lists(cs[2:11:3]) == _as_lists(items[2:11:3])
    assert _as_lists(cs[::-1]) == _as_lists(items[::-1])
    assert _as_lists(cs[5:100]) == _as_lists(items[5:]) and len(cs[9:3]) == 0
    mask = np.arange(15) % 4 == 1
    assert _as_lists(cs[mask]) == _as_lists([c for c, k in zip(items, mask) if k])
    assert _as_lists(cs[[3, -1, 3, 0]]) == _as_lists([items[3], items[-1], items[3], items[0]])
    assert len(cs[[]]) == 0 and cs[[]].network is net
    # per-cluster values
    assert cs.sizes.tolist() == [9] * 15
    assert cs.seeds.tolist() == [c.grains[0] for c in items]
    np.testing.assert_allclose(cs.centroids, [c.positions.mean(axis=0) for c in items], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(cs.positions, np.concatenate([c.positions for c in items]))
    for arr in (cs.offsets, cs.members, cs.images, cs.sizes, cs.seeds, cs.centroids):
        assert not arr.flags.writeable
    # to and from a list of Clusters
    back = gg.ClusterSet.from_clusters(items)
    for name in ("offsets", "members", "images"):
        np.testing.assert_array_equal(getattr(back, name), getattr(cs, name))
    both = gg.ClusterSet.concat([cs[:4], cs[4:]])
    np.testing.assert_array_equal(both.members, cs.members)
    assert len(gg.ClusterSet.concat([], network=net)) == 0
    assert len(gg.ClusterSet.from_clusters([], network=net)) == 0
    # the functions take the set, a list of its clusters, or a slice, and agree
    _, h = _chain(net)
    np.testing.assert_array_equal(gg.cluster_gamma(h, cs[3:7]), gg.cluster_gamma(h, items[3:7]))
    np.testing.assert_array_equal(gg.cluster_stresses(h, cs)[mask], gg.cluster_stresses(h, cs[mask]))
    assert gg.cluster_gamma(h, []).shape == (0,) and gg.cluster_stresses(h, cs[:0]).shape == (0, 2, 2)
    assert items[4].gamma(h) == gg.cluster_gamma(h, cs)[4]
    with pytest.raises(IndexError):
        cs[15]
    with pytest.raises(IndexError):
        cs[-16]
    with pytest.raises(IndexError):
        cs[[0, 15]]
    with pytest.raises(IndexError):
        cs[np.ones(14, bool)]
    for key in ("a", 1.5, [0.5], np.zeros((2, 2), int), True):
        with pytest.raises(TypeError):
            cs[key]
    assert repr(cs) == "ClusterSet(n_clusters=15, m=9)"


def test_cluster_set_validation():
    net = lattice_network(6, 6, wheels=0)
    z = np.zeros((3, 2), np.int64)
    assert len(gg.ClusterSet(net, [0, 1, 3], [0, 1, 2], z)) == 2
    for offsets in ([0, 3, 1, 3], [1, 3], [0, 2], [0, 0, 3], []):
        with pytest.raises(gg.ValidationError, match="offsets"):
            gg.ClusterSet(net, offsets, [0, 1, 2], z)
    with pytest.raises(gg.ValidationError, match="one-dimensional"):
        gg.ClusterSet(net, [[0, 3]], [0, 1, 2], z)
    with pytest.raises(gg.ValidationError, match="cluster 1: grain 36 is out of range"):
        gg.ClusterSet(net, [0, 1, 3], [0, 1, 36], z)
    with pytest.raises(gg.ValidationError, match="cluster 0: grain -1"):
        gg.ClusterSet(net, [0, 3], [0, -1, 2], z)
    with pytest.raises(gg.ValidationError, match="cluster 1: grain 2 appears twice"):
        gg.ClusterSet(net, [0, 1, 4], [2, 2, 3, 2], np.zeros((4, 2), np.int64))
    with pytest.raises(gg.ValidationError, match="images"):
        gg.ClusterSet(net, [0, 3], [0, 1, 2], z[:2])
    with pytest.raises(gg.ValidationError, match="images"):
        gg.ClusterSet(net, [0, 3], [0, 1, 2], z + 0.5)
    with pytest.raises(gg.ValidationError, match="members"):
        gg.ClusterSet(net, [0, 3], [0, 1, 2.5], z)
    with pytest.raises(gg.ValidationError, match="ContactNetwork"):
        gg.ClusterSet(net.packing, [0, 3], [0, 1, 2], z)
    # a rattler: a grain with two contacts in an otherwise rigid network
    rat = generated(0.84)
    r = int(np.flatnonzero(rat.rattlers)[0])
    with pytest.raises(gg.ValidationError, match=f"grain {r} is a rattler"):
        gg.ClusterSet(rat, [0, 1], [r], [[0, 0]])
    # sizes: m needs one common size
    mixed = gg.ClusterSet(net, [0, 1, 3], [0, 1, 2], z)
    assert mixed.sizes.tolist() == [1, 2] and repr(mixed) == "ClusterSet(n_clusters=2, m=1..2)"
    with pytest.raises(gg.ValidationError, match=r"differ in size \(sizes \[1, 2\]\)"):
        mixed.m
    with pytest.raises(gg.ValidationError, match="empty"):
        mixed[:0].m
    # from_clusters and concat
    other = lattice_network(6, 6, wheels=0)
    a, b = gg.Cluster.from_grains(net, [0, 1]), gg.Cluster.from_grains(other, [0, 1])
    with pytest.raises(gg.ValidationError, match="different contact networks"):
        gg.ClusterSet.from_clusters([a, b])
    with pytest.raises(gg.ValidationError, match="different contact networks"):
        gg.ClusterSet.from_clusters([a], network=other)
    with pytest.raises(gg.ValidationError, match="network="):
        gg.ClusterSet.from_clusters([])
    with pytest.raises(gg.ValidationError, match="expected Cluster"):
        gg.ClusterSet.from_clusters([a, "b"])
    with pytest.raises(gg.ValidationError, match="different contact networks"):
        gg.ClusterSet.concat([mixed, gg.ClusterSet.from_clusters([b])])
    with pytest.raises(gg.ValidationError, match="network="):
        gg.ClusterSet.concat([])
    _, h = _chain(net)
    with pytest.raises(gg.ValidationError, match="different contact networks"):
        gg.cluster_gamma(h, gg.ClusterSet.from_clusters([b]))
    with pytest.raises(gg.ValidationError, match="different contact networks"):
        gg.cluster_areas(gg.void_graph(other), mixed)


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_cluster_set_indexing_matches_list_indexing(data):
    cs = _INDEX_SET
    items = _as_lists(cs)
    n = len(items)
    kind = data.draw(st.sampled_from(["int", "slice", "mask", "array"]))
    if kind == "int":
        k = data.draw(st.integers(-n, n - 1))
        assert _as_lists([cs[k]]) == [items[k]]
        return
    if kind == "slice":
        bound = st.none() | st.integers(-n - 3, n + 3)
        key = slice(data.draw(bound), data.draw(bound), data.draw(st.none() | st.integers(-4, 4).filter(bool)))
        want = items[key]
    elif kind == "mask":
        key = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)), bool)
        want = [c for c, keep in zip(items, key) if keep]
    else:
        key = data.draw(st.lists(st.integers(-n, n - 1), max_size=2 * n))
        want = [items[k] for k in key]
    sub = cs[key]
    assert isinstance(sub, gg.ClusterSet) and _as_lists(sub) == want
    assert sub.sizes.tolist() == [len(g) for g, _ in want]
    assert sub.offsets[0] == 0 and sub.offsets[-1] == sub.members.size


def _mixed_sizes():
    """Clusters of 1 to 12 grains of one generated packing (sizes differ, so offsets are not a multiple of m)."""
    net = generated(0.96)
    parts = [gg.sample_clusters(net, m, rng=m, seeds=2) for m in range(1, 13)]
    return gg.ClusterSet.concat(parts)


_INDEX_SET = _mixed_sizes()


# ---- kappa_m, and Gamma_m by boundary sums against the bulk sum ---------------------------------


@pytest.mark.parametrize("phi", [0.84, 0.92, 1.0])
@pytest.mark.parametrize("m", [5, 24])
def test_gamma_and_kappa_of_every_cluster_by_boundary_sums_equal_bulk_sums(phi, m):
    net = generated(phi)
    _, h = _chain(net)
    cs = gg.sample_clusters(net, m)  # a cluster from every seed
    bnd = gg.cluster_stresses(h, cs)
    bulk = gg.cluster_stresses(h, cs, "bulk")
    gamma = gg.cluster_gamma(h, cs)
    # the half rule's Gamma_m is the trace of the boundary sum, bit for bit (same kernel, diagonal only)
    np.testing.assert_array_equal(gamma, bnd[:, 0, 0] + bnd[:, 1, 1])
    # ... and the sum of the members' grain virials to round-off
    virials = np.trace(gg.grain_stresses(net), axis1=1, axis2=2)
    by_virials = np.array([virials[c.grains].sum() for c in cs])
    scale = float(np.abs(by_virials).max())
    np.testing.assert_allclose(gamma, by_virials, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(gamma, np.trace(bulk, axis1=1, axis2=2), rtol=0, atol=1e-10 * scale)
    kappa = gg.cluster_kappa(h, cs)
    assert kappa.shape == (len(cs),)
    np.testing.assert_array_equal(kappa, bnd[:, 0, 0] * bnd[:, 1, 1] - bnd[:, 0, 1] * bnd[:, 1, 0])
    np.testing.assert_allclose(kappa, np.linalg.det(bnd), rtol=1e-12, atol=1e-12 * scale ** 2)
    np.testing.assert_allclose(kappa, np.linalg.det(bulk), rtol=0, atol=1e-9 * scale ** 2)
    # a cluster is compressed in both directions: kappa > 0 (both eigenvalues of Sigma_A positive)
    assert np.all(kappa > 0)
    # a list of the set's clusters gives the same values
    np.testing.assert_array_equal(gg.cluster_kappa(h, list(cs[:5])), kappa[:5])


def test_clusters_that_touch_a_void_in_two_images():
    """Clusters as large as a small torus touch some voids in two images: the per-copy sums take over."""
    net = lattice_network(6, 6, rng=2, wheels=3)
    v, h = _chain(net)
    cs = gg.sample_clusters(net, 30)
    seen_twice = 0
    for c in cs:
        void, _ = c.boundary_voids(h)
        seen_twice += void.size > np.unique(void).size
    assert seen_twice > 0  # the case is exercised
    _assert_bulk_equals_boundary(h, cs, 1e-11)
    np.testing.assert_allclose(gg.cluster_gamma(h, cs), np.trace(gg.cluster_stresses(h, cs, "bulk"), axis1=1, axis2=2),
                               rtol=0, atol=1e-11)
    # the boundary voids of each copy, summed by hand, give the same Sigma_A
    for c in cs[:5]:
        vv, img, count, dp, height = c._groups(h)
        edge = count < v.void_sizes[vv]
        np.testing.assert_allclose(np.einsum("gi,gj->ij", dp[edge], height[edge]), c.stress(h), atol=1e-11)


@pytest.mark.parametrize("make, m", [(lambda: generated(0.88), 40), (lambda: lattice_network(8, 8, wheels=0), 20),
                                    (lambda: lattice_network(6, 6, wheels=0), 33)],
                         ids=["generated", "lattice-ties", "small-torus"])
def test_growth_follows_the_reference_rule(make, m):
    net = make()
    seeds = np.flatnonzero(~net.rattlers)[::7]
    cs = gg.sample_clusters(net, m, seeds=seeds)
    for c, seed in zip(cs, seeds):
        ref = reference_growth(net, int(seed), m)
        assert c.grains.tolist() == [g for g, _ in ref]
        assert c.images.tolist() == [list(t) for _, t in ref]
