"""Hand-built force networks for the graph, height, stress and cluster tests.

All are exactly force balanced by construction (up to round-off): a uniform
compression of a triangular lattice plus self-stresses.
"""
import heapq

import numpy as np

import granograph as gg

SQ3 = np.sqrt(3.0)
# neighbour offsets (column, row) of a triangular lattice with rows shifted by half a spacing
_EVEN = ((1, 0), (0, 1), (-1, 1))
_ODD = ((1, 0), (1, 1), (0, 1))


def lattice_index(c, r, nx):
    return r * nx + c


def triangular_lattice(nx=6, ny=6):
    """Positions (N, 2), box, edges (M, 2), shifts (M, 2) of a periodic triangular lattice.

    Unit spacing, radius 0.5 (the grains just touch), ``ny`` even.
    """
    assert ny % 2 == 0
    pos = np.array([[c + 0.5 * (r % 2), r * SQ3 / 2] for r in range(ny) for c in range(nx)])
    box = gg.Box(float(nx), ny * SQ3 / 2)
    edges, shifts = [], []
    for r in range(ny):
        for c in range(nx):
            for dc, dr in (_ODD if r % 2 else _EVEN):
                c2, r2 = c + dc, r + dr
                sx, sy = c2 // nx, r2 // ny
                i, j = lattice_index(c, r, nx), lattice_index(c2 % nx, r2 % ny, nx)
                if i < j:
                    edges.append((i, j))
                    shifts.append((sx, sy))
                else:
                    edges.append((j, i))
                    shifts.append((-sx, -sy))
    return pos, box, np.array(edges), np.array(shifts)


def compression(pos, box, edges, shifts, stress=(1.0, 1.0, 0.0)):
    """Forces of a homogeneous stress on a lattice: f_ij = S n_ij with S = [[a, c], [c, b]]."""
    b = pos[edges[:, 1]] + shifts * box.lengths - pos[edges[:, 0]]
    a, bb, c = stress
    s = np.array([[a, c], [c, bb]])
    return b @ s.T


def wheel_forces(pos, box, edges, shifts, centre, amplitude):
    """Central self-stress around grain ``centre``: its six spokes +s, the six rim contacts -s."""
    b = pos[edges[:, 1]] + shifts * box.lengths - pos[edges[:, 0]]
    n = b / np.hypot(b[:, 0], b[:, 1])[:, None]
    spokes = (edges[:, 0] == centre) | (edges[:, 1] == centre)
    nb = set(edges[spokes].ravel().tolist()) - {centre}
    rim = np.array([(i in nb) and (j in nb) for i, j in edges.tolist()])
    df = np.zeros_like(b)
    df[spokes] = amplitude * n[spokes]
    df[rim] = -amplitude * n[rim]
    return df, np.array(sorted(nb | {centre}))


def lattice_network(nx=6, ny=6, rng=0, wheels=5, frictional=False, stress=(1.0, 1.0, 0.0)):
    """A balanced periodic triangular-lattice network: compression plus random wheel moves.

    ``frictional``: also random tangential self-stresses (height moves of
    single voids), so forces carry tangential parts (torques are then not
    balanced, which only the torque residual sees).
    """
    rng = np.random.default_rng(rng)
    pos, box, edges, shifts = triangular_lattice(nx, ny)
    f = compression(pos, box, edges, shifts, stress)
    for g in rng.choice(nx * ny, size=wheels, replace=False):
        f = f + wheel_forces(pos, box, edges, shifts, int(g), rng.uniform(-0.2, 0.2))[0]
    pk = gg.Packing(pos, np.full(nx * ny, 0.5), box)
    net = gg.ContactNetwork.from_forces(pk, edges, f, shifts)
    if not frictional:
        return net
    v = gg.void_graph(net)
    dh = rng.normal(0.0, 0.05, (v.n_voids, 2))
    # a height change dh[mu] at void mu changes each contact by the jump across it
    a, b = v.edge_voids[: v.n_contacts].T
    f = net.forces.copy()
    f[v.contacts] += dh[a] - dh[b]
    return gg.ContactNetwork.from_forces(pk, net.edges, f, net.shifts, frictional=True)


def loaded_patch(rings=3, pressure=1.0):
    """An open hexagonal patch of the triangular lattice under uniform compression.

    Contacts carry ``f = pressure * b``; every boundary grain carries the
    external load that balances it, applied on its rim opposite the load.
    """
    pos_list = []
    for r in range(-rings, rings + 1):
        for c in range(-rings, rings + 1):
            x = c + 0.5 * r
            y = r * SQ3 / 2
            if np.hypot(x, y) <= rings + 1e-9 and abs(r) <= rings and abs(c + r) <= rings and abs(c) <= rings:
                pos_list.append((x, y))
    pos = np.array(pos_list)
    d = np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1))
    i, j = np.nonzero(np.triu(np.isclose(d, 1.0), 1))
    edges = np.stack([i, j], 1)
    b = pos[j] - pos[i]
    f = pressure * b
    n = pos.shape[0]
    net_f = np.zeros((n, 2))
    np.add.at(net_f, j, f)
    np.subtract.at(net_f, i, f)
    loaded = np.flatnonzero(np.hypot(net_f[:, 0], net_f[:, 1]) > 1e-12)
    ext_f = -net_f[loaded]
    ext_p = pos[loaded] - 0.5 * ext_f / np.hypot(ext_f[:, 0], ext_f[:, 1])[:, None]
    box = gg.Box(4.0 * rings + 4, 4.0 * rings + 4, periodic=False, origin=(-2.0 * rings - 2, -2.0 * rings - 2))
    pk = gg.Packing(pos, np.full(n, 0.5), box)
    return gg.ContactNetwork.from_forces(pk, edges, f, external_grains=loaded, external_points=ext_p,
                                         external_forces=ext_f)


def equilibrium_matrix(net):
    """The (3N, 2M) matrix A with A @ forces.ravel() = (net forces (N, 2), net torques (N,)) of the grains.

    Grain j feels ``+f_ij`` at the contact point, grain i feels ``-f_ij``.
    """
    n, m = net.n_grains, net.edges.shape[0]
    d_ij = net.lever_arms
    d_ji = d_ij - net.branches
    a = np.zeros((3 * n, 2 * m))
    for c, (i, j) in enumerate(net.edges.tolist()):
        for k in range(2):
            a[2 * j + k, 2 * c + k] += 1.0
            a[2 * i + k, 2 * c + k] -= 1.0
        # torque z = d_x f_y - d_y f_x
        a[2 * n + j, 2 * c + 1] += d_ji[c, 0]
        a[2 * n + j, 2 * c] -= d_ji[c, 1]
        a[2 * n + i, 2 * c + 1] -= d_ij[c, 0]
        a[2 * n + i, 2 * c] += d_ij[c, 1]
    return a


def frictional_lattice(nx=6, ny=6, rng=0, amplitude=0.2, stress=(1.0, 1.0, 0.0)):
    """A periodic triangular lattice with frictional forces balanced in force AND torque.

    Homogeneous compression plus random force 2-vectors projected onto the
    self-stresses of the lattice (the null space of the equilibrium matrix),
    so every contact carries a tangential part and every grain is balanced
    to round-off.
    """
    rng = np.random.default_rng(rng)
    pos, box, edges, shifts = triangular_lattice(nx, ny)
    pk = gg.Packing(pos, np.full(nx * ny, 0.5), box)
    f0 = compression(pos, box, edges, shifts, stress)
    net = gg.ContactNetwork.from_forces(pk, edges, f0, shifts)
    a = equilibrium_matrix(net)
    noise = rng.normal(0.0, amplitude, 2 * len(edges))
    noise -= np.linalg.pinv(a) @ (a @ noise)
    f = net.forces + noise.reshape(-1, 2)
    return gg.ContactNetwork.from_forces(pk, net.edges, f, net.shifts, frictional=True)


_GENERATED = {}
#: packing fractions of the generated test packings
PHIS = (0.84, 0.88, 0.92, 0.96, 1.0)


def generated(phi, n=128):
    """A jammed fixed-phi packing's contact network (cached; first jammed seed from 1 on)."""
    key = (phi, n)
    if key not in _GENERATED:
        from granograph.generate import fixed_phi

        for seed in range(1, 20):
            net = gg.contacts(fixed_phi(n=n, phi=phi, rng=seed))
            if net.jammed:
                break
        _GENERATED[key] = net
    return _GENERATED[key]


def frictional_patch(rings=3, rng=0, amplitude=0.2):
    """:func:`loaded_patch` plus a random frictional self-stress of its inner contacts (force and torque balanced)."""
    net = loaded_patch(rings)
    a = equilibrium_matrix(net)
    noise = np.random.default_rng(rng).normal(0.0, amplitude, a.shape[1])
    noise -= np.linalg.pinv(a) @ (a @ noise)
    return gg.ContactNetwork.from_forces(net.packing, net.edges, net.forces + noise.reshape(-1, 2),
                                         external_grains=net.external_grains, external_points=net.external_points,
                                         external_forces=net.external_forces, frictional=True)


def growth_key(dx, dy):
    """The growth key of DESIGN §6 as documented (docs/analysis.md, "The tie rule"): ``dx*dx + dy*dy`` in plain
    Python floats, each product and the sum rounded on its own (no FMA, no BLAS)."""
    return dx * dx + dy * dy


def reference_growth(net, seed, m, taken=frozenset(), key=growth_key):
    """The growth rule of DESIGN §6 with heapq, over grains not in ``taken``: nearest (unwrapped) neighbour of
    the cluster first, equal distances in the order queued, a grain queued again at the same image not queued
    twice; the whole frontier kept. Returns [(grain, image)], shorter than m when the grains run out.

    The distance is the documented key, computed with Python floats (one IEEE double operation at a time,
    the same on every CPU): ``dx = (x_o + t_x * Lx) - x_seed``, ``dy`` likewise, ``key(dx, dy)``.
    ``key`` is a parameter only so that a test can show what another formula (an FMA) would pick."""
    pk = net.packing
    lx, ly = float(pk.box.lx), float(pk.box.ly)
    pos = pk.positions.tolist()
    adj = {}
    for (i, j), s in zip(net.edges[net.active].tolist(), net.shifts[net.active].tolist()):
        adj.setdefault(i, []).append((j, (s[0], s[1])))
        adj.setdefault(j, []).append((i, (-s[0], -s[1])))
    x0, y0 = pos[seed]
    heap, queued, joined, order, count = [(0.0, 0, seed, (0, 0))], {(seed, (0, 0))}, set(), [], 1
    while heap and len(order) < m:
        _, _, g, t = heapq.heappop(heap)
        if g in joined:
            continue
        joined.add(g)
        order.append((g, t))
        for o, s in adj.get(g, ()):
            to = (t[0] + s[0], t[1] + s[1])
            if o in taken or o in joined or (o, to) in queued:
                continue
            queued.add((o, to))
            dx = (pos[o][0] + to[0] * lx) - x0
            dy = (pos[o][1] + to[1] * ly) - y0
            heapq.heappush(heap, (key(dx, dy), count, o, to))
            count += 1
    return order
