"""Height field (BFS over the void graph), its closure and torque checks, and grain stresses from heights and from forces."""
import numpy as np
from numba import njit

from .csr import scratch



def height_bfs(void_ptr, void_corners, void_of, corner_image, half_shift, half_force, origin, buf=np):
    """Heights of the voids placed by a BFS spanning tree of the dual.

    Crossing the edge of half-edge ``h`` counterclockwise around its grain,
    from void ``void_of[h ^ 1]`` to void ``void_of[h]``, the height rises by
    ``half_force[h]``. The BFS places a copy of every void reached at an image
    ``image`` (relative to the void's own frame) so that tree edges join
    adjacent copies.

    Returns
    -------
    height : (F, 2) float64
        Height of each placed copy (origin void: 0).
    image : (F, 2) int64
        Image of each placed copy.
    reached : (F,) bool
    tree : (E,) bool
        Edges of the spanning tree.

    Outputs and scratch from ``buf``.
    """
    nf = void_ptr.shape[0] - 1
    # every reached copy is written (the origin here); unreached voids are left undefined
    height = buf.empty((nf, 2))
    image = buf.empty((nf, 2), np.int64)
    height[origin] = 0.0
    image[origin] = 0
    reached = buf.zeros(nf, np.bool_)
    tree = buf.zeros(void_of.shape[0] // 2, np.bool_)
    queue, parent, across = scratch(buf, np.int64, nf + 1, nf + 1, nf + 1)
    dual = (void_ptr, void_corners, void_of, corner_image, half_shift, half_force)
    _height_bfs_into(dual, origin, (height, image, reached, tree), (queue, parent, across))
    return height, image, reached, tree


@njit(cache=True)
def _height_bfs_into(dual, origin, out, scratch):
    """The work of :func:`height_bfs`, in two passes.

    ``dual = (void_ptr, void_corners, void_of, corner_image, half_shift,
    half_force)``: the arguments of :func:`height_bfs` before ``origin``;
    ``out = (height, image, reached, tree)``: its outputs; ``scratch = (queue,
    parent, across)``, (F + 1,) each.

    The BFS proper reads only the void adjacency and the ``reached`` mask and
    lists the voids in BFS order with the void and the half-edge each was
    reached from. It has no branch on ``reached`` (a coin toss the processor
    would mispredict half the time, throwing away the loads it had started):
    every side writes the next queue slot and only a new void moves the tail
    on. The heights and images are then placed in BFS order.
    """
    void_ptr, void_corners, void_of, corner_image, half_shift, half_force = dual
    height, image, reached, tree = out
    queue, parent, across = scratch
    queue[0] = origin
    reached[origin] = True
    head = 0
    tail = 1
    while head < tail:
        a = queue[head]
        head += 1
        for k in range(void_ptr[a], void_ptr[a + 1]):
            h = void_corners[k]
            b = void_of[h ^ 1]
            new = not reached[b]
            reached[b] = True
            queue[tail] = b
            parent[tail] = a
            across[tail] = h
            tail += np.int64(new)
    for q in range(1, tail):
        b = queue[q]
        a = parent[q]
        h = across[q]
        t = h ^ 1
        tree[h >> 1] = True
        # h's grain sits at corner_image[h] in a's frame; the far grain one shift on;
        # b's copy next to it is offset by minus that grain's image in b's frame
        image[b, 0] = image[a, 0] + corner_image[h, 0] + half_shift[h, 0] - corner_image[t, 0]
        image[b, 1] = image[a, 1] + corner_image[h, 1] + half_shift[h, 1] - corner_image[t, 1]
        height[b, 0] = height[a, 0] - half_force[h, 0]
        height[b, 1] = height[a, 1] - half_force[h, 1]


def corner_heights(void_of, corner_image, height, jx, jy, buf=np):
    """Height of each corner's void, for the copy next to the corner's grain at its stored position.

    ``height[void_of[h]] - corner_image[h] . (H_x, H_y)``, (H, 2), from ``buf``.
    """
    out = buf.empty((void_of.shape[0], 2))
    _corner_heights_into(void_of, corner_image, height, jx, jy, out)
    return out


@njit(cache=True)
def _corner_heights_into(void_of, corner_image, height, jx, jy, out):
    for h in range(void_of.shape[0]):
        mu = void_of[h]
        ix = corner_image[h, 0]
        iy = corner_image[h, 1]
        out[h, 0] = height[mu, 0] - ix * jx[0] - iy * jy[0]
        out[h, 1] = height[mu, 1] - ix * jx[1] - iy * jy[1]


@njit(cache=True)
def _edge_wrap(e, void_of, corner_image, half_shift, image):
    """Voids ``(a, b)`` on either side of edge e and the box vectors between their placed copies."""
    h = 2 * e
    t = h + 1
    a = void_of[h]
    b = void_of[t]
    wx = image[a, 0] + corner_image[h, 0] + half_shift[h, 0] - corner_image[t, 0] - image[b, 0]
    wy = image[a, 1] + corner_image[h, 1] + half_shift[h, 1] - corner_image[t, 1] - image[b, 1]
    return a, b, wx, wy


@njit(cache=True)
def loose_edges(void_of, corner_image, half_shift, half_force, image, height, tree):
    """Mismatch of the non-tree edges of the BFS.

    For an edge ``e`` not in the spanning tree, ``wrap[e]`` is the number of
    box vectors between the placed copies of its two voids and ``resid[e]``
    the height difference across it minus the force; a single-valued field
    has ``resid = wrap . (H_x, H_y)``.

    Returns ``(wrap (K, 2) int64, resid (K, 2) float64, worst)``: the rows of
    the loose edges that wrap the box (they fix the jump vectors), and the
    largest ``|resid|`` over the loose edges that do not wrap.
    """
    ne = tree.shape[0]
    k = 0
    worst2 = 0.0
    # one pass over the edges; the few that wrap the box (about the box perimeter
    # in voids) are listed and read again
    wrapping = np.empty(ne, np.int64)
    for e in range(ne):
        if tree[e]:
            continue
        a, b, wx, wy = _edge_wrap(e, void_of, corner_image, half_shift, image)
        if wx != 0 or wy != 0:
            wrapping[k] = e
            k += 1
            continue
        rx = height[a, 0] - height[b, 0] - half_force[2 * e, 0]
        ry = height[a, 1] - height[b, 1] - half_force[2 * e, 1]
        worst2 = max(worst2, rx * rx + ry * ry)
    wrap = np.empty((k, 2), np.int64)
    resid = np.empty((k, 2), np.float64)
    for q in range(k):
        e = wrapping[q]
        a, b, wx, wy = _edge_wrap(e, void_of, corner_image, half_shift, image)
        wrap[q, 0] = wx
        wrap[q, 1] = wy
        resid[q, 0] = height[a, 0] - height[b, 0] - half_force[2 * e, 0]
        resid[q, 1] = height[a, 1] - height[b, 1] - half_force[2 * e, 1]
    return wrap, resid, np.sqrt(worst2)


def unwrap_heights(height, image, jx, jy, buf=np):
    """Heights of the reference copies: ``height - image . (H_x, H_y)``, (F, 2), from ``buf``."""
    out = buf.empty((height.shape[0], 2), np.float64)
    _unwrap_heights_into(height, image, jx, jy, out)
    return out


@njit(cache=True)
def _unwrap_heights_into(height, image, jx, jy, out):
    for mu in range(height.shape[0]):
        for c in range(2):
            out[mu, c] = height[mu, c] - image[mu, 0] * jx[c] - image[mu, 1] * jy[c]


def half_edge_torques(n, half_grain, half_point, half_force, pos, buf=np):
    """Net torque (z) on each of the ``n`` grains from its half-edges, (n,), from ``buf``.

    Half-edge h acts on grain ``half_grain[h]`` (skipped when ``>= n``, the
    outside) with ``-half_force[h]`` (it carries the force the grain exerts)
    at ``half_point[h]``.
    """
    out = buf.zeros(n, np.float64)
    _half_edge_torques_into(n, half_grain, half_point, half_force, pos, out)
    return out


@njit(cache=True)
def _half_edge_torques_into(n, half_grain, half_point, half_force, pos, out):
    for h in range(half_grain.shape[0]):
        g = half_grain[h]
        if g >= n:
            continue
        dx = half_point[h, 0] - pos[g, 0]
        dy = half_point[h, 1] - pos[g, 1]
        out[g] -= dx * half_force[h, 1] - dy * half_force[h, 0]


def height_stresses(n, corners, field, buf=np):
    """Grain stresses by summation by parts, (n, 2, 2).

    ``corners = (rot_ptr, rotation, rot_next, void_of, corner_image,
    half_point)``: the corners of the void graph, the half-edges of grain g
    counterclockwise ``rotation[rot_ptr[g]:rot_ptr[g+1]]``, the next one
    ``rot_next[h]``, and per corner h its void, that void's image and h's
    contact point. ``field = (height, jx, jy)``: the void heights (F, 2) and
    the jump vectors H_x, H_y (2,).

    ``sigma_g = sum_k (p_{c_k} - p_{c_{k+1}}) (x) h_{mu_k}`` over the corners of
    grain g in counterclockwise order, with the corner heights of
    :func:`corner_heights`. The differences ``p_{c_k} - p_{c_{k+1}}`` add up to
    zero around the grain, so the height of the grain's first corner is
    subtracted from all of them first: the same sum, with smaller products
    (heights grow with the box size, the grain stress does not).
    """
    out = buf.zeros((n, 2, 2))
    _height_stresses_into(n, corners, field, out)
    return out


@njit(cache=True)
def _height_stresses_into(n, corners, field, out):
    rot_ptr, rotation, rot_next, void_of, corner_image, half_point = corners
    height, jx, jy = field
    for g in range(n):
        a = rot_ptr[g]
        if a == rot_ptr[g + 1]:
            continue
        h0 = rotation[a]
        m0 = void_of[h0]
        rx = height[m0, 0] - corner_image[h0, 0] * jx[0] - corner_image[h0, 1] * jy[0]
        ry = height[m0, 1] - corner_image[h0, 0] * jx[1] - corner_image[h0, 1] * jy[1]
        s00 = 0.0
        s01 = 0.0
        s10 = 0.0
        s11 = 0.0
        for r in range(a, rot_ptr[g + 1]):
            h = rotation[r]
            b = rot_next[h]
            mu = void_of[h]
            hx = height[mu, 0] - corner_image[h, 0] * jx[0] - corner_image[h, 1] * jy[0] - rx
            hy = height[mu, 1] - corner_image[h, 0] * jx[1] - corner_image[h, 1] * jy[1] - ry
            dx = half_point[h, 0] - half_point[b, 0]
            dy = half_point[h, 1] - half_point[b, 1]
            s00 += dx * hx
            s01 += dx * hy
            s10 += dy * hx
            s11 += dy * hy
        out[g, 0, 0] = s00
        out[g, 0, 1] = s01
        out[g, 1, 0] = s10
        out[g, 1, 1] = s11


def force_stresses(n, contacts, active, pos, box, loads, buf=np):
    """Grain stresses from forces, (n, 2, 2): ``sigma_g = sum d (x) f`` over the forces g exerts.

    ``contacts = (edges, shifts, forces, points)``, the contact arrays (M, 2)
    of a network, of which those with ``active`` (M,) count; ``box = (lx,
    ly)``; ``loads = (ext_grain, ext_point, ext_force)``, (K,) and (K, 2).
    Active contact c (i, j): i exerts ``f`` at lever arm ``d_ij = p - x_i``, j
    exerts ``-f`` at ``d_ji = p - (x_j + shift L)`` (the point is in i's frame).
    External load k on grain g: g exerts ``-F`` at ``p_k - x_g``. Output
    from ``buf``.
    """
    out = buf.zeros((n, 2, 2))
    _force_stresses_into(contacts, active, pos, box, loads, out)
    return out


@njit(cache=True)
def _force_stresses_into(contacts, active, pos, box, loads, out):
    edges, shifts, forces, points = contacts
    lx, ly = box
    ext_grain, ext_point, ext_force = loads
    for c in range(edges.shape[0]):
        if not active[c]:
            continue
        i = edges[c, 0]
        j = edges[c, 1]
        fx = forces[c, 0]
        fy = forces[c, 1]
        ax = points[c, 0] - pos[i, 0]
        ay = points[c, 1] - pos[i, 1]
        bx = points[c, 0] - (pos[j, 0] + shifts[c, 0] * lx)
        by = points[c, 1] - (pos[j, 1] + shifts[c, 1] * ly)
        out[i, 0, 0] += ax * fx
        out[i, 0, 1] += ax * fy
        out[i, 1, 0] += ay * fx
        out[i, 1, 1] += ay * fy
        out[j, 0, 0] -= bx * fx
        out[j, 0, 1] -= bx * fy
        out[j, 1, 0] -= by * fx
        out[j, 1, 1] -= by * fy
    for k in range(ext_grain.shape[0]):
        g = ext_grain[k]
        ax = ext_point[k, 0] - pos[g, 0]
        ay = ext_point[k, 1] - pos[g, 1]
        out[g, 0, 0] -= ax * ext_force[k, 0]
        out[g, 0, 1] -= ax * ext_force[k, 1]
        out[g, 1, 0] -= ay * ext_force[k, 0]
        out[g, 1, 1] -= ay * ext_force[k, 1]
