"""The values of the force network ensemble: :class:`ForcePolytope` (the force sets of a network) and
:class:`FNESamples` (force sets drawn from it, with the chain's diagnostics).

:func:`~granograph.fne.force_polytope` builds the first
(:mod:`granograph.fne.polytope`), :func:`~granograph.fne.sample_force_network_ensemble`
the second (:mod:`granograph.fne.sampler`); each sample becomes a
:class:`~granograph.ContactNetwork` for the rest of the pipeline
(:meth:`FNESamples.network`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .._value import FrozenValue, freeze_fields
from ..contacts import ContactNetwork
from ..errors import ValidationError
from ..packing import _int_value

__all__ = ["ForcePolytope", "FNESamples"]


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
