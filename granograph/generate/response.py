"""The linear response of a jammed packing to a dilation: where the jamming search starts its last trials.

Just above jamming, decompressing a jammed packing by a few times in Gamma_N
opens few of its contacts: the new minimum is close to the minimum of the old
contact network with every contact a two-sided spring (the same sigma and
stiffness, pulling as well as pushing) in the dilated box. That minimum is
one sparse factorization and a few chord solves away, while FIRE, started
from the affinely dilated packing, crawls there along the soft modes (what
the response start saves, measured with ``benchmarks/bench_polish.py
--jam-only``: docs/generate.md, "The jamming protocol" and "Where the steps
go").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._kernels.forces import list_forces
from .._kernels.hessian import overlapping_pairs
from .._kernels.neighbors import build_pair_list
from .._kernels.rattlers import remove_rattlers
from ..box import Box
from ..contacts import FRICTIONLESS_THRESHOLD
from ..errors import ValidationError
from ..packing import Packing
from ..potentials import potential_code
from .._checks import nonnegative_number, positive_number
from .minimize import _kernel_frame
from .newton import ASSEMBLY_COST, FACTOR_COST, SOLVE_COST, factor_hessian, pinned_blocks, rattler_steps

__all__ = ["DilationResponse", "dilation_response"]

#: Chord solves (one factorization) allowed to bring the two-sided network to balance.
MAX_SOLVES = 10
#: Largest move of a grain from its affinely dilated position, in units of the smallest radius, that is
#: still a linear response.
MAX_MOVE = 0.1
#: Passes of stepping the rattlers off the grains they overlap.
RATTLER_PASSES = 3


@dataclass(frozen=True)
class DilationResponse:
    """The two-sided-spring minimum of a packing's contact network at a new packing fraction.

    Attributes
    ----------
    packing : Packing
        The grains at that minimum in the dilated box, the rattlers stepped
        off the grains they overlap: the start of a minimization, not a
        minimum of the real, one-sided potential.
    residual : float
        Largest net force of the two-sided network over its mean spring
        force at the end.
    tension : int
        Springs pulling at the end: the contacts the real potential will
        open.
    force_evaluations : int
        Evaluations of the network's forces.
    force_evaluation_equivalents : float
        The same plus the linear algebra, at the cost model of the Newton
        polish (:data:`granograph.generate.newton.FACTOR_COST` ...).
    newton_solves : int
        Chord solves.
    """

    packing: Packing
    residual: float
    tension: int
    force_evaluations: int
    force_evaluation_equivalents: float
    newton_solves: int


def _spring_terms(pos, ci, cj, offx, offy, sigma, stiffness):
    """Branch vectors and signed spring forces (positive: pushing) of the network, and the net forces."""
    bx = (pos[cj, 0] + offx) - pos[ci, 0]
    by = (pos[cj, 1] + offy) - pos[ci, 1]
    r = np.sqrt(bx * bx + by * by)
    fm = stiffness * (sigma - r)
    sx = fm * bx / r
    sy = fm * by / r
    n = pos.shape[0]
    net = np.empty((n, 2))
    net[:, 0] = np.bincount(cj, sx, n) - np.bincount(ci, sx, n)
    net[:, 1] = np.bincount(cj, sy, n) - np.bincount(ci, sy, n)
    return bx, by, fm, net


def _touching(pos, radii, box, skin):
    """The overlapping pairs of kernel-frame positions (in [0, L)): grains and integer image shifts, int64
    (K,) each, and the length of the Verlet list they were found in."""
    _, first, second, offx, offy, sigma = build_pair_list(pos.copy(), radii, box.lx, box.ly, skin,
                                                          np.empty_like(pos))
    bx = (pos[second, 0] + offx) - pos[first, 0]
    by = (pos[second, 1] + offy) - pos[first, 1]
    on = sigma - np.sqrt(bx * bx + by * by) > 0.0
    sx = np.rint(offx[on] / box.lx).astype(np.int64)
    sy = np.rint(offy[on] / box.ly).astype(np.int64)
    return first[on], second[on], sx, sy, second.shape[0]


def dilation_response(packing: Packing, phi: float, potential: str, *, tol: float = 1e-6, atol: float = 0.0,
                      skin: float = 0.3) -> DilationResponse | None:
    """The minimum of ``packing``'s contact network with two-sided springs, dilated to packing fraction ``phi``.

    The contacts are the overlapping pairs of ``packing`` between
    non-rattlers (fewer than three contacts, iteratively); positions and box
    are scaled to ``phi`` and the network is brought to balance by Newton
    steps on its Hessian (one grain held, one sparse LU, at most
    :data:`MAX_SOLVES` chord solves), until its largest net force is below
    ``max(tol * mean spring force, atol)``. Then the rattlers, dilated
    affinely, step off the grains they overlap. Where no spring pulls
    (``tension == 0``) and no other pair came to overlap, the result is a
    minimum of the real potential.

    The network is not updated further (springs that pull taken out, new
    overlaps put in): tried near jamming and not kept (docs/generate.md, "The
    jamming protocol"): taking out every pulling spring at once after one
    contact closed left a floppy network, and one event at a time costs a
    factorization each, about what FIRE needs to finish from here.

    Parameters
    ----------
    packing : Packing
        A jammed packing in a periodic box (a minimum of ``potential``).
    phi : float
        The new packing fraction (a decompression: below ``packing.phi``;
        a small compression works too).
    potential : str
        ``"soft-sphere"`` or ``"linear-spring"``.
    tol : float
        Relative balance of the two-sided network to reach.
    atol : float
        Absolute balance that suffices (the float64 floor of the forces,
        :func:`granograph.generate.minimize.default_atol`, near jamming).
    skin : float
        Verlet skin of the contact search.

    Returns
    -------
    DilationResponse or None
        None when the network cannot carry the dilation: fewer than two
        non-rattlers, a singular Hessian (a floppy network), non-finite
        steps, no balance within :data:`MAX_SOLVES` solves, or a grain moved
        by more than :data:`MAX_MOVE` of the smallest radius (not a linear
        response).

    Raises
    ------
    ValidationError
        Not a Packing, an unknown potential, a phi that is not a finite
        number > 0, or a negative or non-finite tol or atol.

    Examples
    --------
    A jammed packing dilated by 1e-6 in phi: no contact opens, Gamma_N drops
    by about 4 %, and the response is already the minimum FIRE would find.

    >>> import granograph as gg
    >>> pk = gg.jam(64, target_gamma=1e-3, rng=3)
    >>> r = gg.generate.dilation_response(pk, pk.phi * (1 - 1e-6), "soft-sphere")
    >>> r.tension, r.residual <= 1e-6, round(gg.contacts(r.packing).gamma / gg.contacts(pk).gamma, 2)
    (0, True, 0.96)
    >>> gg.relax(r.packing, tol=1e-6, polish=False).metadata["force_evaluations"]
    1
    """
    return _dilation_response(packing, phi, potential, tol=tol, atol=atol, skin=skin)[0]


def _dilation_response(packing, phi, potential, *, tol=1e-6, atol=0.0, skin=0.3):
    """:func:`dilation_response` and what it cost, also where it declines: ``(DilationResponse or None, cost)``.

    ``cost`` has the keys of a minimization's cost in ``jam``'s trials
    (``steps`` 0, ``force_evaluations``, ``force_evaluation_equivalents``,
    ``newton_solves``): a declined response's work counts in the trial that
    then starts affinely.
    """
    if not isinstance(packing, Packing):
        raise ValidationError(f"dilation_response needs a Packing, got {type(packing).__name__}")
    code = potential_code(potential)
    phi = positive_number("phi", phi)
    tol = nonnegative_number("tol", tol)
    atol = nonnegative_number("atol", atol)
    s = math.sqrt(packing.phi / phi)
    box = Box(packing.box.lx * s, packing.box.ly * s)
    radii = np.ascontiguousarray(packing.radii, dtype=np.float64)
    pos = _kernel_frame(packing)
    n = pos.shape[0]
    ci, cj, shx, shy, n_pairs = _touching(pos, radii, packing.box, skin)
    # the cost model's unit is one force evaluation over the Verlet list
    n_pairs = max(n_pairs, 1)
    pos *= s
    affine = pos.copy()
    evals = solves = 0
    cost = 0.0

    def spent():
        return {"steps": 0, "force_evaluations": evals, "force_evaluation_equivalents": float(evals + cost),
                "newton_solves": solves}

    rat, live = remove_rattlers(n, np.stack((ci, cj), axis=1), FRICTIONLESS_THRESHOLD)
    grains = np.flatnonzero(~rat)
    if grains.size < 2:
        return None, spent()
    ci, cj = ci[live], cj[live]
    ox, oy = shx[live] * box.lx, shy[live] * box.ly
    sig = radii[ci] + radii[cj]
    stiffness = 1.0 / (sig * sig) if code == 0 else np.ones_like(sig)
    moving, block = pinned_blocks(n, grains)
    lu = None
    while True:
        bx, by, fm, net = _spring_terms(pos, ci, cj, ox, oy, sig, stiffness)
        evals += 1
        fmax = math.sqrt(float(np.max(np.sum(net[grains] ** 2, axis=1))))
        mean_f = float(np.mean(np.abs(fm)))
        if fmax <= max(tol * mean_f, atol) or solves >= MAX_SOLVES:
            break
        if lu is None:
            # positive definite for a rigid network under small stress, as at the polish's minima
            lu = factor_hessian(block[ci], block[cj], bx, by, stiffness, fm, 2 * moving.size)
            if lu is None:
                cost += ASSEMBLY_COST  # as the polish counts a singular matrix
                return None, spent()
            cost += ASSEMBLY_COST + FACTOR_COST * lu.nnz / n_pairs
        step = lu.solve(np.ascontiguousarray(net[moving]).ravel())
        solves += 1
        cost += SOLVE_COST * lu.nnz / n_pairs
        if not np.all(np.isfinite(step)):
            return None, spent()
        pos[moving] += step.reshape(-1, 2)
    if fmax > max(tol * mean_f, atol) or np.max(np.abs(pos - affine)) > MAX_MOVE * float(np.min(radii)):
        # not linear: the network did not balance in MAX_SOLVES chord steps, or grains moved like a
        # rearrangement (near jamming the response moves them by about the overlaps)
        return None, spent()
    # rattlers were dilated affinely and now overlap grains that moved otherwise: they step off (again
    # when a step pushed one into another grain of its cage)
    forces = np.empty_like(pos)
    for _ in range(RATTLER_PASSES):
        wrapped = pos.copy()
        # the Verlet list (first, second, offx, offy, sigma), without its row starts
        verlet = build_pair_list(wrapped, radii, box.lx, box.ly, skin, np.empty_like(pos))[1:]
        list_forces(wrapped, verlet, code, forces)
        evals += 1
        pairs = overlapping_pairs(wrapped, np.zeros((0, 2)), radii, verlet, code)
        r_grains, r_step = rattler_steps(n, pairs, rat, forces)
        if r_grains.size == 0 or not np.all(np.isfinite(r_step)):
            break
        pos[r_grains] += r_step.reshape(-1, 2)
    start = Packing(pos + np.asarray(box.origin), packing.radii, box, packing.species)
    c = spent()
    response = DilationResponse(start, fmax / mean_f if mean_f > 0 else math.inf, int(np.sum(fm < 0.0)),
                                c["force_evaluations"], c["force_evaluation_equivalents"], c["newton_solves"])
    return response, c
