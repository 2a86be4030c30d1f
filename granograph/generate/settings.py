"""The settings of the generators, as frozen records validated once at the public entry.

- :class:`FireParams`: the FIRE 2.0 parameters;
- :class:`MinimizerSettings`: one minimization (potential, stopping rule, limits, FIRE, the Newton polish and
  its precision), built by :func:`minimizer_settings` for a box;
- :class:`SearchSettings`: the jamming search of :func:`granograph.jam` (target, window, limits, restarts),
  built by :func:`search_settings`.

:func:`granograph.relax`, :func:`granograph.fixed_phi` and :func:`granograph.jam` build these from their
keyword arguments and pass them down by name; the compiled kernels get plain tuples from them
(:meth:`MinimizerSettings.kernel_system`, :meth:`MinimizerSettings.kernel_stop`, :meth:`FireParams.kernel`).
A new setting is a field here, its check in ``__post_init__``, and the one place that uses it.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass

import numpy as np

from .._checks import integer, nonnegative_number, one_of, positive_int, positive_number
from ..errors import ValidationError
from ..packing import PRECISIONS
from ..potentials import DEFAULT_POTENTIAL, potential_code

__all__ = ["FireParams", "MinimizerSettings", "SearchSettings", "minimizer_settings", "search_settings",
           "default_atol", "POLISH_SWITCH", "PRECISION_CHOICES", "NUMBERINGS", "MAX_RESTARTS",
           "ContactLaw", "FrictionalSettings", "FrictionalSearch"]

_EPS = np.finfo(np.float64).eps

#: Relative residual ``max_i |F_i| / <|f|>`` below which :func:`relax` hands over from FIRE to Newton
#: steps (chosen by measurement: docs/generate.md, "The Newton polish").
POLISH_SWITCH = 1e-5
#: Precisions :func:`relax` accepts: "auto" (double-double only where float64 runs out) or one of PRECISIONS.
PRECISION_CHOICES = ("auto",) + PRECISIONS
#: Grain numberings of a generated packing: along a Hilbert curve through the
#: final positions (the default), or in the order the start was drawn.
NUMBERINGS = ("hilbert", "drawn")
#: Fresh configurations :func:`jam` may start from when one cannot reach the window (its default
#: ``max_restarts``). A budget of failure only: a packing that needs r restarts is the same for every
#: max_restarts >= r. Sized from the reliability battery (docs/generate.md, "The restart rule").
MAX_RESTARTS = 24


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

    def kernel(self) -> tuple:
        """The fields in order, as the FIRE kernel takes them (``fire`` of
        :func:`granograph._kernels.fire.fire_minimize`)."""
        return dataclasses.astuple(self)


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
    precision = one_of("precision", precision, PRECISIONS)
    stiffness = 1.0
    if potential_code(potential) == 0:
        stiffness = 1.0 / (2.0 * float(np.min(radii))) ** 2
    u = _EPS if precision == "float64" else _EPS * _EPS
    return 8.0 * u * max(box.lx, box.ly) * stiffness


@dataclass(frozen=True)
class MinimizerSettings:
    """The settings of one minimization (see :func:`granograph.relax` for their meaning).

    ``replace(**changes)`` gives a copy with some fields changed, checked again (the search of
    :func:`granograph.jam` varies ``tol``, ``stall_steps`` and ``polish`` a trial).

    Parameters
    ----------
    potential : str
        ``"soft-sphere"`` or ``"linear-spring"``.
    tol, atol : float
        Stop when ``max_i |F_i| <= max(tol <|f|>, atol)``; ``atol`` resolved (no None: see
        :func:`minimizer_settings`); not both 0.
    max_steps, stall_steps : int
        FIRE step limit and stall limit, > 0.
    skin : float
        Verlet skin (length units), > 0.
    fire : FireParams
    polish : bool
        Newton steps after FIRE.
    precision : {"auto", "float64", "double-double"}
        Precision of the polish (double-double needs the polish).
    polish_switch : float
        Relative residual at which FIRE hands over to Newton (:data:`POLISH_SWITCH`).
    """

    potential: str
    tol: float
    atol: float
    max_steps: int = 1_000_000
    stall_steps: int = 50_000
    skin: float = 0.3
    fire: FireParams = FireParams()
    polish: bool = True
    precision: str = "auto"
    polish_switch: float = POLISH_SWITCH

    def __post_init__(self):
        potential_code(self.potential)
        put = object.__setattr__
        put(self, "tol", nonnegative_number("tol", self.tol))
        put(self, "atol", nonnegative_number("atol", self.atol))
        if self.tol == 0.0 and self.atol == 0.0:
            raise ValidationError("tol and atol cannot both be 0")
        put(self, "max_steps", positive_int("max_steps", self.max_steps))
        put(self, "stall_steps", positive_int("stall_steps", self.stall_steps))
        put(self, "skin", nonnegative_number("skin", self.skin))
        if self.skin == 0.0:
            raise ValidationError("skin must be > 0")
        if not isinstance(self.fire, FireParams):
            raise ValidationError(f"fire must be a FireParams, got {type(self.fire).__name__}")
        put(self, "polish", bool(self.polish))
        one_of("precision", self.precision, PRECISION_CHOICES)
        if self.precision == "double-double" and not self.polish:
            raise ValidationError("precision='double-double' needs polish=True (the double-double steps are "
                                  "Newton steps)")
        put(self, "polish_switch", nonnegative_number("polish_switch", self.polish_switch))

    def replace(self, **changes) -> "MinimizerSettings":
        """A copy with ``changes`` applied (and checked)."""
        return dataclasses.replace(self, **changes)

    @property
    def code(self) -> int:
        """The potential's kernel code."""
        return potential_code(self.potential)

    def kernel_system(self, lx: float, ly: float) -> tuple:
        """``(lx, ly, potential code, skin)``: the ``system`` tuple of the FIRE kernel."""
        return (lx, ly, self.code, self.skin)

    def check_box(self, box, radii) -> None:
        """A periodic box at least twice the interaction range plus the skin across, else ValidationError."""
        if not box.periodic:
            raise ValidationError("the minimizer needs a periodic box (open boxes have no confining walls)")
        reach = 2.0 * float(np.max(radii)) + self.skin
        if box.lx < 2.0 * reach or box.ly < 2.0 * reach:
            raise ValidationError(
                f"box {box.lx:g} x {box.ly:g} is smaller than twice the interaction range plus skin ({reach:g}); "
                "use more grains or a smaller skin")


def minimizer_settings(box, radii, potential=None, *, tol=1e-12, atol=None, max_steps=1_000_000,
                       stall_steps=50_000, skin=0.3, fire: FireParams = FireParams(), polish=True,
                       precision="auto") -> MinimizerSettings:
    """The checked :class:`MinimizerSettings` of a minimization of grains ``radii`` in ``box``.

    ``potential`` None means :data:`~granograph.potentials.DEFAULT_POTENTIAL`; ``atol`` None means
    :func:`default_atol` (the float64 floor of this box and potential).

    Raises
    ------
    ValidationError
        Bad values, an open box, or a box smaller than twice the interaction range plus skin.
    """
    if not box.periodic:
        raise ValidationError("the minimizer needs a periodic box (open boxes have no confining walls)")
    potential = potential or DEFAULT_POTENTIAL
    tol = nonnegative_number("tol", tol)
    atol = default_atol(box, radii, potential) if atol is None else nonnegative_number("atol", atol)
    settings = MinimizerSettings(potential, tol, atol, max_steps, stall_steps, skin, fire, polish, precision)
    settings.check_box(box, radii)
    return settings


@dataclass(frozen=True)
class SearchSettings:
    """The settings of the jamming search of :func:`granograph.jam` (see there for their meaning).

    Parameters
    ----------
    target : float
        The target Gamma_N (``pressure`` False) or pressure (``pressure`` True), > 0.
    pressure : bool
        Whether ``target`` is a pressure.
    window : float
        Relative half-width of the accepted window, in (0, 1).
    phi_start, phi_max : float
        Packing fraction of the random start, and the largest the search may compress to.
    max_iterations : int
        Minimizations one configuration may use before it is abandoned, > 0.
    max_restarts : int
        Fresh configurations the search may start from, >= 0.
    search_tol : float
        Relative tolerance of the trial minimizations, > 0.
    numbering : {"hilbert", "drawn"}
        Grain order of the result.
    """

    target: float
    pressure: bool = False
    window: float = 0.1
    phi_start: float = 0.86
    phi_max: float = 1.5
    max_iterations: int = 60
    max_restarts: int = MAX_RESTARTS
    search_tol: float = 1e-6
    numbering: str = "hilbert"

    def __post_init__(self):
        put = object.__setattr__
        put(self, "pressure", bool(self.pressure))
        put(self, "target", positive_number(self.target_name, self.target))
        put(self, "window", positive_number("window", self.window))
        if self.window >= 1.0:
            raise ValidationError(f"window is relative and must be in (0, 1), got {self.window!r}")
        put(self, "max_iterations", positive_int("max_iterations", self.max_iterations))
        put(self, "max_restarts", integer("max_restarts", self.max_restarts, 0))
        put(self, "search_tol", positive_number("search_tol", self.search_tol))
        put(self, "phi_max", positive_number("phi_max", self.phi_max))
        one_of("numbering", self.numbering, NUMBERINGS)

    @property
    def target_name(self) -> str:
        """``"target_pressure"`` or ``"target_gamma"``: the keyword the target came in."""
        return "target_pressure" if self.pressure else "target_gamma"

    @property
    def what(self) -> str:
        """``"pressure"`` or ``"Gamma_N"``, for messages."""
        return "pressure" if self.pressure else "Gamma_N"

    @property
    def bounds(self) -> tuple[float, float]:
        """The accepted window ``(target (1 - window), target (1 + window))``."""
        return self.target * (1.0 - self.window), self.target * (1.0 + self.window)


def search_settings(target_gamma=None, target_pressure=None, **fields) -> SearchSettings:
    """The checked :class:`SearchSettings` from :func:`granograph.jam`'s keywords (exactly one target)."""
    if (target_gamma is None) == (target_pressure is None):
        raise ValidationError("give exactly one of target_gamma and target_pressure")
    pressure = target_pressure is not None
    return SearchSettings(target_pressure if pressure else target_gamma, pressure, **fields)


@dataclass(frozen=True)
class ContactLaw:
    """The frictional contact law of :func:`granograph.frictional_fixed_phi` and :func:`granograph.frictional_jam`.

    LAMMPS ``pair_style granular`` with ``hooke kn eta_n``, ``damping mass_velocity`` and ``tangential
    linear_history kt x_gamma_t mu`` (docs/generate.md, "Frictional packings"; the equations are in
    :mod:`granograph._kernels.granular`). Disks of mass ``density pi R^2`` and moment of inertia
    ``m R^2 / 2``. The defaults are those of ``shared/peers/frictional_packing.in``.

    Parameters
    ----------
    mu : float
        Friction coefficient, >= 0 (0: frictionless contacts, still with the tangential damping off the limit).
    kn : float
        Normal stiffness (1: the normal force is the overlap, as the ``linear-spring`` potential).
    kt : float
        Tangential stiffness (0.5), > 0.
    eta_n : float
        Normal damping per effective mass (0.5, LAMMPS ``mass_velocity``: ``F = -eta_n m_eff v_n``), >= 0.
    x_gamma_t : float
        Tangential damping over normal damping (1.0, LAMMPS ``xgammat``), >= 0.
    density : float
        Mass per area of the disks (1.0, LAMMPS ``set density/disc``), > 0.
    """

    mu: float
    kn: float = 1.0
    kt: float = 0.5
    eta_n: float = 0.5
    x_gamma_t: float = 1.0
    density: float = 1.0

    def __post_init__(self):
        put = object.__setattr__
        put(self, "mu", nonnegative_number("mu", self.mu))
        for name in ("kn", "kt", "density"):
            put(self, name, positive_number(name, getattr(self, name)))
        for name in ("eta_n", "x_gamma_t"):
            put(self, name, nonnegative_number(name, getattr(self, name)))

    def to_dict(self) -> dict:
        """JSON-able fields, with the name of the law (recorded in ``metadata["contact_law"]``)."""
        return {"name": "hooke/mass_velocity/linear_history", **asdict(self)}

    def kernel(self) -> tuple:
        """``(kn, kt, eta_n, x_gamma_t, mu)``: the ``law`` tuple of :mod:`granograph._kernels.granular`."""
        return (self.kn, self.kt, self.eta_n, self.x_gamma_t, self.mu)

    def replace(self, **changes) -> "ContactLaw":
        """A copy with ``changes`` applied (and checked)."""
        return dataclasses.replace(self, **changes)

    @property
    def potential(self) -> str | None:
        """``"linear-spring"`` when ``kn == 1`` (the normal force is that potential's), else None."""
        return "linear-spring" if self.kn == 1.0 else None


@dataclass(frozen=True)
class FrictionalSettings:
    """The dynamics and stopping rule of the frictional protocols (docs/generate.md, "Frictional packings").

    The defaults are those of ``shared/peers/frictional_packing.in``.

    Parameters
    ----------
    dt : float
        Time step (0.05; the collision time of two large disks is about 2.5).
    drag, drag_rot : float
        Viscous drag on the velocities and on the angular velocities (0.02 and 0.005: LAMMPS ``fix viscous``
        and ``fix viscous/sphere``), >= 0.
    skin : float
        Verlet skin (0.2), > 0.
    phi_start : float
        Packing fraction of the random start (0.80).
    frictionless_steps : int
        Steps of the damped dynamics without friction (the contact law at ``mu = 0``) from the random start
        at rest, before the compression (20 000: LAMMPS stage A, ``nA``), >= 0.
    compress_steps : int
        Steps of the compression at constant rate over 90 % of the change of box length (200 000).
    tail_stages : int
        Stages of the decelerating tail: each removes half of what is left at half the rate, in
        ``compress_steps // 18`` steps, and a last one ends exactly on the target (20).
    tol : float
        Relative static residual: ``max_i |F_i|`` and ``max_i |tau_i| / R_i`` both ``<= tol <|f|>`` (1e-11).
    max_relax_steps : int
        Step limit of the relaxation at fixed box (4 000 000).
    check_every : int
        Steps between two static checks during the relaxation (1000, like LAMMPS ``fix halt 1000``).
    atol : float or None
        Absolute floor of the static residual: the relaxation also stops when ``max_i |F_i|`` and
        ``max_i |tau_i| / R_i`` are both ``<= atol``. None (default): the float64 floor of the box,
        ``default_atol(box, radii, "linear-spring") * kn`` (``8 eps max(lx, ly) kn``); near jamming
        ``tol <|f|>`` falls below it, where round-off moves the net forces and a relaxation to ``tol``
        would only creep to its step limit. >= 0 (0: ``tol`` alone).
    """

    dt: float = 0.05
    drag: float = 0.02
    drag_rot: float = 0.005
    skin: float = 0.2
    phi_start: float = 0.80
    frictionless_steps: int = 20_000
    compress_steps: int = 200_000
    tail_stages: int = 20
    tol: float = 1e-11
    max_relax_steps: int = 4_000_000
    check_every: int = 1000
    atol: float | None = None

    def __post_init__(self):
        put = object.__setattr__
        if self.atol is not None:
            put(self, "atol", nonnegative_number("atol", self.atol))
        for name in ("dt", "skin", "phi_start", "tol"):
            put(self, name, positive_number(name, getattr(self, name)))
        for name in ("drag", "drag_rot"):
            put(self, name, nonnegative_number(name, getattr(self, name)))
        for name in ("compress_steps", "max_relax_steps", "check_every"):
            put(self, name, positive_int(name, getattr(self, name)))
        put(self, "tail_stages", integer("tail_stages", self.tail_stages, 0))
        put(self, "frictionless_steps", integer("frictionless_steps", self.frictionless_steps, 0))
        if self.compress_steps < 18:
            raise ValidationError(f"compress_steps must be >= 18 (the tail stages take compress_steps // 18 steps), "
                                  f"got {self.compress_steps}")

    def to_dict(self) -> dict:
        """JSON-able fields (recorded in ``metadata["dynamics"]``)."""
        return asdict(self)

    def floor(self, box, radii, law: "ContactLaw") -> float:
        """The absolute residual floor in ``box``: ``atol``, or the float64 floor when it is None."""
        if self.atol is not None:
            return self.atol
        return default_atol(box, radii, "linear-spring") * law.kn

    def kernel_run(self) -> tuple:
        """``(dt, drag, drag_rot, skin)``: the ``run`` tuple of :func:`granograph._kernels.granular.granular_run`."""
        return (self.dt, self.drag, self.drag_rot, self.skin)

    def replace(self, **changes) -> "FrictionalSettings":
        """A copy with ``changes`` applied (and checked)."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class FrictionalSearch:
    """The pressure search of :func:`granograph.frictional_jam` (docs/generate.md, "Frictional packings").

    Parameters
    ----------
    target_pressure : float
        Target pressure ``Gamma_N / (2 lx ly)``, > 0.
    window : float
        Relative half-width of the accepted window, in (0, 1) (0.1).
    phi_max : float
        Largest packing fraction the search may compress to (1.2).
    max_iterations : int
        Relaxed states (trials) the search may make (30).
    slope : float
        Guess of ``dP / dphi`` for the first correction, before two trials give a secant (0.5, about the
        affine value of the linear spring near jamming), > 0.
    """

    target_pressure: float
    window: float = 0.1
    phi_max: float = 1.2
    max_iterations: int = 30
    slope: float = 0.5

    def __post_init__(self):
        put = object.__setattr__
        put(self, "target_pressure", positive_number("target_pressure", self.target_pressure))
        put(self, "window", positive_number("window", self.window))
        if self.window >= 1.0:
            raise ValidationError(f"window is relative and must be in (0, 1), got {self.window!r}")
        put(self, "phi_max", positive_number("phi_max", self.phi_max))
        put(self, "max_iterations", positive_int("max_iterations", self.max_iterations))
        put(self, "slope", positive_number("slope", self.slope))

    @property
    def bounds(self) -> tuple[float, float]:
        """The accepted window ``(target (1 - window), target (1 + window))``."""
        return self.target_pressure * (1.0 - self.window), self.target_pressure * (1.0 + self.window)

    def to_dict(self) -> dict:
        return asdict(self)
