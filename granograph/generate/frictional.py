"""Static frictional packings: :func:`frictional_fixed_phi` and :func:`frictional_jam` (docs/generate.md,
"Frictional packings").

Both start from the seeded random start of the frictionless protocols (:func:`initial.initial`, at
``phi_start``), run the damped dynamics of :mod:`granograph.generate.granular` from rest with friction off
(the law at ``mu = 0``, LAMMPS's stage A), switch friction on, compress the box isotropically and affinely (constant rate, then a decelerating tail) and relax the
damped dynamics at fixed box until the largest net force and the largest net torque over radius are below
``tol`` times the mean contact force. :func:`frictional_jam` repeats compression (or decompression) and
relaxation, by secant steps inside a bracket, until the static pressure is in a window around the target.
The packing's metadata carry the law, the tangential history (so that
:func:`~granograph.generate.granular.frictional_contacts` rebuilds the network with its full force vectors),
what every stage did, and the residuals of that network.
"""
from __future__ import annotations

import math

import numpy as np

from .._checks import flag, one_of, positive_number
from .._provenance import VERSION
from ..box import Box
from ..packing import Packing
from ..errors import ConvergenceError, ValidationError
from .granular import GranularState, compression_schedule, frictional_contacts, history_record, run_stage, \
    torque_residual
from .initial import bidisperse, box_for, initial
from .settings import NUMBERINGS, ContactLaw, FrictionalSearch, FrictionalSettings

__all__ = ["frictional_fixed_phi", "frictional_jam", "FINAL_RETRIES", "CREEP_TRIALS", "UNJAMMED_STEP"]

#: Relaxed states of :func:`frictional_jam` that may end at ``max_relax_steps`` (still creeping: slow sliding
#: near jamming) and be searched on from, before the search gives up with that status.
CREEP_TRIALS = 3
#: The smallest step in phi from an unjammed state (P = 0), doubled while the states stay unjammed.
UNJAMMED_STEP = 1e-3

#: Relaxations the final check may add, each with the tolerance halved, when the network of the returned
#: packing (its own summation order) misses ``tol`` although the compiled loop's check passed.
FINAL_RETRIES = 4


def _setup(n, rng, system, law, settings):
    """The random start at ``phi_start`` after the frictionless stage: ``(GranularState, seed, record)``.

    The stage is LAMMPS's stage A of ``shared/peers/frictional_packing.in``: ``settings.frictionless_steps``
    steps of the damped dynamics from rest with the contact law at ``mu = 0`` (the tangential history it
    leaves, ``-x_gamma_t eta_n m_eff v_t / k_t`` a pair, is carried on, as LAMMPS carries it).
    """
    size_ratio, fraction_small, aspect = system
    start, seed, _ = initial(n, settings.phi_start, rng, size_ratio, fraction_small, aspect)
    reach = 2.0 * float(np.max(start.radii)) + settings.skin
    if start.box.lx < 2.0 * reach or start.box.ly < 2.0 * reach:
        raise ValidationError(f"n = {n} grains make a box {start.box.lx:g} x {start.box.ly:g} at phi_start, smaller "
                              f"than twice the interaction range plus skin ({reach:g}); use more grains")
    state = GranularState.at_rest(start, law)
    rec = run_stage(state, law.replace(mu=0.0), settings, max_steps=settings.frictionless_steps)
    return state, seed, {"kind": "frictionless", **rec}


def _compress(state, target_sides, law, settings, stages, n_first=None):
    """Run the compression schedule to ``target_sides``; appends one record per stage to ``stages``."""
    for lx1, ly1, steps in compression_schedule((state.lx, state.ly), target_sides, settings, n_first):
        rec = run_stage(state, law, settings, box=(lx1, ly1), n_ramp=steps)
        stages.append({"kind": "compression", **rec})


def _relax(state, law, settings, stages, tol=None, max_steps=None):
    rec = run_stage(state, law, settings, tol=settings.tol if tol is None else tol,
                    max_steps=settings.max_relax_steps if max_steps is None else max_steps)
    stages.append({"kind": "relaxation", **rec})
    return rec


def _packing(state, species):
    """The state as a Packing in its periodic box."""
    return Packing(state.pos.copy(), state.radii, Box(state.lx, state.ly), species)


def _finish(state, species, law, settings, stages, numbering):
    """Relax to the static state, check it on the returned packing's own network (relaxing on with the
    tolerance halved, at most :data:`FINAL_RETRIES` times), renumber; ``(packing, network, record)``."""
    rec = _relax(state, law, settings, stages)
    tol = settings.tol
    atol = floor = settings.floor(Box(state.lx, state.ly), state.radii, law)
    retries = 0
    while True:
        pk = _packing(state, species)
        order = None
        if numbering == "hilbert":
            pk, order = pk.spatially_sorted()
        hist = history_record(state.keys, state.vals, state.pos.shape[0], order)
        pk = pk.replace(metadata={"contact_law": law.to_dict(), "tangential_history": hist})
        net = frictional_contacts(pk)
        fres, tres = net.residual, torque_residual(net)
        status = rec["status"]
        if status == "no-contacts" or net.n_contacts == 0:
            status = "unjammed-no-contacts"
            break
        if status != "converged":
            break
        # near jamming tol <|f|> can be below the float64 floor: the floor is then the test
        bound = max(settings.tol, floor / net.mean_force)
        if fres <= bound and tres <= bound:
            break
        if retries >= FINAL_RETRIES:
            status = "final-check"
            break
        retries += 1
        tol *= 0.5
        atol *= 0.5
        rec = _relax(state, law, settings.replace(atol=atol), stages, tol=tol)
    floor_limited = net.n_contacts > 0 and settings.tol * net.mean_force < floor
    final = {"status": status, "residual": fres, "torque_residual": tres, "final_retries": retries,
             "atol": floor, "floor_limited": bool(floor_limited)}
    return pk, net, final


def _metadata(pk, net, final, stages, head):
    sliding = int(net.metadata["n_sliding"])
    return {**head, "potential": net.potential, "mu": head["contact_law"]["mu"], "status": final["status"],
            "residual": final["residual"], "torque_residual": final["torque_residual"],
            "final_retries": final["final_retries"], "atol": final["atol"],
            "floor_limited": final["floor_limited"], "steps": int(sum(s["steps"] for s in stages)),
            "neighbor_builds": int(sum(s.get("builds", 0) for s in stages)), "stages": stages,
            "gamma": net.gamma, "pressure": net.pressure, "z": net.z, "n_contacts": net.n_contacts,
            "n_rattlers": net.n_rattlers, "n_mobilised": net.n_mobilised, "n_sliding": sliding,
            "jammed": bool(net.jammed), "granograph_version": VERSION}


def _records(mu, kt, eta_n, x_gamma_t, density, dynamics):
    law = ContactLaw(mu, 1.0, kt, eta_n, x_gamma_t, density)
    return law, FrictionalSettings(**dynamics)


def _raise_if(strict, pk):
    status = pk.metadata["status"]
    if strict and status in ("max_steps", "final-check"):
        raise ConvergenceError(f"the frictional relaxation ended with status {status!r} (residual "
                               f"{pk.metadata['residual']:.3g}, torque residual {pk.metadata['torque_residual']:.3g}, "
                               f"tol {pk.metadata['dynamics']['tol']:g}); raise max_relax_steps", status=status)


def frictional_fixed_phi(n, phi, mu, rng=None, *, size_ratio=1.4, fraction_small=0.5, aspect=1.0,
                         kt=0.5, eta_n=0.5, x_gamma_t=1.0, density=1.0, dt=0.05, drag=0.02, drag_rot=0.005,
                         skin=0.2, phi_start=0.80, frictionless_steps=20_000, compress_steps=200_000,
                         tail_stages=20, tol=1e-11, max_relax_steps=4_000_000, check_every=1000, atol=None,
                         strict=True, numbering="hilbert"):
    """A static frictional packing at packing fraction ``phi``.

    The random start of :func:`granograph.fixed_phi` at ``phi_start``, ``frictionless_steps`` steps of the
    damped dynamics from rest without friction (the law at ``mu = 0``), friction switched on, an isotropic affine compression to ``phi`` (constant rate over 90 % of the
    change of box length in ``compress_steps`` steps, then ``tail_stages`` stages that each remove half of
    what is left at half the rate, and a last one to ``phi`` exactly), then damped dynamics at fixed box
    until ``max_i |F_i|`` and ``max_i |tau_i| / R_i`` are both ``<= tol <|f|>`` (static forces: velocities
    zero). The protocol of ``shared/peers/frictional_packing.in``, step for step.

    Parameters
    ----------
    n : int
        Number of grains.
    phi : float
        Target packing fraction, > 0 (below the frictional jamming point the packing unjams: status
        ``unjammed-no-contacts``).
    mu : float
        Friction coefficient, >= 0.
    rng : int, numpy.random.Generator or None
        Seed of the start; the same seed gives the same packing bit for bit.
    size_ratio, fraction_small, aspect : float
        The mixture and the box aspect ``lx / ly``, as :func:`granograph.fixed_phi`.
    kt, eta_n, x_gamma_t, density : float
        The contact law (:class:`~granograph.generate.settings.ContactLaw`; ``kn`` is 1, the unit of force).
    dt, drag, drag_rot, skin, phi_start, frictionless_steps, compress_steps, tail_stages, tol, max_relax_steps,
    check_every, atol
        The dynamics and the stopping rule (:class:`~granograph.generate.settings.FrictionalSettings`; ``atol``
        None: the float64 floor ``8 eps max(lx, ly) kn`` of the residuals, which decides near jamming).
    strict : bool
        Raise :class:`~granograph.ConvergenceError` when the relaxation reaches ``max_relax_steps`` (else
        return the packing with status ``max_steps``).
    numbering : {"hilbert", "drawn"}
        Grain order of the result, as :func:`granograph.fixed_phi`.

    Returns
    -------
    Packing
        Wrapped positions; metadata: ``protocol`` ``"frictional-fixed-phi"``, ``protocol_params``, ``seed``,
        ``mu``, ``contact_law``, ``dynamics``, ``tangential_history`` (read by
        :func:`granograph.frictional_contacts`, which gives the network with the full force vectors),
        ``status`` (``converged``, ``unjammed-no-contacts``, ``max_steps``), ``residual`` and
        ``torque_residual`` (of that network), ``atol`` (the absolute floor used) and ``floor_limited``
        (True when ``tol <|f|>`` was below it, so that the floor decided), ``stages`` (each stage: kind,
        status, steps, phi, pressure, the last static check), ``steps``, ``gamma``, ``pressure``, ``z``, ``n_contacts``, ``n_rattlers``,
        ``n_mobilised``, ``n_sliding`` and ``jammed`` (the generalized isostatic rule).

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.frictional_fixed_phi(64, 0.86, 0.5, rng=1, compress_steps=2000, tail_stages=4)
    >>> pk.metadata["status"], pk.metadata["mu"]
    ('converged', 0.5)
    """
    dynamics = dict(dt=dt, drag=drag, drag_rot=drag_rot, skin=skin, phi_start=phi_start,
                    frictionless_steps=frictionless_steps, compress_steps=compress_steps, tail_stages=tail_stages,
                    tol=tol, max_relax_steps=max_relax_steps, check_every=check_every, atol=atol)
    law, settings = _records(mu, kt, eta_n, x_gamma_t, density, dynamics)
    phi = positive_number("phi", phi)
    strict = flag("strict", strict)
    numbering = one_of("numbering", numbering, NUMBERINGS)
    state, seed, pre = _setup(n, rng, (size_ratio, fraction_small, aspect), law, settings)
    species = _species(n, size_ratio, fraction_small)
    target = box_for(state.radii, phi, aspect)
    stages = [pre]
    _compress(state, (target.lx, target.ly), law, settings, stages)
    pk, net, final = _finish(state, species, law, settings, stages, numbering)
    params = {"n": int(n), "phi": float(phi), "mu": law.mu, "size_ratio": float(size_ratio),
              "fraction_small": float(fraction_small), "aspect": float(aspect), "numbering": numbering}
    head = {"protocol": "frictional-fixed-phi", "protocol_params": params, "seed": seed,
            "contact_law": law.to_dict(), "dynamics": settings.to_dict()}
    pk = pk.replace(metadata=_metadata(pk, net, final, stages, head))
    _raise_if(strict, pk)
    return pk


def _species(n, size_ratio, fraction_small):
    return bidisperse(n, size_ratio, fraction_small)[1]


def _sides(state, phi):
    """Box sides at packing fraction ``phi`` with the state's aspect."""
    f = math.sqrt(state.phi / phi)
    return state.lx * f, state.ly * f


def frictional_jam(n, mu, target_pressure, rng=None, *, window=0.1, phi_max=1.2, max_iterations=30, slope=0.5,
                   size_ratio=1.4, fraction_small=0.5, aspect=1.0, kt=0.5, eta_n=0.5, x_gamma_t=1.0, density=1.0,
                   dt=0.05, drag=0.02, drag_rot=0.005, skin=0.2, phi_start=0.80, frictionless_steps=20_000,
                   compress_steps=200_000, tail_stages=20, tol=1e-11, max_relax_steps=4_000_000, check_every=1000,
                   atol=None, strict=True, numbering="hilbert"):
    """A static frictional packing at a target pressure (within ``window``).

    The start of :func:`frictional_fixed_phi`; the box is compressed at the constant rate that takes phi
    from ``phi_start`` up by 0.05 in ``compress_steps`` steps until the pressure (of the moving packing)
    reaches ``target_pressure``, and relaxed to a static state. Then, while the static pressure is outside
    ``target (1 +- window)``, the box is compressed or decompressed to the phi of a secant step on
    P(phi) (the last two static states, or the first with the guess ``slope``; bisection inside the bracket
    of states below and above the window when the secant leaves it) with the decelerating schedule of
    :func:`frictional_fixed_phi` at that rate, and relaxed again: at most ``max_iterations`` relaxed states.
    A relaxation that ends at ``max_relax_steps`` (creeping: slow sliding near jamming) is searched on from
    like any state, at most :data:`CREEP_TRIALS` times (from inside the window by a step towards the target
    that moves the pressure by about half the window); ``metadata["creeping_trials"]`` counts them.
    From an unjammed state (P = 0, no secant) the step is at least :data:`UNJAMMED_STEP`, and at least twice
    the last one when the last state was unjammed too; an end of the bracket that the secant crosses twice
    in a row is dropped as stale (the pressure at a phi depends on the path) and the secant followed
    (``metadata["stale_bracket_ends"]`` counts them; docs/generate.md, "Frictional packings").

    Parameters
    ----------
    n, mu, rng
        As :func:`frictional_fixed_phi`.
    target_pressure : float
        Target pressure ``Gamma_N / (2 lx ly)``, > 0.
    window, phi_max, max_iterations, slope
        The search (:class:`~granograph.generate.settings.FrictionalSearch`).
    size_ratio, fraction_small, aspect, kt, eta_n, x_gamma_t, density, dt, drag, drag_rot, skin, phi_start,
    frictionless_steps, compress_steps, tail_stages, tol, max_relax_steps, check_every, atol, strict, numbering
        As :func:`frictional_fixed_phi`.

    Returns
    -------
    Packing
        As :func:`frictional_fixed_phi`, with ``protocol`` ``"frictional-jam"`` and ``trials`` (every
        relaxed state: ``phi``, ``pressure``, ``side`` ``"below"``, ``"window"``, ``"above"``, ``status``);
        ``phi_j`` is None (frictional packings have no one jamming point).

    Raises
    ------
    ConvergenceError
        No static state in the window after ``max_iterations`` (with ``strict``), or the target above the
        pressure at ``phi_max`` ("out of reach").

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.frictional_jam(64, 0.5, target_pressure=1e-3, rng=2, compress_steps=4000, tail_stages=4)
    >>> abs(pk.metadata["pressure"] / 1e-3 - 1) <= 0.1
    True
    """
    search = FrictionalSearch(target_pressure, window, phi_max, max_iterations, slope)
    dynamics = dict(dt=dt, drag=drag, drag_rot=drag_rot, skin=skin, phi_start=phi_start,
                    frictionless_steps=frictionless_steps, compress_steps=compress_steps, tail_stages=tail_stages,
                    tol=tol, max_relax_steps=max_relax_steps, check_every=check_every, atol=atol)
    law, settings = _records(mu, kt, eta_n, x_gamma_t, density, dynamics)
    strict = flag("strict", strict)
    numbering = one_of("numbering", numbering, NUMBERINGS)
    if search.phi_max <= settings.phi_start:
        raise ValidationError(f"phi_max ({search.phi_max}) must be above phi_start ({settings.phi_start})")
    state, seed, pre = _setup(n, rng, (size_ratio, fraction_small, aspect), law, settings)
    species = _species(n, size_ratio, fraction_small)
    lo_w, hi_w = search.bounds
    target = search.target_pressure
    # the rate: phi up by 0.05 from phi_start in compress_steps steps, as box length per step
    l_start = state.lx
    rate = (l_start - _sides(state, settings.phi_start + 0.05)[0]) / settings.compress_steps
    stages = [pre]
    max_sides = _sides(state, search.phi_max)
    n_ramp = max(1, int(math.ceil((state.lx - max_sides[0]) / rate)))
    rec = run_stage(state, law, settings, box=max_sides, n_ramp=n_ramp, p_stop=target)
    stages.append({"kind": "compression", **rec})
    if rec["status"] != "pressure":
        raise ConvergenceError(f"target_pressure {target:g} is out of reach: the pressure at phi_max = "
                               f"{search.phi_max} is {rec['pressure']:.3g}", status="out-of-reach")
    trials = []
    below = None  # (phi, pressure) of the last static state below the window
    above = None
    prev = None
    last_step = last_side = last_crossed = None
    creeps = drops = 0
    status = None
    while True:
        pk, net, final = _finish(state, species, law, settings, stages, numbering)
        p = net.pressure if net.n_contacts else 0.0
        side = "below" if p < lo_w else ("above" if p > hi_w else "window")
        phi_now = state.phi
        trials.append({"phi": phi_now, "pressure": p, "side": side, "status": final["status"],
                       "stage": len(stages) - 1})
        creeping = final["status"] in ("max_steps", "final-check")
        if creeping:
            creeps += 1
            if creeps > CREEP_TRIALS:
                status = final["status"]
                break
        elif side == "window":
            status = "converged"
            break
        if len(trials) >= search.max_iterations:
            status = final["status"] if creeping else "max_iterations"
            break
        if side == "below":
            below = (phi_now, p)
        elif side == "above":
            above = (phi_now, p)
        s = None
        if prev is not None and p > 0.0 and prev[1] > 0.0 and prev[0] != phi_now:
            sec = (p - prev[1]) / (phi_now - prev[0])
            if sec > 0.0:
                s = sec
        slope = search.slope if s is None else s
        step = (target - p) / slope
        if p == 0.0:
            # unjammed: the distance to the jamming point has nothing to do with target / slope (1e-8 in phi
            # at P = 1e-8)
            step = max(step, UNJAMMED_STEP)
        if s is None and last_step is not None and last_side == side:
            # no secant (an unjammed state) on the same side as before: double the step, so that a state far
            # below the frictional jamming point is left in a few states
            step = math.copysign(max(abs(step), 2.0 * abs(last_step)), step)
        if creeping and side == "window":
            # in the window but still creeping at the step limit: a small step towards the target, one that
            # moves the pressure by about half the window, and relax again from there
            step = math.copysign(max(abs(step), 0.5 * search.window * target / slope), target - p)
        nxt = min(phi_now + step, phi_now + 0.02, search.phi_max)
        if below is not None and above is not None and not (below[0] < nxt < above[0]):
            # the pressure at a phi depends on the path (friction): an end of the bracket that the secant
            # crosses twice in a row is stale (a state made from the other side); drop it and follow the secant
            crossed = "above" if nxt >= above[0] else "below"
            if crossed == last_crossed:
                drops += 1
                if crossed == "above":
                    above = None
                else:
                    below = None
                last_crossed = None
            else:
                last_crossed = crossed
                nxt = 0.5 * (below[0] + above[0])
        else:
            last_crossed = None
        prev = (phi_now, p)
        last_step, last_side = nxt - phi_now, side
        sides = _sides(state, nxt)
        n_first = max(18, int(math.ceil(0.9 * abs(state.lx - sides[0]) / rate)))
        _compress(state, sides, law, settings, stages, n_first)
    final["status"] = status
    params = {"n": int(n), "mu": law.mu, "target_pressure": target, "window": search.window,
              "phi_max": search.phi_max, "max_iterations": search.max_iterations, "slope": search.slope,
              "size_ratio": float(size_ratio), "fraction_small": float(fraction_small), "aspect": float(aspect),
              "numbering": numbering}
    head = {"protocol": "frictional-jam", "protocol_params": params, "seed": seed, "contact_law": law.to_dict(),
            "dynamics": settings.to_dict(), "search": search.to_dict(), "trials": trials, "iterations": len(trials),
            "creeping_trials": creeps, "stale_bracket_ends": drops,
            "phi_j": None}
    pk = pk.replace(metadata=_metadata(pk, net, final, stages, head))
    if strict and status == "max_iterations":
        raise ConvergenceError(f"frictional_jam found no static state with pressure in [{lo_w:.3g}, {hi_w:.3g}] in "
                               f"{search.max_iterations} relaxations (last {trials[-1]['pressure']:.3g} at phi "
                               f"{trials[-1]['phi']:.6g}); raise max_iterations or widen the window",
                               status="max_iterations")
    _raise_if(strict, pk)
    return pk
