"""Cell-list pair search in a periodic or open rectangular box."""
import numpy as np
from numba import njit

from .csr import group_by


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
    ncell = nx * ny
    cell_of = np.empty(n, np.int64)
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
    return group_by(ncell, cell_of)


@njit(cache=True)
def _emit(out_i, out_j, out_sx, out_sy, m, i, j, sx, sy):
    """Write pair m as (min, max) with the shift of the larger index relative to the smaller."""
    if i < j:
        out_i[m], out_j[m], out_sx[m], out_sy[m] = i, j, sx, sy
    else:
        out_i[m], out_j[m], out_sx[m], out_sy[m] = j, i, -sx, -sy


@njit(cache=True)
def _visit_pairs(ps, rs, lx, ly, periodic, extra, nx, ny, cell_start, order, out_i, out_j, out_sx, out_sy, fill):
    """Count (fill=False) or write (fill=True) pairs with r < R_i + R_j + extra.

    ``ps``, ``rs``: positions and radii in cell order (row a is grain
    ``order[a]``), so the stencil reads contiguous memory. Uses the half
    stencil when the grid has >= 3 cells in each periodic direction;
    otherwise every pair is tested against the minimum image.
    """
    n = ps.shape[0]
    m = 0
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
                            if rx * rx + ry * ry < cut * cut:
                                if fill:
                                    _emit(out_i, out_j, out_sx, out_sy, m, order[a], order[b], sx, sy)
                                m += 1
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
                    if fill:
                        _emit(out_i, out_j, out_sx, out_sy, m, order[a], order[b], sx, sy)
                    m += 1
    return m


@njit(cache=True)
def cell_pairs(pos, radii, lx, ly, periodic, extra):
    """All pairs (i < j) with |x_j + s L - x_i| < R_i + R_j + extra, by cell lists.

    ``pos`` must be wrapped into [0, lx) x [0, ly) for periodic boxes (for
    open boxes: shifted so that the minimum is >= 0; lx, ly then bound it).
    Returns ``(edges (M, 2), shifts (M, 2))`` int64, sorted by (i, j), then shift.
    """
    cutoff = 2.0 * np.max(radii) + extra
    nx, ny = _cell_grid(lx, ly, cutoff)
    cell_start, order = bin_particles(pos, lx, ly, nx, ny)
    n = pos.shape[0]
    ps = np.empty((n, 2), np.float64)
    rs = np.empty(n, np.float64)
    for a in range(n):
        g = order[a]
        ps[a, 0] = pos[g, 0]
        ps[a, 1] = pos[g, 1]
        rs[a] = radii[g]
    dummy = np.empty(0, np.int64)
    m = _visit_pairs(ps, rs, lx, ly, periodic, extra, nx, ny, cell_start, order,
                     dummy, dummy, dummy, dummy, False)
    out_i = np.empty(m, np.int64)
    out_j = np.empty(m, np.int64)
    out_sx = np.empty(m, np.int64)
    out_sy = np.empty(m, np.int64)
    _visit_pairs(ps, rs, lx, ly, periodic, extra, nx, ny, cell_start, order,
                 out_i, out_j, out_sx, out_sy, True)
    return sort_pairs(n, out_i, out_j, out_sx, out_sy)


@njit(cache=True)
def pairs_within(pos, radii, lx, ly, periodic, extra):
    """:func:`cell_pairs` as four (M,) int64 arrays ``(i, j, sx, sy)``."""
    edges, shifts = cell_pairs(pos, radii, lx, ly, periodic, extra)
    return edges[:, 0].copy(), edges[:, 1].copy(), shifts[:, 0].copy(), shifts[:, 1].copy()


@njit(cache=True)
def sort_pairs(n, ci, cj, sx, sy):
    """Pairs as ``(edges (M, 2), shifts (M, 2))`` sorted by (i, j), then shift.

    A counting sort by i, then an insertion sort of each grain's few pairs.
    """
    m = ci.shape[0]
    start, order = group_by(n, ci)
    edges = np.empty((m, 2), np.int64)
    shifts = np.empty((m, 2), np.int64)
    for q in range(m):
        c = order[q]
        edges[q, 0] = ci[c]
        edges[q, 1] = cj[c]
        shifts[q, 0] = sx[c]
        shifts[q, 1] = sy[c]
    for g in range(n):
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
    return edges, shifts


@njit(cache=True)
def pair_geometry(pos, radii, edges, shifts, lx, ly):
    """Branch geometry of contacts: ``b_ij = x_j + shift L - x_i``.

    Returns ``(r (M,), normal (M, 2), delta (M,), point (M, 2), bad)``: centre
    distance, unit normal ``b / r``, overlap ``R_i + R_j - r``, contact point
    ``x_i + (R_i - delta / 2) n`` (the middle of the overlap lens, in i's
    frame); ``bad`` is the first contact with ``r = 0`` (-1 if none; its
    normal is left zero).
    """
    m = edges.shape[0]
    r = np.empty(m, np.float64)
    normal = np.zeros((m, 2), np.float64)
    delta = np.empty(m, np.float64)
    point = np.empty((m, 2), np.float64)
    bad = -1
    for c in range(m):
        i = edges[c, 0]
        j = edges[c, 1]
        bx = pos[j, 0] + shifts[c, 0] * lx - pos[i, 0]
        by = pos[j, 1] + shifts[c, 1] * ly - pos[i, 1]
        d = np.sqrt(bx * bx + by * by)
        r[c] = d
        delta[c] = radii[i] + radii[j] - d
        if d == 0.0:
            if bad < 0:
                bad = c
            point[c, 0] = pos[i, 0]
            point[c, 1] = pos[i, 1]
            continue
        nx = bx / d
        ny = by / d
        normal[c, 0] = nx
        normal[c, 1] = ny
        a = radii[i] - 0.5 * delta[c]
        point[c, 0] = pos[i, 0] + a * nx
        point[c, 1] = pos[i, 1] + a * ny
    return r, normal, delta, point, bad


@njit(cache=True)
def wrap_positions(pos, ox, oy, lx, ly):
    """Positions moved into [0, lx) x [0, ly) relative to the origin, and the image moved by.

    Returns ``(frame (N, 2), wrap (N, 2) int64, moved)``: ``frame = pos - origin
    + wrap * L`` (up to the rounding that puts a point a hair below 0 at 0),
    ``moved`` whether any ``wrap`` is non-zero.
    """
    n = pos.shape[0]
    frame = np.empty((n, 2), np.float64)
    wrap = np.empty((n, 2), np.int64)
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
    return frame, wrap, moved
