"""Cluster growth, cluster validation and cluster stresses by boundary sums.

Clusters come as CSR arrays: cluster ``k`` is ``members[offsets[k]:offsets[k+1]]``
with the images ``images[offsets[k]:offsets[k+1]]``. Every kernel allocates
its own scratch (no module state), so kernels may run in several threads.

The arrays that travel together come as plain tuples, the same in every kernel:

- ``clusters = (offsets, members, images)``: CSR clusters, (K+1,), (T,), (T, 2);
  ``cluster = (members, images)``: one cluster (or the members ``a:b`` of the CSR arrays);
- ``graph = (rot_ptr, rotation, half_grains, half_shifts)``: the contact graph in rotation
  order (the half-edges of grain g counterclockwise are ``rotation[rot_ptr[g]:rot_ptr[g+1]]``),
  the grain of each half-edge (the far grain of h is ``half_grains[h ^ 1]``) and its image shift;
- ``corners = (rot_ptr, rotation, rot_next, void_of, corner_image, half_points)``: the corners of
  the void graph, the same rotation, the next half-edge counterclockwise, and per corner h its void,
  that void's image and h's contact point;
- ``field = (heights, jx, jy)``: the void heights (F, 2) and the jump vectors H_x, H_y (2,);
- ``box = (lx, ly)`` (``(lx, ly, periodic)`` where said).
"""
import numpy as np
from numba import njit

OK = 0
OUT_OF_RANGE = 1
RATTLER = 2
REPEATED = 3


@njit(cache=True)
def check_members(offsets, members, rattlers, n):
    """First bad member of CSR clusters: ``(status, cluster, grain)``.

    ``status`` is ``OUT_OF_RANGE`` (grain not in ``0 .. n-1``), ``RATTLER`` or
    ``REPEATED`` (a grain twice in one cluster), ``OK`` (then ``-1, -1``).
    ``offsets`` must already be checked (start 0, increasing, end ``T``).
    """
    stamp = np.full(n, -1, np.int64)
    for k in range(offsets.shape[0] - 1):
        for q in range(offsets[k], offsets[k + 1]):
            g = members[q]
            if g < 0 or g >= n:
                return OUT_OF_RANGE, k, g
            if rattlers[g]:
                return RATTLER, k, g
            if stamp[g] == k:
                return REPEATED, k, g
            stamp[g] = k
    return OK, -1, -1


#: Unsigned indices: numba wraps a negative signed index round (a compare and a select on every access,
#: and a register); an unsigned one it uses as it is. The hot loops index with unsigned values (tables of
#: uint32, loop counters of uint64, casts of loaded grain numbers), which makes growth and the boundary sums
#: faster (by how much, and the command that measures it: docs/graphs.md, "Speed of clusters"; a number
#: kept here would go stale unseen). (Mixing uint64 with int64 in arithmetic gives float64 in numba, so unsigned values
#: only meet unsigned ones, or literals cast with ``_U``.) The uint32 tables bound the sizes (:func:`_fits_u32`).
_U = np.uint64
_I = np.uint32
_I_MAX = np.iinfo(np.uint32).max


@njit(cache=True)
def _fits_u32(count):
    """Raise ValueError when ``count`` (half-edges, frontier entries) does not fit a uint32 table."""
    if count > _I_MAX:
        raise ValueError("more than 2**32 - 1 half-edges or frontier entries: too large for the cluster kernels")


@njit(cache=True)
def _neighbour_table(graph, pos, box, n):
    """The contact graph of grains ``0 .. n-1`` for the growth, in rotation order.

    Returns ``(ptr, far, sx, sy, longest)``: ``ptr`` (n+1,) uint32, the
    half-edges of grain ``g`` are ``ptr[g]:ptr[g+1]``; ``far`` (H,) uint32,
    the far grain of each; ``sx``, ``sy`` (H,) int64, its image shift
    (separate columns: a 1-D index needs no stride multiply); ``longest``, the
    longest branch vector between grains.
    """
    rot_ptr, rotation, half_grains, half_shifts = graph
    lx, ly = box
    nh = rot_ptr[n]
    _fits_u32(nh)
    ptr = np.empty(n + 1, _I)
    far = np.empty(nh, _I)
    sx = np.empty(nh, np.int64)
    sy = np.empty(nh, np.int64)
    longest = 0.0
    for g in range(n + 1):
        ptr[g] = rot_ptr[g]
    for g in range(n):
        for r in range(rot_ptr[g], rot_ptr[g + 1]):
            h = rotation[r]
            o = half_grains[h ^ 1]
            far[r] = o
            sx[r] = half_shifts[h, 0]
            sy[r] = half_shifts[h, 1]
            if o < n:
                bx = pos[o, 0] + sx[r] * lx - pos[g, 0]
                by = pos[o, 1] + sy[r] * ly - pos[g, 1]
                longest = max(longest, np.sqrt(bx * bx + by * by))
    return ptr, far, sx, sy, longest


#: Stamp of grains no cluster may take: the outside vertex, and grains of earlier disjoint clusters.
_NEVER = np.iinfo(np.int64).max


@njit(cache=True)
def grow_clusters(seeds, m, graph, pos, box, n, exclusive, out):
    """Grow one compact m-grain cluster from every seed into ``out = (members (S, m), images (S, m, 2))``.

    ``graph = (rot_ptr, rotation, half_grains, half_shifts)`` and ``box = (lx,
    ly)`` (module docstring); ``n`` grains (vertex ``n`` is the outside).

    At each step the contact-graph neighbour of the cluster nearest (unwrapped
    distance) to the seed joins; of equal distances the one reached first.

    The tie rule (docs/analysis.md): a neighbour ``o`` reached at image
    ``t`` has the key ``dx*dx + dy*dy`` with ``dx = (x_o + t_x*Lx) - x_seed``,
    ``dy = (y_o + t_y*Ly) - y_seed``, each product, sum and difference one
    separately rounded IEEE double operation (no fused multiply-add); keys
    are compared exactly, and equal keys join in the order queued (members in
    order, each member's contacts in its rotation order). The kernel is
    compiled without fastmath, so LLVM fuses nothing (its IR carries no
    ``contract`` flag and no ``fmuladd``; tests/test_cpu_exact.py checks the
    IR and a case where an FMA would take the other grain).
    ``exclusive``: grains of earlier clusters are taken and skipped (a
    disjoint partition; a seed that cannot reach m grains gives no cluster).
    Rows of seeds without a cluster are left as they were.

    Returns ``ok (S,) bool``.
    """
    rot_ptr = graph[0]
    lx, ly = box
    members, images = out
    ns = seeds.shape[0]
    ok = np.zeros(ns, np.bool_)
    ptr, far, sx, sy, longest = _neighbour_table(graph, pos, box, n)
    # the centres as two columns, for the same reason as sx, sy (the outside vertex n is never queued)
    px = pos[:, 0].copy()
    py = pos[:, 1].copy()
    # A grain reached at two images lies at least half a box side from the seed in one of them. While
    # every member is nearer the seed than (min(L) / 2 - longest branch), all its neighbours are nearer
    # than min(L) / 2: no grain can be queued at two images, and a grain queued once is skipped. Once a
    # member lies beyond (``careful``, for the rest of that cluster) the images are compared as well.
    # (A margin of 1e-9 L keeps round-off in the distances from mattering.)
    reach = 0.5 * min(lx, ly) * (1.0 - 1e-9) - longest
    careful_d2 = reach * reach if reach > 0.0 else 0.0
    # joined[g] = s: g is a member of cluster s; queued[g] = s: g was queued for cluster s, at image (qx, qy).
    # Both are _NEVER for grains no cluster may take, so one test, queued[o] >= s, passes over every
    # neighbour that is a member, taken or already queued at the same image.
    joined = np.full(n + 1, -1, np.int64)
    queued = np.full(n + 1, -1, np.int64)
    joined[n] = _NEVER
    queued[n] = _NEVER
    qx = np.zeros(n + 1, np.int64)
    qy = np.zeros(n + 1, np.int64)
    maxdeg = 0
    for g in range(n):
        d = rot_ptr[g + 1] - rot_ptr[g]
        if d > maxdeg:
            maxdeg = d
    cap = m * maxdeg + 1
    _fits_u32(cap)
    # the frontier: entries slot[lo:hi] sorted by key (ascending; equal keys in the order queued). New
    # neighbours are mostly the farthest so far, so an insertion from the end moves few entries, and the
    # nearest is taken from the front. Entries never move (eg, ex, ey: grain and image of entry e of this
    # cluster, numbered in the order queued); only their slot numbers are sorted.
    key = np.empty(cap, np.float64)
    slot = np.empty(cap, _I)
    eg = np.empty(cap, _I)
    ex = np.empty(cap, np.int64)
    ey = np.empty(cap, np.int64)
    one = _U(1)
    for s in range(ns):
        seed = seeds[s]
        if joined[seed] == _NEVER:
            continue
        x0 = px[seed]
        y0 = py[seed]
        eg[0] = seed
        ex[0] = 0
        ey[0] = 0
        key[0] = 0.0
        slot[0] = 0
        queued[seed] = s
        qx[seed] = 0
        qy[seed] = 0
        lo = _U(0)
        hi = one
        count = 0
        careful = careful_d2 == 0.0
        while lo < hi:
            e = slot[lo]
            d2 = key[lo]
            lo += one
            g = eg[e]
            if joined[g] >= s:  # queued again at another image, already joined (a cluster wrapping the box)
                continue
            joined[g] = s
            careful = careful or d2 >= careful_d2
            tx = ex[e]
            ty = ey[e]
            members[s, count] = g
            images[s, count, 0] = tx
            images[s, count, 1] = ty
            count += 1
            if count == m:
                break
            need = _U(m - count)
            for r in range(ptr[g], ptr[g + one]):
                o = far[r]
                if queued[o] >= s:
                    # a neighbour queued at this image has the same key: queueing it again changes nothing;
                    # at another image (only in a cluster that wraps the box) it is queued there as well
                    if not careful or joined[o] >= s:
                        continue
                    if qx[o] == tx + sx[r] and qy[o] == ty + sy[r]:
                        continue
                ox = tx + sx[r]
                oy = ty + sy[r]
                queued[o] = s
                qx[o] = ox
                qy[o] = oy
                # the key of the tie rule, exactly as documented (no fastmath: nothing is fused)
                dx = (px[o] + ox * lx) - x0
                dy = (py[o] + oy * ly) - y0
                d2 = dx * dx + dy * dy
                # Trimming, while the cluster is not careful: a neighbour behind need = m - count entries at
                # most as near never joins, so it is marked queued (it comes back at the same key) but left
                # out of the sort (faster growth: docs/graphs.md, "Speed of clusters"). Every entry
                # ahead of it joins, so the cluster is full first: it and they lie nearer the seed than half
                # a box side (it is within the longest branch of the member), and so would a member that is
                # another image of one of them (one that joined while no member was careful, or one taken
                # while this neighbour waited in the frontier); two images of one grain cannot both.
                if not careful and hi - lo >= need and key[lo + need - one] <= d2:
                    continue
                eg[hi] = o
                ex[hi] = ox
                ey[hi] = oy
                j = hi
                while j > lo and key[j - one] > d2:
                    key[j] = key[j - one]
                    slot[j] = slot[j - one]
                    j -= one
                key[j] = d2
                slot[j] = hi
                hi += one
        if count == m:
            ok[s] = True
            if exclusive:
                for q in range(m):
                    joined[members[s, q]] = _NEVER
                    queued[members[s, q]] = _NEVER
    return ok


@njit(cache=True)
def _max_corners(offsets, members, rot_ptr):
    """The largest number of corners (member half-edges) of one cluster."""
    best = 0
    for k in range(offsets.shape[0] - 1):
        c = 0
        for q in range(offsets[k], offsets[k + 1]):
            g = members[q]
            c += rot_ptr[g + 1] - rot_ptr[g]
        if c > best:
            best = c
    return best


@njit(cache=True)
def _group_corners(a, b, stamp_value, cluster, corners, groups):
    """Group the corners of cluster members ``a:b`` by void copy; returns the number of groups G.

    ``cluster = (members, images)``, ``corners`` as in the module docstring;
    ``groups = (vstamp, vhead, gvoid, gimg, gcount, gdp, gnext)``, from
    :func:`_group_scratch`.

    A corner ``h`` of a member at image ``t`` borders the copy
    ``(void_of[h], t - corner_image[h])``. Group ``i`` gets that copy
    (``gvoid``, ``gimg``), its number of corners ``gcount`` and the sum
    ``gdp`` of ``p_a - p_b`` (the corner's contact points before and after the
    void). Copies are found through ``vstamp``/``vhead`` (per void: the last
    cluster that saw it and its first group) and ``gnext`` (the next group of
    the same void: other images, only when a cluster wraps the box), so
    grouping costs one lookup per corner and no sort. Group 0 is the copy of
    the first member's first corner.
    """
    members, images = cluster
    rot_ptr, rotation, rot_next, void_of, corner_image, half_points = corners
    vstamp, vhead, gvoid, gimg, gcount, gdp, gnext = groups
    ng = 0
    for q in range(a, b):
        g = members[q]
        tx = images[q, 0]
        ty = images[q, 1]
        for r in range(rot_ptr[g], rot_ptr[g + 1]):
            h = rotation[r]
            mu = void_of[h]
            ix = tx - corner_image[h, 0]
            iy = ty - corner_image[h, 1]
            if vstamp[mu] != stamp_value:
                vstamp[mu] = stamp_value
                head = -1
            else:
                head = vhead[mu]
            gi = head
            while gi >= 0 and (gimg[gi, 0] != ix or gimg[gi, 1] != iy):
                gi = gnext[gi]
            if gi < 0:
                gi = ng
                ng += 1
                gvoid[gi] = mu
                gimg[gi, 0] = ix
                gimg[gi, 1] = iy
                gcount[gi] = 0
                gdp[gi, 0] = 0.0
                gdp[gi, 1] = 0.0
                gnext[gi] = head
                vhead[mu] = gi
            gcount[gi] += 1
            bh = rot_next[h]
            gdp[gi, 0] += half_points[h, 0] - half_points[bh, 0]
            gdp[gi, 1] += half_points[h, 1] - half_points[bh, 1]
    return ng


@njit(cache=True)
def _group_scratch(offsets, members, rot_ptr, n_voids):
    """Scratch of :func:`_group_corners` for the largest cluster: vstamp, vhead, gvoid, gimg, gcount, gdp, gnext."""
    cap = _max_corners(offsets, members, rot_ptr)
    return (np.full(n_voids, -1, np.int64), np.empty(n_voids, np.int64), np.empty(cap, np.int64),
            np.empty((cap, 2), np.int64), np.empty(cap, np.int64), np.empty((cap, 2), np.float64),
            np.empty(cap, np.int64))


@njit(cache=True)
def _corner_table(corners, pos, box, n, n_voids):
    """Void, corner image and ``p_a - p_b`` of every corner of grains ``0 .. n-1``, in rotation order
    (read per member grain as one contiguous run), and the widest void.

    Returns ``(ptr, cvoid, cix, ciy, dpx, dpy, wx, wy)``: ``ptr`` (n+1,)
    uint32, the corners of grain ``g`` are ``ptr[g]:ptr[g+1]``; ``cvoid``
    (H,) uint32; the corner image and ``p_a - p_b`` as columns (H,). The
    width of a void is that of the bounding box of its corner grains'
    centres in the void's frame (``x_g + corner_image * L``); ``wx``, ``wy``
    are the largest widths in x and y.
    """
    rot_ptr, rotation, rot_next, void_of, corner_image, half_points = corners
    lx, ly = box
    nh = rot_ptr[n]
    _fits_u32(nh)
    ptr = np.empty(n + 1, _I)
    cvoid = np.empty(nh, _I)
    cix = np.empty(nh, np.int64)
    ciy = np.empty(nh, np.int64)
    dpx = np.empty(nh, np.float64)
    dpy = np.empty(nh, np.float64)
    lo = np.full((n_voids, 2), np.inf)
    hi = np.full((n_voids, 2), -np.inf)
    for g in range(n + 1):
        ptr[g] = rot_ptr[g]
    for g in range(n):
        for r in range(rot_ptr[g], rot_ptr[g + 1]):
            h = rotation[r]
            b = rot_next[h]
            mu = void_of[h]
            cvoid[r] = mu
            cix[r] = corner_image[h, 0]
            ciy[r] = corner_image[h, 1]
            dpx[r] = half_points[h, 0] - half_points[b, 0]
            dpy[r] = half_points[h, 1] - half_points[b, 1]
            x = pos[g, 0] + corner_image[h, 0] * lx
            y = pos[g, 1] + corner_image[h, 1] * ly
            lo[mu, 0] = min(lo[mu, 0], x)
            lo[mu, 1] = min(lo[mu, 1], y)
            hi[mu, 0] = max(hi[mu, 0], x)
            hi[mu, 1] = max(hi[mu, 1], y)
    wx = 0.0
    wy = 0.0
    for mu in range(n_voids):
        if hi[mu, 0] >= lo[mu, 0]:
            wx = max(wx, hi[mu, 0] - lo[mu, 0])
            wy = max(wy, hi[mu, 1] - lo[mu, 1])
    return ptr, cvoid, cix, ciy, dpx, dpy, wx, wy


@njit(cache=True)
def _may_wrap(a, b, cluster, pos, box, width):
    """Whether members ``a:b`` of ``cluster = (members, images)`` could touch one void in two images.

    Two members at the corners of copies ``I != J`` of one void lie in the
    void's corner box moved by ``I L`` and by ``J L``: they are at least
    ``Lx - wx`` apart in x or ``Ly - wy`` apart in y. A cluster narrower than
    that (unwrapped centres; a margin of 1e-9 L for round-off) touches every
    void in one image at most. ``box = (lx, ly)``; ``width = (wx, wy)``, the
    widest void of :func:`_corner_table`.
    """
    members, images = cluster
    lx, ly = box
    wx, wy = width
    x0 = np.inf
    x1 = -np.inf
    y0 = np.inf
    y1 = -np.inf
    for q in range(a, b):
        g = members[q]
        x = pos[g, 0] + images[q, 0] * lx
        y = pos[g, 1] + images[q, 1] * ly
        x0 = min(x0, x)
        x1 = max(x1, x)
        y0 = min(y0, y)
        y1 = max(y1, y)
    return x1 - x0 >= (lx - wx) - 1e-9 * lx or y1 - y0 >= (ly - wy) - 1e-9 * ly


@njit(cache=True)
def _copy_sums(a, b, k, cluster, corners, void_size, field, groups):
    """``Sigma_A`` of members ``a:b`` summed per void copy (:func:`_group_corners`), as ``(xx, xy, yx, yy)``:
    the sums of :func:`boundary_stresses`, for a cluster that may touch one void in two images."""
    heights, jx, jy = field
    s00 = 0.0
    s01 = 0.0
    s10 = 0.0
    s11 = 0.0
    vstamp, vhead, gvoid, gimg, gcount, gdp, gnext = groups
    ng = _group_corners(a, b, k, cluster, corners, groups)
    if ng == 0:  # members without contacts: nothing to sum (not a cluster of non-rattlers)
        return s00, s01, s10, s11
    mu0 = gvoid[0]
    for gi in range(ng):
        mu = gvoid[gi]
        if gcount[gi] < void_size[mu]:
            dx = gimg[gi, 0] - gimg[0, 0]
            dy = gimg[gi, 1] - gimg[0, 1]
            hx = (heights[mu, 0] - heights[mu0, 0]) + dx * jx[0] + dy * jy[0]
            hy = (heights[mu, 1] - heights[mu0, 1]) + dx * jx[1] + dy * jy[1]
            s00 += gdp[gi, 0] * hx
            s01 += gdp[gi, 0] * hy
            s10 += gdp[gi, 1] * hx
            s11 += gdp[gi, 1] * hy
    return s00, s01, s10, s11


@njit(cache=True)
def boundary_stresses(clusters, corners, void_size, field, pos, box):
    """Sigma_A of every cluster by the sum over its boundary voids, (K, 2, 2).

    ``clusters``, ``corners``, ``field`` as in the module docstring;
    ``void_size`` (F,), the number of corners of every void; ``pos`` (N, 2);
    ``box = (lx, ly, periodic)``.

    ``Sigma_A = sum over boundary copies mu of dp_mu (x) h_mu``: ``dp_mu``
    the sum of ``p_a - p_b`` over the cluster's corners at the copy, ``h_mu``
    the copy's height, ``heights[mu] + I . (H_x, H_y)`` for the copy moved by
    ``I`` box vectors. A copy with all its corners in the cluster
    (``count == void_size``) is internal and left out.

    The corners are summed per void (``acc``: count and dp) with few
    unpredictable branches: each corner adds to its void's row, and
    ``first_r``, ``first_q`` list the voids in the order first seen (the copy
    follows from that corner and its member). A
    cluster that could touch one void in two images (:func:`_may_wrap`) is
    summed per void copy instead (:func:`_copy_sums`); both give the same
    sums in the same order. The dp of all copies add up to zero (each grain's
    contact points close a loop), so the height of the first copy is taken
    off every height: the same sum, smaller products; images are differenced
    as integers. (The scratch is allocated here, next to the loop, so the
    compiler knows that it aliases nothing.)
    """
    offsets, members, images = clusters
    rot_ptr = corners[0]
    heights, jx, jy = field
    lx, ly, periodic = box
    nk = offsets.shape[0] - 1
    n_voids = void_size.shape[0]
    out = np.zeros((nk, 2, 2), np.float64)
    ptr, cvoid, cix, ciy, dpx, dpy, wx, wy = _corner_table(corners, pos, (lx, ly), pos.shape[0], n_voids)
    hx = heights[:, 0].copy()
    hy = heights[:, 1].copy()
    groups = _group_scratch(offsets, members, rot_ptr, n_voids)
    # per void: number of the cluster's corners, and their sum of dp (one row: one cache line per corner);
    # 4 wide: 32-byte rows, never split over two cache lines, flat: the row start is a shift, not a multiply
    acc = np.zeros(4 * n_voids, np.float64)
    # per void first seen: one of its corners (rotation slot) and that corner's member
    _fits_u32(offsets[nk])
    first_r = np.empty(groups[2].shape[0], _I)
    first_q = np.empty(groups[2].shape[0], _I)
    one = _U(1)
    two = _U(2)
    four = _U(4)
    for k in range(nk):
        a = offsets[k]
        b = offsets[k + 1]
        if periodic and _may_wrap(a, b, (members, images), pos, (lx, ly), (wx, wy)):
            s00, s01, s10, s11 = _copy_sums(a, b, k, (members, images), corners, void_size, field, groups)
            out[k, 0, 0] = s00
            out[k, 0, 1] = s01
            out[k, 1, 0] = s10
            out[k, 1, 1] = s11
            continue
        nt = 0
        for q in range(_U(a), _U(b)):
            g = _U(members[q])
            for r in range(ptr[g], ptr[g + one]):
                row = cvoid[r] * four
                c = acc[row]
                # written for every corner, kept (nt moves on) for the first corner of each void
                first_r[nt] = r
                first_q[nt] = q
                nt += c == 0.0
                acc[row] = c + 1.0
                acc[row + one] += dpx[r]
                acc[row + two] += dpy[r]
        if nt == 0:  # members without contacts: nothing to sum (not a cluster of non-rattlers)
            continue
        r0 = first_r[0]
        q0 = first_q[0]
        mu0 = cvoid[r0]
        ix0 = images[q0, 0] - cix[r0]
        iy0 = images[q0, 1] - ciy[r0]
        s00 = 0.0
        s01 = 0.0
        s10 = 0.0
        s11 = 0.0
        for t in range(nt):
            r = first_r[t]
            mu = cvoid[r]
            row = mu * four
            if acc[row] < void_size[mu]:
                q = first_q[t]
                dx = (images[q, 0] - cix[r]) - ix0
                dy = (images[q, 1] - ciy[r]) - iy0
                ux = (hx[mu] - hx[mu0]) + dx * jx[0] + dy * jy[0]
                uy = (hy[mu] - hy[mu0]) + dx * jx[1] + dy * jy[1]
                px = acc[row + one]
                py = acc[row + two]
                s00 += px * ux
                s01 += px * uy
                s10 += py * ux
                s11 += py * uy
            acc[row] = 0.0
            acc[row + one] = 0.0
            acc[row + two] = 0.0
        out[k, 0, 0] = s00
        out[k, 0, 1] = s01
        out[k, 1, 0] = s10
        out[k, 1, 1] = s11
    return out


@njit(cache=True)
def boundary_groups(cluster, corners, field):
    """Void copies touched by one cluster (all of its members), with their partial sums.

    ``cluster = (members, images)``; ``corners``, ``field`` as in the module docstring.

    Returns ``(void, image (G, 2), count, dp (G, 2), height (G, 2))``:
    ``count`` corners of the cluster around that copy, ``dp`` the sum over them
    of ``p_a - p_b``, ``height`` the copy's height. A copy with
    ``count < void_size`` is a boundary void.
    """
    members = cluster[0]
    rot_ptr = corners[0]
    heights, jx, jy = field
    offsets = np.array([0, members.shape[0]], np.int64)
    groups = _group_scratch(offsets, members, rot_ptr, heights.shape[0])
    vstamp, vhead, gvoid, gimg, gcount, gdp, gnext = groups
    ng = _group_corners(0, members.shape[0], 0, cluster, corners, groups)
    height = np.empty((ng, 2), np.float64)
    for gi in range(ng):
        mu = gvoid[gi]
        for p in range(2):
            height[gi, p] = heights[mu, p] + gimg[gi, 0] * jx[p] + gimg[gi, 1] * jy[p]
    return gvoid[:ng].copy(), gimg[:ng].copy(), gcount[:ng].copy(), gdp[:ng].copy(), height


@njit(cache=True)
def contact_virials(clusters, graph, half_points, half_forces, pos, n):
    """Per cluster: sum of ``d . f`` over internal contact ends, over boundary ends, and of
    the far ends' ``-d_far . f`` of boundary contacts, (K, 3).

    ``d`` is the lever arm of the member grain, ``f`` the force it exerts
    (``half_points``, ``half_forces`` (H, 2): per half-edge). ``clusters``,
    ``graph`` as in the module docstring; ``n`` grains.
    """
    cptr, members, images = clusters
    rot_ptr, rotation, half_grains, half_shifts = graph
    nk = cptr.shape[0] - 1
    out = np.zeros((nk, 3), np.float64)
    stamp = np.full(n + 1, -1, np.int64)
    tx = np.zeros(n + 1, np.int64)
    ty = np.zeros(n + 1, np.int64)
    for k in range(nk):
        for q in range(cptr[k], cptr[k + 1]):
            g = members[q]
            stamp[g] = k
            tx[g] = images[q, 0]
            ty[g] = images[q, 1]
        for q in range(cptr[k], cptr[k + 1]):
            g = members[q]
            for r in range(rot_ptr[g], rot_ptr[g + 1]):
                h = rotation[r]
                t = h ^ 1
                o = half_grains[t]
                fx = half_forces[h, 0]
                fy = half_forces[h, 1]
                v = (half_points[h, 0] - pos[g, 0]) * fx + (half_points[h, 1] - pos[g, 1]) * fy
                inside = (o < n and stamp[o] == k and tx[o] == images[q, 0] + half_shifts[h, 0]
                          and ty[o] == images[q, 1] + half_shifts[h, 1])
                if inside:
                    out[k, 0] += v
                else:
                    out[k, 1] += v
                    if o < n:
                        # the far grain's lever arm, d_far = p - x_far (force it exerts is -f)
                        out[k, 2] -= (half_points[t, 0] - pos[o, 0]) * fx + (half_points[t, 1] - pos[o, 1]) * fy
    return out


@njit(cache=True)
def boundary_tile_areas(clusters, graph, voids, field, n):
    """Signed area of the union of every cluster's force tiles, from its boundary contacts alone, (K,).

    ``clusters``, ``graph``, ``field`` as in the module docstring; ``voids =
    (void_of, corner_image)``, the void of every corner and that void's image;
    ``n`` grains.

    The tile of member g at image t is the polygon of its corners' void
    heights, the copy of corner h's void at ``t - corner_image[h]``; its
    shoelace is ``1/2 sum_h h_before(h) x h_after(h)`` over g's half-edges
    (the corners before and after h, counterclockwise). A contact between two
    members at consistent images is crossed once from each side, between the
    same two void copies in opposite order, so its two terms cancel exactly:
    only contacts leaving the cluster (to a non-member, to a member at
    another image, or to the outside, vertex ``n``) are summed. Heights are
    taken relative to the first member's first corner copy (image
    differences as integers), the same floats for the same copy from either
    side; the sum does not depend on that origin when the cluster is force
    balanced (its boundary forces add up to zero).
    """
    offsets, members, images = clusters
    rot_ptr, rotation, half_grains, half_shifts = graph
    void_of, corner_image = voids
    heights, jx, jy = field
    nk = offsets.shape[0] - 1
    out = np.zeros(nk, np.float64)
    stamp = np.full(n + 1, -1, np.int64)
    tx = np.zeros(n + 1, np.int64)
    ty = np.zeros(n + 1, np.int64)
    for k in range(nk):
        a = offsets[k]
        b = offsets[k + 1]
        for q in range(a, b):
            g = members[q]
            stamp[g] = k
            tx[g] = images[q, 0]
            ty[g] = images[q, 1]
        g0 = members[a]
        if rot_ptr[g0 + 1] == rot_ptr[g0]:
            continue  # a member without contacts: no tile (not a cluster of non-rattlers)
        h0 = rotation[rot_ptr[g0]]
        mu0 = void_of[h0]
        ix0 = images[a, 0] - corner_image[h0, 0]
        iy0 = images[a, 1] - corner_image[h0, 1]
        acc = 0.0
        for q in range(a, b):
            g = members[q]
            gx = images[q, 0]
            gy = images[q, 1]
            lo = rot_ptr[g]
            hi = rot_ptr[g + 1]
            for r in range(lo, hi):
                h = rotation[r]
                o = half_grains[h ^ 1]
                if o < n and stamp[o] == k and tx[o] == gx + half_shifts[h, 0] and ty[o] == gy + half_shifts[h, 1]:
                    continue
                p = rotation[r - 1] if r > lo else rotation[hi - 1]  # the corner before h ends at h
                mp = void_of[p]
                dx = (gx - corner_image[p, 0]) - ix0
                dy = (gy - corner_image[p, 1]) - iy0
                ux = (heights[mp, 0] - heights[mu0, 0]) + dx * jx[0] + dy * jy[0]
                uy = (heights[mp, 1] - heights[mu0, 1]) + dx * jx[1] + dy * jy[1]
                ma = void_of[h]
                dx = (gx - corner_image[h, 0]) - ix0
                dy = (gy - corner_image[h, 1]) - iy0
                vx = (heights[ma, 0] - heights[mu0, 0]) + dx * jx[0] + dy * jy[0]
                vy = (heights[ma, 1] - heights[mu0, 1]) + dx * jx[1] + dy * jy[1]
                acc += ux * vy - uy * vx
        out[k] = 0.5 * acc
    return out
