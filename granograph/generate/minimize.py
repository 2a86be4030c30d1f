"""Energy minimization of a packing: :func:`relax` (FIRE 2.0) and its parameters.

The minimizer, its parameters and the stopping rule are described in
``docs/generate.md``. In short: FIRE 2.0 (Guénolé et al. 2020, semi-implicit
Euler, half step back on uphill steps) in one compiled loop, a Verlet
neighbour list rebuilt only when a grain moved more than half the skin, and
convergence on the force residual

    max_i |F_i| <= max(tol * mean contact force, atol),

not on the energy, because near jamming the energy per grain is ~1e-18 while
the forces still carry the information.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .._kernels.cells import bin_particles
from .._kernels.ddouble import wrap_dd_into
from .._kernels.fire import CONVERGED, DIVERGED, LOW_ENERGY, MAX_STEPS, STALLED, fire_minimize
from .._kernels.neighbors import wrap_in_place
from .._checks import nonnegative_number
from .._provenance import VERSION
from ..contacts import contacts
from ..errors import ConvergenceError, PrecisionWarning, ValidationError
from ..packing import Packing
from .newton import (FLOOR_MARGIN, FLOOR_STALL_STEPS, NEWTON_MAX_STEPS, POLISH_MAX_FALLBACKS, POLISH_MAX_SOLVES,
                     PolishLog, dd_force_floor, newton_polish, polish_budget)
from .settings import POLISH_SWITCH, FireParams, MinimizerSettings, default_atol, minimizer_settings

__all__ = ["FireParams", "relax", "STATUSES", "default_atol", "minimize_run", "MinimizeRun", "POLISH_SWITCH",
           "NEWTON_MAX_STEPS", "POLISH_MAX_FALLBACKS", "POLISH_MAX_SOLVES", "FLOOR_STALL_STEPS", "PRECISION_FLOOR",
           "polish_budget"]

#: Status code of a run whose polish stopped at the round-off floor of every precision it may use, above the
#: target (set by :func:`minimize_run`, never by the FIRE kernel).
PRECISION_FLOOR = 5

#: Kernel status code -> status string recorded in ``metadata["status"]``.
STATUSES = {
    CONVERGED: "converged",
    MAX_STEPS: "max_steps",
    STALLED: "stalled",
    LOW_ENERGY: "unjammed-zero-energy",
    DIVERGED: "diverged",
    PRECISION_FLOOR: "precision-floor",
}

def _spatial_order(pos, lx, ly):
    """A permutation that sorts grains by cell (unit-size cells, row-major)."""
    nx = max(1, int(lx))
    ny = max(1, int(ly))
    _, order = bin_particles(pos, lx, ly, nx, ny)
    return order


def _kernel_frame(packing: Packing):
    """Positions wrapped into [0, L) relative to the box origin, as a new array."""
    o = np.asarray(packing.box.origin)
    p = packing.box.wrap(packing.positions) - o
    L = packing.box.lengths
    p = np.where(p >= L, 0.0, np.where(p < 0.0, 0.0, p))
    return np.ascontiguousarray(p, dtype=np.float64)


def relax(packing: Packing, potential: str | None = None, *, tol: float = 1e-12, atol: float | None = None,
          max_steps: int = 1_000_000, stall_steps: int = 50_000, skin: float = 0.3,
          energy_floor: float = 1e-30, fire: FireParams = FireParams(), strict: bool = True,
          polish: bool = True, precision: str = "auto") -> Packing:
    """Minimize the pair energy of a packing to a mechanically stable state.

    FIRE 2.0 first; once the relative residual is below
    :data:`POLISH_SWITCH`, Newton steps on the sparse Hessian
    (:func:`granograph.hessian`) finish the job in a few solves, falling back
    to FIRE when a step does not lower the largest net force or changes the
    contact set. Where float64 positions cannot resolve the target (near
    jamming: ``tol * <|f|>`` below the float64 floor), the Newton steps go
    on in double-double positions and the result carries
    ``positions_lo`` (``docs/generate.md``, "Precision").

    Parameters
    ----------
    packing : Packing
        Initial state; the box must be periodic.
    potential : str, optional
        ``"soft-sphere"`` or ``"linear-spring"``; default the packing's
        recorded potential, else ``"soft-sphere"``.
    tol : float
        Relative force tolerance: stop when ``max_i |F_i| <= tol * <|f|>``
        (``<|f|>`` the mean contact force) ... (default 1e-12)
    atol : float, optional
        ... or when ``max_i |F_i| <= atol``, the absolute floor. Default
        :func:`default_atol`, the round-off level of the positions
        (``8 eps max(L) k`` for float64; the far lower double-double floor
        where the result has double-double positions). Pass 0 to use ``tol``
        only.
    max_steps : int
        FIRE step limit (status ``max_steps``).
    stall_steps : int
        Stop with status ``stalled`` when the largest net force has not
        reached a new minimum for this many steps.
    skin : float
        Verlet skin (length units); the list is rebuilt when a grain moved
        more than ``skin / 2``.
    energy_floor : float
        Energy per grain below which the packing counts as unjammed (status
        ``unjammed-zero-energy``); also when no overlap is left.
    fire : FireParams
        FIRE 2.0 parameters.
    strict : bool
        Raise :class:`ConvergenceError` for status ``max_steps`` or
        ``stalled`` (default; a diverged run always raises). With False the packing is returned and the
        status is in its metadata. Status ``precision-floor`` (the polish
        stopped at the round-off floor of every precision ``precision``
        allows, above the target) never raises: the packing is as balanced
        as that arithmetic allows, and a :class:`PrecisionWarning` says what
        was reached against the target.
    polish : bool
        Newton steps after FIRE (default True); False runs FIRE alone, in
        float64.
    precision : {"auto", "float64", "double-double"}
        ``"auto"`` (default): double-double positions only where float64
        runs out (the result is float64 otherwise): a float64 polish that
        reaches the target ends the run, one that stops at the float64
        round-off above it goes on in double-double at once; ``"float64"``:
        never (near jamming the absolute floor then limits the residual, as
        without the polish); ``"double-double"``: always. Double-double needs
        the polish. The polish has a budget (:func:`polish_budget`,
        ``docs/generate.md``, "The polish budget").

    Returns
    -------
    Packing
        Positions wrapped into the box, same grain order, radii, species and
        box, and ``positions_lo`` when double-double was used; metadata
        updated with ``potential``, ``status``, ``steps``,
        ``force_evaluations`` (of this call: FIRE's and the polish's),
        ``newton_solves``, ``force_evaluation_equivalents`` (force
        evaluations plus the polish's linear algebra in force evaluations, by
        the cost model of :mod:`granograph.generate.newton`: docs/generate.md,
        "The Newton polish"), ``precision``,
        ``residual`` (exactly ``contacts(result).residual``), ``fmax``
        (largest net force), ``energy_per_grain``, ``gamma``, ``tol``,
        ``atol``, ``minimizer`` (variant and FIRE parameters), ``polish``
        (the polish's record: ``budget`` (:func:`polish_budget`, None
        without the polish), ``newton_solves``, ``fallbacks``, ``stopped``
        (why the polishing ended), ``precision``, ``requested_precision``,
        ``fmax_float64`` / ``fmax_double_double`` (where the last polish of
        each precision stopped, None if it did not run) and
        ``float64_floor``) and ``granograph_version``.

    Warns
    -----
    PrecisionWarning
        Status ``precision-floor``: no precision allowed reaches the target.

    Raises
    ------
    ValidationError
        Bad parameters, an open box, or a box smaller than twice the
        interaction range.
    ConvergenceError
        With ``strict``, when the minimizer did not converge (its ``status``
        attribute says how it stopped).

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.Packing([[0.0, 0.0], [0.9, 0.1], [3.0, 3.0]], [0.5, 0.5, 0.5], gg.Box(6.0, 6.0))
    >>> gg.relax(pk).metadata["status"]
    'unjammed-zero-energy'
    >>> done = gg.fixed_phi(64, 0.9, rng=1)
    >>> m = done.metadata
    >>> m["minimizer"]["polish"], m["precision"], m["newton_solves"] > 0, gg.contacts(done).residual <= 1e-12
    (True, 'float64', True, True)
    """
    if not isinstance(packing, Packing):
        raise ValidationError(f"relax needs a Packing, got {type(packing).__name__}")
    settings = minimizer_settings(packing.box, packing.radii, potential or packing.potential, tol=tol, atol=atol,
                                  max_steps=max_steps, stall_steps=stall_steps, skin=skin, fire=fire, polish=polish,
                                  precision=precision)
    energy_floor = nonnegative_number("energy_floor", energy_floor)
    run = minimize_run(packing, settings, energy_stop=energy_floor * packing.n)
    result = run.packing.replace(metadata=run.metadata(packing.n))
    if strict and run.status in ("max_steps", "stalled"):
        raise run.error()
    if run.status == "precision-floor":
        warnings.warn(run.floor_message(), PrecisionWarning, stacklevel=2)
    return result


@dataclass(frozen=True)
class MinimizeRun:
    """What one :func:`minimize_run` produced (internal to the generators).

    ``packing`` is the start at the final positions (renumbered along a
    Hilbert curve when the run was asked to); ``network`` and ``fmax`` are
    those of that packing, so the convergence check holds for what is returned.
    """

    packing: Packing
    status: str
    steps: int
    force_evaluations: int
    network: object
    fmax: float
    tol: float
    atol: float
    minimizer: dict
    force_evaluation_equivalents: float = 0.0
    newton_solves: int = 0
    precision: str = "float64"
    polish: dict | None = None

    def metadata(self, n) -> dict:
        net = self.network
        return {
            "potential": net.potential,
            "status": self.status,
            "steps": self.steps,
            "force_evaluations": self.force_evaluations,
            "newton_solves": self.newton_solves,
            "force_evaluation_equivalents": self.force_evaluation_equivalents,
            "precision": self.precision,
            "residual": net.residual,
            "fmax": self.fmax,
            "energy_per_grain": net.energy / n,
            "gamma": net.gamma,
            "tol": self.tol,
            "atol": self.atol,
            "minimizer": self.minimizer,
            "polish": self.polish,
            "granograph_version": VERSION,
        }

    def floor_message(self) -> str:
        """What a ``precision-floor`` run reached, against its target and the floors of the precisions."""
        rec = self.polish or {}
        target = max(self.tol * self.network.mean_force, self.atol)
        reached = ", ".join(f"{k} {v:.3g}" for k, v in (("float64", rec.get("fmax_float64")),
                                                      ("double-double", rec.get("fmax_double_double")))
                            if v is not None)
        return (f"max |F| = {self.fmax:.3g} is above the target {target:.3g}: the polish stopped at the round-off "
                f"floor of every precision allowed (precision={rec.get('requested_precision')!r}; reached: "
                f"{reached}; float64 floor ~{rec.get('float64_floor', float('nan')):.3g}, double-double floor ~8 eps "
                f"x the largest contact force); status 'precision-floor'")

    def error(self) -> ConvergenceError:
        net = self.network
        target = max(self.tol * net.mean_force, self.atol)
        what = (f"reached max_steps = {self.minimizer['max_steps']}" if self.status == "max_steps"
                else f"stalled for {self.minimizer['stall_steps']} steps")
        return ConvergenceError(
            f"FIRE {what} with max |F| = {self.fmax:.3g} (target {target:.3g}, relative residual "
            f"{net.residual:.3g}) after {self.steps} steps", status=self.status)


def _final_forces(packing, potential):
    """The contact network of a minimized packing and its largest net force on a grain."""
    net = contacts(packing, potential)
    nf = net.net_forces()
    return net, float(np.max(np.hypot(nf[:, 0], nf[:, 1])))


def minimize_run(packing: Packing, settings: MinimizerSettings, *, energy_stop: float = 0.0,
                 renumber: bool = False) -> MinimizeRun:
    """Checked settings in, one minimization (FIRE, Newton polish, the final check) out.

    ``settings``: a :class:`~granograph.generate.settings.MinimizerSettings` (its ``atol`` resolved).
    ``energy_stop``: total energy below which the run stops with status
    ``unjammed-zero-energy`` (the jamming search uses it as an early exit).
    ``renumber``: check, and return, the packing renumbered along a Hilbert
    curve (:meth:`Packing.spatially_sorted`): the net forces are sums whose
    last bits depend on the order of the contacts, and the tolerance must hold
    in the numbering the caller gets.

    ``settings.polish``: once FIRE has brought the relative residual below
    ``settings.polish_switch``, Newton steps take over
    (:func:`~granograph.generate.newton.newton_polish`); when they
    do not reach the target FIRE goes on from where they left, at most
    :data:`POLISH_MAX_FALLBACKS` rounds and :data:`POLISH_MAX_SOLVES` solves
    in all (then FIRE alone finishes). ``settings.precision``:
    ``"auto"`` continues in double-double positions where a float64 polish
    stopped at the round-off of its positions above the target (then an
    ``atol`` at the float64 floor, at most 1.5 x :func:`default_atol`, gives
    way to the double-double floor, where ``tol > 0``: with ``tol = 0`` the
    atol is the only target and stays); ``"float64"`` never does;
    ``"double-double"`` always returns double-double positions. A polish
    that stops at the round-off floor of every precision allowed ends the
    run: converged if the caller's own ``tol`` / ``atol`` hold, else status
    ``precision-floor``. Without the polish the run is float64 FIRE alone.
    """
    if not isinstance(settings, MinimizerSettings):
        raise ValidationError(f"settings must be a MinimizerSettings, got {type(settings).__name__}")
    box = packing.box
    potential, tol, atol = settings.potential, settings.tol, settings.atol
    max_steps, stall_steps, skin = settings.max_steps, settings.stall_steps, settings.skin
    polish, precision, polish_switch = settings.polish, settings.precision, settings.polish_switch
    system = settings.kernel_system(box.lx, box.ly)
    fire = settings.fire.kernel()
    frame = _kernel_frame(packing)
    order = _spatial_order(frame, box.lx, box.ly)
    pos = np.ascontiguousarray(frame[order])
    radii = np.ascontiguousarray(packing.radii[order])
    floor64 = default_atol(box, packing.radii, potential)
    dd_allowed = polish and precision != "float64"
    # the float64 floor is no floor for double-double positions: there the default floor follows them, so that
    # the relative tolerance rules. Not with tol = 0: an atol is then the only target, and the double-double
    # floor in its place would be a goal no net force (a float64 sum) can reach.
    floor_like = atol <= 1.5 * floor64 and tol > 0.0
    atol_dd = default_atol(box, packing.radii, potential, "double-double") if floor_like else atol
    steps = evals = 0
    internal_tol = tol
    internal_atol = atol
    internal_atol_dd = atol_dd
    log = PolishLog()
    lo = None

    def fire_to(run_tol):
        nonlocal steps, evals
        stop = (run_tol, internal_atol, energy_stop, max_steps - steps, stall_steps)
        status, k_steps, k_evals = fire_minimize(pos, radii, system, stop, fire)[:3]
        steps += k_steps
        evals += k_evals
        if status == DIVERGED or not np.all(np.isfinite(pos)):
            raise ConvergenceError(
                f"FIRE diverged after {steps} steps (non-finite forces or energy: grains on top of each "
                "other, or a time step too large for the stiffness)", status=STATUSES[DIVERGED])
        return status

    def polish_here(goal_atol):
        """Newton in float64, then in double-double where float64 stopped at its round-off.

        Returns whether the goal was reached, the low parts (None: float64) and whether the polish stopped
        at the round-off floor of every precision it may use (then neither FIRE nor another round helps).
        """
        lo = None
        reached, fmax_n, fmean_n = newton_polish(pos, None, radii, system, (internal_tol, goal_atol, floor64), log)
        log.fmax["float64"] = fmax_n
        log.outcome = "reached" if reached else "stopped"
        log.stopped = "reached" if reached else f"float64: {log.reason}"
        at_floor = fmax_n <= FLOOR_MARGIN * floor64
        floor_hit = False
        if log.spent:
            return reached, lo, False
        if dd_allowed and ((not reached and at_floor) or precision == "double-double"):
            lo = np.zeros_like(pos)
            saved = pos.copy()
            reached_dd, fmax_dd, _ = newton_polish(pos, lo, radii, system, (internal_tol, goal_atol, floor64), log)
            log.fmax["double-double"] = fmax_dd
            dd_floor_hit = (not reached_dd and not log.spent
                            and fmax_dd <= FLOOR_MARGIN * dd_force_floor(log.force_scale))
            if reached_dd or precision == "double-double":
                reached = reached_dd
                log.outcome = "reached in double-double" if reached_dd else "stopped in double-double"
                log.stopped = "reached in double-double" if reached_dd else f"double-double: {log.reason}"
                floor_hit = dd_floor_hit
            else:
                # double-double did not get there either: at the floor of its net forces (no precision reaches
                # the goal) or because the contact set changed at its scale. Its positions are kept only where
                # they are better balanced and float64 misses the caller's own target.
                floor_hit = dd_floor_hit
                log.stopped = ("double-double floor" if dd_floor_hit else f"double-double: {log.reason}")
                if dd_floor_hit and fmax_dd < fmax_n and fmax_n > max(internal_tol * fmean_n, internal_atol):
                    log.outcome = "stopped in double-double"
                else:
                    pos[:] = saved
                    lo = None
        elif not reached and at_floor and not dd_allowed:
            # float64 is the only precision allowed and it stopped at its round-off
            floor_hit = True
            log.stopped = "float64 floor"
        return reached, lo, floor_hit

    floor_stop = False
    for _attempt in range(4):
        lo = None
        if not polish:
            status = fire_to(internal_tol)
        else:
            # FIRE to the switch, Newton from there; where Newton stops short, FIRE 100 times further and
            # Newton again, down to FIRE's own stopping rule (and Newton once more, for double-double). The
            # rounds stop at once where the polish stopped at the round-off floor of every precision it may
            # use, and they have a budget (POLISH_MAX_FALLBACKS rounds, POLISH_MAX_SOLVES solves): when it is
            # spent FIRE alone finishes.
            run_tol = max(internal_tol, polish_switch)
            while True:
                status = fire_to(run_tol)
                if status != CONVERGED:
                    break
                if log.spent:
                    reached, lo, floor_hit = False, None, False
                else:
                    reached, lo, floor_hit = polish_here(internal_atol_dd if dd_allowed else internal_atol)
                if reached:
                    break
                if floor_hit:
                    floor_stop = True
                    break
                if run_tol <= internal_tol:
                    log.outcome = "FIRE"
                    break
                if log.spent or log.fallbacks >= POLISH_MAX_FALLBACKS:
                    # the budget is spent: FIRE alone, to its own stopping rule
                    log.stopped = ("solve budget" if log.spent else "fallback budget") + f" ({log.stopped})"
                    status = fire_to(internal_tol)
                    # FIRE moves the float64 parts: "double-double" still returns double-double positions
                    lo = np.zeros_like(pos) if precision == "double-double" else None
                    log.outcome = "FIRE"
                    break
                log.fallbacks += 1
                run_tol = max(run_tol * 1e-2, internal_tol)
            if lo is None:
                wrap_in_place(pos, box.lx, box.ly)
            else:
                wrap_dd_into(pos, lo, (0.0, 0.0), (box.lx, box.ly), pos, lo, np.empty(pos.shape, np.int64))
        out = np.empty_like(pos)
        out[order] = pos
        out += np.asarray(box.origin)
        if lo is not None:
            out_lo = np.empty_like(lo)
            out_lo[order] = lo
            final = packing.replace(positions=out, positions_lo=out_lo)
        else:
            final = packing.replace(positions=out, positions_lo=None)
        if renumber:
            final = final.spatially_sorted()[0]
        net, fmax_true = _final_forces(final, potential)
        applied = atol_dd if lo is not None else atol
        if status != CONVERGED or fmax_true <= max(tol * net.mean_force, applied):
            break
        if floor_stop:
            # no precision reaches the goal: the caller's own atol may still hold (where double-double's
            # floor stood in for it), else the run ends here, at the floor, without retries
            if fmax_true <= max(tol * net.mean_force, atol):
                applied = atol
            else:
                status = PRECISION_FLOOR
            break
        # the kernel's mean force counts every overlap (rattlers too), and its net forces are sums in
        # another order (last bits differ near the absolute floor): tighten both and go on
        internal_tol *= 0.5
        internal_atol *= 0.5
        internal_atol_dd *= 0.5
        if steps >= max_steps:
            status = MAX_STEPS
            break
    else:
        # converged in the kernel's eyes four times, never in the check: no better minimum within reach
        status = STALLED
    if not (floor_stop and status == CONVERGED):
        applied = atol_dd if lo is not None else atol
    record = {"method": "FIRE 2.0 (semi-implicit Euler, half step back)", "skin": skin,
                "max_steps": max_steps, "stall_steps": stall_steps, **settings.fire.to_dict(),
                "polish": polish, "polish_switch": polish_switch if polish else None,
                "newton_steps": log.steps, "newton_solves": log.solves,
                "newton_factorizations": log.factorizations, "newton_force_evaluations": log.evals,
                "newton_outcome": log.outcome if polish else "off",
                "newton_stop_reason": log.reason if polish else "",
                "newton_contact_changes": log.contact_changes,
                "newton_fallbacks": log.fallbacks,
                "precision": final.precision}
    polish_record = {"budget": polish_budget() if polish else None, "newton_solves": log.solves,
                     "fallbacks": log.fallbacks, "stopped": log.stopped if polish else "off",
                     "precision": final.precision, "requested_precision": precision,
                     "fmax_float64": log.fmax.get("float64"), "fmax_double_double": log.fmax.get("double-double"),
                     "float64_floor": floor64}
    total = evals + log.evals
    equivalents = total + log.cost
    return MinimizeRun(packing=final, status=STATUSES[int(status)], steps=int(steps), force_evaluations=int(total),
                       network=net, fmax=fmax_true, tol=tol, atol=applied, minimizer=record,
                       force_evaluation_equivalents=float(equivalents), newton_solves=int(log.solves),
                       precision=final.precision, polish=polish_record)
