"""The jamming protocol of DESIGN §2: :func:`jam`, a search in packing fraction for a target Gamma_N or pressure.

The search is a small state and a loop over named steps, each a function of that state:

- :class:`_Search` holds the whole call (the settings, the trial history, the restarts, the totals, the start
  of the next trial) and :class:`_Configuration` the bracket of one configuration (one random start and the
  states minimized from it);
- :func:`_trial` minimizes one trial, :func:`_finish` the accepted packing; :func:`_update` moves the
  bracket; :func:`_abandon` is the restart rule and :func:`_restart` starts a fresh configuration;
  :func:`_recover` goes back to the jammed end after a collapse of the bracket; :func:`_next_start` makes
  the next trial's start (rescaled, or the linear response); :func:`_next_phi` picks its packing fraction.

docs/generate.md ("The jamming protocol", "The restart rule") describes the search and its measurements.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..box import Box
from ..contacts import contacts
from ..errors import ConvergenceError, ValidationError
from ..packing import Packing
from .initial import initial, redraw
from .minimize import MinimizeRun, minimize_run
from .response import _dilation_response
from .settings import (MAX_RESTARTS, FireParams, MinimizerSettings, SearchSettings, default_atol,
                       minimizer_settings, search_settings)

__all__ = ["jam", "SEARCH_STALL_STEPS", "TRIAL_POLISH_FLOOR", "MAX_COLLAPSES", "MAX_RESTARTS", "STALLED_TRIALS",
           "JUMP_SLOPES"]

#: Stall limit of the trial minimizations of :func:`jam` (at most its ``stall_steps``).
SEARCH_STALL_STEPS = 20_000
#: Trials are polished (double-double) when the float64 force floor exceeds this fraction of the target's
#: mean contact force: near 1e-3 the side of the window is no longer certain at the floor (Gamma_N still moves
#: after a trial first reaches it, by the drift measured in docs/generate.md, "The jamming protocol").
TRIAL_POLISH_FLOOR = 1e-4
#: Times the jam search may restart from the jammed side after its bracket shrank to round-off.
MAX_COLLAPSES = 3
#: Trials of one configuration that may stall (FIRE creeping along floppy modes) before jam abandons it.
STALLED_TRIALS = 3
#: jam abandons a configuration when its jammed branch above the window, continued to the lower end of the
#: bracket along this many times its secant slope, still lies above the window there ("jump").
JUMP_SLOPES = 1.0


def jam(n, target_gamma=None, target_pressure=None, rng=None, *, window=0.1, potential="soft-sphere",
        size_ratio=1.4, fraction_small=0.5, aspect=1.0, phi_start=0.86, phi_max=1.5, max_iterations=60,
        max_restarts=MAX_RESTARTS, search_tol=1e-6, tol=1e-12, atol=None, max_steps=1_000_000,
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
    (Cauchy-Schwarz: Gamma_N <= c sqrt(2 N_c E)). A trial that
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
        Fresh configurations the search may start from, >= 0 (24). Only
        whether the call fails depends on it: a packing that needed r
        restarts is the same for every ``max_restarts >= r``.
    search_tol : float
        Relative tolerance of the trial minimizations.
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
        trial), ``steps``, ``force_evaluations``,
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
    s = _Search.begin(n, rng, search_settings(
        target_gamma, target_pressure, window=window, phi_start=phi_start, phi_max=phi_max,
        max_iterations=max_iterations, max_restarts=max_restarts, search_tol=search_tol, numbering=numbering),
        dict(potential=potential, tol=tol, atol=atol, max_steps=max_steps, stall_steps=stall_steps, skin=skin,
             fire=fire), (size_ratio, fraction_small, aspect))
    while True:
        run, cost, restarts = _trial(s)
        pk, net = run.packing, run.network
        value = s.value(net)
        jammed = net.jammed and run.status == "converged"
        if run.status in ("stalled", "max_steps"):
            s.config.stalls += 1
        if jammed and s.lo_t <= value <= s.hi_t:
            s.record("search", s.current.phi, run, cost, net, "window", restarts)
            done, final, net = _finish(s, pk)
            if done is not None:
                return done
            pk, value, jammed = final.packing, s.value(net), net.jammed and final.status == "converged"
        else:
            s.record("search", s.current.phi, run, cost, net, "above" if net.jammed and value > s.hi_t else "below",
                     restarts)
        _update(s, pk, net, value, jammed, stalled=run.status in ("stalled", "max_steps"))
        phi = pk.phi
        cfg = s.config
        if cfg.hi is None and phi >= s.phi_cap * (1.0 - 1e-12):
            raise ConvergenceError(
                f"jam: target {s.search.what} = {s.search.target:g} is out of reach: at phi = {phi:.6g} (phi_max) "
                f"the minimized packing has {s.search.what} = {value:.3g}")
        phi_next = min(_next_phi(cfg.hi, cfg.lo, cfg.jammed_points, s.search.target, cfg.moves_hi, cfg.moves_lo),
                       s.phi_cap)
        collapsed = cfg.hi is not None and cfg.lo is not None and abs(cfg.hi.phi - cfg.lo.phi) <= 1e-12 * cfg.hi.phi
        if collapsed:
            cfg.collapses += 1
        reason = _abandon(cfg, collapsed, s.hi_t, s.search.max_iterations)
        if reason is not None:
            _restart(s, reason, pk, net, value, jammed)
            continue
        if collapsed:
            pk, phi_next = _recover(s)
        else:
            s.origin = "last"
        _next_start(s, pk, phi_next)


class _End(NamedTuple):
    """One end of the bracket: the last trial above the window (``hi``) or below it (``lo``).

    ``value``: its Gamma_N (or P), 0 for an unjammed ``lo``; ``packing``: the minimized state (None for an
    unjammed ``lo``); ``minimum``: for ``hi``, whether it is a converged jammed minimum; for ``lo``, whether
    the trial ended at a minimum (did not stall).
    """

    phi: float
    value: float
    packing: Packing | None
    minimum: bool


@dataclass
class _Configuration:
    """The search state of one configuration (one random start and the states minimized from it).

    ``hi``, ``lo``: the ends of the bracket (:class:`_End`); ``jammed_points``: ``(phi, value)`` of its
    jammed minima, for the secant; ``moves_hi``, ``moves_lo``: how often in a row that end moved;
    ``collapses``: brackets shrunk to round-off; ``stalls``: trials that stalled; ``trials``: minimizations.
    """

    hi: _End | None = None
    lo: _End | None = None
    jammed_points: list = field(default_factory=list)
    moves_hi: int = 0
    moves_lo: int = 0
    collapses: int = 0
    stalls: int = 0
    trials: int = 0


@dataclass
class _Search:
    """The state of one :func:`jam` call: its settings and what the search has done so far.

    ``start`` is the first random start and ``gen`` the stream it came from (the fresh starts of the restarts
    are drawn from it); ``current``, ``origin``, ``from_phi`` and ``start_cost`` describe the next trial's
    start; ``trials``, ``restart_log`` and ``totals`` become the metadata.
    """

    search: SearchSettings
    minimizer: MinimizerSettings
    start: Packing
    seed: int | None
    gen: np.random.Generator
    system: tuple                   # (size_ratio, fraction_small, aspect), for the record
    phi_cap: float
    trial_polish: bool
    energy_bound: float             # c of Gamma_N <= c sqrt(2 N_c E)
    clock: float
    atol_asked: float | None = None  # the caller's atol (None: the default floor), as recorded
    config: _Configuration = field(default_factory=_Configuration)
    trials: list = field(default_factory=list)
    restart_log: list = field(default_factory=list)
    totals: dict = field(default_factory=lambda: _cost())
    spent_before: float = 0.0       # force-evaluation equivalents of the configurations abandoned so far
    iterations: int = 0
    current: Packing | None = None
    origin: str = "random"
    from_phi: list | None = None
    start_cost: dict | None = None  # what making `current` cost (the linear response), added to its trial

    @classmethod
    def begin(cls, n, rng, search: SearchSettings, minimizer_kw: dict, system: tuple) -> "_Search":
        """The checked start of a search: settings, the random start, the float64 floor of the target."""
        clock = time.perf_counter()
        start, seed, gen = initial(n, search.phi_start, rng, *system)
        if search.phi_max <= start.phi:
            raise ValidationError(f"phi_max must be above phi_start = {start.phi:g}, got {search.phi_max!r}")
        minimizer = minimizer_settings(start.box, start.radii, **minimizer_kw)
        n = start.n
        # the box shrinks as phi grows: stop where it would become smaller than twice the interaction range
        reach = 2.0 * float(np.max(start.radii)) + minimizer.skin
        phi_cap = min(search.phi_max, start.phi * (min(start.box.lx, start.box.ly) / (2.0 * reach)) ** 2)
        scale = search.target * 2.0 * start.box.area if search.pressure else search.target
        # Gamma_N ~ N_c delta / sigma: below N eps L the overlaps are under one ulp of the positions, where the
        # float64 search cannot tell a jammed packing from an unjammed one (double-double helps only the polish)
        floor = n * np.finfo(np.float64).eps * max(start.box.lx, start.box.ly)
        if scale < floor:
            raise ValidationError(
                f"{search.target_name} = {search.target:g} is below the float64 resolution of this packing "
                f"(Gamma_N ~ {floor:.2g}: overlaps smaller than one unit in the last place of the positions)")
        # Gamma_N <= c * sum(delta/sigma) <= c * sqrt(N_c * 2E) with N_c <= 3N (six contacts a grain)
        c = 1.0 if minimizer.potential == "soft-sphere" else 2.0 * float(np.max(start.radii))
        # The float64 floor of the net force against the target's mean contact force (about 2N contacts of
        # length ~sigma carry Gamma_N): far below jamming-scale targets (N = 1024 at Gamma_N 1e-7: 1.6e-3) a
        # float64 trial stops at a residual where Gamma_N may still move by tens of residuals (the drift measured
        # in docs/generate.md, "The jamming protocol") and the side of the window is a guess, so there the trials
        # are polished too (double-double); elsewhere they run FIRE alone.
        f_target = scale / (2.0 * n * 2.0 * float(np.mean(start.radii)))
        trial_polish = default_atol(start.box, start.radii, minimizer.potential) > TRIAL_POLISH_FLOOR * f_target
        return cls(search, minimizer, start, seed, gen, system, phi_cap, trial_polish, c, clock,
                   atol_asked=minimizer_kw["atol"], current=start)

    @property
    def lo_t(self) -> float:
        return self.search.bounds[0]

    @property
    def hi_t(self) -> float:
        return self.search.bounds[1]

    def value(self, net) -> float:
        """The searched quantity of a contact network: its pressure or Gamma_N."""
        return net.pressure if self.search.pressure else net.gamma

    def minimize(self, pk, tol, stall_steps, *, renumber=False, polish=None) -> MinimizeRun:
        """One minimization of the search; a run that stalls or hits max_steps is returned, not raised.

        Near phi_J such a run is a packing that unjams slowly along a floppy mode, and the search treats it as
        not jammed. Trials run FIRE alone: near phi_J their states are rarely in Newton's basin (contacts open
        and close, the Hessian has negative modes), and the polish's factorizations in the trials cost more
        than the whole FIRE-only search (docs/generate.md); only the final minimization is polished, unless
        float64 cannot resolve the target (``trial_polish``). The energy stop is the Cauchy-Schwarz bound
        below which Gamma_N must end under the window.
        """
        gamma_lo = self.lo_t * 2.0 * pk.box.area if self.search.pressure else self.lo_t
        e_stop = (gamma_lo / self.energy_bound) ** 2 / (6.0 * self.start.n)
        settings = self.minimizer.replace(tol=tol, stall_steps=stall_steps,
                                          polish=self.trial_polish if polish is None else polish)
        return minimize_run(pk, settings, energy_stop=e_stop, renumber=renumber)

    def record(self, kind, start_phi, run, cost, net, side, restarts=0):
        """Append the record of one minimization to ``trials`` and its cost to ``totals``."""
        for key, value in cost.items():
            self.totals[key] += value
        self.trials.append({"phi": float(start_phi), "kind": kind, "configuration": len(self.restart_log),
                            "start": self.origin, "from_phi": self.from_phi, "status": run.status,
                            "restarts": restarts, **cost, "gamma": float(net.gamma),
                            "residual": float(net.residual), "jammed": bool(net.jammed), "side": side})

    def metadata(self, final: MinimizeRun, net) -> dict:
        """The metadata of the accepted packing."""
        s, m = self.search, self.minimizer
        size_ratio, fraction_small, aspect = self.system
        params = {"n": self.start.n, "target_gamma": None if s.pressure else s.target,
                  "target_pressure": s.target if s.pressure else None, "window": s.window,
                  "potential": m.potential, "size_ratio": float(size_ratio), "fraction_small": float(fraction_small),
                  "aspect": float(aspect), "phi_start": float(s.phi_start), "phi_max": s.phi_max,
                  "max_iterations": s.max_iterations, "max_restarts": s.max_restarts, "search_tol": s.search_tol,
                  "tol": m.tol, "atol": self.atol_asked, "max_steps": m.max_steps, "stall_steps": m.stall_steps,
                  "skin": m.skin, "fire": m.fire.to_dict(), "numbering": s.numbering}
        return {"protocol": "jam", "protocol_params": params, "seed": self.seed, **final.metadata(self.start.n),
                **self.totals, "iterations": self.iterations, "search_restarts": len(self.restart_log),
                "restart_log": self.restart_log, "phi_j": final.packing.phi, "pressure": net.pressure,
                "trials": self.trials, "wall_time": time.perf_counter() - self.clock}


def _trial(s: _Search):
    """One trial minimization from ``s.current`` to ``search_tol``: ``(run, its cost, FIRE restarts)``.

    FIRE crawls near phi_J: a trial that stalls or reaches max_steps is restarted once (fresh dt and alpha)
    from where it stopped, which tells a slow minimization from a packing that is unjamming.
    """
    s.iterations += 1
    s.config.trials += 1
    stall = min(s.minimizer.stall_steps, SEARCH_STALL_STEPS)
    runs = [s.minimize(s.current, s.search.search_tol, stall)]
    restarts = 0
    if runs[-1].status in ("stalled", "max_steps"):
        runs.append(s.minimize(runs[-1].packing, s.search.search_tol, stall))
        restarts = 1
    cost = _cost(*runs)
    if s.start_cost is not None:
        cost = {key: value + s.start_cost[key] for key, value in cost.items()}
    return runs[-1], cost, restarts


def _finish(s: _Search, pk: Packing):
    """Minimize a trial that landed in the window to ``tol`` (polished, renumbered): ``(Packing, run, its
    contact network)`` when it is still a converged jammed packing in the window, else ``(None, run, network)``
    and the search goes on from it."""
    final = s.minimize(pk, s.minimizer.tol, s.minimizer.stall_steps, renumber=s.search.numbering == "hilbert",
                       polish=True)
    net = contacts(final.packing, s.minimizer.potential)
    value = s.value(net)
    ok = final.status == "converged" and net.jammed and s.lo_t <= value <= s.hi_t
    s.origin, s.from_phi = "last", [float(pk.phi)]
    s.record("final", pk.phi, final, _cost(final), net, "window" if ok else ("above" if value > s.hi_t else "below"))
    if ok:
        return final.packing.replace(metadata=s.metadata(final, net)), final, net
    return None, final, net


def _update(s: _Search, pk: Packing, net, value: float, jammed: bool, stalled: bool) -> None:
    """Move the bracket of the configuration to the minimized state ``pk``.

    Jammed above the window (also when not converged: the search only needs the side) it becomes the upper
    end, else the lower one; converged jammed minima join the secant's points.
    """
    cfg = s.config
    phi = pk.phi
    if jammed:
        cfg.jammed_points.append((phi, value))
    if net.jammed and value > s.hi_t:
        cfg.hi = _End(phi, value, pk, jammed)
        cfg.moves_hi += 1
        cfg.moves_lo = 0
    else:
        cfg.lo = _End(phi, value if jammed else 0.0, pk if jammed else None, not stalled)
        cfg.moves_lo += 1
        cfg.moves_hi = 0


def _restart(s: _Search, reason, pk: Packing, net, value: float, jammed: bool) -> None:
    """Abandon the configuration for ``reason`` (``(kind, detail)`` of :func:`_abandon`) and start a fresh one
    from the same random stream; ConvergenceError when ``max_restarts`` are spent."""
    kind, detail = reason
    spent = sum(t["force_evaluation_equivalents"] for t in s.trials) - s.spent_before
    what, target, window = s.search.what, s.search.target, s.search.window
    if len(s.restart_log) >= s.search.max_restarts:
        raise ConvergenceError(
            f"jam: {what} = {target:g} ± {100 * window:g}% not reached from {s.search.max_restarts + 1} "
            f"configurations (the last abandoned: {detail}; last phi = {pk.phi:.10g}, {what} = {value:.3g}, "
            f"jammed = {jammed}); raise max_restarts or widen the window")
    s.restart_log.append({"reason": kind, "detail": detail, "trial": len(s.trials) - 1, "phi": float(pk.phi),
                          "gamma": float(net.gamma), "force_evaluation_equivalents": float(spent)})
    s.spent_before += spent
    s.config = _Configuration()
    s.current = redraw(s.start, s.gen)
    s.origin, s.from_phi, s.start_cost = "restart", None, None


def _recover(s: _Search):
    """After a collapse of the bracket: forget its lower end and decompress again from the jammed one.

    Gamma_N jumps across the bracket: the packing rearranged (or the lower end was a slow minimization that
    looked unjammed). Returns the state to go on from and its next packing fraction.
    """
    cfg = s.config
    cfg.lo = None
    cfg.moves_hi = cfg.moves_lo = 0
    s.origin = "jammed"
    return cfg.hi.packing, _next_phi(cfg.hi, None, cfg.jammed_points, s.search.target, 0, 0)


def _next_start(s: _Search, pk: Packing, phi_next: float) -> None:
    """The next trial's start: ``pk`` scaled to ``phi_next`` (the classic protocol: a packing that unjammed on
    decompression is compressed again from where it went, and finds its own phi_J), or, for a decompression
    below a converged jammed minimum above the window, that minimum's linear response (where the response
    is clearly not linear :func:`_dilation_response` declines and FIRE starts affinely; what it cost counts
    in the trial either way)."""
    s.from_phi = [float(pk.phi)]
    s.current = _scaled(pk, phi_next)
    s.start_cost = None
    hi = s.config.hi
    if hi is not None and hi.minimum and phi_next < hi.phi:
        m = s.minimizer
        response, s.start_cost = _dilation_response(hi.packing, phi_next, m.potential, tol=s.search.search_tol,
                                                    atol=m.atol, skin=m.skin)
        if response is not None:
            s.current, s.origin, s.from_phi = response.packing, "response", [float(hi.phi)]


def _scaled(packing: Packing, phi: float) -> Packing:
    """The packing with positions and box scaled affinely to packing fraction ``phi``."""
    k = math.sqrt(packing.phi / phi)
    box = Box(packing.box.lx * k, packing.box.ly * k)
    return Packing(packing.positions * k, packing.radii, box, packing.species)


def _branch_slope(jammed_points):
    """The secant slope d value / d phi through the last jammed minimum and the latest one at a clearly
    different phi, or None when there is none or it is not positive."""
    if not jammed_points:
        return None
    p2, v2 = jammed_points[-1]
    for p1, v1 in reversed(jammed_points[:-1]):
        if abs(p2 - p1) > 1e-9 * p2:
            slope = (v2 - v1) / (p2 - p1)
            return slope if slope > 0 else None
    return None


def _abandon(cfg: _Configuration, collapsed: bool, hi_t: float, max_iterations: int):
    """Why the search should abandon this configuration, as ``(reason, detail)``, or None to go on.

    The restart rule of :func:`jam` (docs/generate.md, "The restart rule"), tested in this order:
    ``collapse`` (the bracket shrank to round-off more than ``MAX_COLLAPSES`` times), ``jump`` (the jammed
    branch above, continued linearly along its secant slope to the lower end of the bracket, is still above
    the window there although the lower end is below it: Gamma_N jumps over the window inside the bracket),
    ``stalls`` (``STALLED_TRIALS`` trials stalled) and ``budget`` (``max_iterations`` minimizations).
    """
    if collapsed and cfg.collapses > MAX_COLLAPSES:
        return "collapse", f"the bracket shrank to round-off {cfg.collapses} times"
    hi, lo = cfg.hi, cfg.lo
    # (only between two minima: a stalled trial below may still be creeping down the branch)
    if hi is not None and lo is not None and hi.minimum and lo.minimum and lo.phi < hi.phi:
        slope = _branch_slope(cfg.jammed_points)
        if slope is not None:
            at_lo = hi.value - JUMP_SLOPES * slope * (hi.phi - lo.phi)
            if at_lo > hi_t:
                return "jump", (f"the jammed branch at phi = {hi.phi:.10g} ({hi.value:.3g}) extends to {at_lo:.3g} "
                                f"at phi = {lo.phi:.10g}, above the window, where the trial is below it")
    if cfg.stalls >= STALLED_TRIALS:
        return "stalls", f"{cfg.stalls} trials stalled"
    if cfg.trials >= max_iterations:
        return "budget", f"{max_iterations} minimizations"
    return None


def _cost(*runs) -> dict:
    """Steps, force evaluations, their equivalents (Newton's linear algebra included) and Newton solves."""
    return {"steps": sum(r.steps for r in runs),
            "force_evaluations": sum(r.force_evaluations for r in runs),
            "force_evaluation_equivalents": float(sum(r.force_evaluation_equivalents for r in runs)),
            "newton_solves": sum(r.newton_solves for r in runs)}


def _next_phi(hi, lo, jammed_points, target, moves_hi, moves_lo):
    """Next packing fraction of the jamming search (secant, safeguarded by the bracket)."""
    if hi is None:
        # everything so far is below the window: compress, by more each time
        return lo.phi + 0.01 * 2.0 ** min(moves_lo - 1, 5)
    slope = _branch_slope(jammed_points)
    if lo is None:
        if slope is None:
            # one jammed point: assume Gamma ~ (phi - phi_J) with phi_J 0.02 below, then aim
            slope = hi.value / 0.02
        return hi.phi - (hi.value - target) / slope
    if lo.value > 0.0:
        guess = lo.phi + (target - lo.value) * (hi.phi - lo.phi) / (hi.value - lo.value)
    elif slope is not None:
        guess = hi.phi - (hi.value - target) / slope
    else:
        guess = 0.5 * (lo.phi + hi.phi)
    width = hi.phi - lo.phi
    # Illinois-like safeguard: bisect when one end keeps moving
    if moves_hi >= 3 or moves_lo >= 3:
        return 0.5 * (lo.phi + hi.phi)
    return min(max(guess, lo.phi + 0.02 * width), hi.phi - 0.02 * width)
