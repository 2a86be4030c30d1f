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

import math
import warnings
from dataclasses import asdict, dataclass

import numpy as np

from .._kernels.cells import bin_particles
from .._provenance import VERSION
from .._kernels.ddouble import wrap_dd_into
from .._kernels.fire import CONVERGED, DIVERGED, LOW_ENERGY, MAX_STEPS, STALLED, fire_minimize, newton_move
from .._kernels.forces import list_forces
from .._kernels.hessian import first_crossing, hessian_triplets, overlapping_pairs
from .._kernels.neighbors import build_pair_list, wrap_in_place
from .._kernels.rattlers import remove_rattlers
from ..contacts import FRICTIONLESS_THRESHOLD, contacts
from ..errors import ConvergenceError, PrecisionWarning, ValidationError
from ..hessian import csr_from_triplets
from ..packing import PRECISIONS, Packing
from ..potentials import DEFAULT_POTENTIAL, potential_code

__all__ = ["FireParams", "relax", "STATUSES", "default_atol", "check_settings", "minimize_run", "POLISH_SWITCH",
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

_EPS = np.finfo(np.float64).eps

#: Relative residual ``max_i |F_i| / <|f|>`` below which :func:`relax` hands over from FIRE to Newton
#: steps (chosen by measurement: docs/generate.md, "The Newton polish").
POLISH_SWITCH = 1e-5
#: Newton steps one polish may take before it gives up and hands back to FIRE (near jamming a polish
#: can cross a few dozen contact changes, each a step).
NEWTON_MAX_STEPS = 50
#: A float64 polish that stops within this many float64 floors (:func:`default_atol`) stopped at the
#: round-off of its positions: the double-double continuation takes over there. A double-double polish that
#: stops within this many of its own floor (:func:`_dd_force_floor`) stopped at the round-off of its net forces.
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
#: Precisions :func:`relax` accepts: "auto" (double-double only where float64 runs out) or one of PRECISIONS.
PRECISION_CHOICES = ("auto",) + PRECISIONS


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


def _dd_force_floor(force_scale):
    """Round-off floor of a net force of double-double positions: 8 eps x the largest contact force.

    The positions resolve overlaps to ~eps^2 L, but a net force is a float64 sum of a grain's contact
    forces, each rounded to eps of its size.
    """
    return 8.0 * _EPS * force_scale


@dataclass(frozen=True)
class FireParams:
    """Parameters of FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584, 2020).

    Time in units where masses are 1 and the contact stiffness is O(1)
    (``linear-spring``: k = 1; ``soft-sphere``: k = 1 / sigma_ij^2). The
    defaults are the ones the LAMMPS peer run uses (``min_style fire`` with
    ``dt 0.1 tmax 4 tmin 0.02 delaystep 20 dtgrow 1.1 dtshrink 0.5 alpha0
    0.25 alphashrink 0.99 dmax 0.1 halfstepback yes initialdelay yes``).

    Parameters
    ----------
    dt_start : float
        Initial time step (0.1).
    dt_max : float
        Largest time step (0.4, i.e. ``tmax = 4`` times ``dt_start``).
    dt_min : float
        Smallest time step (0.002, i.e. ``tmin = 0.02`` times ``dt_start``).
    n_delay : int
        Downhill steps before dt may grow and alpha shrink (20).
    f_inc : float
        Growth factor of dt (1.1).
    f_dec : float
        Shrink factor of dt on an uphill step (0.5).
    alpha_start : float
        Initial and reset velocity-mixing parameter (0.25).
    f_alpha : float
        Shrink factor of alpha (0.99).
    max_move : float
        Largest velocity component times dt, per step (0.1; LAMMPS ``dmax``).
    initial_delay : bool
        Do not shrink dt during the first ``n_delay`` steps (True).
    """

    dt_start: float = 0.1
    dt_max: float = 0.4
    dt_min: float = 0.002
    n_delay: int = 20
    f_inc: float = 1.1
    f_dec: float = 0.5
    alpha_start: float = 0.25
    f_alpha: float = 0.99
    max_move: float = 0.1
    initial_delay: bool = True

    def __post_init__(self):
        for name in ("dt_start", "dt_max", "dt_min", "f_inc", "max_move"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValidationError(f"FireParams.{name} must be finite and > 0, got {v!r}")
        if not self.dt_min <= self.dt_start <= self.dt_max:
            raise ValidationError(f"FireParams needs dt_min <= dt_start <= dt_max, got "
                                  f"{self.dt_min}, {self.dt_start}, {self.dt_max}")
        if self.f_inc < 1.0:
            raise ValidationError(f"FireParams.f_inc must be >= 1, got {self.f_inc}")
        for name in ("f_dec", "f_alpha", "alpha_start"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 < v < 1.0):
                raise ValidationError(f"FireParams.{name} must be in (0, 1), got {v!r}")
        if not (isinstance(self.n_delay, (int, np.integer)) and self.n_delay >= 0):
            raise ValidationError(f"FireParams.n_delay must be an integer >= 0, got {self.n_delay!r}")

    def to_dict(self) -> dict:
        """JSON-able parameters (recorded in ``metadata["minimizer"]``)."""
        return asdict(self)


def default_atol(box, radii, potential: str | None, precision: str = "float64") -> float:
    """Absolute force floor: 8 * u * max(lx, ly) * largest contact stiffness.

    Positions are numbers of size up to L, so a grain can only be placed to
    within u * L; the net force then cannot be resolved below about
    (stiffness) * u * L. The factor 8 leaves room for the several contacts
    of a grain. ``u`` is the unit round-off of the positions: ``eps`` for
    float64 (this is the one definition of the float64 floor), ``eps^2`` for
    double-double positions (``precision="double-double"``; their net forces
    are float64 sums, so in practice they stop at ``tol * <|f|>`` long before).

    Examples
    --------
    >>> import granograph as gg
    >>> from granograph.generate.minimize import default_atol
    >>> f64 = default_atol(gg.Box(10.0, 10.0), [0.5], "linear-spring")
    >>> dd = default_atol(gg.Box(10.0, 10.0), [0.5], "linear-spring", "double-double")
    >>> bool(f64 == 8 * 2.0 ** -52 * 10), bool(dd < 1e-28)
    (True, True)
    """
    if precision not in PRECISIONS:
        raise ValidationError(f"precision must be one of {', '.join(PRECISIONS)}; got {precision!r}")
    stiffness = 1.0
    if potential_code(potential) == 0:
        stiffness = 1.0 / (2.0 * float(np.min(radii))) ** 2
    u = _EPS if precision == "float64" else _EPS * _EPS
    return 8.0 * u * max(box.lx, box.ly) * stiffness


def _check_positive(name, value, integer=False):
    if integer:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
            raise ValidationError(f"{name} must be a positive integer, got {value!r}")
        return int(value)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0:
        raise ValidationError(f"{name} must be finite and >= 0, got {value!r}")
    return v


def _positive_number(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(v) or v <= 0:
        raise ValidationError(f"{name} must be finite and > 0, got {value!r}")
    return v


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
        evaluations plus the polish's linear algebra at its measured cost in
        force evaluations), ``precision``,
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
    potential, tol, atol, max_steps, stall_steps, skin = check_settings(
        packing.box, packing.radii, potential or packing.potential, tol, atol, max_steps, stall_steps, skin)
    energy_floor = _check_positive("energy_floor", energy_floor)
    if precision != "auto" and not polish and _check_precision(precision) == "double-double":
        raise ValidationError("precision='double-double' needs polish=True (the double-double steps are Newton steps)")
    run = minimize_run(packing, potential, tol, atol, max_steps, stall_steps, skin, energy_floor * packing.n, fire,
                       polish=polish, precision=precision)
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
    settings: dict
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
            "minimizer": self.settings,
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
        what = (f"reached max_steps = {self.settings['max_steps']}" if self.status == "max_steps"
                else f"stalled for {self.settings['stall_steps']} steps")
        return ConvergenceError(
            f"FIRE {what} with max |F| = {self.fmax:.3g} (target {target:.3g}, relative residual "
            f"{net.residual:.3g}) after {self.steps} steps", status=self.status)


def _final_forces(packing, potential):
    """The contact network of a minimized packing and its largest net force on a grain."""
    net = contacts(packing, potential)
    nf = net.net_forces()
    return net, float(np.max(np.hypot(nf[:, 0], nf[:, 1])))


def check_settings(box, radii, potential, tol, atol, max_steps, stall_steps, skin):
    """Validate and normalise the minimizer settings; returns them (atol resolved).

    Raises
    ------
    ValidationError
        Bad values, an open box, or a box smaller than twice the interaction
        range plus skin.
    """
    if not box.periodic:
        raise ValidationError("the minimizer needs a periodic box (open boxes have no confining walls)")
    potential = potential or DEFAULT_POTENTIAL
    potential_code(potential)
    tol = _check_positive("tol", tol)
    atol = default_atol(box, radii, potential) if atol is None else _check_positive("atol", atol)
    if tol == 0.0 and atol == 0.0:
        raise ValidationError("tol and atol cannot both be 0")
    max_steps = _check_positive("max_steps", max_steps, integer=True)
    stall_steps = _check_positive("stall_steps", stall_steps, integer=True)
    skin = _check_positive("skin", skin)
    if skin == 0.0:
        raise ValidationError("skin must be > 0")
    reach = 2.0 * float(np.max(radii)) + skin
    if box.lx < 2.0 * reach or box.ly < 2.0 * reach:
        raise ValidationError(
            f"box {box.lx:g} x {box.ly:g} is smaller than twice the interaction range plus skin ({reach:g}); "
            "use more grains or a smaller skin")
    return potential, tol, atol, max_steps, stall_steps, skin


#: Cost of a sparse LU factorization of the Hessian in force evaluations, per LU non-zero per listed
#: pair (``lu.nnz / n_pairs``), and of a forward/back solve; plus a fixed part for the assembly. Measured
#: (one core, docs/generate.md, "The Newton polish"): factor / force evaluation = 5.7-10.2 x nnz / pairs
#: and solve = 0.29-0.34 x at N = 1024 and 4096, the assembly (overlaps, rattlers, triplets, CSR) 120
#: evaluations at N = 1024; the upper ends are used. A model, not a clock, so that
#: the metadata of a packing (and its equality with a remade one) does not depend on the machine's load.
FACTOR_COST = 10.0
SOLVE_COST = 0.35
ASSEMBLY_COST = 120.0


class _PolishLog:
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


def _rattler_steps(n, pairs, rattler, forces):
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


def _pinned_blocks(n, grains):
    """The grains that move (every one of ``grains`` but the first, which stays put: that removes the two
    translations) and the block row of each of the ``n`` grains in the reduced Hessian (-1: not in it)."""
    moving = np.ascontiguousarray(grains[1:])
    block = np.full(n, -1, np.int64)
    block[moving] = np.arange(moving.size, dtype=np.int64)
    return moving, block


def _factor_hessian(bi, bj, bx, by, stiffness, fmag, n_dof):
    """Sparse LU of the stressed Hessian of these contacts (block rows ``bi``, ``bj``; see
    :func:`granograph._kernels.hessian.hessian_triplets`), or None when it is exactly singular."""
    from scipy.sparse.linalg import splu

    rows, cols, vals, t = hessian_triplets(bi, bj, bx, by, stiffness, fmag, True)
    h = csr_from_triplets(rows[:t], cols[:t], vals[:t], n_dof)
    try:
        # symmetric mode (no pivoting: H is positive definite at a stable minimum) with a minimum
        # degree ordering of H + H^T: measured at N = 4096, half the fill and time of COLAMD
        return splu(h.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError:
        # exactly singular: a floppy mode besides the translations
        return None


def _newton(pos, lo, radii, lx, ly, code, skin, tol, atol, log, floor=0.0):
    """Newton steps on kernel-frame positions, in place; whether ``max|F_i| <= max(tol <|f|>, atol)``.

    Each step solves ``H dx = F`` on the non-rattlers of the current contact
    set (the Hessian of :mod:`granograph.hessian`; rattlers and their
    contacts out, their forces on the others kept), with the first
    non-rattler held fixed: that removes the two translations, the only
    zero modes of a jammed packing, so the reduced matrix is non-singular
    and a sparse LU (``scipy.sparse.linalg.splu`` in symmetric mode, minimum
    degree ordering) solves it. Rattlers that overlap a grain step off it
    (:func:`_rattler_steps`). The factorization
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
    :func:`_dd_force_floor` for double-double ones), :data:`NEWTON_MAX_STEPS`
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
    n = pos.shape[0]
    dd = lo is not None
    lo_arr = lo if dd else np.zeros((0, 2))
    if dd:
        wrap_dd_into(pos, lo, 0.0, 0.0, lx, ly, pos, lo, np.empty((n, 2), np.int64))
    ref = np.empty_like(pos)
    # wraps pos in place; after wrap_dd_into it only moves a high part that rounded onto L (to 0, which
    # keeps hi + lo the same image)
    _, first, second, offx, offy, sigma = build_pair_list(pos, radii, lx, ly, skin, ref)
    f = np.empty_like(pos)
    half_skin2 = 0.25 * skin * skin

    n_pairs = max(second.shape[0], 1)

    def evaluate():
        _, sum_f, nc, _ = list_forces(pos, sigma, first, second, offx, offy, code, f, lo)
        log.evals += 1
        return math.sqrt(float(np.max(f[:, 0] * f[:, 0] + f[:, 1] * f[:, 1]))), (sum_f / nc if nc else 0.0), nc

    fmax, fmean, nc = evaluate()
    pairs = overlapping_pairs(pos, lo_arr, radii, first, second, offx, offy, code)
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
            moving, block = _pinned_blocks(n, grains)
            lu = _factor_hessian(block[ci[live]], block[cj[live]], bx[live], by[live], k[live], fm[live],
                                 2 * moving.size)
            if lu is None:
                log.cost += ASSEMBLY_COST
                log.reason = "singular Hessian"
                return False, fmax, fmean
            log.factorizations += 1
            log.cost += FACTOR_COST * lu.nnz / n_pairs + ASSEMBLY_COST
            fresh = True
        dx = lu.solve(np.ascontiguousarray(f[moving]).ravel())
        r_grains, r_dx = _rattler_steps(n, pairs, rat, f)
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
                    t_cross = first_crossing(pos, radii, first, second, offx, offy, sblock, step, 1e-9)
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
                        now = overlapping_pairs(pos, lo_arr, radii, first, second, offx, offy, code)
                        log.cost += 1.0
                        rg, rdx = _rattler_steps(n, now, rat, f)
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
                new_pairs = overlapping_pairs(pos, lo_arr, radii, first, second, offx, offy, code)
                log.cost += 1.0
                if not (np.array_equal(new_pairs[0], ci) and np.array_equal(new_pairs[1], cj)):
                    # a contact opened or closed: Newton goes on on the piece of the energy the step landed in
                    log.contact_changes += 1
                    lu = None
                elif not fresh and f_new > 0.25 * fmax:
                    lu = None  # the reused factorization converges too slowly: rebuild it
                pairs = new_pairs
                log.reason = ""
                at_floor = fmax <= FLOOR_MARGIN * (_dd_force_floor(log.force_scale) if dd else floor)
                slow = slow + 1 if at_floor and f_new > 0.5 * fmax else 0
                fmax, fmean, nc = f_new, fmean_new, nc_new
                fresh = False
                steps += 1
                log.steps += 1
                continue
        if fresh:
            return False, fmax, fmean
        lu = None  # a reused factorization failed: try once more with the current Hessian


def _check_precision(precision):
    if precision not in PRECISION_CHOICES:
        raise ValidationError(f"precision must be one of {', '.join(PRECISION_CHOICES)}; got {precision!r}")
    return precision


def minimize_run(packing, potential, tol, atol, max_steps, stall_steps, skin, energy_stop, fire,
                 renumber=False, *, polish=True, precision="auto", polish_switch=POLISH_SWITCH) -> MinimizeRun:
    """Validated parameters in, one minimization (FIRE, Newton polish, the final check) out.

    ``energy_stop``: total energy below which the run stops with status
    ``unjammed-zero-energy`` (the jamming search uses it as an early exit).
    ``renumber``: check, and return, the packing renumbered along a Hilbert
    curve (:meth:`Packing.spatially_sorted`): the net forces are sums whose
    last bits depend on the order of the contacts, and the tolerance must hold
    in the numbering the caller gets.

    ``polish``: once FIRE has brought the relative residual below
    ``polish_switch``, Newton steps take over (:func:`_newton`); when they
    do not reach the target FIRE goes on from where they left, at most
    :data:`POLISH_MAX_FALLBACKS` rounds and :data:`POLISH_MAX_SOLVES` solves
    in all (then FIRE alone finishes). ``precision``:
    ``"auto"`` continues in double-double positions where a float64 polish
    stopped at the round-off of its positions above the target (then an
    ``atol`` at the float64 floor, at most 1.5 x :func:`default_atol`, gives
    way to the double-double floor, where ``tol > 0``: with ``tol = 0`` the
    atol is the only target and stays); ``"float64"`` never does;
    ``"double-double"`` always returns double-double positions. A polish
    that stops at the round-off floor of every precision allowed ends the
    run: converged if the caller's own ``tol`` / ``atol`` hold, else status
    ``precision-floor``. Without
    ``polish`` the run is float64 FIRE alone, as before the polish existed.
    """
    box = packing.box
    code = potential_code(potential)
    precision = _check_precision(precision)
    if not isinstance(fire, FireParams):
        raise ValidationError(f"fire must be a FireParams, got {type(fire).__name__}")
    polish = bool(polish)
    polish_switch = _check_positive("polish_switch", polish_switch)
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
    p = fire
    steps = evals = 0
    internal_tol = tol
    internal_atol = atol
    internal_atol_dd = atol_dd
    log = _PolishLog()
    lo = None

    def fire_to(run_tol):
        nonlocal steps, evals
        status, k_steps, k_evals = fire_minimize(
            pos, radii, box.lx, box.ly, code, skin, run_tol, internal_atol, energy_stop, max_steps - steps,
            stall_steps, p.dt_start, p.dt_max, p.dt_min, p.n_delay, p.f_inc, p.f_dec, p.alpha_start,
            p.f_alpha, p.max_move, p.initial_delay)[:3]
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
        reached, fmax_n, fmean_n = _newton(pos, None, radii, box.lx, box.ly, code, skin, internal_tol, goal_atol,
                                           log, floor64)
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
            reached_dd, fmax_dd, _ = _newton(pos, lo, radii, box.lx, box.ly, code, skin, internal_tol, goal_atol,
                                             log, floor64)
            log.fmax["double-double"] = fmax_dd
            dd_floor_hit = (not reached_dd and not log.spent
                            and fmax_dd <= FLOOR_MARGIN * _dd_force_floor(log.force_scale))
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
                wrap_dd_into(pos, lo, 0.0, 0.0, box.lx, box.ly, pos, lo, np.empty(pos.shape, np.int64))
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
    settings = {"method": "FIRE 2.0 (semi-implicit Euler, half step back)", "skin": skin,
                "max_steps": max_steps, "stall_steps": stall_steps, **p.to_dict(),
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
    return MinimizeRun(final, STATUSES[int(status)], int(steps), int(total), net, fmax_true, tol, applied,
                       settings, float(equivalents), int(log.solves), final.precision, polish_record)
