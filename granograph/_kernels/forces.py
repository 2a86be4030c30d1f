"""Pair forces and energy of the two contact potentials over a Verlet list.

Potential codes (granograph.potentials.POTENTIALS): 0 = soft-sphere,
force delta / sigma^2 and V = (delta / sigma)^2 / 2; 1 = linear-spring,
force delta and V = delta^2 / 2, with delta = sigma - r, sigma = R_i + R_j.
"""
import numpy as np
from numba import njit, uint64

from .ddouble import dd_pair


@njit(cache=True, error_model="numpy")
def list_forces(pos, pairs, potential, out, pos_lo=None):
    """Net force on every grain (written to ``out``) and contact sums, over a flat pair list.

    One loop over the pairs, without inner loops per grain (their exits
    mispredict: rows hold about three pairs), with the indices read as
    unsigned so that no negative-index wrap is evaluated per access.

    The branch vector is b_ij = (x_j + shift L) - x_i, evaluated in that
    order (as :func:`granograph.contacts` does); the force grain i exerts on
    j is +|f| b_ij / r_ij.

    With ``pos_lo`` the positions are the double-double ``pos + pos_lo``:
    pairs clearly apart on the high parts are skipped (they carry no force);
    every other pair's unit normal, distance and overlap come from
    :func:`granograph._kernels.ddouble.dd_pair` (b, r and delta = sigma - r
    formed in double-double and rounded once); the force magnitude, the
    force and the sums stay float64. numba compiles the two cases apart
    (``pos_lo is None`` is decided at compile time), so the float64 loop is
    the one FIRE has always run.

    Parameters
    ----------
    pos : float64 (N, 2)
        Positions (length units; the high parts with ``pos_lo``).
    pairs : tuple ``(first, second, offx, offy, sigma)``
        The pair list, as :func:`granograph._kernels.neighbors.build_pair_list`
        returns it after ``start``: ``first``, ``second`` int64 (M,), the two
        grains i and j of every listed pair; ``offx``, ``offy`` float64 (M,),
        the image offset of j relative to i (shift times L); ``sigma`` float64
        (M,), the contact distance R_i + R_j of every pair (read with the pair,
        not gathered from the two radii: two loads a pair fewer).
    potential : int
        0 soft-sphere, 1 linear-spring.
    out : float64 (N, 2)
        Overwritten with the net force on every grain.
    pos_lo : float64 (N, 2), optional
        Low parts of double-double positions.

    Returns
    -------
    energy : total pair energy
    sum_f : sum of contact force magnitudes
    n_contacts : number of overlapping pairs (delta > 0)
    gamma : sum over contacts of r_ij |f_ij|
    """
    first, second, offx, offy, sigma = pairs
    n = pos.shape[0]
    for i in range(n):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
    energy = 0.0
    sum_f = 0.0
    gamma = 0.0
    nc = 0
    soft = potential == 0
    for k in range(second.shape[0]):
        i = uint64(first[k])
        j = uint64(second[k])
        dx = (pos[j, 0] + offx[k]) - pos[i, 0]
        dy = (pos[j, 1] + offy[k]) - pos[i, 1]
        sig = sigma[k]
        if pos_lo is None:
            r = np.sqrt(dx * dx + dy * dy)
            # branch-free: pairs of the skin shell get delta = 0 and no force
            delta = max(sig - r, 0.0)
            # one division a pair: s = |f| / r
            if soft:
                s = delta / (sig * sig * r)
                fm = s * r
            else:
                s = delta / r
                fm = delta
            fx = s * dx
            fy = s * dy
        else:
            # pairs of the skin shell, separated beyond any round-off of the high parts (1e-10 of sigma^2
            # covers eps L for boxes up to 1e5 diameters), carry no force: no double-double work for them
            if dx * dx + dy * dy > sig * sig * (1.0 + 1e-10):
                continue
            nx, ny, r, d = dd_pair((pos[i, 0], pos_lo[i, 0], pos[i, 1], pos_lo[i, 1]),
                                   (pos[j, 0], pos_lo[j, 0], pos[j, 1], pos_lo[j, 1]),
                                   offx[k], offy[k], sig)
            delta = max(d, 0.0)
            if soft:
                fm = delta / (sig * sig)
            else:
                fm = delta
            fx = fm * nx
            fy = fm * ny
        energy += 0.5 * fm * delta
        out[i, 0] -= fx
        out[i, 1] -= fy
        out[j, 0] += fx
        out[j, 1] += fy
        sum_f += fm
        gamma += r * fm
        nc += np.int64(delta > 0.0)
    return energy, sum_f, nc, gamma
