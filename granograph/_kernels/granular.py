"""Damped granular dynamics of frictional disks in a periodic box (LAMMPS ``pair_style granular`` law).

The contact law is LAMMPS's ``pair_style granular`` with ``hooke kn eta_n``, ``damping mass_velocity`` and
``tangential linear_history kt x_gamma_t mu`` (docs/generate.md, "Frictional packings"). For a pair i, j
with branch ``b = x_j + shift L - x_i``, distance ``r``, unit normal ``n = b / r`` (from i to j), tangent
``t = (-n_y, n_x)``, overlap ``delta = R_i + R_j - r > 0``, effective mass ``m_eff = m_i m_j / (m_i + m_j)``
and the arms ``a_i = R_i - delta / 2``, ``a_j = R_j - delta / 2`` from the centres to the contact point
(DESIGN §3):

- relative velocity: normal ``v_n = (v_j - v_i) . n`` and tangential ``v_t = (v_j - v_i) . t - (omega_i R_i +
  omega_j R_j)`` (LAMMPS's, with the full radii; the slip of the contact points would have the arms, which
  differ by ``delta / 2``);
- normal force ``F_n = k_n delta - eta_n m_eff v_n`` (repulsive positive; it may turn attractive while a
  pair separates fast, as in LAMMPS without ``limit_damping``);
- the tangential spring: the history ``xi`` is the accumulated tangential displacement, one number a pair
  along ``t`` (in 2D the tangent plane is the line of ``t``: LAMMPS's projection of the history onto the
  new tangent plane, rescaled to its old length, is ``xi t_new``, which is what one number along the
  current ``t`` is); ``xi += dt v_t`` each step, ``F_t = -k_t xi - x_gamma_t eta_n m_eff v_t``;
- the Coulomb limit ``|F_t| <= mu |F_n|`` (LAMMPS's critical force ``|F_ne + F_n,damp|``): when exceeded
  ``F_t`` is scaled onto the limit and the spring is rescaled to match (Cundall-Strack:
  ``xi = -(F_t + gamma_t v_t) / k_t``);
- the force grain i exerts on grain j is ``F_n n + F_t t``; its torque on either grain is ``-a F_t``
  (``a`` the grain's arm), the ``(R - delta / 2) n x F_t`` of LAMMPS.

``xi`` is the same number seen from i or from j (``t_ji = -t_ij`` and the relative displacement changes sign
too), so the history is keyed by the unordered pair: ``key = min(i, j) N + max(i, j)``. It is carried across
neighbour-list rebuilds as sorted ``(keys, values)`` arrays of the pairs whose ``xi`` is non-zero, and set to
0 when a pair stops touching.

Velocity Verlet with rotations (LAMMPS ``fix nve/sphere disc``: disks of inertia ``m R^2 / 2``), viscous
drags ``-drag v`` and ``-drag_rot omega`` (``fix viscous``, ``fix viscous/sphere``; in the forces of the
start of a run too, as LAMMPS's setup applies them), and an affine change of the box at the end of each step
(``fix deform ... remap x``, ``end_of_step``: the box of step k is ``box0 + (k / n_ramp) (box1 - box0)``,
positions mapped through ``x / L_old``, velocities kept; the forces of a step see the box of the step before).
Step for step this is LAMMPS's arithmetic: from one state the two agree to round-off over hundreds of steps
(``tests/test_granular_lammps.py``). Status codes: 0 the steps ran out
with a box ramp done (``DONE``), 1 the step limit came first (``MAX_STEPS``), 2 the pressure reached the stop
(``PRESSURE``), 3 converged (static residual below the tolerance), 5 no contact left (``NO_CONTACTS``), 4
non-finite forces (``DIVERGED``).
"""
import numpy as np
from numba import njit, uint64

from .neighbors import build_pair_list, wrap_in_place

DONE = 0
MAX_STEPS = 1
PRESSURE = 2
CONVERGED = 3
DIVERGED = 4
NO_CONTACTS = 5


@njit(cache=True, error_model="numpy")
def pair_forces(pos, motion, grains, pairs, hist, law, dt, out):
    """Forces and torques of the contact law over a pair list; ``hist`` is advanced by ``dt v_t``.

    Parameters
    ----------
    pos : float64 (N, 2)
    motion : tuple ``(vel (N, 2), omega (N,))``; zeros give the static forces
    grains : tuple ``(radii (N,), mass (N,))``
    pairs : tuple ``(first, second, sx, sy, sigma, lx, ly)``: int64 (M,) grains and integer image shifts of the
        second relative to the first, float64 (M,) contact distances, the box sides
    hist : float64 (M,)  tangential displacement of every listed pair, updated in place (0 when apart)
    law : tuple ``(kn, kt, eta_n, x_gamma_t, mu)``
    dt : float  time step of the history update (0: no update, the static forces)
    out : tuple ``(force (N, 2), torque (N,))``, overwritten

    Returns
    -------
    sum_f : sum over touching pairs of |F_n n + F_t t|
    n_contacts : touching pairs
    n_sliding : pairs whose tangential force was scaled onto the Coulomb limit
    gamma : sum over touching pairs of r F_n
    """
    vel, omega = motion
    radii, mass = grains
    first, second, sx, sy, sigma, lx, ly = pairs
    kn, kt, eta_n, xgt, mu = law
    force, torque = out
    n = pos.shape[0]
    for i in range(n):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
        torque[i] = 0.0
    sum_f = 0.0
    gamma = 0.0
    nc = 0
    nslide = 0
    for k in range(second.shape[0]):
        i = uint64(first[k])
        j = uint64(second[k])
        dx = (pos[j, 0] + sx[k] * lx) - pos[i, 0]
        dy = (pos[j, 1] + sy[k] * ly) - pos[i, 1]
        sig = sigma[k]
        r2 = dx * dx + dy * dy
        if r2 >= sig * sig:
            hist[k] = 0.0
            continue
        r = np.sqrt(r2)
        delta = sig - r
        if not delta > 0.0:
            hist[k] = 0.0
            continue
        nx = dx / r
        ny = dy / r
        ai = radii[i] - 0.5 * delta
        aj = radii[j] - 0.5 * delta
        dvx = vel[j, 0] - vel[i, 0]
        dvy = vel[j, 1] - vel[i, 1]
        vn = dvx * nx + dvy * ny
        vt = (dvy * nx - dvx * ny) - (omega[i] * radii[i] + omega[j] * radii[j])
        mi = mass[i]
        mj = mass[j]
        meff = mi * mj / (mi + mj)
        damp = eta_n * meff
        fn = kn * delta - damp * vn
        xi = hist[k] + dt * vt
        gt = xgt * damp
        ft = -kt * xi - gt * vt
        fscrit = mu * abs(fn)
        if abs(ft) > fscrit:
            if xi != 0.0:
                ft = ft * (fscrit / abs(ft))
                xi = -(ft + gt * vt) / kt
            else:
                ft = 0.0
            nslide += 1
        hist[k] = xi
        # t = (-ny, nx)
        fx = fn * nx - ft * ny
        fy = fn * ny + ft * nx
        force[i, 0] -= fx
        force[i, 1] -= fy
        force[j, 0] += fx
        force[j, 1] += fy
        torque[i] -= ai * ft
        torque[j] -= aj * ft
        sum_f += np.sqrt(fn * fn + ft * ft)
        gamma += r * fn
        nc += 1
    return sum_f, nc, nslide, gamma


@njit(cache=True)
def _pair_list(pos, radii, lx, ly, skin, ref, keys, vals):
    """A fresh pair list (``build_pair_list``, integer shifts) and the history of its pairs from the sorted
    ``keys`` / ``vals``: ``(first, second, sx, sy, sigma, hist)``."""
    start, first, second, offx, offy, sigma = build_pair_list(pos, radii, lx, ly, skin, ref)
    m = second.shape[0]
    n = pos.shape[0]
    sx = np.empty(m, np.int64)
    sy = np.empty(m, np.int64)
    hist = np.zeros(m, np.float64)
    nk = keys.shape[0]
    for k in range(m):
        # offsets are exactly 0 or +-L: the sign is the shift
        sx[k] = np.int64(offx[k] > 0.0) - np.int64(offx[k] < 0.0)
        sy[k] = np.int64(offy[k] > 0.0) - np.int64(offy[k] < 0.0)
        if nk:
            i = first[k]
            j = second[k]
            key = min(i, j) * n + max(i, j)
            p = np.searchsorted(keys, key)
            if p < nk and keys[p] == key:
                hist[k] = vals[p]
    return first, second, sx, sy, sigma, hist


@njit(cache=True)
def export_history(first, second, hist, n):
    """The non-zero history of a pair list as sorted ``(keys, values)``, ``key = min(i, j) n + max(i, j)``."""
    cnt = 0
    for k in range(hist.shape[0]):
        if hist[k] != 0.0:
            cnt += 1
    keys = np.empty(cnt, np.int64)
    vals = np.empty(cnt, np.float64)
    c = 0
    for k in range(hist.shape[0]):
        if hist[k] != 0.0:
            i = first[k]
            j = second[k]
            keys[c] = min(i, j) * n + max(i, j)
            vals[c] = hist[k]
            c += 1
    order = np.argsort(keys, kind="mergesort")
    return keys[order], vals[order]


@njit(cache=True, error_model="numpy")
def _static_check(pos, grains, pairs, hist, law, scratch, zero, out):
    """Largest net force, largest net torque over radius and mean contact force of the static forces
    (velocities zero, the history as it stands, Coulomb-limited): ``(fmax, tmax, fmean, n_contacts)``."""
    radii, mass = grains
    for k in range(hist.shape[0]):
        scratch[k] = hist[k]
    sum_f, nc, _, _ = pair_forces(pos, zero, grains, pairs, scratch, law, 0.0, out)
    force, torque = out
    fmax2 = 0.0
    tmax = 0.0
    for i in range(pos.shape[0]):
        fmax2 = max(fmax2, force[i, 0] * force[i, 0] + force[i, 1] * force[i, 1])
        tmax = max(tmax, abs(torque[i]) / radii[i])
    fmean = sum_f / nc if nc > 0 else 0.0
    return np.sqrt(fmax2), tmax, fmean, nc


@njit(cache=True, error_model="numpy")
def granular_run(state, grains, history, law, run, box, stop):
    """Run damped granular dynamics; ``pos``, ``vel``, ``omega`` of ``state`` are updated in place.

    Parameters
    ----------
    state : tuple ``(pos (N, 2), vel (N, 2), omega (N,))``
    grains : tuple ``(radii, mass, inertia)``, float64 (N,) each
    history : tuple ``(keys, vals)``: the sorted non-zero tangential history at the start
    law : tuple ``(kn, kt, eta_n, x_gamma_t, mu)``
    run : tuple ``(dt, drag, drag_rot, skin)``
    box : tuple ``(lx0, ly0, lx1, ly1, n_ramp)``: the box goes linearly from ``(lx0, ly0)`` to ``(lx1, ly1)``
        at the ends of the first ``n_ramp`` steps (affine remap of the positions), then stays
    stop : tuple ``(max_steps, tol, check_every, p_stop, f_floor, atol)``: at most ``max_steps`` steps; with
        ``tol > 0``, every ``check_every`` steps after the ramp, stop when the static largest net force and
        largest net torque over radius are both ``<= max(tol x the mean contact force, atol)`` (``CONVERGED``;
        ``atol`` the absolute float64 floor, below which round-off moves the forces), or when
        no pair touches or the mean contact force is ``<= f_floor`` (``NO_CONTACTS``); with ``p_stop > 0``
        stop when the pressure ``sum r F_n / (2 lx ly)`` reaches it

    Returns
    -------
    status, steps, builds : int
    lx, ly : the box at the end
    keys, vals : the sorted non-zero history at the end (positions wrapped)
    stats : float64 (6,)  fmax, tmax, fmean (the last static check, -1 if none), pressure, n_contacts,
        n_sliding (of the last step)
    """
    pos, vel, omega = state
    radii, mass, inertia = grains
    keys, vals = history
    dt, drag, drag_rot, skin = run
    lx0, ly0, lx1, ly1, n_ramp = box
    max_steps, tol, check_every, p_stop, f_floor, atol = stop
    n = pos.shape[0]
    force = np.zeros((n, 2), np.float64)
    torque = np.zeros(n, np.float64)
    out = (force, torque)
    sforce = np.zeros((n, 2), np.float64)
    storque = np.zeros(n, np.float64)
    zero = (np.zeros((n, 2), np.float64), np.zeros(n, np.float64))
    ref = np.empty((n, 2), np.float64)
    rmax = 0.0
    for i in range(n):
        rmax = max(rmax, radii[i])
    lx = lx0
    ly = ly0
    first, second, sx, sy, sigma, hist = _pair_list(pos, radii, lx, ly, skin, ref, keys, vals)
    builds = 1
    lx_build = lx
    pairs = (first, second, sx, sy, sigma, lx, ly)
    gm = (radii, mass)
    sum_f, nc, nslide, gamma = pair_forces(pos, (vel, omega), gm, pairs, hist, law, 0.0, out)
    for i in range(n):
        force[i, 0] -= drag * vel[i, 0]
        force[i, 1] -= drag * vel[i, 1]
        torque[i] -= drag_rot * omega[i]
    pressure = gamma / (2.0 * lx * ly)
    half = 0.5 * dt
    status = MAX_STEPS
    stats = np.full(6, -1.0)
    step = 0
    while step < max_steps:
        for i in range(n):
            im = half / mass[i]
            vel[i, 0] += im * force[i, 0]
            vel[i, 1] += im * force[i, 1]
            omega[i] += half * torque[i] / inertia[i]
        disp2 = 0.0
        for i in range(n):
            x = pos[i, 0] + dt * vel[i, 0]
            y = pos[i, 1] + dt * vel[i, 1]
            pos[i, 0] = x
            pos[i, 1] = y
            ddx = x - ref[i, 0]
            ddy = y - ref[i, 1]
            disp2 = max(disp2, ddx * ddx + ddy * ddy)
        # a list built in a larger box loses the pairs that the affine compression brings closer: the
        # skin left is s skin - (1 - s) 2 R_max (s = box now / box at the build), shared by two grains
        s = lx / lx_build
        left = skin if s >= 1.0 else s * skin - (1.0 - s) * 2.0 * rmax
        step += 1
        if left <= 0.0 or 4.0 * disp2 > left * left:
            keys, vals = export_history(first, second, hist, n)
            first, second, sx, sy, sigma, hist = _pair_list(pos, radii, lx, ly, skin, ref, keys, vals)
            builds += 1
            lx_build = lx
        pairs = (first, second, sx, sy, sigma, lx, ly)
        sum_f, nc, nslide, gamma = pair_forces(pos, (vel, omega), gm, pairs, hist, law, dt, out)
        for i in range(n):
            force[i, 0] -= drag * vel[i, 0]
            force[i, 1] -= drag * vel[i, 1]
            torque[i] -= drag_rot * omega[i]
            im = half / mass[i]
            vel[i, 0] += im * force[i, 0]
            vel[i, 1] += im * force[i, 1]
            omega[i] += half * torque[i] / inertia[i]
        pressure = gamma / (2.0 * lx * ly)
        if step <= n_ramp:
            # the box change at the end of the step, as LAMMPS fix deform ... remap x (end_of_step): the box
            # of step k is box0 + (k / n_ramp) (box1 - box0), positions mapped through lamda = x / L_old
            f = step / n_ramp
            nlx = lx0 + f * (lx1 - lx0)
            nly = ly0 + f * (ly1 - ly0)
            if step == n_ramp:
                nlx = lx1
                nly = ly1
            ix = 1.0 / lx
            iy = 1.0 / ly
            for i in range(n):
                pos[i, 0] = nlx * (pos[i, 0] * ix)
                pos[i, 1] = nly * (pos[i, 1] * iy)
                ref[i, 0] = nlx * (ref[i, 0] * ix)
                ref[i, 1] = nly * (ref[i, 1] * iy)
            lx = nlx
            ly = nly
            pairs = (first, second, sx, sy, sigma, lx, ly)
        if not np.isfinite(sum_f + gamma):
            status = DIVERGED
            break
        if p_stop > 0.0 and pressure >= p_stop:
            status = PRESSURE
            break
        if step >= n_ramp and tol > 0.0 and step % check_every == 0:
            scratch = np.empty(hist.shape[0], np.float64)
            fmax, tmax, fmean, snc = _static_check(pos, gm, pairs, hist, law, scratch, zero, (sforce, storque))
            stats[0] = fmax
            stats[1] = tmax
            stats[2] = fmean
            if not np.isfinite(fmax + tmax):
                status = DIVERGED
                break
            if snc == 0 or fmean <= f_floor:
                status = NO_CONTACTS
                break
            bound = max(tol * fmean, atol)
            if fmax <= bound and tmax <= bound:
                status = CONVERGED
                break
    if status == MAX_STEPS and tol <= 0.0 and p_stop <= 0.0:
        status = DONE
    stats[3] = pressure
    stats[4] = nc
    stats[5] = nslide
    wrap_in_place(pos, lx, ly)
    keys, vals = export_history(first, second, hist, n)
    return status, step, builds, lx, ly, keys, vals, stats


@njit(cache=True, error_model="numpy")
def contact_law_forces(pos, radii, contacts, box, xi, law, forces):
    """Static forces (velocities zero) of given contacts with tangential displacements ``xi``.

    ``contacts = (edges (M, 2), shifts (M, 2))`` int64, ``box = (lx, ly)``; ``forces`` (M, 2) is
    overwritten with the force grain ``edges[c, 0]`` exerts on ``edges[c, 1]``: ``F_n n + F_t t`` with
    ``F_n = kn delta`` and ``F_t = -kt xi`` scaled onto ``mu F_n`` where it exceeds it (the same arithmetic
    as :func:`pair_forces` at rest). Returns the number of contacts on the Coulomb limit and the first
    contact with ``delta <= 0`` (-1 if none).
    """
    edges, shifts = contacts
    lx, ly = box
    kn, kt, eta_n, xgt, mu = law
    nslide = 0
    bad = -1
    for c in range(edges.shape[0]):
        i = edges[c, 0]
        j = edges[c, 1]
        dx = (pos[j, 0] + shifts[c, 0] * lx) - pos[i, 0]
        dy = (pos[j, 1] + shifts[c, 1] * ly) - pos[i, 1]
        r = np.sqrt(dx * dx + dy * dy)
        delta = (radii[i] + radii[j]) - r
        if not delta > 0.0 and bad < 0:
            bad = c
        nx = dx / r
        ny = dy / r
        fn = kn * delta - 0.0
        ft = -kt * xi[c] - 0.0
        fscrit = mu * abs(fn)
        if abs(ft) > fscrit:
            if xi[c] != 0.0:
                ft = ft * (fscrit / abs(ft))
            else:
                ft = 0.0
            nslide += 1
        forces[c, 0] = fn * nx - ft * ny
        forces[c, 1] = fn * ny + ft * nx
    return nslide, bad
