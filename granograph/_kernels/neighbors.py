"""Verlet neighbour list (half list, CSR by first grain) in a periodic box.

Built from the cell-list pair search of :mod:`cells` with a skin; a list stays
valid while no grain has moved more than half the skin since the build.
"""
from collections import namedtuple

import numpy as np
from numba import njit

from .cells import _bin_particles_into, pairs_within


@njit(cache=True)
def wrap_in_place(pos, lx, ly):
    """Wrap positions into [0, lx) x [0, ly) in place (the same rule as Box.wrap)."""
    n = pos.shape[0]
    for i in range(n):
        for a in range(2):
            side = lx if a == 0 else ly
            x = pos[i, a]
            if x < 0.0 or x >= side:
                x = x - np.floor(x / side) * side
                # round-off can land exactly on the upper edge (or below 0): that is the origin
                if x >= side or x < 0.0:
                    x = 0.0
                pos[i, a] = x


@njit(cache=True)
def _csr_from_pairs(n, ci, cj, sx, sy, radii, lx, ly):
    """CSR half list from (i < j)-sorted pairs (small boxes: the all-pairs path)."""
    m = ci.shape[0]
    start = np.zeros(n + 1, np.int64)
    for k in range(m):
        start[ci[k] + 1] += 1
    for i in range(n):
        start[i + 1] += start[i]
    offx = np.empty(m, np.float64)
    offy = np.empty(m, np.float64)
    sigma = np.empty(m, np.float64)
    for k in range(m):
        offx[k] = sx[k] * lx
        offy[k] = sy[k] * ly
        sigma[k] = radii[ci[k]] + radii[cj[k]]
    return start, ci.copy(), cj.copy(), offx, offy, sigma


@njit(cache=True)
def row_of_pairs(start):
    """The row (first grain) of every pair of a CSR list: int64 (start[-1],)."""
    first = np.empty(start[-1], np.int64)
    for i in range(start.shape[0] - 1):
        for k in range(start[i], start[i + 1]):
            first[k] = i
    return first


@njit(cache=True)
def build_pair_list(pos, radii, lx, ly, skin, ref):
    """Wrap ``pos`` in place and list every pair closer than R_i + R_j + skin.

    One pass over the grains, visiting the half stencil of their cell in the
    grid of :func:`cells.bin_particles`, written straight into CSR order (no
    sort) with a branch-free append. Boxes with fewer than 3 cells a side use
    :func:`cells.pairs_within`. Grain i's row lists j > i only within its own
    cell; rows need not have j > i otherwise.

    The candidates are read from copies of the positions and radii in cell
    order, and the cells of the stencil that lie side by side in that order
    are scanned as one run (this cell and the next; the three cells of the
    row above): two loops a grain instead of five, whose exits the processor
    mispredicts, over contiguous memory. The list is the same, pair for pair
    and in the same order, as five scans of the cells one by one.

    Parameters
    ----------
    pos : float64 (N, 2), modified in place (wrapped into the box)
    radii : float64 (N,)
    lx, ly : box sides (periodic)
    skin : Verlet skin
    ref : float64 (N, 2), overwritten with the wrapped positions (the reference
        for the displacement check)

    Returns
    -------
    start : int64 (N + 1,)  the pairs are grouped by first grain: those of grain i
        are start[i]:start[i+1]
    first, second : int64 (M,)  the two grains of each pair
    offx, offy : float64 (M,)  image offset of the second grain relative to the
        first (shift * L)
    sigma : float64 (M,)  contact distance R_i + R_j of each pair
    """
    wrap_in_place(pos, lx, ly)
    n = pos.shape[0]
    for i in range(n):
        ref[i, 0] = pos[i, 0]
        ref[i, 1] = pos[i, 1]
    rmax = 0.0
    for i in range(n):
        if radii[i] > rmax:
            rmax = radii[i]
    cutoff = 2.0 * rmax + skin
    nx = int(np.floor(lx / cutoff))
    ny = int(np.floor(ly / cutoff))
    if nx < 3 or ny < 3:
        ci, cj, sx, sy = pairs_within(pos, radii, lx, ly, True, skin)
        return _csr_from_pairs(n, ci, cj, sx, sy, radii, lx, ly)
    cell_of = np.empty(n, np.int64)
    cell_start = np.zeros(nx * ny + 1, np.int64)
    order = np.empty(n, np.int64)
    _bin_particles_into(pos, lx, ly, nx, ny, cell_of, cell_start, order)
    xs = np.empty(n, np.float64)
    ys = np.empty(n, np.float64)
    rs = np.empty(n, np.float64)
    for b in range(n):
        g = order[b]
        xs[b] = pos[g, 0]
        ys[b] = pos[g, 1]
        rs[b] = radii[g]
    cands = (xs, ys, rs, order)
    # upper bound on the list length: candidates of the half stencil
    cap = 1
    for cy in range(ny):
        for cx in range(nx):
            c = cx + nx * cy
            own = cell_start[c + 1] - cell_start[c]
            others = 0
            for h in range(1, 5):
                others += _cell_count(cell_start, cx, cy, h, nx, ny)
            cap += own * (own + others)
    out = _PairBuffers(np.empty(cap, np.int64), np.empty(cap, np.float64), np.empty(cap, np.float64),
                       np.empty(cap, np.float64))
    start = np.empty(n + 1, np.int64)
    m = 0
    for i in range(n):
        start[i] = m
        xi = pos[i, 0]
        yi = pos[i, 1]
        c = cell_of[i]
        cy = c // nx
        cx = c - nx * cy
        own_end = cell_start[c + 1]
        grain = (i, xi, yi, radii[i])
        if cx + 1 < nx:
            m = _scan((cell_start[c], cell_start[c + 2], own_end), grain, skin, (0.0, 0.0), cands, out, m)
        else:
            # the next cell is the row's first, one box length to the right
            m = _scan((cell_start[c], own_end, own_end), grain, skin, (0.0, 0.0), cands, out, m)
            c1 = nx * cy
            m = _scan((cell_start[c1], cell_start[c1 + 1], 0), grain, skin, (lx, 0.0), cands, out, m)
        oy = cy + 1
        shy = 0.0
        if oy >= ny:
            oy -= ny
            shy = ly
        row = nx * oy
        if cx >= 1 and cx + 1 < nx:
            run = (cell_start[row + cx - 1], cell_start[row + cx + 2], 0)
            m = _scan(run, grain, skin, (0.0, shy), cands, out, m)
        else:
            for h in range(2, 5):
                ox, _, shx, _ = _half_stencil(cx, cy, h, nx, ny, lx, ly)
                c2 = row + ox
                m = _scan((cell_start[c2], cell_start[c2 + 1], 0), grain, skin, (shx, shy), cands, out, m)
    start[n] = m
    return (start, row_of_pairs(start), out.second[:m].copy(), out.offx[:m].copy(), out.offy[:m].copy(),
            out.sigma[:m].copy())


_PairBuffers = namedtuple("_PairBuffers", ("second", "offx", "offy", "sigma"))


@njit(cache=True, inline="always")
def _scan(run, grain, skin, shift, cands, out, m):
    """Append grain i's pairs among the cell-ordered candidates b0:b1 (shifted by shx, shy) at slot m.

    ``run = (b0, b1, own_end)``: the candidates b0:b1; those before
    ``own_end`` are in grain i's own cell, where only j > i is kept (the half
    stencil). ``grain = (i, xi, yi, ri)``: the grain, its centre and radius.
    ``shift = (shx, shy)``: the image offset of the run's cells.
    ``cands = (xs, ys, rs, order)``: the candidates' centres and radii in cell
    order and their grain numbers. Returns the next free slot.
    """
    b0, b1, own_end = run
    i, xi, yi, ri = grain
    shx, shy = shift
    xs, ys, rs, order = cands
    cut_i = ri + skin
    for b in range(b0, b1):
        j = order[b]
        dx = (xs[b] + shx) - xi
        dy = (ys[b] + shy) - yi
        cut = cut_i + rs[b]
        # branch-free append: write always, advance only for a real pair
        out.second[m] = j
        out.offx[m] = shx
        out.offy[m] = shy
        out.sigma[m] = ri + rs[b]
        keep = (dx * dx + dy * dy < cut * cut) & ((b >= own_end) | (j > i))
        m += np.int64(keep)
    return m


@njit(cache=True, inline="always")
def _half_stencil(cx, cy, h, nx, ny, lx, ly):
    """Cell h of the half stencil of (cx, cy): itself, then (+1,0), (-1,+1), (0,+1), (+1,+1).

    Returns the wrapped cell coordinates and the image offset of that cell.
    """
    if h == 0:
        return cx, cy, 0.0, 0.0
    if h == 1:
        ox, oy = cx + 1, cy
    elif h == 2:
        ox, oy = cx - 1, cy + 1
    elif h == 3:
        ox, oy = cx, cy + 1
    else:
        ox, oy = cx + 1, cy + 1
    shx = 0.0
    shy = 0.0
    if ox < 0:
        ox += nx
        shx = -lx
    elif ox >= nx:
        ox -= nx
        shx = lx
    if oy >= ny:
        oy -= ny
        shy = ly
    return ox, oy, shx, shy


@njit(cache=True, inline="always")
def _cell_count(cell_start, cx, cy, h, nx, ny):
    ox, oy, _, _ = _half_stencil(cx, cy, h, nx, ny, 1.0, 1.0)
    c = ox + nx * oy
    return cell_start[c + 1] - cell_start[c]
