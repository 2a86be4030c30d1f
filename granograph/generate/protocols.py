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

import numpy as np

from ..box import Box
from ..contacts import contacts
from ..errors import ConvergenceError, ValidationError
from ..packing import Packing
from .minimize import FireParams, _check_positive, _positive_number, check_settings, default_atol, minimize_run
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
#: Relative residuals at which a trial minimization of :func:`jam` pauses to ask whether the side of the
#: window it will end on is already certain (then it goes on to ``search_tol``).
SEARCH_STAGES = (1e-2, 3e-3, 1e-3)
#: ``C`` of the early side decision: a jammed trial at relative residual r whose Gamma_N (or P) is more
#: than ``C r`` (relative) outside the window ends there (derivation in docs/generate.md).
SIDE_MARGIN = 100.0


def resolve_rng(rng):
    """``(Generator, seed)`` from ``int | Generator | None``.

    ``None`` draws fresh entropy and records it, so every packing can be made
    again bit for bit from its metadata; a Generator is used as given and the
    seed is recorded as None.
    """
    if rng is None:
        seed = int(np.random.SeedSequence().entropy)
        return np.random.default_rng(seed), seed
    if isinstance(rng, np.random.Generator):
        return rng, None
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        if rng < 0:
            raise ValidationError(f"rng seed must be >= 0, got {rng}")
        return np.random.default_rng(int(rng)), int(rng)
    raise ValidationError(f"rng must be an int seed, a numpy.random.Generator or None, got {type(rng).__name__}")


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
    n = _check_positive("n", n, integer=True)
    size_ratio = _positive_number("size_ratio", size_ratio)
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
    if numbering not in NUMBERINGS:
        raise ValidationError(f"numbering must be one of {', '.join(NUMBERINGS)}; got {numbering!r}")
    return numbering


def _box_for(radii, phi, aspect):
    area = float(np.sum(np.pi * radii * radii) / phi)
    ly = float(np.sqrt(area / aspect))
    return Box(aspect * ly, ly)


def _initial(n, phi, rng, size_ratio, fraction_small, aspect):
    radii, species = bidisperse(n, size_ratio, fraction_small)
    phi = _positive_number("phi", phi)
    aspect = _positive_number("aspect", aspect)
    box = _box_for(radii, phi, aspect)
    gen, seed = resolve_rng(rng)
    pos = gen.uniform(0.0, [box.lx, box.ly], size=(n, 2))
    return Packing(pos, radii, box, species), seed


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
    start, seed = _initial(n, phi, rng, size_ratio, fraction_small, aspect)
    potential, tol, atol_v, max_steps, stall_steps, skin = check_settings(
        start.box, start.radii, potential, tol, atol, max_steps, stall_steps, skin)
    energy_floor = _check_positive("energy_floor", energy_floor)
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
        search_tol=1e-6, early_stop=False, tol=1e-12, atol=None, max_steps=1_000_000, stall_steps=50_000,
        skin=0.3, fire: FireParams = FireParams(), numbering="hilbert") -> Packing:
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
    residual) outside the window (near a minimum Gamma_N moves by less than
    that: docs/generate.md, "The jamming protocol"); such an early value is
    not used for the secant. A trial that decompresses from the last jammed
    minimum above the window starts from its linear response
    (:func:`granograph.generate.response.dilation_response`: the minimum of
    its contact network with two-sided springs in the dilated box) instead
    of the affinely scaled state: near jamming that is the new minimum up to
    the few contacts that change, and FIRE, which would crawl there along
    the soft modes, only finishes it. The accepted packing is
    minimized to ``tol``. A trial that stalls (20 000 steps without
    progress) or reaches ``max_steps`` is restarted once from where it
    stopped; if it stalls again it counts as not jammed at that phi unless
    it is jammed above the window (near phi_J such a packing is unjamming
    slowly along a floppy mode). When the bracket shrinks to round-off
    without a hit (Gamma_N jumps there: the packing rearranged), the search
    forgets the lower end and decompresses again from the jammed one, at
    most 3 times. Only a converged, jammed packing inside the window is
    returned.

    Parameters
    ----------
    n : int
        Number of grains.
    target_gamma, target_pressure : float
        Exactly one: the target internal virial Gamma_N, or pressure.
    rng : int, numpy.random.Generator or None
        Seed of the initial positions.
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
        Re-minimizations allowed before :class:`ConvergenceError`.
    search_tol : float
        Relative tolerance of the trial minimizations.
    early_stop : bool
        Stop trials whose side of the window is certain before
        ``search_tol`` (False). Measured (docs/generate.md, "Where the steps
        go"): within the spread between seeds at N = 1024, 1.4-2.4 times the
        evaluations at N = 4096 (more trials), so off by default.
    tol, atol, max_steps, stall_steps, skin, fire
        Minimizer settings of every minimization, see :func:`granograph.relax`.
    numbering : {"hilbert", "drawn"}
        Grain order of the result, as in :func:`fixed_phi`.

    Returns
    -------
    Packing
        Metadata: ``protocol = "jam"``, ``protocol_params``, ``seed``,
        ``phi_j`` (the final packing fraction), ``gamma``, ``pressure``,
        ``iterations`` (trial minimizations), ``steps``,
        ``force_evaluations``, ``force_evaluation_equivalents`` and
        ``newton_solves`` summed over all minimizations, ``wall_time``
        (seconds of the whole call), ``trials`` (one record a minimization,
        in order: ``kind`` "search" or "final", ``phi``, ``start`` —
        "random", "last" (the state the previous one ended in, rescaled),
        "jammed" (the last jammed state above the window, after a collapse of
        the bracket) or "response" (the linear response of that state, see
        above) — and ``from_phi``, ``status``, ``restarts``, ``early``
        (stopped by the side bound), ``steps``, ``force_evaluations``,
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
        When the target is out of reach (above Gamma_N at ``phi_max``), the
        bracket on phi shrank to round-off without hitting the window, or
        the window is not reached in ``max_iterations`` minimizations.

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
    target = _positive_number("target_pressure" if use_p else "target_gamma", target_pressure if use_p else target_gamma)
    window = _positive_number("window", window)
    if window >= 1.0:
        raise ValidationError(f"window is relative and must be in (0, 1), got {window!r}")
    max_iterations = _check_positive("max_iterations", max_iterations, integer=True)
    search_tol = _positive_number("search_tol", search_tol)
    if not isinstance(early_stop, (bool, np.bool_)):
        raise ValidationError(f"early_stop must be True or False, got {early_stop!r}")
    stages = tuple(s for s in SEARCH_STAGES if s > search_tol) if early_stop else ()
    phi_max = _positive_number("phi_max", phi_max)
    numbering = _check_numbering(numbering)
    start, seed = _initial(n, phi_start, rng, size_ratio, fraction_small, aspect)
    if phi_max <= start.phi:
        raise ValidationError(f"phi_max must be above phi_start = {start.phi:g}, got {phi_max!r}")
    potential, tol, atol_v, max_steps, stall_steps, skin = check_settings(
        start.box, start.radii, potential, tol, atol, max_steps, stall_steps, skin)
    n = start.n
    # the box shrinks as phi grows: stop where it would become smaller than twice the interaction range
    reach = 2.0 * float(np.max(start.radii)) + skin
    phi_cap = min(phi_max, start.phi * (min(start.box.lx, start.box.ly) / (2.0 * reach)) ** 2)
    scale = target * 2.0 * start.box.area if use_p else target
    # Gamma_N ~ N_c delta / sigma: below N eps L the overlaps are under one ulp of the positions, where the
    # float64 search cannot tell a jammed packing from an unjammed one (double-double helps only the polish)
    floor = n * np.finfo(np.float64).eps * max(start.box.lx, start.box.ly)
    if scale < floor:
        what = "target_pressure" if use_p else "target_gamma"
        raise ValidationError(
            f"{what} = {target:g} is below the float64 resolution of this packing (Gamma_N ~ {floor:.2g}: "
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

    totals = _cost()        # over every minimization of the call
    trials = []             # one record a minimization of the search, and the final one (metadata["trials"])
    # hi: (phi, value, Packing, residual if it stopped early else inf, whether it is a converged jammed
    # minimum); lo: (phi, value, Packing or None), value 0 when it is not jammed
    hi = lo = None
    jammed_points = []      # (phi, value) of jammed minima, for the secant slope
    current = start
    moves_hi = moves_lo = 0
    last = None
    collapses = 0
    origin, from_phi, r_parent = "random", None, math.inf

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

    def record(kind, start_phi, run, cost, net, side, restarts=0, early=False):
        for key, value in cost.items():
            totals[key] += value
        trials.append({"phi": float(start_phi), "kind": kind, "start": origin, "from_phi": from_phi,
                       "status": run.status, "restarts": restarts, "early": early, **cost,
                       "gamma": float(net.gamma), "residual": float(net.residual), "jammed": bool(net.jammed),
                       "side": side})

    start_cost = None       # what making `current` cost (the linear response), added to its trial
    for iteration in range(1, int(max_iterations) + 1):
        run, cost, restarts, early = trial(current, r_parent)
        if start_cost is not None:
            cost = {key: value + start_cost[key] for key, value in cost.items()}
        pk, net = run.packing, run.network
        value = net.pressure if use_p else net.gamma
        jammed = net.jammed and run.status == "converged"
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
                          "search_tol": search_tol, "early_stop": bool(early_stop), "tol": tol, "atol": atol, "max_steps": max_steps,
                          "stall_steps": stall_steps, "skin": skin, "fire": fire.to_dict(), "numbering": numbering}
                meta = {"protocol": "jam", "protocol_params": params, "seed": seed, **final.metadata(n),
                        **totals, "iterations": iteration,
                        "phi_j": pk_f.phi, "pressure": net_f.pressure, "trials": trials,
                        "wall_time": time.perf_counter() - clock}
                return pk_f.replace(metadata=meta)
            pk, net, value, jammed = pk_f, net_f, value_f, net_f.jammed and final.status == "converged"
        else:
            record("search", current.phi, run, cost, net, "above" if net.jammed and value > hi_t else "below",
                   restarts, early)
        phi = pk.phi
        last = (phi, value, jammed)
        if jammed and not early:
            # the secant runs through minima only: an early value is still above its minimum's by up to C r
            jammed_points.append((phi, value))
        if net.jammed and value > hi_t:
            # above the window (also when not converged: the search only needs the side)
            hi = (phi, value, pk, r_parent, jammed and not early)
            moves_hi += 1
            moves_lo = 0
        else:
            lo = (phi, value if jammed else 0.0, pk if jammed else None)
            moves_lo += 1
            moves_hi = 0
        if hi is None and phi >= phi_cap * (1.0 - 1e-12):
            what = "pressure" if use_p else "Gamma_N"
            raise ConvergenceError(
                f"jam: target {what} = {target:g} is out of reach: at phi = {phi:.6g} (phi_max) the minimized "
                f"packing has {what} = {value:.3g}")
        phi_next = min(_next_phi(hi, lo, jammed_points, target, moves_hi, moves_lo), phi_cap)
        if hi is not None and lo is not None and abs(hi[0] - lo[0]) <= 1e-12 * hi[0]:
            # Gamma_N jumps across the bracket: the packing rearranged (or lo was a slow minimization that
            # looked unjammed). Forget lo and decompress again from the jammed side, a few times at most.
            collapses += 1
            if collapses > MAX_COLLAPSES:
                what = "pressure" if use_p else "Gamma_N"
                raise ConvergenceError(
                    f"jam: the bracket on phi shrank to round-off {collapses} times (last at phi = {phi:.16g}) "
                    f"without a jammed packing with {what} in {lo_t:.3g} .. {hi_t:.3g} (last {what} = "
                    f"{value:.3g}, jammed = {jammed}); widen the window")
            lo = None
            moves_hi = moves_lo = 0
            phi_next = _next_phi(hi, lo, jammed_points, target, moves_hi, moves_lo)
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
    what = "pressure" if use_p else "Gamma_N"
    raise ConvergenceError(
        f"jam: {what} = {target:g} ± {100 * window:g}% not reached in {max_iterations} minimizations "
        f"(last: phi = {last[0]:.10g}, {what} = {last[1]:.3g}, jammed = {last[2]}); "
        "raise max_iterations or widen the window")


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
