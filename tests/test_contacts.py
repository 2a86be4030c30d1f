"""ContactNetwork: contacts from overlaps, rattlers, jammed check, reference data."""
import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import granograph as gg
from granograph.potentials import pair_force
from conftest import lammps_reference


def _net(edges, n, periodic=True, L=50.0):
    """A network with the given contact pairs on grains laid out on a circle (geometry irrelevant)."""
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pos = 10 + 5 * np.stack([np.cos(ang), np.sin(ang)], 1)
    pk = gg.Packing(pos, np.full(n, 0.4), gg.Box(L, L, periodic))
    e = np.asarray(edges, dtype=int).reshape(-1, 2)
    f = np.ones((len(e), 2))
    return gg.ContactNetwork.from_forces(pk, e, f, shifts=np.zeros_like(e), frictional=False)


def test_iterative_rattler_removal_chain():
    # triangle fan: grains 0-3 form K4 (3 contacts each); grain 4 hangs on 0 and 1 (2 contacts);
    # grain 5 touches 4 only: removing 5 leaves 4 with 2 -> rattler; K4 stays.
    edges = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (0, 4), (1, 4), (4, 5), (3, 4)]
    net = _net(edges, 6)
    # 4 has contacts 0,1,3,5 -> 4 >= 3: not a rattler; 5 has one -> rattler
    assert net.rattlers.tolist() == [False] * 5 + [True]
    edges2 = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (0, 4), (4, 5), (3, 4)]
    net2 = _net(edges2, 6)
    # 5 removed -> 4 left with (0, 3): 2 < 3 -> removed too (iterative)
    assert net2.rattlers.tolist() == [False] * 4 + [True, True]
    assert net2.n_contacts == 6
    dead = {tuple(e) for e in net2.edges[~net2.active].tolist()}
    assert dead == {(0, 4), (3, 4), (4, 5)}


def test_rattler_threshold_frictional():
    pos = np.array([[1.0, 1.0], [1.9, 1.0], [2.8, 1.0]])
    pk = gg.Packing(pos, [0.5, 0.5, 0.5], gg.Box(10.0, 10.0, periodic=False))
    e = [(0, 1), (1, 2)]
    f = [(1.0, 0.1), (1.0, -0.1)]
    net = gg.ContactNetwork.from_forces(pk, e, f)
    assert net.frictional and net.rattler_threshold == 2
    # ends have one contact (< 2) -> removed; then the middle grain has none
    assert net.rattlers.all()
    # a frictional grain held by two contacts is not a rattler at threshold 2
    ring = [(0, 1), (1, 2), (0, 2)]
    pk3 = gg.Packing([[1.0, 1.0], [1.9, 1.0], [1.45, 1.8]], [0.5, 0.5, 0.5], gg.Box(10.0, 10.0, periodic=False))
    net3 = gg.ContactNetwork.from_forces(pk3, ring, [(1.0, 0.1), (1.0, -0.1), (0.2, 1.0)])
    assert net3.frictional and not net3.rattlers.any()
    assert gg.ContactNetwork.from_forces(pk3, ring, [(1.0, 0.1), (1.0, -0.1), (0.2, 1.0)],
                                         rattler_threshold=3).rattlers.all()


def test_isostatic_count():
    # a periodic network with N' grains is jammed iff N_c >= 2(N'-1)+1
    n = 6
    full = [(i, j) for i in range(n) for j in range(i + 1, n)]
    # 6 grains need 11 contacts
    assert _net(full[:11], n).jammed
    assert not _net(full[:10], n).jammed
    assert not _net([], n).jammed


def test_contact_from_overlap_both_potentials():
    pk = gg.Packing([[1.0, 1.0], [1.0 + 0.8, 1.0]], [0.5, 0.4], gg.Box(10.0, 10.0))
    soft = gg.contacts(pk, "soft-sphere")
    lin = gg.contacts(pk, "linear-spring")
    delta, sigma = 0.1, 0.9
    np.testing.assert_allclose(soft.normal_forces, [delta / sigma**2], rtol=1e-13)
    np.testing.assert_allclose(lin.normal_forces, [delta], rtol=1e-13)
    np.testing.assert_allclose(soft.energy, 0.5 * (delta / sigma) ** 2, rtol=1e-12)
    # contact point in the middle of the lens: |d_ij| + |d_ji| = r_ij
    d_ij = soft.lever_arms
    d_ji = d_ij - soft.branches
    np.testing.assert_allclose(np.hypot(*d_ij.T) + np.hypot(*d_ji.T), soft.distances, rtol=1e-14)
    np.testing.assert_allclose(np.hypot(*d_ij.T), [0.5 - delta / 2], rtol=1e-13)
    # f_ij points from i to j (repulsive: pushes j away)
    assert soft.forces[0, 0] > 0
    with pytest.raises(gg.ValidationError):
        gg.contacts(pk, "lennard-jones")


@pytest.mark.parametrize("potential", sorted(gg.POTENTIALS))
def test_forces_are_the_potential_law_along_the_normals(potential):
    # contacts() computes the forces in one kernel pass; they are pair_force times the unit normal
    pk = gg.fixed_phi(200, 0.95, rng=8, potential=potential)
    net = gg.contacts(pk)
    r = pk.radii
    sigma = r[net.edges[:, 0]] + r[net.edges[:, 1]]
    expected = pair_force(net.overlaps, sigma, potential)[:, None] * net.normals
    np.testing.assert_allclose(net.forces, expected, rtol=1e-12, atol=1e-15 * np.abs(expected).max())
    assert np.all(net.normal_forces > 0)


@settings(max_examples=60)
@given(st.integers(0, 2**31), st.floats(0.0, 30.0), st.floats(-30.0, 30.0))
def test_periodic_images_and_unwrapped_positions(seed, ox, oy):
    """Contacts do not depend on which image a stored position sits in."""
    rng = np.random.default_rng(seed)
    n = 40
    box = gg.Box(7.0, 6.0)
    pos = rng.uniform(0, 1, (n, 2)) * box.lengths
    radii = rng.uniform(0.3, 0.6, n)
    a = gg.contacts(gg.Packing(pos, radii, box))
    jumps = rng.integers(-3, 4, (n, 2))
    b = gg.contacts(gg.Packing(pos + jumps * box.lengths, radii, box))
    assert a.edges.tolist() == b.edges.tolist()
    np.testing.assert_allclose(a.branches, b.branches, atol=1e-12)
    np.testing.assert_allclose(a.forces, b.forces, atol=1e-12)
    # brute force over all pairs and images
    want = set()
    for i in range(n):
        for j in range(i + 1, n):
            d = pos[j] - pos[i]
            d -= np.rint(d / box.lengths) * box.lengths
            if np.hypot(*d) < radii[i] + radii[j]:
                want.add((i, j))
    assert set(map(tuple, a.edges.tolist())) == want


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(2, 60), st.floats(0.01, 1.5), st.floats(0.0, 2.0), st.booleans())
def test_find_pairs_with_a_skin_matches_brute_force(seed, n, extra, room, periodic):
    """find_pairs(extra > 0) finds every pair closer than R_i + R_j + extra and none farther, with the image
    shift of the nearest copy (brute force over all pairs, minimum images in the stored coordinates)."""
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.3, 0.7, n)
    # the smallest box find_pairs accepts (twice the interaction range), and up to 3 times that
    side = 2.0 * (2.0 * radii.max() + extra) * (1.0 + room)
    box = gg.Box(side, side * rng.uniform(1.0, 1.5), periodic=periodic)
    pos = rng.uniform(0, 1, (n, 2)) * box.lengths
    if periodic:
        pos = pos + rng.integers(-2, 3, (n, 2)) * box.lengths  # stored in other images
    edges, shifts = gg.find_pairs(gg.Packing(pos, radii, box), extra)
    assert edges.dtype == shifts.dtype == np.int64 and np.all(edges[:, 0] < edges[:, 1])
    assert edges.tolist() == sorted(edges.tolist())
    got = {(i, j): tuple(s) for (i, j), s in zip(edges.tolist(), shifts.tolist())}
    assert len(got) == len(edges)  # one entry per pair
    for i in range(n):
        for j in range(i + 1, n):
            d = pos[j] - pos[i]
            s = -np.rint(d / box.lengths).astype(np.int64) if periodic else np.zeros(2, np.int64)
            gap = np.hypot(*(d + s * box.lengths)) - (radii[i] + radii[j] + extra)
            if abs(gap) < 1e-9:
                continue  # at the cutoff to round-off: either answer is right
            if gap < 0:
                assert got.get((i, j)) == tuple(s.tolist()), (i, j, gap)
            else:
                assert (i, j) not in got, (i, j, gap)


def test_open_box_pairs():
    rng = np.random.default_rng(3)
    pos = rng.uniform(-5, 5, (60, 2))
    radii = np.full(60, 0.6)
    net = gg.contacts(gg.Packing(pos, radii, gg.Box(10.0, 10.0, periodic=False, origin=(-5.0, -5.0))))
    d = np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1))
    want = {(i, j) for i in range(60) for j in range(i + 1, 60) if d[i, j] < 1.2}
    assert set(map(tuple, net.edges.tolist())) == want
    assert not net.shifts.any()


def test_small_periodic_box_rejected():
    with pytest.raises(gg.ValidationError, match="twice the interaction range"):
        gg.contacts(gg.Packing([[0.0, 0.0]], [0.5], gg.Box(1.5, 1.5)))


@pytest.mark.parametrize("tag", ["N1024_phi0.84_s1", "N1024_phi0.95_s1"])
def test_lammps_reference_numbers(tag):
    pk, ref = lammps_reference(tag)
    net = gg.contacts(pk)
    r = ref["ref"]
    assert net.potential == "linear-spring"
    assert net.n_contacts == r["n_contacts_nonrattler"]
    assert net.n_rattlers == r["n_rattlers"]
    assert net.jammed
    np.testing.assert_allclose(net.z, r["z"], rtol=1e-14)
    np.testing.assert_allclose(net.gamma, r["gamma"], rtol=1e-10)
    np.testing.assert_allclose(net.pressure, ref["lammps_log"]["pvir"], rtol=1e-10)
    np.testing.assert_allclose(net.energy / pk.n, ref["lammps_log"]["pe_per_atom"], rtol=1e-10)
    # a LAMMPS minimum: grains are force balanced to the tolerance it was run with
    assert net.residual < 1e-8


def test_from_forces_flips_reversed_pairs():
    pk = gg.Packing([[1.0, 1.0], [1.9, 1.0]], [0.5, 0.5], gg.Box(10.0, 10.0))
    a = gg.ContactNetwork.from_forces(pk, [(0, 1)], [(0.1, 0.0)])
    b = gg.ContactNetwork.from_forces(pk, [(1, 0)], [(-0.1, 0.0)])
    assert a.edges.tolist() == b.edges.tolist()
    np.testing.assert_array_equal(a.forces, b.forces)
    np.testing.assert_allclose(a.contact_points, b.contact_points)
    with pytest.raises(gg.ValidationError):
        gg.ContactNetwork.from_forces(pk, [(0, 1), (1, 0)], [(0.1, 0.0), (-0.1, 0.0)])
    with pytest.raises(gg.ValidationError):
        gg.ContactNetwork.from_forces(pk, [(0, 5)], [(0.1, 0.0)])
    with pytest.raises(gg.ValidationError):
        gg.ContactNetwork.from_forces(pk, [(0, 1)], [(np.nan, 0.0)])


@pytest.mark.parametrize("kwargs, match", [
    (dict(edges=[(0, 1.5)]), "edges"),                       # not truncated to grain 1
    (dict(edges=[("a", "b")]), "edges"),
    (dict(edges=[0, 1, 2]), "edges"),
    (dict(forces=[("x", 0.0)]), "forces"),
    (dict(shifts=[(0.5, 0.0)]), "shifts"),
    (dict(contact_points=[("q", 1.0)]), "contact_points"),
    (dict(external_grains=[0.5], external_points=[(0.0, 0.0)], external_forces=[(1.0, 0.0)]), "external_grains"),
    (dict(external_grains=[0], external_points=[(0.0, 0.0)], external_forces=[("f", 0.0)]), "external_forces"),
    (dict(rattler_threshold="x"), "rattler_threshold"),
    (dict(rattler_threshold=1.5), "rattler_threshold"),
    (dict(rattler_threshold=-1), "rattler_threshold"),
])
def test_from_forces_bad_input_names_the_parameter(kwargs, match):
    pk = gg.Packing([[1.0, 1.0], [1.9, 1.0]], [0.5, 0.5], gg.Box(10.0, 10.0, periodic=False))
    args = {"edges": [(0, 1)], "forces": [(0.1, 0.0)], **kwargs}
    with pytest.raises(gg.ValidationError, match=match):
        gg.ContactNetwork.from_forces(pk, args.pop("edges"), args.pop("forces"), **args)
    # whole-number floats are integers
    net = gg.ContactNetwork.from_forces(pk, [(0.0, 1.0)], [(0.1, 0.0)], shifts=[(0.0, 0.0)], rattler_threshold=0.0)
    assert net.edges.dtype == np.int64 and net.edges.tolist() == [[0, 1]] and net.rattler_threshold == 0


def test_grain_a_hair_below_the_box_edge_keeps_its_image():
    # -1e-17 wraps to L - 1e-17, which rounds to L: the grain must be put at 0 in image 0, not image 1
    box = gg.Box(6.0, 6.0)
    pk = gg.Packing([[-1e-17, 3.0], [0.9, 3.0], [-0.9, 3.0]], [0.5, 0.5, 0.5], box)
    net = gg.contacts(pk)
    assert net.edges.tolist() == [[0, 1], [0, 2]]
    np.testing.assert_allclose(net.branches, [[0.9, 0.0], [-0.9, 0.0]], atol=1e-12)
    assert not net.shifts.any()


def test_graph_view_attributes_match_the_arrays():
    x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(4) for i in range(4)])
    pk = gg.Packing(x, [0.505] * 16, gg.Box(4.0, 2 * 3 ** 0.5))
    net = gg.contacts(pk, "linear-spring")
    g = net.graph()
    assert g.number_of_nodes() == 16 and g.number_of_edges() == net.n_contacts == 48
    assert all(d == 6 for _, d in g.degree())
    for u, v, d in g.edges(data=True):
        c = d["contact"]
        assert (u, v) == tuple(net.edges[c].tolist())
        np.testing.assert_allclose(d["force"], net.forces[c])
        np.testing.assert_allclose(d["normal_force"], 0.01, rtol=1e-9)  # overlap 0.01 on every contact
        assert d["shift"] == tuple(net.shifts[c].tolist())
    assert g.nodes[5]["position"] == tuple(x[5]) and g.nodes[5]["radius"] == 0.505
    assert net.z == 6.0 and net.jammed
    m = net.graph(multi=True)
    assert sorted(m.edges(keys=True)) == sorted((u, v, d["contact"]) for u, v, d in g.edges(data=True))


def _narrow_lattice(rows=4):
    """A triangular lattice (spacing 1) two grains wide on a 2 x (rows sqrt(3)/2) torus, unit repulsive
    forces on every bond: each row's two grains touch twice, directly and across the periodic boundary."""
    h = np.sqrt(3.0) / 2.0
    box = gg.Box(2.0, rows * h)
    pos = np.array([[c + 0.5 * (r % 2), r * h] for r in range(rows) for c in range(2)])
    edges, shifts, forces = [], [], []
    for i, p in enumerate(pos):
        for d in ((1.0, 0.0), (0.5, h), (-0.5, h)):
            q = p + d
            wrapped = box.wrap(q[None])[0]
            j = int(np.argmin(np.hypot(*(pos - wrapped).T)))
            edges.append((i, j))
            shifts.append(np.rint((q - pos[j]) / [box.lx, box.ly]).astype(int))
            forces.append(d)  # i pushes j away along the bond, unit magnitude
    pk = gg.Packing(pos, [0.5] * len(pos), box)
    return gg.ContactNetwork.from_forces(pk, edges, forces, shifts=shifts)


def test_graph_of_a_pair_touching_through_two_images():
    net = _narrow_lattice()
    assert net.n_contacts == 24 and not net.rattlers.any() and net.residual < 1e-12
    with pytest.raises(gg.ValidationError, match=r"grains 0 and 1 touch through 2 images .*shifts \[\[0, 0\], \[-1, 0\]\]"):
        net.graph()
    g = net.graph(multi=True)
    assert isinstance(g, nx.MultiGraph) and g.number_of_nodes() == 8
    assert g.number_of_edges() == net.n_contacts  # one edge per contact, none dropped
    for u, v, k, d in g.edges(keys=True, data=True):
        assert k == d["contact"] and (u, v) == tuple(net.edges[k].tolist())
        assert d["shift"] == tuple(net.shifts[k].tolist())
        np.testing.assert_allclose(d["force"], net.forces[k])
        assert d["normal_force"] == pytest.approx(1.0)
    for r in range(4):  # the two grains of every row: two contacts, through images 0 and -1
        assert sorted(d["shift"] for d in g.get_edge_data(2 * r, 2 * r + 1).values()) == [(-1, 0), (0, 0)]
    assert all(deg == 6 for _, deg in g.degree())


# ---- frictional jammed rule (generalized isostaticity, DESIGN §2) ---------------------------------------------

LATTICE = 10  # 10 x 10 triangular lattice: N = 100 grains on the torus


def _lattice_bonds(side=LATTICE):
    """Positions of a ``side x side`` triangular lattice (spacing 1) and its bonds: horizontal, then diagonal."""
    h = np.sqrt(3.0) / 2.0
    pos = np.array([[c + 0.5 * (r % 2), r * h] for r in range(side) for c in range(side)])
    horizontal, diagonal = [], []
    for r in range(side):
        for c in range(side):
            i = r * side + c
            up = (r + 1) % side
            horizontal.append((i, r * side + (c + 1) % side))
            left, right = (c - 1, c) if r % 2 == 0 else (c, c + 1)
            diagonal += [(i, up * side + left % side), (i, up * side + right % side)]
    return pos, gg.Box(float(side), side * h), horizontal, diagonal


def _frictional_lattice(n_diagonal, mobilised=(), mu=0.5, rng=0, **kwargs):
    """Every horizontal bond and the first ``n_diagonal`` diagonal ones (in a shuffled order), with random
    repulsive normal forces and tangential parts below ``mu / 2`` of them, except the contacts ``mobilised``
    (indices into the kept bonds), which sit at the Coulomb limit ``|f_t| = mu f_n``. Every grain keeps its two
    horizontal contacts, so none is a rattler at the frictional threshold 2."""
    pos, box, horizontal, diagonal = _lattice_bonds()
    g = np.random.default_rng(rng)
    order = g.permutation(len(diagonal))[:n_diagonal]
    bonds = np.array(horizontal + [diagonal[k] for k in order])
    b, _ = box.minimum_image(pos[bonds[:, 1]] - pos[bonds[:, 0]])
    nrm = b / np.hypot(b[:, 0], b[:, 1])[:, None]
    tan = np.stack([-nrm[:, 1], nrm[:, 0]], 1)
    fn = g.uniform(0.5, 1.5, len(bonds))
    ft = fn * mu * g.uniform(-0.5, 0.5, len(bonds))
    idx = np.asarray(mobilised, dtype=int)
    ft[idx] = mu * fn[idx] * g.choice([-1.0, 1.0], idx.size)
    forces = fn[:, None] * nrm + ft[:, None] * tan
    pk = gg.Packing(pos, np.full(len(pos), 0.5), box)
    return gg.ContactNetwork.from_forces(pk, bonds, forces, mu=mu, **kwargs)


def test_frictional_network_with_z_3_9_is_jammed():
    # the issue's case: z = 3.9 is below the frictionless count (z >= 4 - 2/N') but far above the frictional one
    net = _frictional_lattice(95)
    assert net.frictional and net.rattler_threshold == 2 and net.n_rattlers == 0
    assert net.z == pytest.approx(3.9) and net.n_mobilised == 0
    assert net.jammed
    assert not _frictional_lattice(95, frictional=False, rattler_threshold=2).jammed


def test_frictional_count_is_sharp_and_mobilised_contacts_lower_it():
    # N = 100 grains, N_c = 100 + D contacts: jammed iff 2 (100 + D) - n_mob >= 3 * 99 + 2, i.e. 2 D - n_mob >= 99
    at = _frictional_lattice(50)
    assert (at.n_contacts, at.n_mobilised, at.z) == (150, 0, 3.0) and at.jammed
    assert not _frictional_lattice(49).jammed  # one contact short
    one = _frictional_lattice(50, mobilised=[3])
    assert one.n_mobilised == 1 and one.jammed  # 100 - 1 >= 99
    two = _frictional_lattice(50, mobilised=[3, 120])
    assert two.n_mobilised == 2 and not two.jammed  # 100 - 2 < 99
    # the same forces with mu unknown: no contact counts as mobilised
    unknown = gg.ContactNetwork.from_forces(two.packing, two.edges, two.forces)
    assert unknown.mu is None and unknown.frictional and unknown.n_mobilised == 0 and unknown.jammed
    # mu decides: a larger one leaves those two contacts inside the Coulomb cone
    wider = gg.ContactNetwork.from_forces(two.packing, two.edges, two.forces, mu=0.51)
    assert wider.n_mobilised == 0 and wider.jammed


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 200), st.integers(0, 20), st.integers(0, 2**31))
def test_frictional_count_on_random_lattices(n_diagonal, n_mob, seed):
    n_mob = min(n_mob, 100 + n_diagonal)
    mob = np.random.default_rng(seed).choice(100 + n_diagonal, n_mob, replace=False)
    net = _frictional_lattice(n_diagonal, mobilised=mob, rng=seed)
    assert net.n_rattlers == 0 and net.n_contacts == 100 + n_diagonal and net.n_mobilised == n_mob
    assert net.jammed == (2 * n_diagonal - n_mob >= 99)


def test_mobilised_at_the_coulomb_limit_up_to_round_off():
    pk = gg.Packing([[1.0, 1.0], [1.9, 1.0]], [0.5, 0.5], gg.Box(10.0, 10.0, periodic=False))
    for ft, want in [(0.3, 1), (-0.3, 1), (0.3 * (1 - 1e-12), 1), (0.3 * (1 - 1e-6), 0), (0.0, 0)]:
        net = gg.ContactNetwork.from_forces(pk, [(0, 1)], [(1.0, ft)], mu=0.3, rattler_threshold=0)
        assert net.n_mobilised == want, ft
    # rattler contacts are not counted
    assert gg.ContactNetwork.from_forces(pk, [(0, 1)], [(1.0, 0.3)], mu=0.3).n_mobilised == 0


def test_open_frictional_packing_counts_both_components_of_each_load():
    # a square of 4 grains (4 contacts along the axes): 2 * 4 - n_mob + 2 K >= 3 * 4
    pk = gg.Packing([[0, 0], [0.9, 0], [0, 0.9], [0.9, 0.9]], [0.5] * 4, gg.Box(5.0, 5.0, periodic=False))
    e = [[0, 1], [0, 2], [1, 3], [2, 3]]
    f = [[1.0, 0.2], [-0.2, 1.0], [-0.5, 1.0], [1.0, 0.5]]  # tangential parts 0.2, 0.2, 0.5, 0.5

    def net(grains, mu=None, **kw):
        pts = [[-0.5, 0.0], [1.4, 0.0], [-0.5, 0.9], [1.4, 0.9]]
        return gg.ContactNetwork.from_forces(pk, e, f, mu=mu, external_grains=grains,
                                             external_points=[pts[g] for g in grains],
                                             external_forces=[[0.0, 0.0]] * len(grains), **kw)

    assert not net([0]).jammed  # 8 + 2 < 12
    assert net([0, 3]).jammed  # 8 + 4 >= 12
    assert net([0, 3], mu=0.6).jammed and net([0, 3], mu=0.6).n_mobilised == 0
    assert net([0, 3], mu=0.4).n_mobilised == 2 and not net([0, 3], mu=0.4).jammed  # 8 - 2 + 4 < 12
    assert net([0, 1, 3], mu=0.4).jammed  # 8 - 2 + 6 >= 12
    # frictionless count of the same contacts: N_c + K >= 2 N'
    assert not net([0, 3], frictional=False, rattler_threshold=2).jammed  # 4 + 2 < 8
    assert net([0, 1, 2, 3], frictional=False, rattler_threshold=2).jammed  # 4 + 4 >= 8


def test_frictionless_rule_unchanged_with_mu_known():
    # central forces and a given mu = 0 stay frictionless: threshold 3, N_c >= 2 (N' - 1) + 1
    n = 6
    full = [(i, j) for i in range(n) for j in range(i + 1, n)]
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pk = gg.Packing(10 + 5 * np.stack([np.cos(ang), np.sin(ang)], 1), np.full(n, 0.4), gg.Box(50.0, 50.0))
    for m, want in [(11, True), (10, False)]:
        e = np.array(full[:m])
        b = pk.positions[e[:, 1]] - pk.positions[e[:, 0]]
        net = gg.ContactNetwork.from_forces(pk, e, b, shifts=np.zeros_like(e), mu=0.0)
        assert not net.frictional and net.rattler_threshold == 3 and net.mu == 0.0
        assert net.jammed is want
    # contacts() makes frictionless networks with mu unknown
    pk = gg.fixed_phi(64, 0.9, rng=1)
    net = gg.contacts(pk)
    assert net.mu is None and not net.frictional and net.n_mobilised == 0
    assert net.jammed == (net.n_contacts >= 2 * (net.n_nonrattlers - 1) + 1)


def test_mu_makes_central_forces_frictional_and_is_validated():
    pk = gg.Packing([[1.0, 1.0], [1.9, 1.0]], [0.5, 0.5], gg.Box(10.0, 10.0, periodic=False))
    net = gg.ContactNetwork.from_forces(pk, [(0, 1)], [(0.1, 0.0)], mu=0.5)
    assert net.frictional and net.rattler_threshold == 2 and net.mu == 0.5 and "mu=0.5" in repr(net)
    assert gg.summarize(net)["mu"] == 0.5 and gg.summarize(pk)["mu"] is None  # info --json reports it
    assert not gg.ContactNetwork.from_forces(pk, [(0, 1)], [(0.1, 0.0)], mu=0.5, frictional=False).frictional
    assert type(gg.ContactNetwork.from_forces(pk, [(0, 1)], [(0.1, 0.0)], mu=np.float32(0.25)).mu) is float
    for bad in (-0.1, float("nan"), float("inf"), "x", True, [0.5]):
        with pytest.raises(gg.ValidationError, match="mu"):
            gg.ContactNetwork.from_forces(pk, [(0, 1)], [(0.1, 0.0)], mu=bad)
    with pytest.raises(gg.ValidationError, match="mu"):
        gg.ContactNetwork(net.packing, net.edges, net.shifts, net.forces, net.contact_points, net.rattlers,
                          net.active, mu=-1.0)
