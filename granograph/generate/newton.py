"""The Newton polish of a minimization: Newton steps on the sparse Hessian, in float64 or double-double
positions, and its budget.

:func:`granograph.generate.minimize.minimize_run` hands over from FIRE to :func:`newton_polish` once the
relative residual is below the switch (docs/generate.md, "The Newton polish" and "The polish budget").
"""
from __future__ import annotations

import math

import numpy as np

from .._kernels.ddouble import wrap_dd_into
from .._kernels.fire import newton_move
from .._kernels.forces import list_forces
from .._kernels.hessian import first_crossing, hessian_triplets, overlapping_pairs
from .._kernels.neighbors import build_pair_list
from .._kernels.rattlers import remove_rattlers
from ..contacts import FRICTIONLESS_THRESHOLD
from ..hessian import csr_from_triplets

__all__ = ["newton_polish", "polish_budget", "PolishLog", "NEWTON_MAX_STEPS", "FLOOR_MARGIN",
           "POLISH_MAX_FALLBACKS", "POLISH_MAX_SOLVES", "FLOOR_STALL_STEPS", "FACTOR_COST", "SOLVE_COST",
           "ASSEMBLY_COST", "dd_force_floor", "factor_hessian", "pinned_blocks", "rattler_steps"]

_EPS = np.finfo(np.float64).eps

#: Newton steps one polish may take before it gives up and hands back to FIRE (near jamming a polish
#: can cross a few dozen contact changes, each a step).
NEWTON_MAX_STEPS = 50
#: A float64 polish that stops within this many float64 floors (:func:`default_atol`) stopped at the
#: round-off of its positions: the double-double continuation takes over there. A double-double polish that
#: stops within this many of its own floor (:func:`dd_force_floor`) stopped at the round-off of its net forces.
FLOOR_MARGIN = 16.0
#: The polish budget (docs/generate.md, "The polish budget"). Rounds of "FIRE 100 times further down, then
#: Newton again" after a polish stopped short, per minimization; when they are spent FIRE alone finishes, to
#: its own stopping rule.
POLISH_MAX_FALLBACKS = 8
#: Newton solves one minimization may spend in all its polishes (both precisions, every round, every retry of
#: the final check); when they are spent FIRE alone finishes.
POLISH_MAX_SOLVES = 400
#: Accepted Newton steps in a row that fail to halve max|F| within FLOOR_MARGIN of the round-off floor of their
#: precision before that polish stops ("no progress at the round-off floor").
FLOOR_STALL_STEPS = 2


def polish_budget() -> dict:
    """The budget of the Newton polish, as recorded in ``metadata["polish"]["budget"]``.

    ``newton_steps``: steps of one Newton polish (:data:`NEWTON_MAX_STEPS`);
    ``fallbacks``: FIRE -> Newton rounds after a polish stopped short
    (:data:`POLISH_MAX_FALLBACKS`); ``solves``: Newton solves of one
    minimization in all (:data:`POLISH_MAX_SOLVES`); ``floor_stall_steps``:
    steps without halving max|F| at the round-off floor
    (:data:`FLOOR_STALL_STEPS`).

    Examples
    --------
    >>> from granograph.generate.minimize import polish_budget
    >>> polish_budget()["solves"]
    400
    """
    return {"newton_steps": NEWTON_MAX_STEPS, "fallbacks": POLISH_MAX_FALLBACKS, "solves": POLISH_MAX_SOLVES,
            "floor_stall_steps": FLOOR_STALL_STEPS}


def dd_force_floor(force_scale):
    """Round-off floor of a net force of double-double positions: 8 eps x the largest contact force.

    The positions resolve overlaps to ~eps^2 L, but a net force is a float64 sum of a grain's contact
    forces, each rounded to eps of its size.
    """
    return 8.0 * _EPS * force_scale


#: Cost of a sparse LU factorization of the Hessian in force evaluations, per LU non-zero per listed
#: pair (``lu.nnz / n_pairs``), and of a forward/back solve; plus a fixed part for the assembly (overlaps,
#: rattlers, triplets, CSR): the upper ends of what was measured on one core (docs/generate.md, "The Newton
#: polish"). A model, not a clock, so that the metadata of a packing (and its equality with a remade one) does
#: not depend on the machine's load.
FACTOR_COST = 10.0
SOLVE_COST = 0.35
ASSEMBLY_COST = 120.0


class PolishLog:
    """What the Newton polish of one minimization did (mutable tally, internal).

    ``cost`` is the polish's linear algebra and extra passes over the pair
    list (overlaps, crossings) in force-evaluation equivalents: a
    factorization costs ``FACTOR_COST * nnz / pairs + ASSEMBLY_COST``, a solve
    ``SOLVE_COST * nnz / pairs``, a pass 1; its force evaluations are counted
    in ``evals``.
    """

    def __init__(self):
        self.steps = 0
        self.solves = 0
        self.factorizations = 0
        self.evals = 0
        self.cost = 0.0
        self.outcome = "not needed"
        self.reason = ""
        self.contact_changes = 0
        self.fallbacks = 0
        self.max_solves = POLISH_MAX_SOLVES
        self.spent = False          # the solve budget ran out
        self.force_scale = 0.0      # largest contact force at the end of the last polish
        self.stopped = "not needed" # why the polishing ended (metadata["polish"]["stopped"])
        self.fmax = {}              # precision -> max|F_i| where its last polish stopped


def rattler_steps(n, pairs, rattler, forces):
    """Steps that push the touching rattlers off their overlaps, the non-rattlers held fixed.

    Rattlers have no stiffness of their own in the Hessian of the
    non-rattlers, but a step can push a grain into one (near jamming they
    rest at zero gap, often two in a row in one cage). They are moved
    together by one solve of ``(K + mu I) dx = F`` over the rattlers in the
    overlapping pairs, ``K`` the stiffness part ``k n n^T`` of those pairs
    (a pair with a non-rattler adds to the rattler's block only), ``mu =
    1e-6 max k`` keeping K invertible across the contacts: for one contact
    the step is the overlap along its normal, which a free grain gives way
    by; for two rattlers pressed together, both move.

    Returns the rattlers moved (int64 (R,)) and their steps ((2 R,), x0, y0, x1, ...).
    """
    from scipy.sparse import identity
    from scipy.sparse.linalg import spsolve

    ci, cj, bx, by, k, fm = pairs
    near = rattler[ci] | rattler[cj]
    if not np.any(near):
        return np.zeros(0, np.int64), np.zeros(0)
    ends = np.concatenate((ci[near], cj[near]))
    grains = np.unique(ends[rattler[ends]])
    block = np.full(n, -1, np.int64)
    block[grains] = np.arange(grains.size, dtype=np.int64)
    rows, cols, vals, t = hessian_triplets(block[ci[near]], block[cj[near]], bx[near], by[near], k[near], fm[near],
                                           False)
    h = csr_from_triplets(rows[:t], cols[:t], vals[:t], 2 * grains.size)
    h = (h + 1e-6 * float(np.max(k[near])) * identity(2 * grains.size, format="csr")).tocsc()
    return grains, np.asarray(spsolve(h, np.ascontiguousarray(forces[grains]).ravel()), dtype=np.float64)


def pinned_blocks(n, grains):
    """The grains that move (every one of ``grains`` but the first, which stays put: that removes the two
    translations) and the block row of each of the ``n`` grains in the reduced Hessian (-1: not in it)."""
    moving = np.ascontiguousarray(grains[1:])
    block = np.full(n, -1, np.int64)
    block[moving] = np.arange(moving.size, dtype=np.int64)
    return moving, block


def factor_hessian(bi, bj, bx, by, stiffness, fmag, n_dof):
    """Sparse LU of the stressed Hessian of these contacts (block rows ``bi``, ``bj``; see
    :func:`granograph._kernels.hessian.hessian_triplets`), or None when it is exactly singular."""
    from scipy.sparse.linalg import splu

    rows, cols, vals, t = hessian_triplets(bi, bj, bx, by, stiffness, fmag, True)
    h = csr_from_triplets(rows[:t], cols[:t], vals[:t], n_dof)
    try:
        # symmetric mode (no pivoting: H is positive definite at a stable minimum) with a minimum
        # degree ordering of H + H^T: less fill and time than COLAMD (measured: docs/generate.md, "The Newton polish")
        return splu(h.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError:
        # exactly singular: a floppy mode besides the translations
        return None


def newton_polish(pos, lo, radii, system, goal, log):
    """Newton steps on kernel-frame positions, in place; whether ``max|F_i| <= max(tol <|f|>, atol)``.

    ``system = (lx, ly, potential code, skin)`` (:meth:`MinimizerSettings.kernel_system`), ``goal = (tol, atol,
    floor)`` with ``floor`` the float64 floor of the net force (:func:`default_atol`), ``log`` the
    :class:`PolishLog` of the minimization.

    Each step solves ``H dx = F`` on the non-rattlers of the current contact
    set (the Hessian of :mod:`granograph.hessian`; rattlers and their
    contacts out, their forces on the others kept), with the first
    non-rattler held fixed: that removes the two translations, the only
    zero modes of a jammed packing, so the reduced matrix is non-singular
    and a sparse LU (``scipy.sparse.linalg.splu`` in symmetric mode, minimum
    degree ordering) solves it. Rattlers that overlap a grain step off it
    (:func:`rattler_steps`). The factorization
    is reused for the next step (a chord step: the positions move by
    ~|F| / k, the matrix by as little) until a step falls short of a 4-fold
    reduction of ``max|F_i|`` or the contact set changes; then it is rebuilt.

    A step is taken only when ``max|F_i|`` falls (full step, else a half or
    a quarter of it) and no grain moves more than half the skin. Near
    jamming, gaps of ~1e-9 sit beside the contacts and a full step along a
    soft mode closes them: when no shortened step helps, the step stops
    where the first pair starts or stops touching (the energy is piecewise
    quadratic; an active-set step), which may raise ``max|F_i|`` up to
    two-fold while the new contact takes its load. A failed step with a
    fresh factorization ends the polish (False, the positions of the last
    accepted step), and so do :data:`FLOOR_STALL_STEPS` accepted steps in a
    row that fail to halve ``max|F_i|`` within :data:`FLOOR_MARGIN` of the
    round-off floor (``floor``, the float64 floor, for float64 positions;
    :func:`dd_force_floor` for double-double ones), :data:`NEWTON_MAX_STEPS`
    steps, and the minimization's solve budget (``log.max_solves``).

    ``lo``: None for float64 positions, else the (N, 2) low parts of
    double-double positions ``pos + lo`` (forces from ``list_forces`` with ``pos_lo``,
    steps added error-free); the Hessian is formed from ``pos`` alone, which
    only slows the convergence by its relative error, ~eps L / delta.

    Returns
    -------
    reached : bool
    fmax, fmean : float
        Largest net force and mean overlap force at the final positions.
    """
    lx, ly, code, skin = system
    tol, atol, floor = goal
    n = pos.shape[0]
    dd = lo is not None
    lo_arr = lo if dd else np.zeros((0, 2))
    if dd:
        wrap_dd_into(pos, lo, (0.0, 0.0), (lx, ly), pos, lo, np.empty((n, 2), np.int64))
    ref = np.empty_like(pos)
    # wraps pos in place; after wrap_dd_into it only moves a high part that rounded onto L (to 0, which
    # keeps hi + lo the same image)
    # the Verlet list (first, second, offx, offy, sigma), without its row starts
    verlet = build_pair_list(pos, radii, lx, ly, skin, ref)[1:]
    f = np.empty_like(pos)
    half_skin2 = 0.25 * skin * skin

    n_pairs = max(verlet[1].shape[0], 1)

    def evaluate():
        _, sum_f, nc, _ = list_forces(pos, verlet, code, f, lo)
        log.evals += 1
        return math.sqrt(float(np.max(f[:, 0] * f[:, 0] + f[:, 1] * f[:, 1]))), (sum_f / nc if nc else 0.0), nc

    fmax, fmean, nc = evaluate()
    pairs = overlapping_pairs(pos, lo_arr, radii, verlet, code)
    lu = None
    fresh = False
    steps = 0
    slow = 0  # accepted steps in a row at the round-off floor that did not halve max|F|
    while True:
        ci, cj, bx, by, k, fm = pairs
        log.force_scale = float(np.max(fm)) if fm.size else 0.0
        if nc == 0:
            log.reason = "no contacts"
            return False, fmax, fmean
        if fmax <= max(tol * fmean, atol):
            log.reason = ""
            return True, fmax, fmean
        if steps >= NEWTON_MAX_STEPS:
            log.reason = f"{NEWTON_MAX_STEPS} steps"
            return False, fmax, fmean
        if slow >= FLOOR_STALL_STEPS:
            log.reason = "no progress at the round-off floor"
            return False, fmax, fmean
        if log.solves >= log.max_solves:
            log.reason = f"solve budget ({log.max_solves})"
            log.spent = True
            return False, fmax, fmean
        if lu is None:
            rat, live = remove_rattlers(n, np.stack((ci, cj), axis=1), FRICTIONLESS_THRESHOLD)
            grains = np.flatnonzero(~rat)
            if grains.size < 2:
                log.reason = "no non-rattlers"
                return False, fmax, fmean
            moving, block = pinned_blocks(n, grains)
            lu = factor_hessian(block[ci[live]], block[cj[live]], bx[live], by[live], k[live], fm[live],
                                 2 * moving.size)
            if lu is None:
                log.cost += ASSEMBLY_COST
                log.reason = "singular Hessian"
                return False, fmax, fmean
            log.factorizations += 1
            log.cost += FACTOR_COST * lu.nnz / n_pairs + ASSEMBLY_COST
            fresh = True
        dx = lu.solve(np.ascontiguousarray(f[moving]).ravel())
        r_grains, r_dx = rattler_steps(n, pairs, rat, f)
        step_grains = np.concatenate((moving, r_grains))
        step = np.concatenate((dx, r_dx))
        log.solves += 1
        log.cost += SOLVE_COST * lu.nnz / n_pairs
        if not np.all(np.isfinite(step)):
            log.reason = "non-finite step"
        else:
            saved = (pos.copy(), lo.copy() if dd else None, f.copy())
            scales = [1.0, 0.5, 0.25] if fresh else [1.0]
            crossing = False
            f_new = None
            for scale in scales + ([None] if fresh else []):
                if scale is None:
                    # the last resort: stop where the first pair starts or stops touching
                    sblock = np.full(n, -1, np.int64)
                    sblock[step_grains] = np.arange(step_grains.size, dtype=np.int64)
                    t_cross = first_crossing(pos, radii, verlet, sblock, step, 1e-9)
                    log.cost += 1.0
                    if t_cross >= 0.25:
                        break
                    scale = t_cross * (1.0 + 1e-6)
                    crossing = True
                moved = newton_move(pos, lo_arr, step_grains, step * scale if scale != 1.0 else step, ref)
                if moved > half_skin2:
                    log.reason = "step longer than half the skin"
                else:
                    f_try, fmean_new, nc_new = evaluate()
                    # rattlers give way: a grain that moved into one pushes it off (a few sweeps, each one
                    # force evaluation; a rattler caught on three sides joins the next Hessian)
                    for _sweep in range(4):
                        if f_try < (2.0 * fmax if crossing else fmax):
                            break
                        now = overlapping_pairs(pos, lo_arr, radii, verlet, code)
                        log.cost += 1.0
                        rg, rdx = rattler_steps(n, now, rat, f)
                        if rg.size == 0:
                            break
                        moved = max(moved, newton_move(pos, lo_arr, rg, rdx, ref))
                        f_try, fmean_new, nc_new = evaluate()
                    if moved <= half_skin2 and f_try < (2.0 * fmax if crossing else fmax):
                        f_new = f_try
                        break
                    log.reason = "max|F| did not fall"
                pos[:] = saved[0]
                if dd:
                    lo[:] = saved[1]
                f[:] = saved[2]
            if f_new is not None:
                new_pairs = overlapping_pairs(pos, lo_arr, radii, verlet, code)
                log.cost += 1.0
                if not (np.array_equal(new_pairs[0], ci) and np.array_equal(new_pairs[1], cj)):
                    # a contact opened or closed: Newton goes on on the piece of the energy the step landed in
                    log.contact_changes += 1
                    lu = None
                elif not fresh and f_new > 0.25 * fmax:
                    lu = None  # the reused factorization converges too slowly: rebuild it
                pairs = new_pairs
                log.reason = ""
                at_floor = fmax <= FLOOR_MARGIN * (dd_force_floor(log.force_scale) if dd else floor)
                slow = slow + 1 if at_floor and f_new > 0.5 * fmax else 0
                fmax, fmean, nc = f_new, fmean_new, nc_new
                fresh = False
                steps += 1
                log.steps += 1
                continue
        if fresh:
            return False, fmax, fmean
        lu = None  # a reused factorization failed: try once more with the current Hessian


