"""Rotation system and half-edge face tracing of an embedded graph.

Half-edge ``2e`` sits at the first end of edge ``e`` and ``2e + 1`` at the
second, so the twin of ``h`` is ``h ^ 1``. A *corner* is identified with the
half-edge that starts it: corner ``h`` is the sector at ``h``'s vertex from
``h`` counterclockwise to the next half-edge ``nxt[h]``. The face after corner
``h`` continues at the corner ``nxt[h] ^ 1`` (faces are walked clockwise, face
on the right of the walk).
"""
import numpy as np
from numba import njit

from .csr import group_by_into

#: status codes
OK = 0
DUPLICATE_ANGLE = 1
OPEN_FACE = 2


def rotation_system(n_vert, half_vertex, angle, buf=np):
    """Sort each vertex's half-edges by angle, counterclockwise (outputs from ``buf``).

    Returns ``(ptr, rot, nxt, status, bad)``: half-edges of vertex v in
    counterclockwise order are ``rot[ptr[v]:ptr[v+1]]``; ``nxt[h]`` is the next
    one counterclockwise around h's vertex. ``status`` is DUPLICATE_ANGLE when
    two half-edges of one vertex point the same way (``bad`` = that vertex).
    """
    nh = half_vertex.shape[0]
    ptr = buf.zeros(n_vert + 1, np.int64)
    rot = buf.empty(nh, np.int64)
    nxt = buf.empty(nh, np.int64)
    status, bad = _rotation_system_into(n_vert, half_vertex, angle, ptr, rot, nxt, buf.empty(n_vert, np.int64))
    return ptr, rot, nxt, status, bad


@njit(cache=True)
def _rotation_system_into(n_vert, half_vertex, angle, ptr, rot, nxt, fill):
    """The work of :func:`rotation_system` (``ptr`` zeroed, ``fill`` (n_vert,) scratch); returns ``(status, bad)``.

    Degrees are small (about 3 to 7). Each half-edge's place among its
    vertex's is its rank: the number of smaller angles, plus the equal ones
    before it (a stable sort, the order insertion sort gives), counted
    without branches, so the processor does not mispredict and lose the
    random angle reads it has in flight. The work per vertex grows as the
    degree squared, which stays small for disks.
    """
    group_by_into(n_vert, half_vertex, ptr, rot, fill)
    status = OK
    bad = -1
    dmax = 0
    for v in range(n_vert):
        dmax = max(dmax, ptr[v + 1] - ptr[v])
    key = np.empty(dmax, np.float64)
    item = np.empty(dmax, np.int64)
    for v in range(n_vert):
        a = ptr[v]
        b = ptr[v + 1]
        d = b - a
        for i in range(d):
            item[i] = rot[a + i]
            key[i] = angle[item[i]]
        for i in range(d):
            ki = key[i]
            r = 0
            for j in range(d):
                r += np.int64(key[j] < ki) + np.int64((key[j] == ki) & (j < i))
            rot[a + r] = item[i]
        for k in range(a + 1, b):
            if angle[rot[k]] == angle[rot[k - 1]] and status == OK:
                status = DUPLICATE_ANGLE
                bad = v
        for k in range(a, b):
            nxt[rot[k]] = rot[k + 1] if k + 1 < b else rot[a]
    return status, bad


def trace_faces(nxt, half_shift, half_point, lx, ly, buf=np):
    """Faces of the rotation system ``nxt``, with images and centres (outputs from ``buf``).

    Parameters
    ----------
    nxt : (H,) int64
        Counterclockwise successor of each half-edge around its vertex.
    half_shift : (H, 2) int64
        Image of the far end of each half-edge relative to its own end.
    half_point : (H, 2) float64
        The contact point of each half-edge in its own vertex's frame.
    lx, ly : float
        Box lengths (unused for open boxes, where all shifts are zero).

    Returns
    -------
    face_of : (H,) int64
        Face of corner h.
    ptr, corners : (F+1,), (H,) int64
        Corners of face f in walk order: ``corners[ptr[f]:ptr[f+1]]``.
    image : (H, 2) int64
        Image of corner h's vertex in the frame of its face (the frame in
        which the face's first corner vertex has image 0).
    centre : (F, 2) float64
        Mean of the contact points around each face, in the face's frame.
    status, bad : int
        OPEN_FACE when a face does not close on the torus (a walk around it
        wraps the box: the embedding is not cellular); ``bad`` is that face.
    """
    nh = nxt.shape[0]
    face_of = buf.empty(nh, np.int64)
    seen = buf.zeros(nh, np.bool_)
    corners = buf.empty(nh, np.int64)
    ptr = buf.empty(nh + 1, np.int64)
    image = buf.empty((nh, 2), np.int64)
    centre = buf.empty((nh, 2), np.float64)
    out = (face_of, corners, ptr, image, centre)
    nf, status, bad = _trace_faces_into(nxt, half_shift, half_point, (lx, ly), seen, out)
    return face_of, ptr[: nf + 1], corners, image, centre[:nf], status, bad


@njit(cache=True)
def _trace_faces_into(nxt, half_shift, half_point, box, seen, out):
    """The work of :func:`trace_faces` (``box = (lx, ly)``): fills ``out = (face_of, corners, ptr, image,
    csum)``, ``ptr`` (F + 1 used) and ``csum`` (the centres, F used); returns ``(F, status, bad)``.
    ``seen`` (H,) bool, preset to False, marks the walked half-edges (a small array the sweep can keep in
    cache).
    """
    lx, ly = box
    face_of, corners, ptr, image, csum = out
    nh = nxt.shape[0]
    ptr[0] = 0
    nf = 0
    pos = 0
    status = OK
    bad = -1
    for h0 in range(nh):
        if seen[h0]:
            continue
        h = h0
        ox = 0
        oy = 0
        sx = 0.0
        sy = 0.0
        cnt = 0
        while True:
            seen[h] = True
            face_of[h] = nf
            corners[pos] = h
            pos += 1
            image[h, 0] = ox
            image[h, 1] = oy
            g = nxt[h]
            sx += half_point[g, 0] + ox * lx
            sy += half_point[g, 1] + oy * ly
            ox += half_shift[g, 0]
            oy += half_shift[g, 1]
            cnt += 1
            h = g ^ 1
            if h == h0:
                break
        if (ox != 0 or oy != 0) and status == OK:
            status = OPEN_FACE
            bad = nf
        csum[nf, 0] = sx / cnt
        csum[nf, 1] = sy / cnt
        nf += 1
        ptr[nf] = pos
    return nf, status, bad


@njit(cache=True)
def segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
    """Whether the open segments ab and cd cross (shared end points do not count)."""
    d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    return d1 * d2 < 0.0 and d3 * d4 < 0.0


@njit(cache=True)
def local_crossings(rot_ptr, rotation, half_vertex, branch, n, limit):
    """Crossing contacts among the contacts of each grain and of its neighbours.

    ``branch[h]`` is the vector from half-edge h's grain to the far grain
    (unwrapped). Contacts of the outside (vertex ``n``) are skipped. Returns an
    (P, 2) int64 array of crossing edge pairs, at most ``limit`` rows.
    """
    out = np.empty((limit, 2), np.int64)
    m = 0
    for i in range(n):
        for r1 in range(rot_ptr[i], rot_ptr[i + 1]):
            h1 = rotation[r1]
            j = half_vertex[h1 ^ 1]
            if j >= n:
                continue
            bx = branch[h1, 0]
            by = branch[h1, 1]
            for r2 in range(rot_ptr[i], rot_ptr[i + 1]):
                h2 = rotation[r2]
                k = half_vertex[h2 ^ 1]
                if h2 == h1 or k >= n or k == j:
                    continue
                kx = branch[h2, 0]
                ky = branch[h2, 1]
                for r3 in range(rot_ptr[k], rot_ptr[k + 1]):
                    h3 = rotation[r3]
                    l = half_vertex[h3 ^ 1]
                    if l >= n or l == i or l == j or (h3 >> 1) == (h1 >> 1):
                        continue
                    if segments_cross(0.0, 0.0, bx, by, kx, ky, kx + branch[h3, 0], ky + branch[h3, 1]):
                        e1 = h1 >> 1
                        e2 = h3 >> 1
                        if m < limit and e1 < e2:
                            out[m, 0] = e1
                            out[m, 1] = e2
                            m += 1
    return out[:m]


@njit(cache=True)
def pseudo_angle(dx, dy):
    """A number in [0, 4) that grows with the angle of (dx, dy) from the +x axis, counterclockwise.

    Same order as ``atan2`` on [0, 2 pi) (a "diamond angle"), without the
    trigonometry; (0, 0) gives 0.
    """
    s = abs(dx) + abs(dy)
    if s == 0.0:
        return 0.0
    if dy >= 0.0:
        return dy / s if dx >= 0.0 else 1.0 - dx / s
    return 2.0 - dy / s if dx < 0.0 else 3.0 + dx / s


@njit(cache=True)
def half_edges(embed, contacts, pos, box, loads, n, out):
    """Fill the half-edge arrays of the embedded contacts and external loads.

    ``contacts = (edges, shifts, forces, points)`` are the contact arrays of a
    network, (C, 2) each; edge c is contact ``embed[c]`` (``embed``: (M,)
    int64 rows of the contact arrays, e.g. the active ones; read in place, no
    gathered copies). Its grain i = ``edges[embed[c], 0]`` and j give
    half-edges ``2c`` at i and ``2c + 1`` at j. ``loads = (ext_grain,
    ext_point, ext_force)``, (K,) and (K, 2) each: external load k gives
    ``2(M + k)`` at its grain and ``2(M + k) + 1`` at the outside (vertex
    ``n``). ``box = (lx, ly)``. The outputs ``out = (grain, point, shift,
    force, angle)`` (H = 2 (M + K) rows) are allocated by the caller (from
    ``buf``).

    Outputs
    -------
    grain : (H,) int64
    point : (H, 2) float64
        Contact point in the frame of the half-edge's grain.
    shift : (H, 2) int64
        Image of the far grain relative to the half-edge's grain.
    force : (H, 2) float64
        Force the half-edge's grain exerts across it (``f_ij`` at i, ``-f_ij``
        at j; ``-F`` at a loaded grain, ``+F`` at the outside).
    angle : (H,) float64
        Direction of the lever arm ``p - x`` as a :func:`pseudo_angle` (0 at the outside).
    """
    edges, shifts, forces, points = contacts
    lx, ly = box
    ext_grain, ext_point, ext_force = loads
    grain, point, shift, force, angle = out
    m = embed.shape[0]
    k = ext_grain.shape[0]
    for c in range(m):
        e = embed[c]
        i = edges[e, 0]
        j = edges[e, 1]
        sx = shifts[e, 0]
        sy = shifts[e, 1]
        px = points[e, 0]
        py = points[e, 1]
        qx = px - sx * lx
        qy = py - sy * ly
        a = 2 * c
        grain[a] = i
        grain[a + 1] = j
        point[a, 0] = px
        point[a, 1] = py
        point[a + 1, 0] = qx
        point[a + 1, 1] = qy
        shift[a, 0] = sx
        shift[a, 1] = sy
        shift[a + 1, 0] = -sx
        shift[a + 1, 1] = -sy
        force[a, 0] = forces[e, 0]
        force[a, 1] = forces[e, 1]
        force[a + 1, 0] = -forces[e, 0]
        force[a + 1, 1] = -forces[e, 1]
        angle[a] = pseudo_angle(px - pos[i, 0], py - pos[i, 1])
        angle[a + 1] = pseudo_angle(qx - pos[j, 0], qy - pos[j, 1])
    for q in range(k):
        g = ext_grain[q]
        a = 2 * (m + q)
        grain[a] = g
        grain[a + 1] = n
        for d in range(2):
            shift[a, d] = 0
            shift[a + 1, d] = 0
            point[a, d] = ext_point[q, d]
            point[a + 1, d] = ext_point[q, d]
            force[a, d] = -ext_force[q, d]
            force[a + 1, d] = ext_force[q, d]
        angle[a] = pseudo_angle(ext_point[q, 0] - pos[g, 0], ext_point[q, 1] - pos[g, 1])
        angle[a + 1] = 0.0


def cell_polygons(n, rot_ptr, rotation, half_point, voids, box, buf=np):
    """Grain cells: contact points and void centres in turn, counterclockwise.

    The cell of grain g is ``xy[2 rot_ptr[g]:2 rot_ptr[g+1]]``: for each
    half-edge h of g in counterclockwise order, its contact point, then the
    centre of the void after it (moved into g's frame by ``-corner_image[h]``).
    ``voids = (void_of, corner_image, centre)``: the void after every corner,
    (H,), the image of that void's copy, (H, 2), and the void centres, (F, 2);
    ``box = (lx, ly)``.

    Returns ``xy (2 H_g, 2) float64``, from ``buf``.
    """
    xy = buf.empty((2 * int(rot_ptr[n]), 2))
    _cell_polygons_into(n, rot_ptr, rotation, half_point, voids, box, xy)
    return xy


def cell_areas(n, rot_ptr, rotation, half_point, voids, box, buf=np):
    """Signed areas (counterclockwise positive) of the cells of :func:`cell_polygons` (the same arguments), (n,).

    Computed on the fly, without the vertex array; coordinates are taken
    relative to the grain's first contact point for precision.
    """
    area = buf.zeros(n)
    _cell_areas_into(n, rot_ptr, rotation, half_point, voids, box, area)
    return area


@njit(cache=True)
def _cell_corner(h, half_point, voids, box):
    """The two cell vertices of corner h: its contact point and the centre of its void, in h's grain frame."""
    void_of, corner_image, centre = voids
    lx, ly = box
    mu = void_of[h]
    return (half_point[h, 0], half_point[h, 1],
            centre[mu, 0] - corner_image[h, 0] * lx, centre[mu, 1] - corner_image[h, 1] * ly)


@njit(cache=True)
def _cell_polygons_into(n, rot_ptr, rotation, half_point, voids, box, xy):
    for r in range(rot_ptr[n]):
        xy[2 * r, 0], xy[2 * r, 1], xy[2 * r + 1, 0], xy[2 * r + 1, 1] = _cell_corner(
            rotation[r], half_point, voids, box)


@njit(cache=True)
def _cell_areas_into(n, rot_ptr, rotation, half_point, voids, box, area):
    for g in range(n):
        a = rot_ptr[g]
        b = rot_ptr[g + 1]
        if b - a < 1:
            continue
        x0 = half_point[rotation[a], 0]
        y0 = half_point[rotation[a], 1]
        # shoelace over p_1, v_1, p_2, v_2, ... relative to p_1 (which is (0, 0) there)
        acc = 0.0
        qx = 0.0
        qy = 0.0
        for r in range(a, b):
            px, py, vx, vy = _cell_corner(rotation[r], half_point, voids, box)
            px -= x0
            py -= y0
            vx -= x0
            vy -= y0
            acc += qx * py - px * qy
            acc += px * vy - vx * py
            qx = vx
            qy = vy
        area[g] = 0.5 * acc


def components(n_vert, half_vertex, node, buf=np):
    """Connected components of the graph (edge e joins ``half_vertex[2e]`` and ``half_vertex[2e + 1]``).

    Union-find with path halving. Returns ``(count, label)``: the number of
    components among the vertices with ``node`` true, and a component label
    (a root vertex) for every vertex. Arrays from ``buf``.
    """
    parent = buf.empty(n_vert, np.int64)
    count = _components_into(half_vertex, node, parent, buf.zeros(n_vert, np.bool_))
    return count, parent


@njit(cache=True)
def _components_into(half_vertex, node, parent, seen):
    """The work of :func:`components`: ``parent`` (V,) is overwritten, ``seen`` (V,) False."""
    n_vert = parent.shape[0]
    for v in range(n_vert):
        parent[v] = v
    for e in range(half_vertex.shape[0] // 2):
        a = half_vertex[2 * e]
        b = half_vertex[2 * e + 1]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a != b:
            if a < b:
                parent[b] = a
            else:
                parent[a] = b
    for v in range(n_vert):
        r = v
        while parent[r] != r:
            r = parent[r]
        parent[v] = r
    count = 0
    for v in range(n_vert):
        if node[v] and not seen[parent[v]]:
            seen[parent[v]] = True
            count += 1
    return count
