"""Hit-and-run steps on the force polytope ``{f = f_p + y B, f >= 0}`` (the force network ensemble).

``f`` (Nc,) are the contact forces, ``y`` (d,) their coordinates in the
null-space basis ``basis`` (d, Nc; rows orthonormal). Each step moves along
a direction ``v`` of the null space by ``t`` drawn uniformly on the chord
``{t : f + t v >= 0}``, so every step preserves the uniform measure on the
polytope. The random numbers come from the caller (a numpy Generator), so a
seed gives the same chain bit for bit.
"""
import numpy as np
from numba import njit


# Fast-math without 'nnan'/'ninf' (the chord ends start at +-inf and must stay exact there) and without
# 'afn': reassociation lets LLVM vectorize the min/max reductions of the chord (the speed-up is in
# docs/fne.md, "Speed"); the results differ from strict IEEE order only by round-off. No discrete outcome of
# the library depends on these steps: they only move a Markov chain's continuous state.
FASTMATH = {"nsz", "arcp", "contract", "reassoc"}


@njit(cache=True, fastmath=FASTMATH)
def _chord(f, v):
    """End points ``lo <= 0 <= hi`` of ``{t : f + t v >= 0}``.

    Forces that round-off left a hair below zero count as zero, so the chord
    always holds the current point. Written without branches on the data
    (selects only), so the loop vectorizes.
    """
    lo = -np.inf
    hi = np.inf
    for c in range(f.size):
        vc = v[c]
        fc = f[c] if f[c] > 0.0 else 0.0
        r = -fc / vc if vc != 0.0 else 0.0
        a = r if vc > 0.0 else -np.inf
        b = r if vc < 0.0 else np.inf
        lo = a if a > lo else lo
        hi = b if b < hi else hi
    return lo, hi


@njit(cache=True, fastmath=FASTMATH)
def coordinate_steps(f, y, basis, ks, us, where):
    """Coordinate hit-and-run: step ``s`` moves along basis row ``ks[s]``.

    Parameters
    ----------
    f : float64 (Nc,), y : float64 (d,)
        The state, updated in place.
    basis : float64 (d, Nc), C-contiguous
        Orthonormal rows spanning the null space.
    ks : int64 (S,)
        Direction of each step.
    us : float64 (S,)
        Uniform numbers in [0, 1): the point ``lo + us[s] (hi - lo)`` on the chord.
    where : float64 (S,)
        Filled with the chord length of each step.
    """
    nc = f.size
    for s in range(ks.size):
        k = ks[s]
        v = basis[k]
        lo, hi = _chord(f, v)
        t = lo + us[s] * (hi - lo)
        where[s] = hi - lo
        for c in range(nc):
            f[c] += t * v[c]
        y[k] += t


@njit(cache=True, fastmath=FASTMATH)
def hit_and_run_steps(f, y, basis, gauss, us, where, v):
    """Hit-and-run with isotropic directions: step ``s`` moves along ``gauss[s] @ basis / |gauss[s]|``.

    Parameters
    ----------
    f, y, basis, us, where
        As in :func:`coordinate_steps`.
    gauss : float64 (S, d)
        Standard normal numbers: the direction of each step in null-space coordinates.
    v : float64 (Nc,)
        Scratch for the direction.

    The direction is formed here, one step at a time (single-threaded like
    the coordinate steps; a BLAS product per chunk of steps was no faster on
    a shared machine).
    """
    d, nc = basis.shape
    for s in range(us.size):
        g = gauss[s]
        norm = 0.0
        for k in range(d):
            norm += g[k] * g[k]
        norm = np.sqrt(norm)
        v[:] = 0.0
        for k in range(d):
            w = g[k] / norm
            row = basis[k]
            for c in range(nc):
                v[c] += w * row[c]
        lo, hi = _chord(f, v)
        t = lo + us[s] * (hi - lo)
        where[s] = hi - lo
        for c in range(nc):
            f[c] += t * v[c]
        for k in range(d):
            y[k] += t * g[k] / norm
