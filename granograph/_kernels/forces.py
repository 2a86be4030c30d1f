"""Pair forces and energy of the two contact potentials over a Verlet list.

Potential codes (granograph.potentials.POTENTIALS): 0 = soft-sphere,
force delta / sigma^2 and V = (delta / sigma)^2 / 2; 1 = linear-spring,
force delta and V = delta^2 / 2, with delta = sigma - r, sigma = R_i + R_j.
"""
import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def pair_forces(pos, radii, start, nbr, offx, offy, potential, out):
    """Net force on every grain (written to ``out``, (N, 2)) and contact sums.

    The branch vector is b_ij = (x_j + shift L) - x_i, evaluated in that
    order (as :func:`granograph.contacts` does); the force grain i exerts on
    j is +|f| b_ij / r_ij.

    Returns
    -------
    energy : total pair energy
    sum_f : sum of contact force magnitudes
    n_contacts : number of overlapping pairs (delta > 0)
    gamma : sum over contacts of r_ij |f_ij|
    """
    n = pos.shape[0]
    for i in range(n):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
    energy = 0.0
    sum_f = 0.0
    gamma = 0.0
    nc = 0
    soft = potential == 0
    for i in range(n):
        xi = pos[i, 0]
        yi = pos[i, 1]
        ri = radii[i]
        fxi = 0.0
        fyi = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx = (pos[j, 0] + offx[k]) - xi
            dy = (pos[j, 1] + offy[k]) - yi
            sig = ri + radii[j]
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
            energy += 0.5 * fm * delta
            fx = s * dx
            fy = s * dy
            fxi -= fx
            fyi -= fy
            out[j, 0] += fx
            out[j, 1] += fy
            sum_f += fm
            gamma += r * fm
            nc += np.int64(delta > 0.0)
        out[i, 0] += fxi
        out[i, 1] += fyi
    return energy, sum_f, nc, gamma
