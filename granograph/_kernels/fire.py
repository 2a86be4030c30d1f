"""FIRE 2.0 energy minimization of soft disks in a periodic box (one njit call).

The variant is FIRE 2.0 of Guénolé et al., Comput. Mater. Sci. 175, 109584
(2020), Algorithm 2: semi-implicit Euler integrator, velocity mixing applied
after the kick, "half step back" on an uphill step, an initial delay during
which dt is never decreased, unit masses, and a cap ``max_move`` on the
largest velocity component times dt (as LAMMPS ``min_style fire`` does with
``dmax``). The neighbour list is rebuilt inside the loop when a grain moved
more than half the skin, so the whole minimization runs without returning to
Python.

Stop criterion: ``max_i |F_i| <= max(tol * mean contact force, atol)``,
checked on wrapped positions with a fresh neighbour list (so the final forces
are the ones a fresh contact search finds).

Status codes: 0 converged, 1 max_steps, 2 stalled (no new lowest max force in
``stall_steps`` steps), 3 low energy (no overlap left, or total energy below
``energy_stop``), 4 diverged (non-finite force or energy).
"""
import numpy as np
from numba import njit

from .ddouble import dd_add_f
from .forces import list_forces
from .neighbors import build_pair_list

CONVERGED = 0
MAX_STEPS = 1
STALLED = 2
LOW_ENERGY = 3
DIVERGED = 4


@njit(cache=True, error_model="numpy")
def fire_minimize(pos, radii, system, stop, fire):
    """Minimize the pair energy; ``pos`` (N, 2) is updated in place (wrapped).

    The settings come as three plain tuples (built by
    :class:`granograph.generate.settings.MinimizerSettings`): ``system = (lx, ly, potential code, skin)``,
    ``stop = (tol, atol, energy_stop, max_steps, stall_steps)`` and ``fire = (dt_start, dt_max, dt_min,
    n_delay, f_inc, f_dec, alpha_start, f_alpha, max_move, initial_delay)``, the fields of
    :class:`~granograph.generate.settings.FireParams` in order.

    Returns
    -------
    status, steps, force_evaluations, neighbor_builds : int
    fmax : largest net force magnitude at the end
    fmean : mean contact force magnitude (over overlapping pairs)
    energy, gamma : total energy and sum of r_ij |f_ij|
    n_contacts : overlapping pairs
    """
    lx, ly, potential, skin = system
    tol, atol, energy_stop, max_steps, stall_steps = stop
    dt_start, dt_max, dt_min, n_delay, f_inc, f_dec, alpha_start, f_alpha, max_move, initial_delay = fire
    n = pos.shape[0]
    v = np.zeros((n, 2), np.float64)
    f = np.empty((n, 2), np.float64)
    ref = np.empty((n, 2), np.float64)
    start, first, nbr, offx, offy, sigma = build_pair_list(pos, radii, lx, ly, skin, ref)
    n_build = 1
    half_skin2 = 0.25 * skin * skin
    energy, sum_f, nc, gamma = list_forces(pos, (first, nbr, offx, offy, sigma), potential, f)
    n_eval = 1
    fresh = True
    dt = dt_start
    alpha = alpha_start
    n_pos = 0
    best = np.inf
    last_improve = 0
    status = MAX_STEPS
    step = 0
    fmax = np.inf
    fmean = 0.0
    while True:
        p = 0.0
        vv = 0.0
        ff = 0.0
        vmax = 0.0
        fmax2 = 0.0
        for i in range(n):
            fx = f[i, 0]
            fy = f[i, 1]
            vx = v[i, 0]
            vy = v[i, 1]
            p += fx * vx + fy * vy
            vv += vx * vx + vy * vy
            f2 = fx * fx + fy * fy
            ff += f2
            # max() compiles to a select, not a branch
            fmax2 = max(fmax2, f2)
            vmax = max(vmax, max(abs(vx), abs(vy)))
        fmax = np.sqrt(fmax2)
        if not (np.isfinite(fmax) and np.isfinite(energy)):
            status = DIVERGED
            break
        if nc == 0 or energy < energy_stop:
            fmean = sum_f / nc if nc > 0 else 0.0
            status = LOW_ENERGY
            break
        fmean = sum_f / nc
        if fmax <= max(tol * fmean, atol):
            if fresh:
                status = CONVERGED
                break
            # confirm on wrapped positions with a fresh list before stopping
            start, first, nbr, offx, offy, sigma = build_pair_list(pos, radii, lx, ly, skin, ref)
            n_build += 1
            energy, sum_f, nc, gamma = list_forces(pos, (first, nbr, offx, offy, sigma), potential, f)
            n_eval += 1
            fresh = True
            continue
        if fmax < best:
            best = fmax
            last_improve = step
        elif step - last_improve >= stall_steps:
            status = STALLED
            break
        if step >= max_steps:
            status = MAX_STEPS
            break
        # ---- FIRE 2.0 velocity and time-step control
        if p > 0.0:
            n_pos += 1
            if n_pos > n_delay:
                dt = min(dt * f_inc, dt_max)
                alpha *= f_alpha
        else:
            n_pos = 0
            if not (initial_delay and step < n_delay):
                dt = max(dt * f_dec, dt_min)
                alpha = alpha_start
            h = 0.5 * dt
            for i in range(n):
                pos[i, 0] -= h * v[i, 0]
                pos[i, 1] -= h * v[i, 1]
                v[i, 0] = 0.0
                v[i, 1] = 0.0
            p = 0.0
            vv = 0.0
            vmax = 0.0
        dts = dt
        if vmax * dts > max_move:
            dts = max_move / vmax
        # |v + dt F|^2 without another pass over the grains
        vnew2 = vv + 2.0 * dts * p + dts * dts * ff
        c1 = 1.0 - alpha
        c2 = alpha * np.sqrt(max(vnew2, 0.0) / ff) if ff > 0.0 else 0.0
        disp2 = 0.0
        for i in range(n):
            fx = f[i, 0]
            fy = f[i, 1]
            vx = c1 * (v[i, 0] + dts * fx) + c2 * fx
            vy = c1 * (v[i, 1] + dts * fy) + c2 * fy
            v[i, 0] = vx
            v[i, 1] = vy
            x = pos[i, 0] + dts * vx
            y = pos[i, 1] + dts * vy
            pos[i, 0] = x
            pos[i, 1] = y
            dx = x - ref[i, 0]
            dy = y - ref[i, 1]
            disp2 = max(disp2, dx * dx + dy * dy)
        step += 1
        fresh = False
        if disp2 > half_skin2:
            start, first, nbr, offx, offy, sigma = build_pair_list(pos, radii, lx, ly, skin, ref)
            n_build += 1
            fresh = True
        energy, sum_f, nc, gamma = list_forces(pos, (first, nbr, offx, offy, sigma), potential, f)
        n_eval += 1
    return status, step, n_eval, n_build, fmax, fmean, energy, gamma, nc


@njit(cache=True)
def newton_move(pos, pos_lo, grains, dx, ref):
    """Move ``grains`` by ``dx`` ((2 K,) as x0, y0, x1, ...) and return the largest squared displacement
    of a moved grain from ``ref``.

    With ``pos_lo`` of shape (N, 2) the positions are the double-double
    ``pos + pos_lo`` and each step is added error-free (``dd_add_f``), so a
    step far below ulp(pos) is kept in full; with ``pos_lo`` of shape (0, 2)
    the float64 positions are moved by a plain sum. (A rejected step is
    undone from a saved copy: neither sum is exactly invertible.)
    """
    dd = pos_lo.shape[0] == pos.shape[0]
    disp2 = 0.0
    for b in range(grains.shape[0]):
        g = grains[b]
        for a in range(2):
            step = dx[2 * b + a]
            if dd:
                pos[g, a], pos_lo[g, a] = dd_add_f(pos[g, a], pos_lo[g, a], step)
            else:
                pos[g, a] += step
        ddx = pos[g, 0] - ref[g, 0]
        ddy = pos[g, 1] - ref[g, 1]
        disp2 = max(disp2, ddx * ddx + ddy * ddy)
    return disp2
