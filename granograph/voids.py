"""The void graph: faces of the embedded contact graph and their dual (DESIGN §4).

The contact graph of the non-rattlers is embedded by its geometry: around each
grain its contacts are sorted counterclockwise by the angle of ``d_ij`` (the
lever arm from the grain centre to the contact point). Half-edge tracing over
this rotation system gives the faces, the voids. On the torus
``V - E + F = 0``; in the plane ``V - E + F = 2``. In an open packing each
external load is an edge to one extra vertex, *the outside*, placed in the
grain's rotation system at its point of application, so the loads cut the
outer face into boundary voids (conventions: ``docs/conventions.md``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _pool
from ._kernels.csr import flatnonzero, shoelace
from ._kernels.faces import DUPLICATE_ANGLE, OPEN_FACE, components, half_edges, local_crossings, rotation_system, trace_faces
from ._value import FrozenValue
from .contacts import ContactNetwork, _frozen, _ro
from .errors import TopologyError, ValidationError

__all__ = ["VoidGraph", "void_graph"]

_ARRAYS = {
    "contacts": (np.int64, 1), "externals": (np.int64, 1), "half_grains": (np.int64, 1),
    "half_points": (np.float64, 2), "half_shifts": (np.int64, 2), "half_forces": (np.float64, 2),
    "rotation_ptr": (np.int64, 1), "rotation": (np.int64, 1), "rotation_next": (np.int64, 1),
    "void_of": (np.int64, 1), "void_ptr": (np.int64, 1), "void_corners": (np.int64, 1),
    "corner_images": (np.int64, 2), "centers": (np.float64, 2), "boundary": (np.int64, 1),
}


@dataclass(frozen=True, eq=False)
class VoidGraph(FrozenValue):
    """Voids (faces) of an embedded contact network, as half-edge arrays.

    Built by :func:`void_graph`. Edge ``e`` of the embedded graph is active
    contact ``contacts[e]`` of the network for ``e < n_contacts``, then external
    load ``externals[e - n_contacts]``. Half-edge ``2e`` sits at the edge's
    first grain (grain i of the contact, or the loaded grain), ``2e + 1`` at the
    second (grain j, or the outside, vertex ``N``). A *corner* ``h`` is the
    sector at ``h``'s grain from ``h`` counterclockwise to ``rotation_next[h]``;
    it belongs to void ``void_of[h]``.

    Attributes
    ----------
    network : ContactNetwork
    contacts : (E_c,) int64
        Network index of each embedded contact.
    externals : (K,) int64
        Index into ``network.external_*`` of each embedded external load.
    half_grains : (H,) int64
        Grain of each half-edge (``N`` = the outside), ``H = 2 (E_c + K)``.
    half_points : (H, 2) float64
        Contact point of each half-edge, in the image frame of its grain.
    half_shifts : (H, 2) int64
        Image of the far grain relative to the half-edge's grain.
    half_forces : (H, 2) float64
        Force the half-edge's grain exerts across it (``f_ij`` at i, ``-f_ij``
        at j; ``-F`` at a loaded grain, ``+F`` at the outside).
    rotation_ptr, rotation : (N+2,), (H,) int64
        Half-edges of grain g counterclockwise: ``rotation[rotation_ptr[g]:rotation_ptr[g+1]]``.
    rotation_next : (H,) int64
        Next half-edge counterclockwise around the same grain.
    void_of : (H,) int64
        Void of each corner.
    void_ptr, void_corners : (F+1,), (H,) int64
        Corners of void mu in walk order (clockwise around the void).
    corner_images : (H, 2) int64
        Image of a corner's grain in its void's frame (the frame in which the
        void's first corner grain sits at its stored position).
    centers : (F, 2) float64
        Void centres (mean of the contact points around the void), in the void's frame.
    euler : int
        ``V - E + F`` (0 on the torus, 2 in the plane; the outside counts as a vertex).
    outer_void : int
        Open packing without external loads: the outer face; -1 otherwise.
    boundary : (B,) int64
        Open packing with external loads: the boundary voids in order around
        the outside; the outer void for an open packing without loads; empty on the torus.
    """

    network: ContactNetwork
    contacts: np.ndarray
    externals: np.ndarray
    half_grains: np.ndarray
    half_points: np.ndarray
    half_shifts: np.ndarray
    half_forces: np.ndarray
    rotation_ptr: np.ndarray
    rotation: np.ndarray
    rotation_next: np.ndarray
    void_of: np.ndarray
    void_ptr: np.ndarray
    void_corners: np.ndarray
    corner_images: np.ndarray
    centers: np.ndarray
    euler: int
    outer_void: int
    boundary: np.ndarray

    def __post_init__(self):
        if not isinstance(self.network, ContactNetwork):
            raise ValidationError("VoidGraph.network must be a ContactNetwork")
        nh = np.shape(self.half_grains)[0]
        nf = np.shape(self.void_ptr)[0] - 1
        rows = {"half_grains": nh, "half_points": nh, "half_shifts": nh, "half_forces": nh, "rotation": nh,
                "rotation_next": nh, "void_of": nh, "void_corners": nh, "corner_images": nh, "centers": nf,
                "rotation_ptr": self.network.n_grains + 2}
        for name, (dtype, ndim) in _ARRAYS.items():
            a = getattr(self, name)
            k = rows.get(name, np.shape(a)[0])
            object.__setattr__(self, name, _ro(a, dtype, name, (k,) if ndim == 1 else (k, 2)))
        if 2 * (self.contacts.shape[0] + self.externals.shape[0]) != nh:
            raise ValidationError("VoidGraph: half-edge count must be twice the edge count")
        object.__setattr__(self, "euler", int(self.euler))
        object.__setattr__(self, "outer_void", int(self.outer_void))

    # ---- counts -------------------------------------------------------------
    @property
    def n_voids(self) -> int:
        """Number of voids F (boundary voids included)."""
        return int(self.void_ptr.shape[0] - 1)

    @property
    def n_edges(self) -> int:
        """Edges of the embedded graph: active contacts plus external loads."""
        return int(self.half_grains.shape[0] // 2)

    @property
    def n_contacts(self) -> int:
        """Embedded contacts (the network's active contacts), external loads not counted."""
        return int(self.contacts.shape[0])

    @property
    def n_vertices(self) -> int:
        """V: non-rattler grains, plus one for the outside when there are external loads."""
        deg = np.diff(self.rotation_ptr)
        return int(np.count_nonzero(deg))

    @property
    def void_sizes(self) -> np.ndarray:
        """Number of sides (corners) of every void, (F,) int64."""
        return np.diff(self.void_ptr)

    def void_grains(self, mu: int) -> np.ndarray:
        """Grains around void ``mu`` in walk order (``-1`` for the outside)."""
        g = self.half_grains[self.void_corners[self.void_ptr[mu]:self.void_ptr[mu + 1]]]
        return np.where(g == self.network.n_grains, -1, g)

    def void_contacts(self, mu: int) -> np.ndarray:
        """Network contact indices on the sides of void ``mu`` (``-1 - k`` for external load k)."""
        e = self.rotation_next[self.void_corners[self.void_ptr[mu]:self.void_ptr[mu + 1]]] >> 1
        return self.edge_labels[e]

    @property
    def edge_labels(self) -> np.ndarray:
        """Per embedded edge: network contact index, or ``-1 - k`` for external load k."""
        return np.concatenate([self.contacts, -1 - self.externals])

    @property
    def edge_voids(self) -> np.ndarray:
        """The two voids on either side of each edge, (E, 2): ``(void after i, void after j)``."""
        return self.void_of.reshape(-1, 2)

    # ---- views ----------------------------------------------------------------
    def graph(self, heights=None):
        """The dual as a ``networkx.MultiGraph``: one node per void, one edge per contact.

        Parameters
        ----------
        heights : HeightField, optional
            A height field of this void graph: adds the node attribute
            ``height`` (2-tuple, the height of the void's reference copy).

        Returns
        -------
        networkx.MultiGraph
            Node attributes: ``center`` (2-tuple, void frame), ``n_sides``,
            ``boundary`` (bool). Edge key: the network contact index (``-1 - k``
            for external load k); attributes ``grains`` (i, j; -1 = outside),
            ``force`` (force i exerts on j), ``contact_point``, ``external``.
            A bridge contact gives a self-loop.
        """
        import networkx as nx

        if heights is not None and getattr(heights, "voids", None) is not self:
            raise ValidationError("graph(heights=...) needs a HeightField of this VoidGraph")
        g = self._graph(nx)
        if heights is not None:
            nx.set_node_attributes(g, dict(enumerate(map(tuple, heights.heights.tolist()))), "height")
        return g

    def _graph(self, nx):
        g = nx.MultiGraph()
        bnd = np.zeros(self.n_voids, bool)
        bnd[self.boundary] = True
        # 2-vectors as tuples zipped from two flat columns: no list per row to build and
        # drop (fewer container allocations, so fewer and shorter garbage collections)
        g.add_nodes_from((mu, {"center": c, "n_sides": s, "boundary": b})
                         for mu, (c, s, b) in enumerate(zip(_pairs(self.centers), self.void_sizes.tolist(),
                                                            bnd.tolist())))
        hg = self.half_grains.reshape(-1, 2)
        hg = np.where(hg == self.network.n_grains, -1, hg)
        g.add_edges_from(
            (a, b, lab, {"grains": gr, "force": f, "contact_point": p, "external": lab < 0})
            for (a, b), lab, gr, f, p in zip(_pairs(self.edge_voids), self.edge_labels.tolist(), _pairs(hg),
                                             _pairs(self.half_forces[0::2]), _pairs(self.half_points[0::2])))
        return g

    def __repr__(self):
        return f"VoidGraph(n_voids={self.n_voids}, n_edges={self.n_edges}, euler={self.euler})"


def _pairs(a):
    """The rows of an (R, 2) array as 2-tuples of Python numbers."""
    return zip(*a.T.tolist())


def _half_edges(net: ContactNetwork):
    """Half-edge arrays of the active contacts and the external loads on non-rattlers."""
    pk = net.packing
    act = flatnonzero(net.active, _pool.empty(net.n_contacts, np.int64))
    ext = np.flatnonzero(~net.rattlers[net.external_grains]) if net.external_grains.size else np.zeros(0, np.int64)
    if ext.size and pk.box.periodic:
        raise ValidationError("external loads need an open box (Box(..., periodic=False))")
    nh = 2 * (act.size + ext.size)
    hv, hs = _pool.empty(nh, np.int64), _pool.empty((nh, 2), np.int64)
    hp, hf, angle = _pool.empty((nh, 2)), _pool.empty((nh, 2)), _pool.empty(nh)
    # the kernel reads the active contacts through ``act`` (no gathered copies of the contact arrays)
    loads = (net.external_grains[ext], np.ascontiguousarray(net.external_points[ext]),
             np.ascontiguousarray(net.external_forces[ext]))
    contacts = (net.edges, net.shifts, net.forces, net.contact_points)
    half_edges(act, contacts, pk.positions, (pk.box.lx, pk.box.ly), loads, pk.n, (hv, hp, hs, hf, angle))
    return act, ext, hv, hp, hs, hf, angle


def _check_connected(net, hv, n_vert):
    """Raise TopologyError when the non-rattler network falls apart."""
    node = np.ones(n_vert, bool)
    node[: net.n_grains] = ~net.rattlers
    count, lab = components(n_vert, hv, node, buf=_pool)
    if count <= 1:
        return
    # count > 1: the nodes fall into several components (np.unique finds the same count)
    nodes = np.flatnonzero(node)
    comp = lab[nodes]
    labels, counts = np.unique(comp, return_counts=True)
    big = labels[np.argmax(counts)]
    stray = nodes[(comp != big) & (nodes < net.n_grains)]
    raise TopologyError(
        f"the non-rattler contact network is disconnected: {labels.size} components of sizes "
        f"{sorted(counts.tolist(), reverse=True)[:10]}; grains outside the largest one are listed", stray)


def _face_polygon_areas(hv, hp, image, ptr, corners, pos, L, n):
    """Signed areas of the faces' grain-centre polygons (outside corners use the load point)."""
    c = corners
    g = hv[c]
    xy = np.where((g < n)[:, None], pos[np.minimum(g, n - 1)], hp[c]) + image[c] * L
    return shoelace(ptr, np.ascontiguousarray(xy))


def _diagnose(net, hv, hp, ptr, rot, image, fptr, corners, *, euler, expected, wrap_face):
    """Raise a TopologyError naming the grains where the embedding breaks."""
    pk = net.packing
    n = pk.n
    what = (f"V - E + F = {euler}, expected {expected} for a {'torus' if pk.box.periodic else 'plane'}"
            if euler != expected else "a void wraps around the periodic box (the network does not fill the torus)")
    far = hv[np.arange(hv.size) ^ 1]
    own = pk.positions[np.minimum(hv, n - 1)]
    other = pk.positions[np.minimum(far, n - 1)]
    branch = (hp - own) - (hp[np.arange(hv.size) ^ 1] - other)
    pairs = local_crossings(ptr, rot, hv, np.ascontiguousarray(branch), n, 10)
    if pairs.shape[0]:
        c1, c2 = int(pairs[0, 0]), int(pairs[0, 1])
        grains = [hv[2 * c1], hv[2 * c1 + 1], hv[2 * c2], hv[2 * c2 + 1]]
        raise TopologyError(f"{what}: contacts {grains[0]}-{grains[1]} and {grains[2]}-{grains[3]} cross "
                            f"({pairs.shape[0]} crossing pair(s) found)", grains)
    area = _face_polygon_areas(hv, hp, image, fptr, corners, pk.positions, pk.box.lengths, n)
    bad = area >= 0.0
    if not pk.box.periodic and area.size:
        bad[int(np.argmax(area))] = False  # the outer face is the one counterclockwise face
    if wrap_face >= 0:
        bad[wrap_face] = True
    face_of = np.empty(hv.size, np.int64)
    face_of[corners] = np.repeat(np.arange(fptr.size - 1), np.diff(fptr))
    grains = np.unique(hv[np.flatnonzero(bad[face_of])])
    raise TopologyError(f"{what}; the grains around the misoriented or wrapping voids are listed",
                        grains[grains < n])


def void_graph(net: ContactNetwork) -> VoidGraph:
    """Voids of a contact network by half-edge tracing (DESIGN §4).

    Parameters
    ----------
    net : ContactNetwork
        Its active contacts (between non-rattlers) are embedded; external loads
        on non-rattlers (open boxes only) become edges to the outside.

    Returns
    -------
    VoidGraph

    Raises
    ------
    TopologyError
        No active contacts; a disconnected non-rattler network; two contacts
        of one grain in the same direction; a void that wraps the torus; or
        ``V - E + F`` not 0 (torus) / 2 (plane), e.g. crossing contacts. The
        message names the grains involved.
    ValidationError
        External loads in a periodic box.

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.Packing([[0.0, 0.0], [0.95, 0.0], [0.475, 0.82]], [0.5] * 3, gg.Box(9.0, 9.0, periodic=False))
    >>> v = gg.void_graph(gg.ContactNetwork.from_forces(pk, [[0, 1], [1, 2], [0, 2]], [[1.0, 0], [0, 0], [0, 0]],
    ...                   rattler_threshold=0))
    >>> v.n_voids, v.euler
    (2, 2)
    """
    if not isinstance(net, ContactNetwork):
        raise ValidationError(f"void_graph needs a ContactNetwork, got {type(net).__name__}")
    if net.n_contacts == 0:
        raise TopologyError("no contacts between non-rattlers: there is no contact graph to embed")
    pk = net.packing
    n = pk.n
    act, ext, hv, hp, hs, hf, angle = _half_edges(net)
    m, k = act.size, ext.size
    lx, ly = pk.box.lx, pk.box.ly
    n_vert = n + 1 if k else n
    _check_connected(net, hv, n_vert)
    # pass 1: every load goes to its own leaf vertex, so the walk of the outer face
    # visits the loads in boundary order
    hv1 = hv
    if k:
        hv1 = hv.copy()
        hv1[2 * m + 1::2] = n + np.arange(k)
    ptr, rot, nxt, status, badv = rotation_system(n + k, hv1, angle, buf=_pool)
    if status == DUPLICATE_ANGLE:
        around = rot[ptr[badv]:ptr[badv + 1]]
        same = np.flatnonzero(angle[around][1:] == angle[around][:-1])[0]
        far = [int(hv[around[same] ^ 1]), int(hv[around[same + 1] ^ 1])]
        names = ["outside" if g == n else str(g) for g in far]
        raise TopologyError(f"contacts {badv}-{names[0]} and {badv}-{names[1]} of grain {badv} point in the same "
                            "direction (they overlap)", [badv] + [g for g in far if g < n])
    face_of, fptr, corners, image, centre, status, wrap_face = trace_faces(nxt, hs, hp, lx, ly, buf=_pool)
    boundary = np.zeros(0, np.int64)
    if k:
        loadfaces = face_of[2 * m::2]
        if np.unique(loadfaces).size > 1:
            common = np.bincount(loadfaces).argmax()
            raise TopologyError("external loads must act from outside the packing, but some point into inner "
                                "voids", net.external_grains[ext[loadfaces != common]])
        f0 = int(loadfaces[0])
        walk = corners[fptr[f0]:fptr[f0 + 1]]
        leaves = walk[(walk >= 2 * m) & (walk % 2 == 1)]
        # the outside's counterclockwise order is the reverse of the boundary walk
        order = leaves[::-1]
        nxt = nxt.copy()
        nxt[order] = np.roll(order, -1)
        rot = rot.copy()
        rot[ptr[n]:] = order
        ptr = np.append(ptr[:n + 1], ptr[n] + k)
        face_of, fptr, corners, image, centre, status, wrap_face = trace_faces(nxt, hs, hp, lx, ly, buf=_pool)
        boundary = face_of[order]
    else:
        ptr = np.append(ptr, ptr[-1])
    n_faces = fptr.size - 1
    n_v = int(np.count_nonzero(np.diff(ptr)))
    euler = n_v - (m + k) + n_faces
    expected = 0 if pk.box.periodic else 2
    if euler != expected or status == OPEN_FACE:
        _diagnose(net, hv, hp, ptr, rot, image, fptr, corners, euler=euler, expected=expected,
                  wrap_face=wrap_face if status == OPEN_FACE else -1)
    outer = -1
    if not pk.box.periodic and not k:
        area = _face_polygon_areas(hv, hp, image, fptr, corners, pk.positions, pk.box.lengths, n)
        outer = int(np.argmax(area))
        boundary = np.array([outer], np.int64)
    arrays = _frozen(act, ext, hv, hp, hs, hf, ptr, rot, nxt, face_of, fptr, corners, image, centre, boundary)
    return VoidGraph(net, *arrays[:14], euler, outer, arrays[14])

