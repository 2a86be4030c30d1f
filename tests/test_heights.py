"""Height field: rule, jumps vs total stress, closure, gauge, tiling, open boundaries."""
import warnings

import numpy as np
import pytest

import granograph as gg
from conftest import lammps_reference
from force_networks import PHIS, frictional_lattice, generated, lattice_network, loaded_patch

TAGS = ["N1024_phi0.84_s1", "N1024_phi0.95_s1"]


def _rule_holds(h, tol):
    """Every contact: h(void after) - h(void before) = force exerted, on adjacent copies."""
    v = h.voids
    hc = h.corner_heights
    # corner h and the corner before it around the same grain border the contact of h
    prev = np.empty_like(v.rotation_next)
    prev[v.rotation_next] = np.arange(v.rotation_next.size)
    jump = hc - hc[prev]
    scale = max(np.abs(v.half_forces).max(), 1e-300)
    assert np.abs(jump - v.half_forces).max() <= tol * scale


@pytest.mark.parametrize("tag", TAGS)
def test_reference_heights_and_jumps(tag):
    pk, _ = lammps_reference(tag)
    net = gg.contacts(pk)
    h = gg.height_field(gg.void_graph(net))
    assert h.closure_error < 1e-7
    _rule_holds(h, 1e-7)
    want = gg.expected_jumps(gg.total_stress(net), pk.box)
    np.testing.assert_allclose(h.jumps, want, atol=1e-8 * np.abs(want).max())
    # the jumps are the total forces across lines through the box
    np.testing.assert_allclose(h.jumps, gg.expected_jumps(net.stress, pk.box), atol=1e-8 * np.abs(want).max())


@pytest.mark.parametrize("stress", [(1.0, 1.0, 0.0), (2.0, 0.5, 0.3), (0.2, 1.3, -0.4)])
def test_lattice_jumps_follow_anisotropic_stress(stress):
    net = lattice_network(6, 8, rng=3, stress=stress)
    h = gg.height_field(gg.void_graph(net))
    assert h.closure_error < 1e-12
    _rule_holds(h, 1e-12)
    sigma = gg.total_stress(net)
    np.testing.assert_allclose(h.jumps, gg.expected_jumps(sigma, net.packing.box), atol=1e-12)
    # moving a copy by a box vector adds the jump
    np.testing.assert_allclose(h.height_at(3, (1, -2)) - h.height_at(3), h.jumps[0] - 2 * h.jumps[1])


def test_origin_and_gauge():
    pk, _ = lammps_reference(TAGS[1])
    v = gg.void_graph(gg.contacts(pk))
    h0 = gg.height_field(v)
    h1 = gg.height_field(v, origin=v.n_voids // 2)
    d = h1.heights - h0.heights
    np.testing.assert_allclose(d, np.broadcast_to(d[0], d.shape), atol=1e-10 * np.abs(h0.heights).max())
    np.testing.assert_allclose(h1.jumps, h0.jumps, atol=1e-12)
    np.testing.assert_allclose(h1.heights[h1.origin], 0.0, atol=0)
    hs = h0.shifted([1.0, -2.0])
    np.testing.assert_allclose(hs.heights - h0.heights, np.broadcast_to([1.0, -2.0], d.shape))
    with pytest.raises(gg.ValidationError):
        gg.height_field(v, origin=v.n_voids)
    with pytest.raises(gg.ValidationError, match="origin"):
        gg.height_field(v, origin=1.5)  # not truncated to void 1
    with pytest.raises(gg.ValidationError, match="image"):
        h0.height_at(0, (0.5, 0))
    np.testing.assert_array_equal(h0.height_at(0, (1.0, 0)), h0.heights[0] + h0.jumps[0])


def test_unbalanced_grain_gives_a_reported_closure_error():
    net = lattice_network(6, 6, rng=1)
    f = net.forces.copy()
    f[5] *= 1.01  # grains edges[5] now feel a net force
    bad = gg.ContactNetwork.from_forces(net.packing, net.edges, f, net.shifts)
    v = gg.void_graph(bad)
    with pytest.warns(gg.ClosureWarning, match="closure error"):
        h = gg.height_field(v)
    assert h.closure_error > 1e-3
    # the mismatch is of the size of the imbalance
    assert h.closure_error <= 0.02 * np.abs(f).max() / bad.mean_force + 1e-12
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gg.height_field(v, tol=1.0)  # a tolerance above it silences the warning, the number stays


def test_frictional_forces_and_torque_residual():
    net = lattice_network(6, 6, rng=2, frictional=True)
    assert net.frictional and np.abs(net.tangential_forces).max() > 1e-3
    v = gg.void_graph(net)
    with pytest.warns(gg.ClosureWarning, match="torque"):
        h = gg.height_field(v)
    assert h.closure_error < 1e-12 and h.torque_residual > 1e-3
    _rule_holds(h, 1e-12)
    np.testing.assert_allclose(h.jumps, gg.expected_jumps(gg.total_stress(net), net.packing.box), atol=1e-12)


def test_force_tiles():
    net = lattice_network(6, 6, rng=4)
    h = gg.height_field(gg.void_graph(net))
    ptr, xy = h.tiles()
    v = h.voids
    g = 7
    tile = xy[ptr[g]:ptr[g + 1]]
    # tile edges are the forces the grain exerts, counterclockwise
    rot = v.rotation[v.rotation_ptr[g]:v.rotation_ptr[g + 1]]
    edges = tile - np.roll(tile, 1, axis=0)
    np.testing.assert_allclose(edges, v.half_forces[rot], atol=1e-12)
    areas = h.tile_areas
    assert areas.shape == (net.n_grains,) and np.all(areas > 0)
    # uniform isotropic compression f = b: each tile is a unit regular hexagon
    flat = gg.height_field(gg.void_graph(lattice_network(6, 6, wheels=0)))
    np.testing.assert_allclose(flat.tile_areas, 3 * np.sqrt(3) / 2, rtol=1e-12)


def test_open_boundary_heights_rise_by_the_external_loads():
    net = loaded_patch(3)
    v = gg.void_graph(net)
    h = gg.height_field(v)
    assert h.closure_error < 1e-12 and np.all(h.jumps == 0)
    _rule_holds(h, 1e-12)
    # the loads counterclockwise around the outside (vertex N); boundary void k is the void after load k
    n = net.n_grains
    out = v.rotation[v.rotation_ptr[n]:v.rotation_ptr[n + 1]]
    np.testing.assert_array_equal(v.void_of[out], v.boundary)
    loads = net.external_forces[v.externals[out // 2 - v.contacts.size]]
    # from boundary void k to k + 1 the walk crosses load k + 1 counterclockwise around the outside, which
    # exerts F on its grain: the height rises by +F (h_after - h_before = f_ij, i = the outside)
    hb = h.heights[v.boundary]
    steps = np.roll(hb, -1, axis=0) - hb
    np.testing.assert_allclose(steps, np.roll(loads, -1, axis=0), atol=1e-12)
    np.testing.assert_allclose(steps.sum(axis=0), 0.0, atol=1e-12)


@pytest.mark.parametrize("phi", PHIS)
def test_generated_heights_jumps_and_origin(phi):
    net = generated(phi)
    v = gg.void_graph(net)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a minimized packing closes: no ClosureWarning
        h = gg.height_field(v)
    assert h.closure_error < 1e-7
    _rule_holds(h, 1e-7)
    want = gg.expected_jumps(gg.total_stress(net), net.packing.box)
    np.testing.assert_allclose(h.jumps, want, atol=1e-7 * np.abs(want).max())
    # under compression the heights fall along +x and rise along +y (H_x,y < 0 < H_y,x)
    assert h.jumps[0, 1] < 0 < h.jumps[1, 0]
    # the force tiles tile the periodic height plane: total tile area = det(H_x, H_y) = kappa / (Lx Ly)
    kappa = np.linalg.det(gg.total_stress(net))
    np.testing.assert_allclose(h.tile_areas.sum(), kappa / net.packing.box.area, rtol=1e-6)
    other = gg.height_field(v, origin=int(np.argmax(v.void_sizes)))
    d = other.heights - h.heights
    np.testing.assert_allclose(d, np.broadcast_to(d[0], d.shape), atol=1e-9 * np.abs(want).max() * 10)


def test_balanced_frictional_heights_close_without_warning():
    net = frictional_lattice(6, 6, rng=5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        h = gg.height_field(gg.void_graph(net))
    assert h.closure_error < 1e-12 and h.torque_residual < 1e-12
    _rule_holds(h, 1e-12)
    np.testing.assert_allclose(h.jumps, gg.expected_jumps(gg.total_stress(net), net.packing.box), atol=1e-12)
    # the tiles' edges are the full force vectors, tangential parts included
    ptr, xy = h.tiles()
    v = h.voids
    for g in (0, 17):
        tile = xy[ptr[g]:ptr[g + 1]]
        rot = v.rotation[v.rotation_ptr[g]:v.rotation_ptr[g + 1]]
        np.testing.assert_allclose(tile - np.roll(tile, 1, axis=0), v.half_forces[rot], atol=1e-12)
    # tiles of a balanced network tile the height plane: their areas add up to det of the jumps
    np.testing.assert_allclose(h.tile_areas.sum(), np.linalg.det(h.jumps), rtol=1e-10)
