"""The force network ensemble (FNE): force sets drawn uniformly on a fixed contact network.

For a frictionless contact network (the geometry of a packing: its contacts
between non-rattlers, unit normals ``n_c`` and centre distances ``r_c``) a
force set is the vector ``f`` (Nc,) of normal force magnitudes with

- ``A f = 0``: every non-rattler in force balance (``A``, 2N' x Nc, holds
  ``+n_c`` in the rows of grain j and ``-n_c`` in those of grain i of contact
  ``c = (i, j)``; ``f_ij = f_c n_c`` is the force i exerts on j);
- ``f >= 0``: repulsive contacts;
- ``sum_c r_c f_c = Gamma_N``: the internal virial (trace of the total stress) fixed.

These force sets form a bounded convex polytope, and the FNE is the uniform
(flat) measure on it (Snoeijer, Vlugt, van Hecke and van Saarloos, PRL 92,
054302 (2004); Tighe, van Eerd and Vlugt, PRL 100, 238001 (2008); Tighe,
Snoeijer, Vlugt and van Hecke, Soft Matter 6, 2908 (2010)): the null model in
which every balanced, repulsive force set of the same geometry and virial is
equally likely. :func:`force_polytope` sets up the polytope (a basis of its
null space), :func:`sample_force_network_ensemble` runs the Markov chain and
returns :class:`FNESamples`, whose :meth:`FNESamples.network` is each sample as
a :class:`~granograph.ContactNetwork` for the rest of the pipeline.
:func:`integrated_autocorrelation_time` and :func:`effective_sample_size`
are the mixing diagnostics. See ``docs/fne.md``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ._kernels.fne import coordinate_steps, hit_and_run_steps
from ._seeds import seeded
from ._value import FrozenValue, freeze_fields
from .contacts import ContactNetwork
from .errors import GranographError, InsufficientDataError, ValidationError
from .packing import _int_value

__all__ = ["ForcePolytope", "FNESamples", "force_polytope", "sample_force_network_ensemble",
           "integrated_autocorrelation_time", "effective_sample_size", "FNE_METHODS"]

#: Chains of :func:`sample_force_network_ensemble`.
FNE_METHODS = ("coordinate", "hit-and-run")
#: A start point is strictly inside when its smallest force is at least this times the mean force.
INTERIOR_MARGIN = 1e-9
#: Fewer kept samples than this get no tau and ESS (NaN): Sokal's window needs a series to work on.
MIN_DIAGNOSTIC_SAMPLES = 10
#: Sweeps between the chain's returns onto the constraints (each kept sample is recomputed exactly anyway).
SYNC_SWEEPS = 16
#: Cluster size of the Gamma_m observables of the diagnostics.
OBSERVABLE_M = 8


# ---- mixing diagnostics ------------------------------------------------------

def _autocorrelation(x: np.ndarray) -> np.ndarray:
    """Normalised autocorrelation ``rho(t)``, t = 0..n-1, of the columns of ``x`` (n, k), by FFT."""
    n = x.shape[0]
    d = x - x.mean(axis=0)
    size = 1 << (2 * n - 1).bit_length()  # zero padding: a linear, not circular, correlation
    spec = np.fft.rfft(d, n=size, axis=0)
    acov = np.fft.irfft(spec * np.conj(spec), n=size, axis=0)[:n]
    with np.errstate(invalid="ignore", divide="ignore"):
        return acov / acov[0]


def integrated_autocorrelation_time(x, c: float = 5.0):
    """Integrated autocorrelation time of a chain, by Sokal's automatic window.

    ``tau = 1 + 2 sum_{t=1}^{W} rho(t)``, with ``rho`` the normalised
    autocorrelation and ``W`` the smallest lag with ``W >= c tau(W)``
    (A. Sokal, *Monte Carlo methods in statistical mechanics*, Cargese
    lectures 1996; the rule of the ``emcee`` package). ``tau`` is in steps of
    the series: the variance of the mean of n steps is ``tau var(x) / n``.
    An AR(1) chain ``x_t = phi x_{t-1} + noise`` has ``tau = (1 + phi) / (1 - phi)``.
    The estimate is reliable when ``n`` is at least about 50 tau.

    Parameters
    ----------
    x : array_like (n,) or (n, k)
        One series, or k series as columns.
    c : float
        Window factor (default 5).

    Returns
    -------
    float, or (k,) float64 for 2-d input
        NaN for a constant series (no fluctuation to correlate).

    Raises
    ------
    InsufficientDataError
        Fewer than 2 steps.
    ValidationError
        ``c`` not positive, ``x`` not numbers or more than 2-d.

    Examples
    --------
    >>> import numpy as np, granograph as gg
    >>> from scipy.signal import lfilter
    >>> x = lfilter([1.0], [1.0, -0.5], np.random.default_rng(1).normal(size=100_000))  # AR(1), phi = 0.5
    >>> tau = gg.fne.integrated_autocorrelation_time(x)  # (1 + 0.5) / (1 - 0.5) = 3
    >>> bool(abs(tau - 3.0) < 0.2)
    True
    """
    if not (isinstance(c, (int, float)) and math.isfinite(c) and c > 0):
        raise ValidationError(f"c must be a positive number, got {c!r}")
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError("x must be numbers") from None
    if a.ndim not in (1, 2):
        raise ValidationError(f"x must be 1-d or 2-d, got shape {a.shape}")
    cols = a.reshape(a.shape[0], -1)
    n = cols.shape[0]
    if n < 2:
        raise InsufficientDataError(f"an autocorrelation time needs at least 2 steps, got {n}")
    rho = _autocorrelation(cols)
    taus = 2.0 * np.cumsum(rho, axis=0) - 1.0
    lags = np.arange(n)[:, None]
    ok = lags >= c * taus
    # first lag where the window condition holds; the whole series when it never does
    window = np.where(ok.any(axis=0), np.argmax(ok, axis=0), n - 1)
    out = taus[window, np.arange(cols.shape[1])]
    out = np.where(np.isfinite(rho[0]), out, np.nan)
    return float(out[0]) if a.ndim == 1 else out


def effective_sample_size(x, c: float = 5.0):
    """Effective number of independent samples of a chain, ``n / tau``.

    ``tau`` is :func:`integrated_autocorrelation_time` (Sokal's window, factor ``c``).

    Examples
    --------
    >>> import numpy as np, granograph as gg
    >>> float(gg.fne.effective_sample_size(np.random.default_rng(0).normal(size=10_000))) > 8_000
    True
    """
    tau = integrated_autocorrelation_time(x, c)
    n = np.shape(x)[0]
    return n / tau


# ---- the polytope ------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ForcePolytope(FrozenValue):
    """The force sets of a frictionless network: ``{f = particular + y @ basis : f >= 0}``.

    Build it with :func:`force_polytope`.

    Attributes
    ----------
    network : ContactNetwork
        The network whose geometry it holds (its own forces give the start).
    contacts : (Nc,) int64
        The active contacts (between non-rattlers), rows of the network's arrays.
    lengths : (Nc,) float64
        Centre distances ``r_c``: ``Gamma = lengths @ f``.
    basis : (d, Nc) float64
        Orthonormal rows spanning the null space of ``[A; r^T]``: the
        directions a force set can move in and keep balance and virial.
    particular : (Nc,) float64
        The balanced force set with virial ``gamma`` orthogonal to the null
        space (``gamma r_perp / |r_perp|^2``, ``r_perp`` the part of ``r``
        in the null space of ``A``); may have negative entries.
    gamma : float
        The prescribed internal virial Gamma_N.
    start : (Nc,) float64
        A strictly interior point (every force positive), where chains start.
    start_kind : str
        ``"real"``: the network's own normal forces rescaled to ``gamma`` and
        projected onto the balance constraints; ``"mixed"``: when those have
        a force below ``INTERIOR_MARGIN`` times the mean force (exact-zero
        contacts, round-off negatives), the midpoint between them and the
        max-min point (the force set that maximizes its smallest force, a
        linear program).
    rank : int
        Rank of ``A`` (2N' - 2 for a rigid periodic network).
    setup_seconds : float
        Wall time of the set-up (dominated by the SVD).
    """

    network: ContactNetwork
    contacts: np.ndarray
    lengths: np.ndarray
    basis: np.ndarray
    particular: np.ndarray
    gamma: float
    start: np.ndarray
    start_kind: str
    rank: int
    setup_seconds: float

    def __post_init__(self):
        freeze_fields(self, "contacts", "lengths", "basis", "particular", "start")

    @property
    def dimension(self) -> int:
        """d, the dimension of the polytope (``Nc - rank([A; r^T])``)."""
        return int(self.basis.shape[0])

    @property
    def n_contacts(self) -> int:
        """Nc, the number of force variables."""
        return int(self.contacts.size)

    @property
    def mean_force(self) -> float:
        """``gamma / sum_c r_c``: the mean force weighted by ``r_c`` (the same for every force set)."""
        return self.gamma / float(self.lengths.sum())

    def forces_of(self, y) -> np.ndarray:
        """The force set with null-space coordinates ``y`` (d,) or (K, d): ``particular + y @ basis``."""
        return self.particular + np.asarray(y, np.float64) @ self.basis

    def network_of(self, forces, metadata=None) -> ContactNetwork:
        """A force set (Nc,) as a :class:`~granograph.ContactNetwork` on the same packing.

        Active contact ``c`` carries ``f_c n_c``; contacts of rattlers carry
        no force. Contacts (in their order), shifts, contact points, rattlers
        and active contacts are those of :attr:`network` (a file of the
        sample read back finds the same rattlers: they follow from the
        contacts); ``potential`` is None (the forces come from no potential).
        ``metadata`` (JSON-able) is merged into the packing's metadata, so
        files written from the network carry it, and is the network's own.
        """
        net = self.network
        f = np.asarray(forces, np.float64).reshape(-1)
        if f.size != self.n_contacts:
            raise ValidationError(f"forces must have {self.n_contacts} entries (the active contacts), got {f.size}")
        vec = np.zeros((net.edges.shape[0], 2))
        vec[self.contacts] = f[:, None] * net.normals[self.contacts]
        pk = net.packing.replace(metadata=metadata) if metadata else net.packing
        return ContactNetwork(pk, net.edges, net.shifts, vec, net.contact_points, net.rattlers, net.active,
                              potential=None, frictional=False, rattler_threshold=net.rattler_threshold,
                              metadata=metadata or {})

    def __repr__(self):
        return (f"ForcePolytope(n_contacts={self.n_contacts}, dimension={self.dimension}, gamma={self.gamma:.6g}, "
                f"start={self.start_kind!r})")


def _equilibrium_matrix(net: ContactNetwork, contacts: np.ndarray) -> np.ndarray:
    """``A`` (2N', Nc): ``(A f)[2 g + k]`` is the k-th component of the net force on non-rattler g."""
    nonr = np.flatnonzero(~net.rattlers)
    row = np.full(net.n_grains, -1, np.int64)
    row[nonr] = np.arange(nonr.size)
    e = net.edges[contacts]
    n_hat = net.normals[contacts]
    a = np.zeros((2 * nonr.size, contacts.size))
    col = np.arange(contacts.size)
    for k in range(2):
        # each (row, column) pair occurs once unless i == j, which a contact never has
        a[2 * row[e[:, 1]] + k, col] += n_hat[:, k]
        a[2 * row[e[:, 0]] + k, col] -= n_hat[:, k]
    return a


def _max_min_point(a: np.ndarray, lengths: np.ndarray, gamma: float):
    """The balanced force set with virial ``gamma`` that maximizes its smallest force, and that force.

    The linear program ``max s`` subject to ``A f = 0``, ``r . f = gamma``,
    ``f_c >= s``, ``f >= 0`` (HiGHS, sparse).
    """
    from scipy import sparse
    from scipy.optimize import linprog

    nc = lengths.size
    a_eq = sparse.vstack([sparse.hstack([sparse.csr_matrix(a), sparse.csr_matrix((a.shape[0], 1))]),
                          sparse.csr_matrix(np.append(lengths, 0.0)[None, :])]).tocsr()
    b_eq = np.append(np.zeros(a.shape[0]), gamma)
    a_ub = sparse.hstack([-sparse.identity(nc), np.ones((nc, 1))]).tocsr()  # s - f_c <= 0
    cost = np.zeros(nc + 1)
    cost[-1] = -1.0
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(nc), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    if res.status != 0:
        return None, 0.0
    return res.x[:nc], float(res.x[-1])


def force_polytope(net: ContactNetwork, gamma: float | None = None) -> ForcePolytope:
    """The FNE polytope of a frictionless network: a basis of the force sets' null space and a start.

    The force sets are ``f = particular + y B`` with ``y`` in R^d and
    ``f >= 0``, where the rows of ``B`` (d, Nc) are an orthonormal basis of
    the null space of ``[A; r^T]`` (module notes). ``B`` comes from one dense
    SVD of ``A`` (``numpy.linalg.svd``, full matrices): the right singular
    vectors of the zero singular values (below ``max(A.shape) eps s_max``)
    span the null space of ``A``, and the part orthogonal to ``r`` in it is
    ``B``. Cost ``O(Nc^3)`` time and ``8 Nc^2`` bytes: about 1 s for
    N = 256 and 5 s for N = 1024 at phi = 0.95 (Nc about 2.6 N); beyond
    N of a few thousand it is out of reach.

    Parameters
    ----------
    net : ContactNetwork
        Frictionless, in a periodic box or without external loads.
    gamma : float, optional
        The prescribed virial Gamma_N > 0. Default: the network's own,
        ``sum_c r_c f_c`` over active contacts.

    Returns
    -------
    ForcePolytope

    Raises
    ------
    ValidationError
        A frictional network (tangential forces make a different polytope),
        external loads on non-rattlers (the loads would be fixed too: not
        implemented), no active contacts, ``gamma`` not positive, or a
        polytope without interior (an isostatic network has one force set
        only; other networks can force some contacts to zero in every
        balanced repulsive force set).

    Examples
    --------
    A 3 x 3 square lattice: the forces along each of its 3 rows and 3
    columns are equal, so the force sets are the 6 chain forces with one sum
    fixed, a 5-simplex:

    >>> import granograph as gg
    >>> x = [[i, j] for j in range(3) for i in range(3)]
    >>> net = gg.contacts(gg.Packing(x, [0.505] * 9, gg.Box(3.0, 3.0)))
    >>> p = gg.fne.force_polytope(net)
    >>> p.n_contacts, p.rank, p.dimension, p.start_kind
    (18, 12, 5, 'real')
    """
    t0 = time.perf_counter()
    if not isinstance(net, ContactNetwork):
        raise ValidationError(f"net must be a ContactNetwork, got {type(net).__name__}")
    if net.frictional:
        raise ValidationError("the force network ensemble here is for frictionless networks: this one is frictional "
                              "(tangential forces and Coulomb cones make a different polytope)")
    if net.external_grains.size and np.any(~net.rattlers[net.external_grains]):
        raise ValidationError("the network carries external loads: the force network ensemble here takes periodic "
                              "networks (or open ones without loads)")
    contacts = np.flatnonzero(net.active)
    if contacts.size == 0:
        raise ValidationError("the network has no active contacts (only rattlers)")
    lengths = np.ascontiguousarray(net.distances[contacts])
    real = np.ascontiguousarray(net.normal_forces[contacts])
    own = float(lengths @ real)
    if gamma is None:
        gamma = own
    try:
        gamma = float(gamma)
    except (TypeError, ValueError):
        raise ValidationError(f"gamma must be a positive number, got {gamma!r}") from None
    if not (math.isfinite(gamma) and gamma > 0):
        raise ValidationError(f"gamma must be a positive number (the virial Gamma_N), got {gamma!r}")
    a = _equilibrium_matrix(net, contacts)
    nc = contacts.size
    if a.shape[0]:
        _, s, vt = np.linalg.svd(a, full_matrices=True)
        tol = max(a.shape) * np.finfo(np.float64).eps * (s[0] if s.size else 0.0)
        rank = int(np.count_nonzero(s > tol))
    else:
        vt, rank = np.eye(nc), 0
    kernel = vt[rank:]  # null space of A, (d + 1, Nc)
    q = kernel @ lengths
    qn = float(np.linalg.norm(q))
    if not qn > 1e-12 * float(np.linalg.norm(lengths)):
        raise ValidationError("no balanced force set has a nonzero virial on this network")
    particular = gamma * (q @ kernel) / qn ** 2
    # the rows of kernel's coordinates orthogonal to q: the null space of [A; r^T]
    _, _, w = np.linalg.svd(q[None, :], full_matrices=True)
    basis = np.ascontiguousarray(w[1:] @ kernel)
    fbar = gamma / float(lengths.sum())
    project = (lambda f: particular + (basis @ f) @ basis)
    start = project(real * (gamma / own) if own > 0 else np.zeros(nc))
    kind = "real"
    if basis.shape[0] == 0 or start.min() < INTERIOR_MARGIN * fbar:
        centre, smallest = _max_min_point(a, lengths, gamma) if basis.shape[0] else (None, 0.0)
        if centre is None or smallest < 1e3 * INTERIOR_MARGIN * fbar:
            raise ValidationError(
                f"the force polytope has no interior (dimension {basis.shape[0]}): every balanced repulsive force "
                "set has a zero force somewhere" if basis.shape[0] else
                "the network is isostatic: its balanced force set is unique (a polytope of dimension 0)")
        start = project(0.5 * (np.maximum(start, 0.0) + centre))
        kind = "mixed"
    return ForcePolytope(network=net, contacts=contacts, lengths=lengths, basis=basis,
                         particular=np.ascontiguousarray(particular), gamma=gamma, start=np.ascontiguousarray(start),
                         start_kind=kind, rank=rank, setup_seconds=time.perf_counter() - t0)


# ---- the chain ------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class FNESamples(FrozenValue):
    """Force sets drawn from the force network ensemble of one network, with the chain's diagnostics.

    Attributes
    ----------
    polytope : ForcePolytope
        The network, its null-space basis and the prescribed ``gamma``.
    forces : (K, Nc) float64
        Normal force magnitudes of the active contacts (``polytope.contacts``), one sample per row.
    method : str
        ``"coordinate"`` or ``"hit-and-run"``.
    thin, burn_in : int
        Sweeps (of d steps each) between kept samples, and before the first.
    observables : tuple of str
        Names of the observables of the diagnostics: ``max_force`` (largest
        force / mean force), ``force[c]`` (force of contact c / mean force),
        ``x[g]`` (``N' Gamma_m / Gamma_N`` of the m = 8 cluster grown from
        grain g; Gamma_m as in DESIGN §6, boundary contacts by half),
        ``projection[k]`` (the coordinate along a fixed random direction of
        the null space / mean force).
    values : (K, n_obs) float64
        The observables of every sample.
    tau : (n_obs,) float64
        Integrated autocorrelation time of each observable, in kept samples
        (:func:`integrated_autocorrelation_time`); NaN for fewer than
        ``MIN_DIAGNOSTIC_SAMPLES`` (10) samples.
    ess : (n_obs,) float64
        Effective sample size ``K / tau`` of each observable.
    steps : int
        Chain steps taken after the burn-in (``K thin d``).
    seconds : float
        Wall time of those steps (the burn-in and the set-up apart).
    burn_in_seconds : float
        Wall time of the burn-in.
    mean_chord : float
        Mean chord length ``hi - lo`` of the steps, in units of the mean force.
    min_force : float
        Smallest force of any kept sample / mean force (``>= 0`` up to round-off).
    metadata : mapping
        Seed and the like.
    """

    polytope: ForcePolytope
    forces: np.ndarray
    method: str
    thin: int
    burn_in: int
    observables: tuple
    values: np.ndarray
    tau: np.ndarray
    ess: np.ndarray
    steps: int
    seconds: float
    burn_in_seconds: float
    mean_chord: float
    min_force: float
    metadata: Mapping = field(default_factory=dict)

    def __post_init__(self):
        freeze_fields(self, "forces", "observables", "values", "tau", "ess", "metadata")

    def __len__(self) -> int:
        return int(self.forces.shape[0])

    @property
    def seconds_per_step(self) -> float:
        """Wall time per chain step (after the burn-in)."""
        return self.seconds / max(self.steps, 1)

    @property
    def min_ess(self) -> float:
        """ESS of the slowest observable (NaN ones left out): independent samples of the whole force set."""
        finite = self.ess[np.isfinite(self.ess)]
        return float(finite.min()) if finite.size else float("nan")

    def network(self, k: int) -> ContactNetwork:
        """Sample ``k`` as a :class:`~granograph.ContactNetwork` (:meth:`ForcePolytope.network_of`)."""
        k = _int_value(k, "k")
        if not -len(self) <= k < len(self):
            raise ValidationError(f"k must be a sample 0..{len(self) - 1}, got {k}")
        k %= len(self)
        meta = {"forces": "force-network-ensemble",
                "fne": {"sample": k, "method": self.method, "gamma": self.polytope.gamma, "thin": self.thin,
                        "burn_in": self.burn_in, **dict(self.metadata)}}
        return self.polytope.network_of(self.forces[k], meta)

    def diagnostics(self) -> dict:
        """The chain's diagnostics as a JSON-able dict (what ``granograph fne`` writes)."""
        p = self.polytope

        def num(v):
            return float(v) if math.isfinite(v) else None

        return {
            "method": self.method, "samples": len(self), "thin_sweeps": self.thin, "burn_in_sweeps": self.burn_in,
            "n_contacts": p.n_contacts, "dimension": p.dimension, "rank": p.rank, "gamma": p.gamma,
            "start": p.start_kind, "steps": self.steps, "seconds": self.seconds,
            "burn_in_seconds": self.burn_in_seconds, "setup_seconds": p.setup_seconds,
            "seconds_per_step": self.seconds_per_step, "acceptance": 1.0, "mean_chord": num(self.mean_chord),
            "min_force": num(self.min_force), "min_ess": num(self.min_ess),
            "ess_per_minute": num(60.0 * self.min_ess / self.seconds) if self.seconds > 0 else None,
            "reliable": bool(np.isfinite(self.tau).any() and np.all(len(self) >= 50 * self.tau[np.isfinite(self.tau)])),
            "tau": {n: num(t) for n, t in zip(self.observables, self.tau.tolist())},
            "ess": {n: num(e) for n, e in zip(self.observables, self.ess.tolist())},
            **{k: v for k, v in self.metadata.items()},
        }

    def __repr__(self):
        return (f"FNESamples(samples={len(self)}, n_contacts={self.polytope.n_contacts}, "
                f"dimension={self.polytope.dimension}, method={self.method!r}, min_ess={self.min_ess:.3g})")


def _observables(p: ForcePolytope, n_contacts: int = 4, n_clusters: int = 4, n_projections: int = 2):
    """Names and the linear weights (n_lin, Nc) of the diagnostics' observables (``max_force`` comes first, apart).

    Gamma_m of cluster A (half rule, DESIGN §6) is linear in the forces:
    ``sum_c ([i in A] |d_ij| + [j in A] |d_ji|) f_c`` (internal contacts
    get ``|d_ij| + |d_ji| = r_ij``).
    """
    from .clusters import sample_clusters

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
        few autocorrelation times; the slowest observables of N = 256
        networks at phi = 0.95 have tau of about 150 sweeps, of N = 1024
        ones more than 400, see ``docs/fne.md``: raise it for large N).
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
