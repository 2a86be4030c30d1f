"""Faces of the embedded contact graph: Euler characteristic, sides, errors, views."""
import networkx as nx
import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

import granograph as gg
from conftest import lammps_reference
from force_networks import PHIS, generated, lattice_network, loaded_patch, triangular_lattice

TAGS = ["N1024_phi0.84_s1", "N1024_phi0.95_s1"]


def _check_faces(v):
    net = v.network
    # every corner appears exactly once in the walks, every contact borders two face sides
    assert np.array_equal(np.sort(v.void_corners), np.arange(v.half_grains.size))
    sides = np.concatenate([v.void_contacts(mu) for mu in range(v.n_voids)])
    lab, cnt = np.unique(sides, return_counts=True)
    assert np.all(cnt == 2) and lab.size == v.n_edges
    assert v.n_vertices - v.n_edges + v.n_voids == v.euler
    assert v.n_contacts == net.n_contacts
    # the walk goes on at the twin of the next half-edge counterclockwise
    nxt = v.void_corners[np.r_[1:v.void_corners.size, 0]]
    ends = v.void_ptr[1:] - 1
    follow = v.rotation_next[v.void_corners] ^ 1
    inner = np.ones(v.void_corners.size, bool)
    inner[ends] = False
    assert np.array_equal(follow[inner], nxt[inner])
    assert np.array_equal(follow[ends], v.void_corners[v.void_ptr[:-1]])


@pytest.mark.parametrize("tag", TAGS)
def test_reference_packings_embed_on_the_torus(tag):
    pk, ref = lammps_reference(tag)
    net = gg.contacts(pk)
    v = gg.void_graph(net)
    assert v.euler == 0
    assert v.n_vertices == ref["ref"]["n_nonrattlers"]
    assert v.n_edges == ref["ref"]["n_contacts_nonrattler"]
    assert v.n_voids == v.n_edges - v.n_vertices
    assert v.void_sizes.min() >= 3
    _check_faces(v)


def test_triangular_lattice_has_triangular_voids():
    net = lattice_network(6, 6)
    v = gg.void_graph(net)
    assert v.euler == 0 and v.n_voids == 72
    assert np.all(v.void_sizes == 3)
    _check_faces(v)
    # each void centre is the centroid of its three contact points, 1/sqrt(3) from each of its grains
    L = net.packing.box.lengths
    for mu in range(v.n_voids):
        c = v.void_corners[v.void_ptr[mu]:v.void_ptr[mu + 1]]
        x = net.packing.positions[v.half_grains[c]] + v.corner_images[c] * L
        np.testing.assert_allclose(np.hypot(*(x - v.centers[mu]).T), 1 / np.sqrt(3), atol=1e-12)


def test_open_patch_with_loads_has_boundary_voids():
    net = loaded_patch(3)
    v = gg.void_graph(net)
    assert v.euler == 2
    k = net.external_grains.size
    assert v.boundary.size == k and np.unique(v.boundary).size == k
    assert v.n_vertices == net.n_nonrattlers + 1
    _check_faces(v)
    # the boundary voids sit outside the interior triangles: each touches the outside once
    for mu in v.boundary:
        assert np.count_nonzero(v.void_grains(mu) == -1) == 1


def test_open_packing_without_loads_has_one_outer_face():
    pos, _, edges, _ = triangular_lattice(4, 4)
    d = np.hypot(*(pos[edges[:, 1]] - pos[edges[:, 0]]).T)
    keep = d < 1.5  # drop the contacts that wrap
    pk = gg.Packing(pos, np.full(len(pos), 0.5), gg.Box(10.0, 10.0, periodic=False))
    net = gg.ContactNetwork.from_forces(pk, edges[keep], np.zeros((keep.sum(), 2)), rattler_threshold=0)
    v = gg.void_graph(net)
    assert v.euler == 2 and v.outer_void >= 0
    assert v.boundary.tolist() == [v.outer_void]
    assert v.void_sizes[v.outer_void] > 3


def test_crossing_contacts_raise_naming_the_grains():
    pos, box, edges, shifts = triangular_lattice(6, 6)
    pk = gg.Packing(pos, np.full(36, 0.5), box)
    # grains 0 and 7 are second neighbours across the rhombus of the contact 1-6
    extra = np.array([[0, 7]])
    e = np.concatenate([edges, extra])
    s = np.concatenate([shifts, [[0, 0]]])
    net = gg.ContactNetwork.from_forces(pk, e, np.zeros((len(e), 2)), s)
    with pytest.raises(gg.TopologyError) as err:
        gg.void_graph(net)
    assert set(err.value.grains) == {0, 7, 1, 6}
    assert "cross" in str(err.value)


def test_two_contacts_in_one_direction_raise_naming_the_grains():
    # grain 0 touches 1 and, through it, 2: both lever arms of 0 point along +x
    pos = np.array([[0.0, 0.0], [0.9, 0.0], [1.8, 0.0], [0.9, 0.9]])
    pk = gg.Packing(pos, np.full(4, 0.5), gg.Box(10.0, 10.0, periodic=False))
    e = [[0, 1], [0, 2], [1, 2], [0, 3], [1, 3], [2, 3]]
    net = gg.ContactNetwork.from_forces(pk, e, np.zeros((6, 2)), rattler_threshold=0)
    with pytest.raises(gg.TopologyError, match="same direction") as err:
        gg.void_graph(net)
    assert set(err.value.grains) == {0, 1, 2}


def test_disconnected_network_raises():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.866], [5.0, 0.0], [6.0, 0.0], [5.5, 0.866]])
    pk = gg.Packing(pos, np.full(6, 0.5), gg.Box(10.0, 10.0, periodic=False))
    e = [[0, 1], [1, 2], [0, 2], [3, 4], [4, 5], [3, 5]]
    net = gg.ContactNetwork.from_forces(pk, e, np.zeros((6, 2)), rattler_threshold=0)
    with pytest.raises(gg.TopologyError, match="disconnected") as err:
        gg.void_graph(net)
    assert set(err.value.grains) in ({0, 1, 2}, {3, 4, 5})


def test_no_contacts_and_wrong_input():
    pk = gg.Packing([[0.0, 0.0], [3.0, 0.0]], [0.5, 0.5], gg.Box(10.0, 10.0))
    with pytest.raises(gg.TopologyError, match="no contacts"):
        gg.void_graph(gg.contacts(pk))
    with pytest.raises(gg.ValidationError):
        gg.void_graph(pk)


def test_band_that_does_not_fill_the_torus_raises():
    # a single row of grains touching around x: a cycle that wraps, no 2D network
    pos = np.array([[i + 0.5, 2.0] for i in range(6)])
    pk = gg.Packing(pos, np.full(6, 0.5), gg.Box(6.0, 6.0))
    net = gg.ContactNetwork.from_forces(pk, [[i, (i + 1) % 6] for i in range(6)], np.zeros((6, 2)),
                                        rattler_threshold=0)
    with pytest.raises(gg.TopologyError):
        gg.void_graph(net)


def test_load_pointing_into_an_inner_void_raises():
    net = loaded_patch(2)
    pts = net.external_points.copy()
    g = net.external_grains[0]
    pts[0] = 2 * net.packing.positions[g] - pts[0]  # turn the load point inward
    bad = gg.ContactNetwork.from_forces(net.packing, net.edges, net.forces, external_grains=net.external_grains,
                                        external_points=pts, external_forces=net.external_forces)
    with pytest.raises(gg.TopologyError):
        gg.void_graph(bad)


def test_bridge_gives_a_self_loop():
    # two triangles joined by one contact, in the plane: the bridge has the outer face on both sides
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.866], [2.0, 0.0], [3.0, 0.0], [2.5, 0.866]])
    pk = gg.Packing(pos, np.full(6, 0.5), gg.Box(10.0, 10.0, periodic=False))
    e = [[0, 1], [1, 2], [0, 2], [3, 4], [4, 5], [3, 5], [1, 3]]
    net = gg.ContactNetwork.from_forces(pk, e, np.zeros((7, 2)), rattler_threshold=0)
    v = gg.void_graph(net)
    assert v.euler == 2 and v.n_voids == 3
    g = v.graph()
    assert g.number_of_edges() == 7 and g.number_of_nodes() == 3
    loops = list(nx.selfloop_edges(g, keys=True))
    bridge = int(np.flatnonzero((net.edges == [1, 3]).all(1))[0])
    assert [k for _, _, k in loops] == [bridge]


def test_void_graph_view_attributes():
    pk, _ = lammps_reference(TAGS[1])
    net = gg.contacts(pk)
    v = gg.void_graph(net)
    g = v.graph()
    assert g.number_of_nodes() == v.n_voids and g.number_of_edges() == net.n_contacts
    a, b, k, data = next(iter(g.edges(keys=True, data=True)))
    assert data["grains"] == tuple(net.edges[k].tolist())
    np.testing.assert_allclose(data["force"], net.forces[k])
    assert {a, b} == set(v.edge_voids[int(np.flatnonzero(v.contacts == k)[0])].tolist())
    h = gg.height_field(v)
    gh = v.graph(heights=h)
    assert gh.nodes[a]["height"] == tuple(h.heights[a].tolist())
    with pytest.raises(gg.ValidationError):
        v.graph(heights=gg.height_field(gg.void_graph(net)))


def test_contact_graph_view():
    pk, ref = lammps_reference(TAGS[0])
    net = gg.contacts(pk)
    g = net.graph()
    assert g.number_of_nodes() == ref["ref"]["n_nonrattlers"]
    assert g.number_of_edges() == net.n_contacts
    i, j, d = next(iter(g.edges(data=True)))
    c = d["contact"]
    assert {i, j} == set(net.edges[c].tolist())
    assert d["normal_force"] > 0 and len(d["force"]) == 2 and len(d["shift"]) == 2
    assert g.nodes[i]["radius"] == net.packing.radii[i]


@pytest.mark.parametrize("phi", PHIS)
def test_generated_packings_embed_on_the_torus(phi):
    net = generated(phi)
    v = gg.void_graph(net)
    assert v.euler == 0
    assert v.n_vertices == net.n_nonrattlers and v.n_edges == net.n_contacts
    _check_faces(v)
    # void centres lie inside their void: the mean of its contact points, at most one grain diameter away
    L = net.packing.box.lengths
    for mu in range(0, v.n_voids, 7):
        c = v.void_corners[v.void_ptr[mu]:v.void_ptr[mu + 1]]
        p = v.half_points[v.rotation_next[c]] + v.corner_images[c] * L
        np.testing.assert_allclose(p.mean(axis=0), v.centers[mu], atol=1e-12)


def test_moved_images_give_the_same_faces():
    """Storing grains in other periodic images changes no face (the shifts carry the images)."""
    net = generated(0.9)
    pk = net.packing
    rng = np.random.default_rng(4)
    moved = gg.Packing(pk.positions + rng.integers(-2, 3, (pk.n, 2)) * pk.box.lengths, pk.radii, pk.box,
                       pk.species, pk.metadata_dict())
    a, b = gg.void_graph(net), gg.void_graph(gg.contacts(moved))
    assert a.n_voids == b.n_voids
    assert sorted(a.void_sizes.tolist()) == sorted(b.void_sizes.tolist())
    ga = sorted(tuple(sorted(a.void_grains(mu).tolist())) for mu in range(a.n_voids))
    gb = sorted(tuple(sorted(b.void_grains(mu).tolist())) for mu in range(b.n_voids))
    assert ga == gb


# ---- fuzzing: damaged lattices either embed correctly or raise a TopologyError -------------------

_POS, _BOX, _EDGES, _SHIFTS = triangular_lattice(6, 6)


def _parts_and_winding_rank(net):
    """Connected components of the non-rattler contact graph and the rank of the windings of its cycles.

    A spanning forest gives each grain an image offset; each contact closes a cycle that winds
    ``offset_i + shift - offset_j`` times around the box (zero on the forest). A connected graph on the
    torus embeds with disk faces (V - E + F = 0) exactly when these windings span both directions
    (rank 2); otherwise some face wraps around the box.
    """
    act = np.flatnonzero(net.active)
    adj = {int(i): [] for i in np.flatnonzero(~net.rattlers)}
    for c in act.tolist():
        i, j = net.edges[c].tolist()
        adj[i].append((j, net.shifts[c]))
        adj[j].append((i, -net.shifts[c]))
    offset, parts = {}, 0
    for root in adj:
        if root in offset:
            continue
        parts += 1
        offset[root] = np.zeros(2, np.int64)
        stack = [root]
        while stack:
            u = stack.pop()
            for w, shift in adj[u]:
                if w not in offset:
                    offset[w] = offset[u] + shift
                    stack.append(w)
    windings = [offset[i] + net.shifts[c] - offset[j] for c, (i, j) in zip(act, net.edges[act].tolist())]
    return parts, (np.linalg.matrix_rank(np.array(windings)) if windings else 0)


_ROW = np.arange(len(_POS)) // 6


def _band(rows):
    """Keep-mask of the bonds among the given rows that do not cross the box in y."""
    return (np.isin(_ROW[_EDGES], rows).all(axis=1) & (_SHIFTS[:, 1] == 0)).tolist()


@settings(max_examples=40, deadline=None)
@given(st.lists(st.booleans(), min_size=len(_EDGES), max_size=len(_EDGES)))
@example([True] * len(_EDGES))  # the whole lattice
@example([False] * len(_EDGES))  # no contacts
@example(_band([0, 1]))  # a band around x: connected, but a void wraps around the box
@example(np.logical_or(_band([0, 1]), _band([3, 4])).tolist())  # two bands: disconnected
def test_lattice_with_contacts_removed(keep):
    keep = np.array(keep)
    pk = gg.Packing(_POS, np.full(len(_POS), 0.5), _BOX)
    e, s = _EDGES[keep], _SHIFTS[keep]
    net = gg.ContactNetwork.from_forces(pk, e, np.zeros((len(e), 2)), s, rattler_threshold=2)
    # no crossings are possible (a subset of a lattice): the only failures are topological
    parts, rank = _parts_and_winding_rank(net)
    if net.n_contacts == 0:
        with pytest.raises(gg.TopologyError, match="no contacts"):
            gg.void_graph(net)
    elif parts > 1:
        with pytest.raises(gg.TopologyError, match=f"disconnected: {parts} components") as err:
            gg.void_graph(net)
        assert len(err.value.grains) > 0
    elif rank < 2:
        with pytest.raises(gg.TopologyError, match=r"V - E \+ F = -?\d+, expected 0 for a torus|a void wraps around"):
            gg.void_graph(net)
    else:
        v = gg.void_graph(net)
        assert v.euler == 0 and v.n_vertices == net.n_nonrattlers and v.n_edges == net.n_contacts
        _check_faces(v)


# non-neighbours of the lattice close enough that no periodic image is needed to join them
_FAR = [(i, j) for i in range(len(_POS)) for j in range(len(_POS))
        if i != j and 1.2 < np.hypot(*(_POS[j] - _POS[i])) < 3.2]


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(_FAR))
def test_any_extra_long_contact_is_caught(pair):
    i, j = pair
    pk = gg.Packing(_POS, np.full(len(_POS), 0.5), _BOX)
    e = np.concatenate([_EDGES, [[min(i, j), max(i, j)]]])
    s = np.concatenate([_SHIFTS, [[0, 0]]])
    net = gg.ContactNetwork.from_forces(pk, e, np.zeros((len(e), 2)), s)
    # lengths 2 and 3 run along a lattice direction, over the bonds in between: the same direction as one
    # of them at i or j, or (when round-off makes the angles differ) a crossing; any other length crosses
    along = min(abs(np.hypot(*(_POS[j] - _POS[i])) - k) for k in (2.0, 3.0)) < 1e-9
    with pytest.raises(gg.TopologyError, match="same direction| cross " if along else " cross ") as err:
        gg.void_graph(net)
    assert {i, j} <= set(err.value.grains)
