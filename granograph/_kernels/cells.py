"""Cell-list pair search in a periodic or open rectangular box."""
import numpy as np
from numba import njit

from .csr import group_by_into, scratch
from .ddouble import dd_branch, dd_pair, two_prod


@njit(cache=True)
def _cell_grid(lx, ly, cutoff):
    nx = max(1, int(np.floor(lx / cutoff)))
    ny = max(1, int(np.floor(ly / cutoff)))
    return nx, ny


@njit(cache=True)
def bin_particles(pos, lx, ly, nx, ny):
    """Counting sort of wrapped positions (in [0, L)) into an nx * ny grid.

    Returns (cell_start (nx*ny+1,), order (N,)) so that the particles of cell c
    are order[cell_start[c]:cell_start[c+1]].
    """
    n = pos.shape[0]
    cell_start = np.zeros(nx * ny + 1, np.int64)
    order = np.empty(n, np.int64)
    _bin_particles_into(pos, lx, ly, nx, ny, np.empty(n, np.int64), cell_start, order)
    return cell_start, order


@njit(cache=True)
def _bin_particles_into(pos, lx, ly, nx, ny, cell_of, cell_start, order):
    """:func:`bin_particles` into given arrays: ``cell_of`` (N,) scratch, ``cell_start`` zeroed."""
    n = pos.shape[0]
    ncell = nx * ny
    for k in range(n):
        cx = int(pos[k, 0] / lx * nx)
        cy = int(pos[k, 1] / ly * ny)
        if cx >= nx:
            cx = nx - 1
        if cy >= ny:
            cy = ny - 1
        if cx < 0:
            cx = 0
        if cy < 0:
            cy = 0
        cell_of[k] = cx + nx * cy
    group_by_into(ncell, cell_of, cell_start, order, np.empty(ncell, np.int64))


@njit(cache=True)
def _emit(count, edges, shifts, fill, i, j, sx, sy):
    """Count pair (i, j, shift) at its smaller grain, or write it into that grain's next slot.

    The swap to ``i < j`` is arithmetic (min, max and a sign), not a branch:
    which of the two is smaller is a coin toss.
    """
    lo = min(i, j)
    hi = max(i, j)
    sign = 2 * np.int64(j > i) - 1
    if fill:
        q = count[lo]
        edges[q, 0] = lo
        edges[q, 1] = hi
        shifts[q, 0] = sign * sx
        shifts[q, 1] = sign * sy
    count[lo] += 1


@njit(cache=True)
def _visit_pairs(cands, box, extra, grid, count, pairs, fill):
    """Count (fill=False) or write (fill=True) the pairs with r < R_i + R_j + extra.

    ``cands = (ps, rs, order)``: positions and radii in cell order (row a is
    grain ``order[a]``), so the stencil reads contiguous memory. ``box = (lx,
    ly, periodic)``; ``grid = (nx, ny, cell_start)`` as :func:`_cell_order`
    returns it. Counting adds one to ``count[i]`` per pair at its smaller
    grain i; filling writes the pair to row ``count[i]`` (start offsets) of
    ``pairs = (edges, shifts)`` and advances it. Uses the half stencil when
    the grid has >= 3 cells in each periodic direction; otherwise every pair
    is tested against the minimum image.
    """
    ps, rs, order = cands
    lx, ly, periodic = box
    nx, ny, cell_start = grid
    edges, shifts = pairs
    n = ps.shape[0]
    use_cells = (nx >= 3 and ny >= 3) or (not periodic)
    if use_cells:
        for cy in range(ny):
            for cx in range(nx):
                c = cx + nx * cy
                for a in range(cell_start[c], cell_start[c + 1]):
                    xa = ps[a, 0]
                    ya = ps[a, 1]
                    ra = rs[a]
                    # half stencil: same cell (b after a), then 4 of the 8 neighbours
                    for nb in range(5):
                        if nb == 0:
                            dx, dy = 0, 0
                        elif nb == 1:
                            dx, dy = 1, 0
                        elif nb == 2:
                            dx, dy = -1, 1
                        elif nb == 3:
                            dx, dy = 0, 1
                        else:
                            dx, dy = 1, 1
                        ox = cx + dx
                        oy = cy + dy
                        sx = 0
                        sy = 0
                        if periodic:
                            if ox < 0:
                                ox += nx
                                sx = -1
                            elif ox >= nx:
                                ox -= nx
                                sx = 1
                            if oy >= ny:
                                oy -= ny
                                sy = 1
                        else:
                            if ox < 0 or ox >= nx or oy >= ny:
                                continue
                        c2 = ox + nx * oy
                        b0 = cell_start[c2]
                        if nb == 0:
                            b0 = a + 1
                        for b in range(b0, cell_start[c2 + 1]):
                            rx = ps[b, 0] + sx * lx - xa
                            ry = ps[b, 1] + sy * ly - ya
                            cut = ra + rs[b] + extra
                            hit = rx * rx + ry * ry < cut * cut
                            if not fill:
                                # counting: no branch on the distance test (about one candidate in
                                # three touches), which the processor would mispredict
                                count[min(order[a], order[b])] += np.int64(hit)
                            elif hit:
                                _emit(count, edges, shifts, fill, order[a], order[b], sx, sy)
    else:
        for a in range(n):
            for b in range(a + 1, n):
                rx = ps[b, 0] - ps[a, 0]
                ry = ps[b, 1] - ps[a, 1]
                sx = -int(np.rint(rx / lx))
                sy = -int(np.rint(ry / ly))
                rx += sx * lx
                ry += sy * ly
                cut = rs[a] + rs[b] + extra
                if rx * rx + ry * ry < cut * cut:
                    _emit(count, edges, shifts, fill, order[a], order[b], sx, sy)


@njit(cache=True)
def _cell_order(pos, radii, lx, ly, extra, cell_of, cands):
    """Cell grid and cell start offsets; fills the grains in cell order and their positions and radii in that order.

    ``cell_of`` (N,) is scratch; ``cands = (ps, rs, order)``, ``ps`` (N, 2),
    ``rs`` and ``order`` (N,), is filled: the positions and radii in cell
    order and the grain of every row. Returns ``(nx, ny, cell_start)``.
    """
    ps, rs, order = cands
    cutoff = 2.0 * np.max(radii) + extra
    nx, ny = _cell_grid(lx, ly, cutoff)
    cell_start = np.zeros(nx * ny + 1, np.int64)
    _bin_particles_into(pos, lx, ly, nx, ny, cell_of, cell_start, order)
    for a in range(pos.shape[0]):
        g = order[a]
        ps[a, 0] = pos[g, 0]
        ps[a, 1] = pos[g, 1]
        rs[a] = radii[g]
    return nx, ny, cell_start


@njit(cache=True)
def _count_pairs(pos, radii, box, extra, start, cell_of, cands):
    """First pass: pairs per smaller grain into ``start[1:]`` (zeroed), then start offsets.

    ``box = (lx, ly, periodic)``. Returns the grid ``(nx, ny, cell_start)``;
    ``cands = (ps, rs, order)`` is filled as by :func:`_cell_order`.
    """
    lx, ly, _ = box
    grid = _cell_order(pos, radii, lx, ly, extra, cell_of, cands)
    dummy = np.empty((0, 2), np.int64)
    _visit_pairs(cands, box, extra, grid, start[1:], (dummy, dummy), False)
    for g in range(pos.shape[0]):
        start[g + 1] += start[g]
    return grid


@njit(cache=True)
def _fill_pairs(cands, box, extra, grid, start, pairs, fill):
    """Second pass: write the pairs grouped by smaller grain into ``pairs = (edges, shifts)``, then sort each
    group by (j, shift).

    ``cands``, ``box``, ``grid`` as for :func:`_visit_pairs`, ``start`` from
    :func:`_count_pairs`; ``fill`` (N,) is scratch.
    """
    edges, shifts = pairs
    fill[:] = start[:-1]
    _visit_pairs(cands, box, extra, grid, fill, pairs, True)
    for g in range(start.shape[0] - 1):
        for k in range(start[g] + 1, start[g + 1]):
            j = edges[k, 1]
            x = shifts[k, 0]
            y = shifts[k, 1]
            q = k - 1
            while q >= start[g] and (edges[q, 1] > j or (edges[q, 1] == j and (
                    shifts[q, 0] > x or (shifts[q, 0] == x and shifts[q, 1] > y)))):
                edges[q + 1, 1] = edges[q, 1]
                shifts[q + 1, 0] = shifts[q, 0]
                shifts[q + 1, 1] = shifts[q, 1]
                q -= 1
            edges[q + 1, 1] = j
            shifts[q + 1, 0] = x
            shifts[q + 1, 1] = y


def cell_pairs(pos, radii, lx, ly, periodic, extra, buf=np):
    """All pairs (i < j) with |x_j + s L - x_i| < R_i + R_j + extra, by cell lists.

    ``pos`` must be wrapped into [0, lx) x [0, ly) for periodic boxes (for
    open boxes: shifted so that the minimum is >= 0; lx, ly then bound it).
    Returns ``(edges (M, 2), shifts (M, 2))`` int64, sorted by (i, j), then
    shift; outputs and scratch come from ``buf``.
    """
    n = pos.shape[0]
    start, cell_of, order = scratch(buf, np.int64, n + 1, n, n)
    start[:] = 0
    ps, rs = scratch(buf, np.float64, 2 * n, n)
    cands = (ps.reshape(n, 2), rs, order)
    box = (lx, ly, periodic)
    grid = _count_pairs(pos, radii, box, extra, start, cell_of, cands)
    m = int(start[-1])
    edges = buf.empty((m, 2), np.int64)
    shifts = buf.empty((m, 2), np.int64)
    # cell_of is free again after the binning: it serves as the fill pointers
    _fill_pairs(cands, box, extra, grid, start, (edges, shifts), cell_of)
    return edges, shifts


@njit(cache=True)
def pairs_within(pos, radii, lx, ly, periodic, extra):
    """:func:`cell_pairs` callable from kernels: four (M,) int64 arrays ``(i, j, sx, sy)``."""
    n = pos.shape[0]
    start = np.zeros(n + 1, np.int64)
    cell_of = np.empty(n, np.int64)
    order = np.empty(n, np.int64)
    cands = (np.empty((n, 2), np.float64), np.empty(n, np.float64), order)
    box = (lx, ly, periodic)
    grid = _count_pairs(pos, radii, box, extra, start, cell_of, cands)
    m = start[-1]
    edges = np.empty((m, 2), np.int64)
    shifts = np.empty((m, 2), np.int64)
    _fill_pairs(cands, box, extra, grid, start, (edges, shifts), cell_of)
    return edges[:, 0].copy(), edges[:, 1].copy(), shifts[:, 0].copy(), shifts[:, 1].copy()


def pair_geometry(pos, radii, edges, shifts, lx, ly, buf=np, pos_lo=None):
    """Branch geometry of contacts: ``b_ij = x_j + shift L - x_i``.

    Returns ``(normal (M, 2), delta (M,), sigma (M,), point (M, 2), bad)``:
    unit normal ``b / r`` (r the centre distance), overlap ``R_i + R_j - r``,
    contact distance ``sigma = R_i + R_j``, contact point ``x_i + (R_i -
    delta / 2) n`` (the middle of the overlap lens, in i's frame); ``bad`` is
    the first contact with ``r = 0`` (-1 if none; its normal is zero).
    With ``pos_lo``, on double-double positions ``pos + pos_lo`` (see
    :func:`_contact_geometry`). Outputs from ``buf``.
    """
    m = edges.shape[0]
    delta, sigma = buf.empty(m), buf.empty(m)
    normal, point = buf.empty((m, 2)), buf.empty((m, 2))
    bad = _pair_geometry_into(pos, pos_lo, radii, (edges, shifts), (lx, ly), (normal, delta, sigma, point))
    return normal, delta, sigma, point, bad


@njit(cache=True)
def _offset_dd(shift, length):
    """shift * L as a float64 offset and its rounding error (zero for |shift| <= 1, where it is exact)."""
    off = shift * length
    if abs(shift) <= 1:
        return off, 0.0
    return two_prod(np.float64(shift), length)


@njit(cache=True)
def _contact_geometry(pos, pos_lo, radii, contacts, box, c):
    """Unit normal, overlap, contact distance and lens point of contact c; the normal is (0, 0) and
    the point ``x_i`` when the two centres coincide (``ok`` False).

    ``contacts = (edges, shifts)``, (M, 2) int64 each; ``box = (lx, ly)``.

    ``pos_lo`` None: float64 positions (numba compiles that branch alone).
    Otherwise positions ``pos + pos_lo``: the normal, distance and overlap
    come from ``dd_pair`` (formed in double-double, rounded once; the
    rounding error of shift L, when there is one, joins the low part of x_j,
    at a cost of eps^2 L); the lens point ``x_i + (R_i - delta / 2) n`` is
    float64 from the high part of ``x_i``, as the lever arms ``p_c - x_i`` of
    every later stage take it.
    """
    edges, shifts = contacts
    lx, ly = box
    i = edges[c, 0]
    j = edges[c, 1]
    sigma = radii[i] + radii[j]
    if pos_lo is None:
        bx = pos[j, 0] + shifts[c, 0] * lx - pos[i, 0]
        by = pos[j, 1] + shifts[c, 1] * ly - pos[i, 1]
        d = np.sqrt(bx * bx + by * by)
        delta = sigma - d
        if d == 0.0:
            return 0.0, 0.0, delta, sigma, pos[i, 0], pos[i, 1], False
        nx = bx / d
        ny = by / d
    else:
        ox, oxe = _offset_dd(shifts[c, 0], lx)
        oy, oye = _offset_dd(shifts[c, 1], ly)
        nx, ny, r, delta = dd_pair((pos[i, 0], pos_lo[i, 0], pos[i, 1], pos_lo[i, 1]),
                                   (pos[j, 0], pos_lo[j, 0] + oxe, pos[j, 1], pos_lo[j, 1] + oye), ox, oy, sigma)
        if r == 0.0:
            return 0.0, 0.0, delta, sigma, pos[i, 0], pos[i, 1], False
    a = radii[i] - 0.5 * delta
    return nx, ny, delta, sigma, pos[i, 0] + a * nx, pos[i, 1] + a * ny, True


@njit(cache=True)
def _pair_geometry_into(pos, pos_lo, radii, contacts, box, out):
    """The work of :func:`pair_geometry`: ``contacts = (edges, shifts)``, ``box = (lx, ly)``, the outputs
    ``out = (normal, delta, sigma, point)``; returns ``bad``."""
    normal, delta, sigma, point = out
    bad = -1
    for c in range(contacts[0].shape[0]):
        nx, ny, dl, sg, px, py, ok = _contact_geometry(pos, pos_lo, radii, contacts, box, c)
        if not ok and bad < 0:
            bad = c
        normal[c, 0] = nx
        normal[c, 1] = ny
        delta[c] = dl
        sigma[c] = sg
        point[c, 0] = px
        point[c, 1] = py
    return bad


def contact_forces(pos, radii, edges, shifts, lx, ly, potential, *, buf=np, with_delta=False):
    """Repulsive contact forces and lens points of the overlapping pairs, in one pass.

    ``potential`` is the kernel code (0 soft-sphere: ``|f| = delta / sigma^2``;
    1 linear-spring: ``|f| = delta``). Returns ``(force (M, 2), point (M, 2),
    bad)``: ``f_ij = |f| n_ij`` (the same arithmetic as
    :func:`granograph.potentials.pair_force` times the normal of
    :func:`pair_geometry`), the lens point, and the first contact with
    ``r = 0`` (-1 if none); with ``with_delta``, ``(force, point, delta,
    bad)``, ``delta = sigma - r`` of every pair. Outputs from ``buf``.
    """
    m = edges.shape[0]
    force, point = buf.empty((m, 2)), buf.empty((m, 2))
    delta = buf.empty(m) if with_delta else None
    bad = _contact_forces_into(pos, None, radii, (edges, shifts), (lx, ly), potential, (force, point), delta)
    return (force, point, delta, bad) if with_delta else (force, point, bad)


def contact_forces_dd(pos, pos_lo, radii, edges, shifts, lx, ly, potential, *, buf=np):
    """:func:`contact_forces` on double-double positions, with the overlaps.

    Returns ``(force (M, 2), point (M, 2), delta (M,), bad)``; ``delta`` is
    the overlap formed in double-double (the caller keeps ``delta > 0``).
    """
    m = edges.shape[0]
    force, point, delta = buf.empty((m, 2)), buf.empty((m, 2)), buf.empty(m)
    bad = _contact_forces_into(pos, pos_lo, radii, (edges, shifts), (lx, ly), potential, (force, point), delta)
    return force, point, delta, bad


@njit(cache=True)
def _contact_forces_into(pos, pos_lo, radii, contacts, box, potential, out, delta):
    """Forces and lens points of every contact into ``out = (force, point)`` (``delta``, when not None, gets
    the overlaps); ``contacts = (edges, shifts)``, ``box = (lx, ly)``. ``pos_lo`` and ``delta`` stay
    arguments of their own: numba drops the branches on ``is None`` only for an argument.
    """
    force, point = out
    bad = -1
    for c in range(contacts[0].shape[0]):
        nx, ny, dl, sg, px, py, ok = _contact_geometry(pos, pos_lo, radii, contacts, box, c)
        if not ok and bad < 0:
            bad = c
        fm = dl / (sg * sg) if potential == 0 else dl
        force[c, 0] = nx * fm
        force[c, 1] = ny * fm
        point[c, 0] = px
        point[c, 1] = py
        if delta is not None:
            delta[c] = dl
    return bad


@njit(cache=True)
def pair_branches_dd(pos, pos_lo, edges, shifts, lx, ly):
    """Branch vectors ``x_j + shift L - x_i`` formed in double-double and rounded, (M, 2)."""
    m = edges.shape[0]
    out = np.empty((m, 2), np.float64)
    for c in range(m):
        i = edges[c, 0]
        j = edges[c, 1]
        ox, oxe = _offset_dd(shifts[c, 0], lx)
        oy, oye = _offset_dd(shifts[c, 1], ly)
        out[c, 0] = dd_branch(pos[i, 0], pos_lo[i, 0], pos[j, 0], pos_lo[j, 0] + oxe, ox)[0]
        out[c, 1] = dd_branch(pos[i, 1], pos_lo[i, 1], pos[j, 1], pos_lo[j, 1] + oye, oy)[0]
    return out


def wrap_positions(pos, ox, oy, lx, ly, buf=np):
    """Positions moved into [0, lx) x [0, ly) relative to the origin, and the image moved by.

    Returns ``(frame (N, 2), wrap (N, 2) int64, moved)``: ``frame = pos - origin
    + wrap * L`` (up to the rounding that puts a point a hair below 0 at 0),
    ``moved`` whether any ``wrap`` is non-zero. Outputs from ``buf``.
    """
    frame = buf.empty((pos.shape[0], 2), np.float64)
    wrap = buf.empty((pos.shape[0], 2), np.int64)
    moved = _wrap_positions_into(pos, ox, oy, lx, ly, frame, wrap)
    return frame, wrap, moved


@njit(cache=True)
def _wrap_positions_into(pos, ox, oy, lx, ly, frame, wrap):
    n = pos.shape[0]
    moved = False
    for g in range(n):
        for d in range(2):
            length = lx if d == 0 else ly
            x = pos[g, d] - (ox if d == 0 else oy)
            w = -np.floor(x / length)
            f = x + w * length
            if f >= length:  # x a hair below a multiple of L: it rounds onto the far edge
                f -= length
                w -= 1.0
            if f < 0.0:
                f = 0.0
            frame[g, d] = f
            wrap[g, d] = np.int64(w)
            if w != 0.0:
                moved = True
    return moved


@njit(cache=True)
def hilbert_keys(pos, lx, ly, bits):
    """Position of each point along a Hilbert curve through a ``2^bits x 2^bits`` grid, (N,) int64.

    ``pos`` (N, 2) in ``[0, lx) x [0, ly)`` (points outside are clamped to the
    edge cells). Consecutive keys are edge-adjacent cells, so sorting points
    by key keeps neighbours close in the order at every scale.
    """
    n = pos.shape[0]
    side = np.int64(1) << bits
    out = np.empty(n, np.int64)
    for g in range(n):
        x = np.int64(pos[g, 0] / lx * side)
        y = np.int64(pos[g, 1] / ly * side)
        x = min(max(x, 0), side - 1)
        y = min(max(y, 0), side - 1)
        d = np.int64(0)
        s = side >> 1
        while s > 0:
            rx = 1 if (x & s) > 0 else 0
            ry = 1 if (y & s) > 0 else 0
            d += s * s * ((3 * rx) ^ ry)
            if ry == 0:
                if rx == 1:
                    x = side - 1 - x
                    y = side - 1 - y
                x, y = y, x
            s >>= 1
        out[g] = d
    return out


@njit(cache=True)
def contact_stress(branch, force):
    """``Sigma = sum_c b_c (x) f_c``, (2, 2), by one exact formula: ``Sigma_ab`` is the sum of the products
    ``b_c,a * f_c,b``, each rounded, added one at a time in contact order.

    No BLAS and no SIMD reduction (numpy's ``einsum`` reduces in lanes whose width and use of fused
    multiply-add depend on the build and the processor), and no fastmath: the value that decides the
    jam search's side of the window is the same on every CPU.
    """
    s00 = 0.0
    s01 = 0.0
    s10 = 0.0
    s11 = 0.0
    for c in range(branch.shape[0]):
        bx = branch[c, 0]
        by = branch[c, 1]
        fx = force[c, 0]
        fy = force[c, 1]
        s00 += bx * fx
        s01 += bx * fy
        s10 += by * fx
        s11 += by * fy
    out = np.empty((2, 2), np.float64)
    out[0, 0] = s00
    out[0, 1] = s01
    out[1, 0] = s10
    out[1, 1] = s11
    return out
