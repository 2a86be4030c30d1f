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
from dataclasses import asdict, dataclass

import numpy as np

from .._kernels.cells import bin_particles
from .._kernels.fire import CONVERGED, DIVERGED, LOW_ENERGY, MAX_STEPS, STALLED, fire_minimize
from ..contacts import contacts
from ..errors import ConvergenceError, ValidationError
from ..packing import Packing
from ..potentials import DEFAULT_POTENTIAL, potential_code

__all__ = ["FireParams", "relax", "STATUSES", "default_atol", "check_settings", "minimize_run"]

#: Kernel status code -> status string recorded in ``metadata["status"]``.
STATUSES = {
    CONVERGED: "converged",
    MAX_STEPS: "max_steps",
    STALLED: "stalled",
    LOW_ENERGY: "unjammed-zero-energy",
    DIVERGED: "diverged",
}

_EPS = np.finfo(np.float64).eps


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


def default_atol(box, radii, potential: str | None) -> float:
    """Absolute force floor: 8 * eps * max(lx, ly) * largest contact stiffness.

    Positions are float64 numbers of size up to L, so a grain can only be
    placed to within eps * L; the net force then cannot be resolved below
    about (stiffness) * eps * L. The factor 8 leaves room for the several
    contacts of a grain.
    """
    stiffness = 1.0
    if potential_code(potential) == 0:
        stiffness = 1.0 / (2.0 * float(np.min(radii))) ** 2
    return 8.0 * _EPS * max(box.lx, box.ly) * stiffness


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
          energy_floor: float = 1e-30, fire: FireParams = FireParams(), strict: bool = True) -> Packing:
    """Minimize the pair energy of a packing to a mechanically stable state.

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
        (``8 eps max(L) k``): near jamming the relative tolerance alone is
        below what float64 positions can resolve. Pass 0 to use ``tol`` only.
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
        status is in its metadata.

    Returns
    -------
    Packing
        Positions wrapped into the box, same grain order, radii, species and
        box; metadata updated with ``potential``, ``status``, ``steps``,
        ``force_evaluations`` (of this call),
        ``residual`` (exactly ``contacts(result).residual``), ``fmax``
        (largest net force), ``energy_per_grain``, ``gamma``, ``tol``,
        ``atol``, ``minimizer`` (variant and FIRE parameters) and
        ``granograph_version``.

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
    """
    if not isinstance(packing, Packing):
        raise ValidationError(f"relax needs a Packing, got {type(packing).__name__}")
    potential, tol, atol, max_steps, stall_steps, skin = check_settings(
        packing.box, packing.radii, potential or packing.potential, tol, atol, max_steps, stall_steps, skin)
    energy_floor = _check_positive("energy_floor", energy_floor)
    run = minimize_run(packing, potential, tol, atol, max_steps, stall_steps, skin, energy_floor * packing.n, fire)
    result = run.packing.replace(metadata=run.metadata(packing.n))
    if strict and run.status in ("max_steps", "stalled"):
        raise run.error()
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

    def metadata(self, n) -> dict:
        from .. import __version__

        net = self.network
        return {
            "potential": net.potential,
            "status": self.status,
            "steps": self.steps,
            "force_evaluations": self.force_evaluations,
            "residual": net.residual,
            "fmax": self.fmax,
            "energy_per_grain": net.energy / n,
            "gamma": net.gamma,
            "tol": self.tol,
            "atol": self.atol,
            "minimizer": self.settings,
            "granograph_version": __version__,
        }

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


def minimize_run(packing, potential, tol, atol, max_steps, stall_steps, skin, energy_stop, fire,
                 renumber=False) -> MinimizeRun:
    """Validated parameters in, one FIRE minimization (with the final check) out.

    ``energy_stop``: total energy below which the run stops with status
    ``unjammed-zero-energy`` (the jamming search uses it as an early exit).
    ``renumber``: check, and return, the packing renumbered along a Hilbert
    curve (:meth:`Packing.spatially_sorted`): the net forces are sums whose
    last bits depend on the order of the contacts, and the tolerance must hold
    in the numbering the caller gets.
    """
    box = packing.box
    code = potential_code(potential)
    frame = _kernel_frame(packing)
    order = _spatial_order(frame, box.lx, box.ly)
    pos = np.ascontiguousarray(frame[order])
    radii = np.ascontiguousarray(packing.radii[order])
    if not isinstance(fire, FireParams):
        raise ValidationError(f"fire must be a FireParams, got {type(fire).__name__}")
    p = fire
    steps = evals = 0
    internal_tol = tol
    internal_atol = atol
    for _attempt in range(4):
        status, k_steps, k_evals = fire_minimize(
            pos, radii, box.lx, box.ly, code, skin, internal_tol, internal_atol, energy_stop, max_steps - steps,
            stall_steps, p.dt_start, p.dt_max, p.dt_min, p.n_delay, p.f_inc, p.f_dec, p.alpha_start,
            p.f_alpha, p.max_move, p.initial_delay)[:3]
        steps += k_steps
        evals += k_evals
        if status == DIVERGED or not np.all(np.isfinite(pos)):
            raise ConvergenceError(
                f"FIRE diverged after {steps} steps (non-finite forces or energy: grains on top of each "
                "other, or a time step too large for the stiffness)", status=STATUSES[DIVERGED])
        out = np.empty_like(pos)
        out[order] = pos
        out += np.asarray(box.origin)
        final = packing.replace(positions=out)
        if renumber:
            final = final.spatially_sorted()[0]
        net, fmax_true = _final_forces(final, potential)
        if status != CONVERGED or fmax_true <= max(tol * net.mean_force, atol):
            break
        # the kernel's mean force counts every overlap (rattlers too), and its net forces are sums in
        # another order (last bits differ near the absolute floor): tighten both and go on
        internal_tol *= 0.5
        internal_atol *= 0.5
        if steps >= max_steps:
            status = MAX_STEPS
            break
    else:
        # converged in the kernel's eyes four times, never in the check: no better minimum within reach
        status = STALLED
    settings = {"method": "FIRE 2.0 (semi-implicit Euler, half step back)", "skin": skin,
                "max_steps": max_steps, "stall_steps": stall_steps, **p.to_dict()}
    return MinimizeRun(final, STATUSES[int(status)], int(steps), int(evals), net, fmax_true, tol, atol, settings)
