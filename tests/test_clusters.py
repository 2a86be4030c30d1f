"""Clusters: sampling, images, bulk sum = boundary sum, gauge and origin, Gamma_m rules, wheel moves."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import granograph as gg
from force_networks import (PHIS, frictional_lattice, frictional_patch, generated, lattice_index, lattice_network,
                            loaded_patch, triangular_lattice, wheel_forces)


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
