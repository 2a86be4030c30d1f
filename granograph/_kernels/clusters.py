"""Cluster growth and cluster stresses by boundary sums."""
import numpy as np
from numba import njit

OK = 0
TOO_SMALL = 1
IMAGE_RANGE = 2

_IMG = 2048  # images are offset by this in the void-copy keys (|image| < 2048)


@njit(cache=True)
def _swap(key, grain, ix, iy, p, q):
    key[p], key[q] = key[q], key[p]
    grain[p], grain[q] = grain[q], grain[p]
    ix[p], ix[q] = ix[q], ix[p]
    iy[p], iy[q] = iy[q], iy[p]


@njit(cache=True)
def _heap_push(key, grain, ix, iy, size, k, g, x, y):
    q = size
    key[q] = k
    grain[q] = g
    ix[q] = x
    iy[q] = y
    while q > 0:
        p = (q - 1) >> 1
        if key[p] <= key[q]:
            break
        _swap(key, grain, ix, iy, p, q)
        q = p
    return size + 1


@njit(cache=True)
def _heap_pop(key, grain, ix, iy, size):
    size -= 1
    key[0] = key[size]
    grain[0] = grain[size]
    ix[0] = ix[size]
    iy[0] = iy[size]
    q = 0
    while True:
        a = 2 * q + 1
        if a >= size:
            break
        if a + 1 < size and key[a + 1] < key[a]:
            a += 1
        if key[q] <= key[a]:
            break
        _swap(key, grain, ix, iy, q, a)
        q = a
    return size


@njit(cache=True)
def grow_clusters(seeds, m, rot_ptr, rotation, half_grains, half_shifts, pos, lx, ly, n, exclusive):
    """Grow one compact m-grain cluster from every seed.

    At each step the contact-graph neighbour of the cluster nearest (unwrapped
    distance) to the seed joins. ``exclusive``: grains of earlier clusters are
    taken and skipped (a disjoint partition; a seed that cannot reach m grains
    gives no cluster).

    Returns ``(ok (S,) bool, members (S, m) int64, images (S, m, 2) int64)``.
    """
    ns = seeds.shape[0]
    members = np.full((ns, m), -1, np.int64)
    images = np.zeros((ns, m, 2), np.int64)
    ok = np.zeros(ns, np.bool_)
    stamp = np.full(n + 1, -1, np.int64)
    taken = np.zeros(n + 1, np.bool_)
    maxdeg = 0
    for g in range(n):
        d = rot_ptr[g + 1] - rot_ptr[g]
        if d > maxdeg:
            maxdeg = d
    cap = m * maxdeg + 1
    key = np.empty(cap, np.float64)
    hg = np.empty(cap, np.int64)
    hx = np.empty(cap, np.int64)
    hy = np.empty(cap, np.int64)
    for s in range(ns):
        seed = seeds[s]
        if exclusive and taken[seed]:
            continue
        x0 = pos[seed, 0]
        y0 = pos[seed, 1]
        size = _heap_push(key, hg, hx, hy, 0, 0.0, seed, 0, 0)
        count = 0
        while count < m and size > 0:
            g = hg[0]
            tx = hx[0]
            ty = hy[0]
            size = _heap_pop(key, hg, hx, hy, size)
            if stamp[g] == s:
                continue
            stamp[g] = s
            members[s, count] = g
            images[s, count, 0] = tx
            images[s, count, 1] = ty
            count += 1
            for r in range(rot_ptr[g], rot_ptr[g + 1]):
                h = rotation[r]
                o = half_grains[h ^ 1]
                if o >= n or stamp[o] == s or (exclusive and taken[o]):
                    continue
                ox = tx + half_shifts[h, 0]
                oy = ty + half_shifts[h, 1]
                dx = pos[o, 0] + ox * lx - x0
                dy = pos[o, 1] + oy * ly - y0
                size = _heap_push(key, hg, hx, hy, size, dx * dx + dy * dy, o, ox, oy)
        if count == m:
            ok[s] = True
            if exclusive:
                for q in range(m):
                    taken[members[s, q]] = True
    return ok, members, images


@njit(cache=True)
def boundary_groups(members, images, rot_ptr, rotation, rot_next, void_of, corner_image,
                    half_points, corner_height, jx, jy):
    """Void copies touched by one cluster, with their partial sums.

    For every corner of a member grain (grain at image t), the void copy is
    ``(void_of[h], t - corner_image[h])``; corners are grouped by copy.

    Returns ``(void, image (G, 2), count, dp (G, 2), height (G, 2), status)``:
    ``count`` corners of the cluster around that copy, ``dp`` the sum over them
    of ``p_a - p_b`` (contact points before and after the void), ``height``
    the copy's height. A copy with ``count < void_size`` is a boundary void.
    """
    nc = 0
    for q in range(members.shape[0]):
        g = members[q]
        nc += rot_ptr[g + 1] - rot_ptr[g]
    keys = np.empty(nc, np.int64)
    hs = np.empty(nc, np.int64)
    ts = np.empty((nc, 2), np.int64)
    status = OK
    c = 0
    for q in range(members.shape[0]):
        g = members[q]
        for r in range(rot_ptr[g], rot_ptr[g + 1]):
            h = rotation[r]
            ix = images[q, 0] - corner_image[h, 0]
            iy = images[q, 1] - corner_image[h, 1]
            if abs(ix) >= _IMG or abs(iy) >= _IMG:
                status = IMAGE_RANGE
            keys[c] = (void_of[h] * (2 * _IMG) + (ix + _IMG)) * (2 * _IMG) + (iy + _IMG)
            hs[c] = h
            ts[c, 0] = images[q, 0]
            ts[c, 1] = images[q, 1]
            c += 1
    order = np.argsort(keys, kind="mergesort")
    ng = 0
    for k in range(nc):
        if k == 0 or keys[order[k]] != keys[order[k - 1]]:
            ng += 1
    void = np.empty(ng, np.int64)
    img = np.empty((ng, 2), np.int64)
    count = np.zeros(ng, np.int64)
    dp = np.zeros((ng, 2), np.float64)
    height = np.empty((ng, 2), np.float64)
    gi = -1
    for k in range(nc):
        o = order[k]
        h = hs[o]
        if k == 0 or keys[o] != keys[order[k - 1]]:
            gi += 1
            void[gi] = void_of[h]
            tx = ts[o, 0]
            ty = ts[o, 1]
            img[gi, 0] = tx - corner_image[h, 0]
            img[gi, 1] = ty - corner_image[h, 1]
            height[gi, 0] = corner_height[h, 0] + tx * jx[0] + ty * jy[0]
            height[gi, 1] = corner_height[h, 1] + tx * jx[1] + ty * jy[1]
        count[gi] += 1
        b = rot_next[h]
        dp[gi, 0] += half_points[h, 0] - half_points[b, 0]
        dp[gi, 1] += half_points[h, 1] - half_points[b, 1]
    return void, img, count, dp, height, status


@njit(cache=True)
def boundary_stresses(cptr, members, images, rot_ptr, rotation, rot_next, void_of, corner_image, void_size,
                      half_points, corner_height, jx, jy):
    """Sigma_A of every cluster by the sum over its boundary voids, (K, 2, 2); status.

    ``Sigma_A = sum over boundary copies mu of dp_mu (x) h_mu`` (see
    :func:`boundary_groups`); copies whose grains all lie in the cluster have
    ``dp = 0`` and are skipped.
    """
    nk = cptr.shape[0] - 1
    out = np.zeros((nk, 2, 2), np.float64)
    status = OK
    for k in range(nk):
        a = cptr[k]
        b = cptr[k + 1]
        void, img, count, dp, height, st = boundary_groups(
            members[a:b], images[a:b], rot_ptr, rotation, rot_next, void_of, corner_image, half_points, corner_height, jx, jy)
        if st != OK:
            status = st
        # the dp of all copies add up to zero (each grain's contact points close a loop), so the
        # height of one copy can be taken off all of them: same sum, smaller products
        for gi in range(void.shape[0]):
            if count[gi] < void_size[void[gi]]:
                for p in range(2):
                    for q in range(2):
                        out[k, p, q] += dp[gi, p] * (height[gi, q] - height[0, q])
    return out, status


@njit(cache=True)
def contact_virials(cptr, members, images, rot_ptr, rotation, half_grains, half_shifts, half_points,
                    half_forces, pos, n):
    """Per cluster: sum of ``d . f`` over internal contact ends, over boundary ends, and of
    the far ends' ``-d_far . f`` of boundary contacts, (K, 3).

    ``d`` is the lever arm of the member grain, ``f`` the force it exerts.
    """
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
