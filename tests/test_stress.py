"""Grain stresses from forces and from heights, total stress, invariants, grain cells."""
import numpy as np
import pytest
import shapely

import granograph as gg
from force_networks import PHIS, frictional_lattice, frictional_patch, generated, lattice_network, loaded_patch


def _scale(s):
    return max(float(np.abs(s).max()), 1e-300)


def _chain(net):
    v = gg.void_graph(net)
    return v, gg.height_field(v)


@pytest.mark.parametrize("phi", PHIS)
def test_generated_grain_stresses_heights_equal_forces(phi):
    net = generated(phi)
    v, h = _chain(net)
    sf = gg.grain_stresses(net)
    sh = gg.grain_stresses(h)
    # round-off plus the closure error (relative to the mean force, times a lever arm ~ 1)
    tol = (1e-12 + 4 * h.closure_error) * net.mean_force
    assert np.abs(sf - sh).max() <= tol
    # rattlers carry no stress
    assert not sf[net.rattlers].any() and not sh[net.rattlers].any()
    # the grain virials add up to Gamma_N, the total stress is the sum over contacts of b (x) f
    gamma_i = np.trace(sf, axis1=1, axis2=2)
    np.testing.assert_allclose(gamma_i.sum(), net.gamma, rtol=1e-12)
    np.testing.assert_allclose(gg.total_stress(net), net.stress, rtol=1e-12, atol=1e-14 * _scale(net.stress))
    np.testing.assert_allclose(gg.total_stress(h), net.stress, rtol=1e-9, atol=1e-12 * _scale(net.stress))
    # frictionless central forces: Gamma = sum r |f|, every grain stress symmetric
    np.testing.assert_allclose(net.gamma, np.sum(net.distances * np.hypot(*net.forces.T)), rtol=1e-12)
    np.testing.assert_allclose(sf, sf.transpose(0, 2, 1), atol=1e-14 * _scale(sf))


@pytest.mark.parametrize("phi", PHIS)
def test_generated_cells_tile_the_box(phi):
    net = generated(phi)
    v = gg.void_graph(net)
    cells = gg.grain_cells(v)
    assert cells.region_area == net.packing.box.area
    assert cells.area_error < 1e-12
    nonr = ~net.rattlers
    assert np.all(cells.areas[nonr] > 0) and not cells.areas[~nonr].any()
    # a cell visits 2 z points: contact points and void centres in turn
    z = np.bincount(net.edges[net.active].ravel(), minlength=net.n_grains)
    assert np.array_equal(np.diff(cells.ptr), 2 * z)
    g = int(np.flatnonzero(nonr)[0])
    poly = cells.polygon(g)
    np.testing.assert_allclose(poly[0::2], v.half_points[v.rotation[v.rotation_ptr[g]:v.rotation_ptr[g + 1]]])
    assert cells.to_shapely([g])[0].area == pytest.approx(cells.areas[g], rel=1e-12)
    # the areas (computed without the vertices) are the areas of the vertex polygons, every cell
    xy = cells.vertices
    for g in np.flatnonzero(nonr)[:50]:
        p = xy[cells.ptr[g]:cells.ptr[g + 1]] - xy[cells.ptr[g]]
        shoelace = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
        assert shoelace == pytest.approx(cells.areas[g], rel=1e-12)
    assert cells.vertices is xy and not xy.flags.writeable


def test_lattice_cells_are_hexagons_and_stress_is_homogeneous():
    net = lattice_network(6, 6, wheels=0, stress=(2.0, 1.0, 0.5))
    v, h = _chain(net)
    cells = gg.grain_cells(v)
    # the Voronoi-like cell of a unit triangular lattice: area sqrt(3)/2
    np.testing.assert_allclose(cells.areas, np.sqrt(3) / 2, rtol=1e-12)
    # f = S b on every contact: sigma_i = (1/2) sum_j b (x) S b = S^T (sum_j b (x) b / 2) = 1.5 S for 6 unit neighbours
    s = np.array([[2.0, 0.5], [0.5, 1.0]])
    for src in (net, h):
        np.testing.assert_allclose(gg.grain_stresses(src), np.broadcast_to(1.5 * s, (36, 2, 2)), atol=1e-12)
    inv = gg.stress_invariants(gg.total_stress(net), net.packing.box.area)
    sig = 36 * 1.5 * s
    assert inv["gamma"] == pytest.approx(np.trace(sig), rel=1e-12)
    assert inv["kappa"] == pytest.approx(np.linalg.det(sig), rel=1e-12)
    assert inv["pressure"] == pytest.approx(np.trace(sig) / (2 * net.packing.box.area), rel=1e-12)
    assert net.kappa == pytest.approx(inv["kappa"], rel=1e-12)


def test_single_contact_sign_convention():
    # compression positive: two grains pushed apart by f along +x give sigma_xx > 0
    pk = gg.Packing([[0.0, 0.0], [0.9, 0.0]], [0.5, 0.5], gg.Box(5.0, 5.0, periodic=False))
    net = gg.ContactNetwork.from_forces(pk, [[0, 1]], [[0.1, 0.02]], rattler_threshold=0)
    s = gg.grain_stresses(net)
    # d_01 = (0.45, 0), grain 0 exerts f = (0.1, 0.02); d_10 = (-0.45, 0), grain 1 exerts -f
    np.testing.assert_allclose(s[0], [[0.045, 0.009], [0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(s[1], [[0.045, 0.009], [0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(s.sum(0), np.outer(net.branches[0], net.forces[0]), atol=1e-15)
    assert net.tangential_forces[0] == pytest.approx(0.02)  # t = n rotated by +90 degrees


@pytest.mark.parametrize("make", [frictional_lattice, frictional_patch], ids=["torus", "open"])
def test_frictional_stresses(make):
    net = make()
    assert net.frictional and net.rattler_threshold == 2
    assert np.abs(net.tangential_forces).max() > 0.05
    v, h = _chain(net)  # no ClosureWarning: force and torque balanced
    assert h.closure_error < 1e-12 and h.torque_residual < 1e-12
    sf = gg.grain_stresses(net)
    np.testing.assert_allclose(gg.grain_stresses(h), sf, atol=1e-12)
    # torque balance makes every grain stress symmetric; tangential forces make it differ from sum r f_n
    np.testing.assert_allclose(sf, sf.transpose(0, 2, 1), atol=1e-12)
    if net.packing.box.periodic:
        np.testing.assert_allclose(sf.sum(0), net.stress, atol=1e-12)


def test_frictional_torque_imbalance_shows_in_the_antisymmetric_part():
    net = lattice_network(6, 6, rng=2, frictional=True)  # tangential parts without torque balance
    with pytest.warns(gg.ClosureWarning, match="torque"):
        _, h = _chain(net)
    sf = gg.grain_stresses(net)
    # sigma_xy - sigma_yx = sum d x f = minus the torque on the grain
    np.testing.assert_allclose(sf[:, 0, 1] - sf[:, 1, 0], -net.net_torques(), atol=1e-12)
    np.testing.assert_allclose(gg.grain_stresses(h), sf, atol=1e-12)


def test_open_patch_cells_and_external_loads():
    net = loaded_patch(3, pressure=0.5)
    v, h = _chain(net)
    sf = gg.grain_stresses(net)
    np.testing.assert_allclose(gg.grain_stresses(h), sf, atol=1e-12)
    # uniform compression f = P b: total stress of the grains is P * sum over contacts b (x) b ... plus
    # the loads (the outside exerts F on the boundary grains): the sum is symmetric and isotropic
    tot = gg.total_stress(net)
    np.testing.assert_allclose(tot, tot[0, 0] * np.eye(2), atol=1e-12)
    cells = gg.grain_cells(v)
    assert cells.area_error < 1e-12 and np.isfinite(cells.region_area)
    region = shapely.union_all(cells.to_shapely())
    assert region.area == pytest.approx(cells.region_area, rel=1e-9)


def test_open_packing_without_loads_has_no_region():
    pk = gg.Packing([[0.0, 0.0], [0.95, 0.0], [0.475, 0.82]], [0.5] * 3, gg.Box(9.0, 9.0, periodic=False))
    net = gg.ContactNetwork.from_forces(pk, [[0, 1], [1, 2], [0, 2]], np.zeros((3, 2)), rattler_threshold=0)
    cells = gg.grain_cells(gg.void_graph(net))
    # without loads the boundary grains' cells run through the outer face's centre: no tiled region
    assert np.isnan(cells.region_area) and np.isnan(cells.area_error)


def test_bad_input():
    with pytest.raises(gg.ValidationError, match="ContactNetwork or a HeightField"):
        gg.grain_stresses(np.zeros((3, 2)))
    with pytest.raises(gg.ValidationError, match="VoidGraph"):
        gg.grain_cells(lattice_network(4, 4, wheels=0))
    cells = gg.grain_cells(gg.void_graph(lattice_network(4, 4, wheels=0)))
    with pytest.raises(ValueError):
        cells.areas[0] = 1.0  # read-only
