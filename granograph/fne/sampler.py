"""Force sets drawn uniformly on an FNE polytope: :func:`sample_force_network_ensemble`.

A hit-and-run Markov chain (random-scan coordinate directions or isotropic
ones) on the polytope's null-space coordinates, the observables of its
diagnostics (the largest force, single forces, the x of a few m-grain
clusters, fixed projections) and their autocorrelation times, gathered into
:class:`FNESamples`.
"""
from __future__ import annotations

import time

import numpy as np

from .._kernels.fne import coordinate_steps, hit_and_run_steps
from .._seeds import seeded
from ..errors import GranographError, ValidationError
from ..packing import _int_value
from .autocorrelation import integrated_autocorrelation_time
from .polytope import force_polytope
from .values import FNESamples, ForcePolytope

__all__ = ["sample_force_network_ensemble", "FNE_METHODS", "MIN_DIAGNOSTIC_SAMPLES", "SYNC_SWEEPS", "OBSERVABLE_M"]

#: Chains of :func:`sample_force_network_ensemble`.
FNE_METHODS = ("coordinate", "hit-and-run")
#: Fewer kept samples than this get no tau and ESS (NaN): Sokal's window needs a series to work on.
MIN_DIAGNOSTIC_SAMPLES = 10
#: Sweeps between the chain's returns onto the constraints (each kept sample is recomputed exactly anyway).
SYNC_SWEEPS = 16
#: Cluster size of the Gamma_m observables of the diagnostics.
OBSERVABLE_M = 8


def _observables(p: ForcePolytope, n_contacts: int = 4, n_clusters: int = 4, n_projections: int = 2):
    """Names and the linear weights (n_lin, Nc) of the diagnostics' observables (``max_force`` comes first, apart).

    Gamma_m of cluster A (half rule, DESIGN §6) is linear in the forces:
    ``sum_c ([i in A] |d_ij| + [j in A] |d_ji|) f_c`` (internal contacts
    get ``|d_ij| + |d_ji| = r_ij``).
    """
    from ..clusters import sample_clusters

    net = p.network
    nc = p.n_contacts
    fbar = p.mean_force
    names, rows = ["max_force"], []
    for c in np.unique(np.linspace(0, nc - 1, min(n_contacts, nc)).astype(np.int64)).tolist():
        w = np.zeros(nc)
        w[c] = 1.0 / fbar
        names.append(f"force[{int(p.contacts[c])}]")
        rows.append(w)
    nonr = np.flatnonzero(~net.rattlers)
    cs = None
    if nonr.size >= OBSERVABLE_M:
        seeds = nonr[np.unique(np.linspace(0, nonr.size - 1, min(n_clusters, nonr.size)).astype(np.int64))]
        try:
            cs = sample_clusters(net, OBSERVABLE_M, seeds=seeds)
        except GranographError:  # a seed in a piece of fewer than m grains: the other observables do
            pass
    if cs is not None:
        arm_i = np.hypot(*(net.lever_arms[p.contacts]).T)
        arm_j = np.hypot(*(net.lever_arms[p.contacts] - net.branches[p.contacts]).T)
        e = net.edges[p.contacts]
        for k, g in enumerate(cs.seeds.tolist()):
            inside = np.zeros(net.n_grains, bool)
            inside[cs.members[cs.offsets[k]:cs.offsets[k + 1]]] = True
            w = inside[e[:, 0]] * arm_i + inside[e[:, 1]] * arm_j
            names.append(f"x[{g}]")
            rows.append(w * nonr.size / p.gamma)
    if p.dimension:
        # fixed directions (seed 0): the same observables whatever the chain's seed
        u = np.random.default_rng(0).normal(size=(n_projections, p.dimension))
        u /= np.linalg.norm(u, axis=1)[:, None]
        for k in range(n_projections):
            names.append(f"projection[{k}]")
            rows.append((u[k] @ p.basis) / fbar)
    return tuple(names), np.array(rows).reshape(len(rows), nc)


def _sweeps(value, name, default):
    if value is None:
        return default
    v = _int_value(value, name, "a whole number of sweeps")
    if v < 0 or (name == "thin" and v < 1):
        raise ValidationError(f"{name} must be {'>= 1' if name == 'thin' else '>= 0'} sweeps, got {value!r}")
    return v


def sample_force_network_ensemble(net, n_samples: int, *, gamma: float | None = None, rng=None, thin: int | None = None,
                                  burn_in: int | None = None, method: str = "coordinate") -> FNESamples:
    """Draw force sets uniformly on a network's FNE polytope by a hit-and-run Markov chain.

    Each step picks a direction ``v`` in the null space of ``[A; r^T]``,
    finds the chord ``{t : f + t v >= 0}`` (end points
    ``max_{v_c > 0} -f_c / v_c`` and ``min_{v_c < 0} -f_c / v_c``) and moves
    to a point drawn uniformly on it. Every step leaves the uniform measure
    on the polytope invariant (it is the conditional of the uniform measure
    on the line: a Gibbs step), and every step is accepted. Forces a hair
    below zero from round-off count as zero when the chord is found.

    - ``"coordinate"`` (default): ``v`` is a basis row picked at random
      (random-scan coordinate hit-and-run). A step costs O(Nc).
    - ``"hit-and-run"``: ``v`` is isotropic in the null space
      (``g @ B / |g|``, ``g`` standard normal). A step costs O(Nc d) for
      the direction. Per sweep the two mix alike (measured in
      ``docs/fne.md``), so coordinate steps give more independent samples
      per second.

    A sweep is d steps. The chain keeps the null-space coordinates ``y``
    beside ``f``; ``f`` returns to ``particular + y @ basis`` every 16
    sweeps and each kept sample is recomputed so (one matrix product for
    all of them), so round-off does not accumulate: every sample is
    balanced and has the prescribed virial to round-off.

    Parameters
    ----------
    net : ContactNetwork or ForcePolytope
        The geometry (a polytope from :func:`force_polytope` reuses its SVD
        for many chains).
    n_samples : int
        K, the samples kept (>= 1).
    gamma : float, optional
        The virial Gamma_N (default: the network's own). Not with a polytope (it has one).
    rng : int, numpy.random.Generator or None
        The chain's random numbers (a seed gives the same samples bit for bit).
    thin : int, optional
        Sweeps between kept samples (default 1).
    burn_in : int, optional
        Sweeps before the first sample (default 200: the chain starts at the
        real forces, a point the FNE does not favour, and forgets it within a
        few autocorrelation times; those grow with N, measured in
        ``docs/fne.md`` (Speed): raise it for large N).
    method : {"coordinate", "hit-and-run"}

    Returns
    -------
    FNESamples
        The forces, their observables, and ``tau`` / ``ess`` of each
        observable (:func:`integrated_autocorrelation_time` over the K
        samples; reliable for K above about 50 tau).

    Raises
    ------
    ValidationError
        Bad parameters (named), or a network :func:`force_polytope` refuses.

    Examples
    --------
    >>> import numpy as np, granograph as gg
    >>> net = gg.contacts(gg.fixed_phi(64, 0.95, rng=1))
    >>> s = gg.fne.sample_force_network_ensemble(net, 50, rng=2)
    >>> s.forces.shape == (50, net.n_contacts), bool(s.forces.min() > -1e-12)
    (True, True)
    >>> k = s.network(7)  # a ContactNetwork: heights, clusters, Gamma_m as for real forces
    >>> bool(np.isclose(k.gamma, net.gamma, rtol=1e-12)), bool(k.residual < 1e-12)
    (True, True)
    """
    if method not in FNE_METHODS:
        raise ValidationError(f"method must be one of {FNE_METHODS}, got {method!r}")
    n_samples = _int_value(n_samples, "n_samples", "a whole number of samples")
    if n_samples < 1:
        raise ValidationError(f"n_samples must be >= 1, got {n_samples}")
    thin = _sweeps(thin, "thin", 1)
    burn_in = _sweeps(burn_in, "burn_in", 200)
    if isinstance(net, ForcePolytope):
        if gamma is not None:
            raise ValidationError("gamma: a ForcePolytope has its own gamma; build another with force_polytope")
        p = net
    else:
        p = force_polytope(net, gamma)
    gen, seed = seeded(rng)
    d, nc = p.basis.shape
    names, weights = _observables(p)
    f = p.start.copy()
    y = p.basis @ (p.start - p.particular)
    steps_per = thin * d
    # random numbers are drawn in chunks of at most about 2**22 numbers (32 MiB)
    chunk = max(1, min(steps_per + burn_in * d, (1 << 22) // (d if method == "hit-and-run" else 2)))
    chord = np.empty(chunk)
    scratch = np.empty(nc)
    chord_sum, steps = 0.0, 0
    t0 = time.perf_counter()

    since_sync = 0

    def run(n):
        nonlocal f, chord_sum, steps, since_sync
        while n > 0:
            m = min(n, chunk)
            us = gen.random(m)
            if method == "coordinate":
                coordinate_steps(f, y, p.basis, gen.integers(0, d, m), us, chord[:m])
            else:
                hit_and_run_steps(f, y, p.basis, gen.standard_normal((m, d)), us, chord[:m], scratch)
            chord_sum += float(chord[:m].sum())
            steps += m
            n -= m
            since_sync += m
            if since_sync >= SYNC_SWEEPS * d:
                # back onto the constraints exactly (the incremental updates carry round-off, ~1e-16 a step)
                f = p.particular + y @ p.basis
                since_sync = 0

    run(burn_in * d)
    t1 = time.perf_counter()
    chord_sum, steps = 0.0, 0  # the statistics of the kept part
    ys = np.empty((n_samples, d))
    for k in range(n_samples):
        run(steps_per)
        ys[k] = y
    # every kept sample exactly on the constraints, in one matrix product
    out = p.forces_of(ys)
    seconds = time.perf_counter() - t1
    fbar = p.mean_force
    values = np.empty((n_samples, len(names)))
    values[:, 0] = out.max(axis=1) / fbar
    values[:, 1:] = out @ weights.T
    if n_samples >= MIN_DIAGNOSTIC_SAMPLES:
        tau = np.atleast_1d(integrated_autocorrelation_time(values))
    else:  # a handful of samples has no autocorrelation time to speak of
        tau = np.full(len(names), np.nan)
    # Sokal's estimate can come out <= 0 on a short series: no effective sample size then
    ess = np.full(tau.shape, np.nan)
    np.divide(n_samples, tau, out=ess, where=tau > 0)
    meta = {} if seed is None else {"seed": int(seed)}
    return FNESamples(polytope=p, forces=out, method=method, thin=thin, burn_in=burn_in, observables=names,
                      values=values, tau=tau, ess=ess, steps=steps, seconds=seconds, burn_in_seconds=t1 - t0,
                      mean_chord=chord_sum / max(steps, 1) / fbar, min_force=float(out.min()) / fbar,
                      metadata=meta)
