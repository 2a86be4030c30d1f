"""The two generation protocols of DESIGN §2: :func:`fixed_phi` and :func:`jam`.

Both start from uniform random positions in a periodic box, drawn as
``rng.uniform(0, [lx, ly], (n, 2))`` after the mixture is laid out (first the
small grains, species 0, then the large ones, species 1), so that with
``rng = numpy.random.default_rng(seed)`` the initial state is the one the
LAMMPS peer scripts use for the same seed. The finished packing is then
renumbered along a Hilbert curve unless ``numbering="drawn"``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .._checks import flag, integer, nonnegative_number, one_of, positive_int, positive_number
from .._seeds import seeded
from ..box import Box
from ..contacts import contacts
from ..errors import ConvergenceError, ValidationError
from ..packing import Packing
from .minimize import FireParams, check_settings, default_atol, minimize_run
from .response import _dilation_response

__all__ = ["fixed_phi", "jam", "bidisperse", "resolve_rng", "NUMBERINGS"]

#: Grain numberings of a generated packing: along a Hilbert curve through the
#: final positions (the default), or in the order the start was drawn.
NUMBERINGS = ("hilbert", "drawn")

#: Stall limit of the trial minimizations of :func:`jam` (at most its ``stall_steps``).
SEARCH_STALL_STEPS = 20_000
#: Trials are polished (double-double) when the float64 force floor exceeds this fraction of the target's
#: mean contact force: near 1e-3 the side of the window is no longer certain at the floor (Gamma_N moves by
#: up to ~40 residuals after a trial first reaches it).
TRIAL_POLISH_FLOOR = 1e-4
#: Times the jam search may restart from the jammed side after its bracket shrank to round-off.
MAX_COLLAPSES = 3
#: Fresh configurations :func:`jam` may start from when one cannot reach the window (its default
#: ``max_restarts``).
MAX_RESTARTS = 8
#: Trials of one configuration that may stall (FIRE creeping along floppy modes) before jam abandons it.
STALLED_TRIALS = 3
#: jam abandons a configuration when its jammed branch above the window, continued to the lower end of the
#: bracket along this many times its secant slope, still lies above the window there ("jump").
JUMP_SLOPES = 1.0
#: Relative residuals at which a trial minimization of :func:`jam` pauses to ask whether the side of the
#: window it will end on is already certain (then it goes on to ``search_tol``).
SEARCH_STAGES = (1e-2, 3e-3, 1e-3)
#: ``C`` of the early side decision: a jammed trial at relative residual r whose Gamma_N (or P) is more
#: than ``C r`` (relative) outside the window ends there (derivation in docs/generate.md).
SIDE_MARGIN = 100.0


#: ``(Generator, seed)`` from ``int | Generator | None`` (:func:`granograph._seeds.seeded`).
resolve_rng = seeded


def bidisperse(n, size_ratio=1.4, fraction_small=0.5):
    """Radii and species of the binary mixture: first the small grains, then the large.

    Parameters
    ----------
    n : int
        Number of grains, > 0.
    size_ratio : float
        Large over small diameter, >= 1 (1.4). The large diameter is 1.
    fraction_small : float
        Fraction of small grains by number, in [0, 1] (0.5); the count is
        ``round(n * fraction_small)``.

    Returns
    -------
    radii : ndarray (n,) float64
    species : ndarray (n,) int64, 0 = small, 1 = large
    """
    n = positive_int("n", n)
    size_ratio = positive_number("size_ratio", size_ratio)
    if size_ratio < 1.0:
        raise ValidationError(f"size_ratio is large over small diameter and must be >= 1, got {size_ratio!r}")
    try:
        fs = float(fraction_small)
    except (TypeError, ValueError):
        raise ValidationError(f"fraction_small must be a number, got {fraction_small!r}") from None
    if not (0.0 <= fs <= 1.0):
        raise ValidationError(f"fraction_small must be in [0, 1], got {fraction_small!r}")
    n_small = int(round(n * fs))
    species = np.ones(n, dtype=np.int64)
    species[:n_small] = 0
    diameters = np.where(species == 0, 1.0 / size_ratio, 1.0).astype(np.float64)
    return 0.5 * diameters, species


def _check_numbering(numbering):
    return one_of("numbering", numbering, NUMBERINGS)


def _box_for(radii, phi, aspect):
    area = float(np.sum(np.pi * radii * radii) / phi)
    ly = float(np.sqrt(area / aspect))
    return Box(aspect * ly, ly)


def _initial(n, phi, rng, size_ratio, fraction_small, aspect):
    radii, species = bidisperse(n, size_ratio, fraction_small)
    phi = positive_number("phi", phi)
    aspect = positive_number("aspect", aspect)
    box = _box_for(radii, phi, aspect)
    gen, seed = resolve_rng(rng)
    pos = gen.uniform(0.0, [box.lx, box.ly], size=(n, 2))
    return Packing(pos, radii, box, species), seed, gen


def fixed_phi(n, phi, rng=None, *, potential="soft-sphere", size_ratio=1.4, fraction_small=0.5, aspect=1.0,
              tol=1e-12, atol=None, max_steps=1_000_000, stall_steps=50_000, skin=0.3,
              energy_floor=1e-30, fire: FireParams = FireParams(), strict=True, numbering="hilbert") -> Packing:
    """A packing at fixed packing fraction: uniform random start, then :func:`relax`.

    Parameters
    ----------
    n : int
        Number of grains (> 0; the box must hold at least a few grains).
    phi : float
        Packing fraction ``sum(pi R^2) / (lx ly)``, > 0.
    rng : int, numpy.random.Generator or None
        Seed or generator of the initial positions; the same seed gives
        bit-identical arrays.
    potential : {"soft-sphere", "linear-spring"}
    size_ratio, fraction_small : float
        The binary mixture (see :func:`bidisperse`); default 1.4 and 0.5.
    aspect : float
        Box aspect ratio ``lx / ly`` (1 = square).
    tol, atol, max_steps, stall_steps, skin, energy_floor, fire, strict
        Minimizer settings, see :func:`granograph.relax`.
    numbering : {"hilbert", "drawn"}
        Grain order of the result: ``"hilbert"`` (default) renumbers the
        finished packing along a Hilbert curve (neighbours get close indices:
        the graph chain runs faster at large N); ``"drawn"`` keeps the order
        of the initial state (small grains first, as the LAMMPS peer scripts
        number them). The physics is the same either way.

    Returns
    -------
    Packing
        Wrapped positions, metadata with ``protocol = "fixed-phi"``,
        ``protocol_params``, ``seed`` and the minimizer record of
        :func:`granograph.relax` (``status`` is ``unjammed-zero-energy``
        below jamming).

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.fixed_phi(64, 0.9, rng=1)
    >>> pk.metadata["protocol"], pk.metadata["status"]
    ('fixed-phi', 'converged')
    """
    start, seed, _ = _initial(n, phi, rng, size_ratio, fraction_small, aspect)
    potential, tol, atol_v, max_steps, stall_steps, skin = check_settings(
        start.box, start.radii, potential, tol, atol, max_steps, stall_steps, skin)
    energy_floor = nonnegative_number("energy_floor", energy_floor)
    numbering = _check_numbering(numbering)
    # a Hilbert curve through the final positions numbers the grains (neighbours get close indices:
    # the graph chain finds its data in cache at large N); only the order of the rows changes
    run = minimize_run(start, potential, tol, atol_v, max_steps, stall_steps, skin, energy_floor * start.n, fire,
                       renumber=numbering == "hilbert")
    params = {"n": int(n), "phi": float(phi), "potential": potential, "size_ratio": float(size_ratio),
              "fraction_small": float(fraction_small), "aspect": float(aspect), "tol": tol,
              "atol": atol, "max_steps": max_steps, "stall_steps": stall_steps, "skin": skin,
              "energy_floor": energy_floor, "fire": fire.to_dict(), "numbering": numbering}
    if strict and run.status in ("max_steps", "stalled"):
        raise run.error()
    meta = {"protocol": "fixed-phi", "protocol_params": params, "seed": seed, **run.metadata(start.n)}
    return run.packing.replace(metadata=meta)


def _scaled(packing: Packing, phi: float) -> Packing:
    """The packing with positions and box scaled affinely to packing fraction ``phi``."""
    s = math.sqrt(packing.phi / phi)
    box = Box(packing.box.lx * s, packing.box.ly * s)
    return Packing(packing.positions * s, packing.radii, box, packing.species)


def jam(n, target_gamma=None, target_pressure=None, rng=None, *, window=0.1, potential="soft-sphere",
        size_ratio=1.4, fraction_small=0.5, aspect=1.0, phi_start=0.86, phi_max=1.5, max_iterations=60,
        max_restarts=MAX_RESTARTS, search_tol=1e-6, early_stop=False, tol=1e-12, atol=None, max_steps=1_000_000,
        stall_steps=50_000, skin=0.3, fire: FireParams = FireParams(), numbering="hilbert") -> Packing:
    """A packing just above jamming, at a target Gamma_N or pressure.

    From a uniform random start at ``phi_start`` the packing is minimized,
    then repeatedly scaled (positions and box together) to a new packing
    fraction and re-minimized, until it is jammed (``contacts(p).jammed``)
    with Gamma_N (or P = Gamma_N / (2 lx ly)) within ``window`` (relative) of
    the target. The next phi is a secant step on Gamma_N(phi), which is close
    to linear just above jamming for both (harmonic) potentials, kept inside
    the current bracket and replaced by bisection when it stops shrinking the
    bracket. Trial minimizations run FIRE alone (polished in double-double
    only when the float64 force floor exceeds ``TRIAL_POLISH_FLOOR`` of the
    target's mean contact force, where float64 cannot tell the side of the
    window), use the looser ``search_tol`` and stop
    early once the energy proves that Gamma_N must end below the window
    (Cauchy-Schwarz: Gamma_N <= c sqrt(2 N_c E)); with ``early_stop``, also
    when, pausing at relative residuals 1e-2, 3e-3 and 1e-3, the trial is
    jammed with Gamma_N more than ``C r`` (relative, C = 100, r the
    residual) outside the window (docs/generate.md, "The jamming protocol");
    such an early value is not used for the secant. A trial that
    decompresses from the last jammed minimum above the window starts from
    its linear response
    (:func:`granograph.generate.response.dilation_response`) instead of the
    affinely scaled state. The accepted packing is minimized to ``tol``. A
    trial that stalls (20 000 steps without progress) or reaches
    ``max_steps`` is restarted once from where it stopped; if it stalls
    again it counts as not jammed at that phi unless it is jammed above the
    window. When the bracket shrinks to round-off without a hit, the search
    forgets the lower end and decompresses again from the jammed one, at
    most 3 times.

    One configuration cannot always reach the window: where the network
    rearranges, Gamma_N(phi) jumps across it and no bisection succeeds.
    The search then abandons that configuration and starts again from a
    fresh uniform random start at ``phi_start``, drawn from the same random
    stream as the first (so the result depends only on the seed, never on
    the worker count), at most ``max_restarts`` times. A configuration is
    abandoned when (the restart rule, docs/generate.md):

    - ``jump``: the jammed minimum above the window, continued across the
      bracket along the secant slope of its branch, still ends above the
      window at the lower end, which is below it: Gamma_N jumps over the
      window inside the bracket;
    - ``stalls``: ``STALLED_TRIALS`` of its trials stalled (FIRE creeping
      along floppy modes at this phi);
    - ``collapse``: its bracket shrank to round-off more than 3 times;
    - ``budget``: it used ``max_iterations`` minimizations.

    Only a converged, jammed packing inside the window is returned; the
    metadata record every restart and why.

    Parameters
    ----------
    n : int
        Number of grains.
    target_gamma, target_pressure : float
        Exactly one: the target internal virial Gamma_N, or pressure.
    rng : int, numpy.random.Generator or None
        Seed of the initial positions (and of the starts after restarts).
    window : float
        Relative half-width of the accepted window, in (0, 1) (0.1 = ±10%).
    potential, size_ratio, fraction_small, aspect
        As in :func:`fixed_phi`.
    phi_start : float
        Packing fraction of the random start (0.86, just above phi_J of the
        default mixture).
    phi_max : float
        Largest packing fraction the search may compress to (1.5; lowered to
        what the box allows for small ``n``). A target still above Gamma_N
        (or P) there is out of reach: :class:`ConvergenceError`.
    max_iterations : int
        Minimizations one configuration may use before it is abandoned
        (60).
    max_restarts : int
        Fresh configurations the search may start from, >= 0 (8).
    search_tol : float
        Relative tolerance of the trial minimizations.
    early_stop : bool
        Stop trials whose side of the window is certain before
        ``search_tol`` (False; measured slower, docs/generate.md).
    tol, atol, max_steps, stall_steps, skin, fire
        Minimizer settings of every minimization, see :func:`granograph.relax`.
    numbering : {"hilbert", "drawn"}
        Grain order of the result, as in :func:`fixed_phi`.

    Returns
    -------
    Packing
        Metadata: ``protocol = "jam"``, ``protocol_params``, ``seed``,
        ``phi_j`` (the final packing fraction), ``gamma``, ``pressure``,
        ``iterations`` (trial minimizations, over all configurations),
        ``search_restarts`` (configurations abandoned) and ``restart_log``
        (one record each: ``reason`` — "jump", "stalls", "collapse" or
        "budget" — ``detail``, ``trial`` (index in ``trials`` of the last
        trial of the abandoned configuration), ``phi`` and ``gamma`` of that
        trial and ``force_evaluation_equivalents`` it had cost), ``steps``,
        ``force_evaluations``, ``force_evaluation_equivalents`` and
        ``newton_solves`` summed over all minimizations, ``wall_time``
        (seconds of the whole call), ``trials`` (one record a minimization,
        in order: ``kind`` "search" or "final", ``configuration`` (0 for the
        first start, k after the k-th restart), ``phi``, ``start`` —
        "random", "restart" (the fresh start of a new configuration),
        "last" (the state the previous one ended in, rescaled), "jammed"
        (the last jammed state above the window, after a collapse of the
        bracket) or "response" (the linear response of that state) — and
        ``from_phi``, ``status``, ``restarts`` (FIRE restarts of this
        trial), ``early``, ``steps``, ``force_evaluations``,
        ``force_evaluation_equivalents``, ``newton_solves``, ``gamma`` and
        ``residual`` reached, ``jammed``, ``side`` ("above", "below" or
        "window")), and the minimizer record of the last one.

    Raises
    ------
    ValidationError
        Bad parameters (including both or neither target), or a target so
        small that its overlaps are below the float64 resolution of the
        positions (Gamma_N < N eps max(lx, ly), about 1e-13 for N = 64 and
        6e-12 for N = 1024). The floor stays float64's with double-double
        positions: the search runs in float64 FIRE, which must resolve the
        overlaps it bisects on; the minimizer's double-double polish then
        takes the accepted packing to ``tol`` (targets down to 1e-7 for N up
        to about 5e5).
    ConvergenceError
        When the target is out of reach (above Gamma_N at ``phi_max``), or
        (not seen in the reliability battery, docs/generate.md) when
        ``max_restarts`` fresh configurations all failed.

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.jam(64, target_gamma=1e-3, rng=3)
    >>> abs(pk.metadata["gamma"] / 1e-3 - 1) <= 0.1, gg.contacts(pk).jammed
    (True, True)
    >>> t = pk.metadata["trials"]
    >>> t[-1]["kind"], t[-1]["side"], pk.metadata["force_evaluations"] == sum(x["force_evaluations"] for x in t)
    ('final', 'window', True)
    """
    clock = time.perf_counter()
    if (target_gamma is None) == (target_pressure is None):
        raise ValidationError("give exactly one of target_gamma and target_pressure")
    use_p = target_pressure is not None
    target = positive_number("target_pressure" if use_p else "target_gamma", target_pressure if use_p else target_gamma)
    window = positive_number("window", window)
    if window >= 1.0:
        raise ValidationError(f"window is relative and must be in (0, 1), got {window!r}")
    max_iterations = positive_int("max_iterations", max_iterations)
    max_restarts = integer("max_restarts", max_restarts, 0)
    search_tol = positive_number("search_tol", search_tol)
    early_stop = flag("early_stop", early_stop)
    stages = tuple(s for s in SEARCH_STAGES if s > search_tol) if early_stop else ()
    phi_max = positive_number("phi_max", phi_max)
    numbering = _check_numbering(numbering)
    start, seed, gen = _initial(n, phi_start, rng, size_ratio, fraction_small, aspect)
    if phi_max <= start.phi:
        raise ValidationError(f"phi_max must be above phi_start = {start.phi:g}, got {phi_max!r}")
    potential, tol, atol_v, max_steps, stall_steps, skin = check_settings(
        start.box, start.radii, potential, tol, atol, max_steps, stall_steps, skin)
    n = start.n
    what = "pressure" if use_p else "Gamma_N"
    # the box shrinks as phi grows: stop where it would become smaller than twice the interaction range
    reach = 2.0 * float(np.max(start.radii)) + skin
    phi_cap = min(phi_max, start.phi * (min(start.box.lx, start.box.ly) / (2.0 * reach)) ** 2)
    scale = target * 2.0 * start.box.area if use_p else target
    # Gamma_N ~ N_c delta / sigma: below N eps L the overlaps are under one ulp of the positions, where the
    # float64 search cannot tell a jammed packing from an unjammed one (double-double helps only the polish)
    floor = n * np.finfo(np.float64).eps * max(start.box.lx, start.box.ly)
    if scale < floor:
        name = "target_pressure" if use_p else "target_gamma"
        raise ValidationError(
            f"{name} = {target:g} is below the float64 resolution of this packing (Gamma_N ~ {floor:.2g}: "
            "overlaps smaller than one unit in the last place of the positions)")
    # Gamma_N <= c * sum(delta/sigma) <= c * sqrt(N_c * 2E) with N_c <= 3N (six contacts a grain)
    c = 1.0 if potential == "soft-sphere" else 2.0 * float(np.max(start.radii))
    lo_t, hi_t = target * (1.0 - window), target * (1.0 + window)
    # The float64 floor of the net force against the target's mean contact force (about 2N contacts of
    # length ~sigma carry Gamma_N): far below jamming-scale targets (N = 1024 at Gamma_N 1e-7: 1.6e-3) a
    # float64 trial stops at a residual where Gamma_N still moves by ~40 r and the side of the window is a
    # guess, so there the trials are polished too (double-double); elsewhere they run FIRE alone.
    f_target = scale / (2.0 * n * 2.0 * float(np.mean(start.radii)))
    trial_polish = default_atol(start.box, start.radii, potential) > TRIAL_POLISH_FLOOR * f_target

    def measure(pk):
        net = contacts(pk, potential)
        return net, (net.pressure if use_p else net.gamma)

    def minimize(pk, tol_now, stall, renumber=False, polish=None):
        # a run that stalls or hits max_steps is not raised: near phi_J it is a packing that unjams
        # slowly along a floppy mode, and the search treats it as not jammed.
        # Trials run FIRE alone: near phi_J their states are rarely in Newton's basin (contacts open and
        # close, the Hessian has negative modes), and at N = 4096 the polish's factorizations in the
        # trials cost 2.3x the whole FIRE-only search; only the final minimization is polished, unless
        # float64 cannot resolve the target (trial_polish).
        gamma_lo = lo_t * 2.0 * pk.box.area if use_p else lo_t
        e_stop = (gamma_lo / c) ** 2 / (6.0 * n)
        return minimize_run(pk, potential, tol_now, atol_v, max_steps, stall, skin, e_stop, fire, renumber,
                            polish=trial_polish if polish is None else polish)

    search_stall = min(stall_steps, SEARCH_STALL_STEPS)

    def trial(pk, r_above):
        """One trial minimization in stages: ``(run, its cost, restarts, early)``.

        With early_stop it pauses at each of SEARCH_STAGES below ``r_above``/2 and ends there when the trial
        is jammed and its value is more than SIDE_MARGIN r outside the window (then ``early``); else, and
        otherwise, it ends at search_tol.
        """
        todo = [s for s in stages if s < 0.5 * r_above] + [search_tol]
        runs = []
        n_restarts = 0
        for k, tol_now in enumerate(todo):
            run = minimize(pk, tol_now, search_stall)
            runs.append(run)
            if run.status in ("stalled", "max_steps"):
                # FIRE crawls near phi_J: one restart (fresh dt and alpha) from where it stopped tells a slow
                # minimization from a packing that is unjamming
                run = minimize(run.packing, tol_now, search_stall)
                runs.append(run)
                n_restarts += 1
            pk = run.packing
            if k == len(todo) - 1 or run.status != "converged":
                break
            net = run.network
            if net.jammed and _early_side(net.pressure if use_p else net.gamma, net.residual, lo_t, hi_t):
                return run, _cost(*runs), n_restarts, True
        return run, _cost(*runs), n_restarts, False

    totals = _cost()        # over every minimization of the call
    trials = []             # one record a minimization of the search, and the final one (metadata["trials"])
    restart_log = []        # one record an abandoned configuration (metadata["restart_log"])
    state = _Configuration()
    spent_before = 0.0      # force-evaluation equivalents of the configurations abandoned so far

    def record(kind, start_phi, run, cost, net, side, restarts=0, early=False):
        for key, value in cost.items():
            totals[key] += value
        trials.append({"phi": float(start_phi), "kind": kind, "configuration": len(restart_log),
                       "start": origin, "from_phi": from_phi, "status": run.status, "restarts": restarts,
                       "early": early, **cost, "gamma": float(net.gamma), "residual": float(net.residual),
                       "jammed": bool(net.jammed), "side": side})

    current = start
    origin, from_phi, r_parent = "random", None, math.inf
    start_cost = None       # what making `current` cost (the linear response), added to its trial
    iteration = 0
    while True:
        iteration += 1
        state.trials += 1
        run, cost, restarts, early = trial(current, r_parent)
        if start_cost is not None:
            cost = {key: value + start_cost[key] for key, value in cost.items()}
        pk, net = run.packing, run.network
        value = net.pressure if use_p else net.gamma
        jammed = net.jammed and run.status == "converged"
        if run.status in ("stalled", "max_steps"):
            state.stalls += 1
        # a trial that stopped early starts the next one from a state that is not a minimum yet: its
        # stages begin below its residual (a looser one would pass at once, unchanged)
        r_parent = net.residual if early else math.inf
        if jammed and lo_t <= value <= hi_t:
            record("search", current.phi, run, cost, net, "window", restarts)
            final = minimize(pk, tol, stall_steps, renumber=numbering == "hilbert", polish=True)
            pk_f = final.packing
            net_f, value_f = measure(pk_f)
            ok = final.status == "converged" and net_f.jammed and lo_t <= value_f <= hi_t
            origin, from_phi = "last", [float(pk.phi)]
            record("final", pk.phi, final, _cost(final), net_f,
                   "window" if ok else ("above" if value_f > hi_t else "below"))
            if ok:
                params = {"n": n, "target_gamma": None if use_p else target, "target_pressure": target if use_p else None,
                          "window": window, "potential": potential, "size_ratio": float(size_ratio),
                          "fraction_small": float(fraction_small), "aspect": float(aspect),
                          "phi_start": float(phi_start), "phi_max": phi_max, "max_iterations": int(max_iterations),
                          "max_restarts": max_restarts, "search_tol": search_tol, "early_stop": bool(early_stop),
                          "tol": tol, "atol": atol, "max_steps": max_steps,
                          "stall_steps": stall_steps, "skin": skin, "fire": fire.to_dict(), "numbering": numbering}
                meta = {"protocol": "jam", "protocol_params": params, "seed": seed, **final.metadata(n),
                        **totals, "iterations": iteration, "search_restarts": len(restart_log),
                        "restart_log": restart_log,
                        "phi_j": pk_f.phi, "pressure": net_f.pressure, "trials": trials,
                        "wall_time": time.perf_counter() - clock}
                return pk_f.replace(metadata=meta)
            pk, net, value, jammed = pk_f, net_f, value_f, net_f.jammed and final.status == "converged"
        else:
            record("search", current.phi, run, cost, net, "above" if net.jammed and value > hi_t else "below",
                   restarts, early)
        phi = pk.phi
        state.last = (phi, value, jammed)
        if jammed and not early:
            # the secant runs through minima only: an early value is still above its minimum's by up to C r
            state.jammed_points.append((phi, value))
        if net.jammed and value > hi_t:
            # above the window (also when not converged: the search only needs the side)
            state.hi = (phi, value, pk, r_parent, jammed and not early)
            state.moves_hi += 1
            state.moves_lo = 0
        else:
            state.lo = (phi, value if jammed else 0.0, pk if jammed else None,
                        run.status not in ("stalled", "max_steps"))
            state.moves_lo += 1
            state.moves_hi = 0
        if state.hi is None and phi >= phi_cap * (1.0 - 1e-12):
            raise ConvergenceError(
                f"jam: target {what} = {target:g} is out of reach: at phi = {phi:.6g} (phi_max) the minimized "
                f"packing has {what} = {value:.3g}")
        hi, lo = state.hi, state.lo
        phi_next = min(_next_phi(hi, lo, state.jammed_points, target, state.moves_hi, state.moves_lo), phi_cap)
        collapsed = hi is not None and lo is not None and abs(hi[0] - lo[0]) <= 1e-12 * hi[0]
        if collapsed:
            state.collapses += 1
        reason = _abandon(state, collapsed, hi_t, max_iterations)
        if reason is not None:
            # this configuration cannot reach the window: start a fresh one from the same random stream
            kind, detail = reason
            spent = sum(t["force_evaluation_equivalents"] for t in trials) - spent_before
            if len(restart_log) >= max_restarts:
                raise ConvergenceError(
                    f"jam: {what} = {target:g} ± {100 * window:g}% not reached from {max_restarts + 1} "
                    f"configurations (the last abandoned: {detail}; last phi = {phi:.10g}, {what} = {value:.3g}, "
                    f"jammed = {jammed}); raise max_restarts or widen the window")
            restart_log.append({"reason": kind, "detail": detail, "trial": len(trials) - 1, "phi": float(phi),
                                "gamma": float(net.gamma), "force_evaluation_equivalents": float(spent)})
            spent_before += spent
            state = _Configuration()
            current = _draw(start, gen)
            origin, from_phi, r_parent, start_cost = "restart", None, math.inf, None
            continue
        if collapsed:
            # Gamma_N jumps across the bracket: the packing rearranged (or lo was a slow minimization that
            # looked unjammed). Forget lo and decompress again from the jammed side, a few times at most.
            state.lo = lo = None
            state.moves_hi = state.moves_lo = 0
            phi_next = _next_phi(hi, lo, state.jammed_points, target, state.moves_hi, state.moves_lo)
            pk = hi[2]
            origin = "jammed"
            r_parent = hi[3]
        else:
            origin = "last"
        from_phi = [float(pk.phi)]
        # go on from the last minimized state, jammed or not (the classic protocol): a packing that
        # unjammed on decompression is compressed again from where it went, and finds its own phi_J;
        # a decompression below the jammed minimum above starts from that minimum's linear response
        current = _scaled(pk, phi_next)
        start_cost = None
        # (from a converged minimum only: the network of a stalled or early-stopped trial is not balanced;
        # where the response is clearly not linear dilation_response declines, and FIRE starts affinely;
        # what it cost counts in the trial either way)
        if hi is not None and hi[4] and phi_next < hi[0]:
            response, start_cost = _dilation_response(hi[2], phi_next, potential, tol=search_tol, atol=atol_v,
                                                      skin=skin)
            if response is not None:
                current, origin, from_phi, r_parent = response.packing, "response", [float(hi[0])], math.inf


@dataclass
class _Configuration:
    """The search state of one configuration (one random start and the states minimized from it).

    ``hi``: ``(phi, value, Packing, residual if it stopped early else inf, whether it is a converged jammed
    minimum)`` of the last trial jammed above the window; ``lo``: ``(phi, value, Packing or None, whether
    it ended at a minimum, not stalled)`` of the last one below (value 0 when not jammed); ``jammed_points``:
    ``(phi, value)`` of its jammed minima, for the secant; ``moves_hi``, ``moves_lo``: how often in a row that end moved; ``collapses``: brackets
    shrunk to round-off; ``stalls``: trials that stalled; ``trials``: minimizations; ``last``: ``(phi,
    value, jammed)`` of the latest trial.
    """

    hi: tuple | None = None
    lo: tuple | None = None
    jammed_points: list = field(default_factory=list)
    moves_hi: int = 0
    moves_lo: int = 0
    collapses: int = 0
    stalls: int = 0
    trials: int = 0
    last: tuple | None = None


def _branch_slope(jammed_points):
    """The secant slope d value / d phi through the last jammed minimum and the latest one at a clearly
    different phi, or None when there is none or it is not positive (the slope of :func:`_next_phi`)."""
    if not jammed_points:
        return None
    p2, v2 = jammed_points[-1]
    for p1, v1 in reversed(jammed_points[:-1]):
        if abs(p2 - p1) > 1e-9 * p2:
            slope = (v2 - v1) / (p2 - p1)
            return slope if slope > 0 else None
    return None


def _abandon(state: _Configuration, collapsed: bool, hi_t: float, max_iterations: int):
    """Why the search should abandon this configuration, as ``(reason, detail)``, or None to go on.

    The restart rule of :func:`jam` (docs/generate.md, "The restart rule"), tested in this order:
    ``collapse`` (the bracket shrank to round-off more than ``MAX_COLLAPSES`` times), ``jump`` (the jammed
    branch above, continued linearly along its secant slope to the lower end of the bracket, is still above
    the window there although the lower end is below it: Gamma_N jumps over the window inside the bracket),
    ``stalls`` (``STALLED_TRIALS`` trials stalled) and ``budget`` (``max_iterations`` minimizations).
    """
    if collapsed and state.collapses > MAX_COLLAPSES:
        return "collapse", f"the bracket shrank to round-off {state.collapses} times"
    hi, lo = state.hi, state.lo
    # (only between two minima: a stalled trial below may still be creeping down the branch)
    if hi is not None and lo is not None and hi[4] and lo[3] and lo[0] < hi[0]:
        slope = _branch_slope(state.jammed_points)
        if slope is not None:
            at_lo = hi[1] - JUMP_SLOPES * slope * (hi[0] - lo[0])
            if at_lo > hi_t:
                return "jump", (f"the jammed branch at phi = {hi[0]:.10g} ({hi[1]:.3g}) extends to {at_lo:.3g} at "
                                f"phi = {lo[0]:.10g}, above the window, where the trial is below it")
    if state.stalls >= STALLED_TRIALS:
        return "stalls", f"{state.stalls} trials stalled"
    if state.trials >= max_iterations:
        return "budget", f"{max_iterations} minimizations"
    return None


def _draw(start: Packing, gen) -> Packing:
    """A fresh uniform random start in ``start``'s box with its grains, drawn from ``gen``."""
    pos = gen.uniform(0.0, [start.box.lx, start.box.ly], size=(start.n, 2))
    return Packing(pos, start.radii, start.box, start.species)


def _cost(*runs) -> dict:
    """Steps, force evaluations, their equivalents (Newton's linear algebra included) and Newton solves."""
    return {"steps": sum(r.steps for r in runs),
            "force_evaluations": sum(r.force_evaluations for r in runs),
            "force_evaluation_equivalents": float(sum(r.force_evaluation_equivalents for r in runs)),
            "newton_solves": sum(r.newton_solves for r in runs)}


def _early_side(value, residual, lo, hi):
    """The side of the window ``[lo, hi]`` a jammed trial will end on, where its residual already decides.

    A trial minimization stopped at relative residual ``r`` with Gamma_N (or
    P) ``value`` ends, near its minimum, within ``C r value`` of it
    (``C = SIDE_MARGIN``; docs/generate.md, "The jamming protocol"):
    ``"above"`` when ``value (1 - C r) > hi``, ``"below"`` when
    ``value (1 + C r) < lo``, else None (go on minimizing).

    Examples
    --------
    >>> from granograph.generate.protocols import _early_side
    >>> _early_side(5e-4, 3e-3, 0.9e-4, 1.1e-4), _early_side(5e-4, 1e-2, 0.9e-4, 1.1e-4)
    ('above', None)
    """
    margin = SIDE_MARGIN * residual
    if value * (1.0 - margin) > hi:
        return "above"
    if value * (1.0 + margin) < lo:
        return "below"
    return None


def _next_phi(hi, lo, jammed_points, target, moves_hi, moves_lo):
    """Next packing fraction of the jamming search (secant, safeguarded by the bracket)."""
    if hi is None:
        # everything so far is below the window: compress, by more each time
        return lo[0] + 0.01 * 2.0 ** min(moves_lo - 1, 5)
    phi_hi, v_hi = hi[0], hi[1]
    slope = None
    if jammed_points:
        # secant through the last jammed point and the latest one at a clearly different phi
        p2, v2 = jammed_points[-1]
        for p1, v1 in reversed(jammed_points[:-1]):
            if abs(p2 - p1) > 1e-9 * p2:
                if (v2 - v1) / (p2 - p1) > 0:
                    slope = (v2 - v1) / (p2 - p1)
                break
    if lo is None:
        if slope is None:
            # one jammed point: assume Gamma ~ (phi - phi_J) with phi_J 0.02 below, then aim
            slope = v_hi / 0.02
        return phi_hi - (v_hi - target) / slope
    phi_lo, v_lo = lo[0], lo[1]
    if v_lo > 0.0:
        guess = phi_lo + (target - v_lo) * (phi_hi - phi_lo) / (v_hi - v_lo)
    elif slope is not None:
        guess = phi_hi - (v_hi - target) / slope
    else:
        guess = 0.5 * (phi_lo + phi_hi)
    width = phi_hi - phi_lo
    # Illinois-like safeguard: bisect when one end keeps moving
    if moves_hi >= 3 or moves_lo >= 3:
        return 0.5 * (phi_lo + phi_hi)
    return min(max(guess, phi_lo + 0.02 * width), phi_hi - 0.02 * width)
