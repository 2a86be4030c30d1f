"""The frictional contact law as a dynamics: the state of a granular run, its stages, and the network it leaves.

- :class:`GranularState`: positions, velocities, angular velocities, the box and the tangential history of a
  run (internal to the frictional protocols);
- :func:`run_stage`: one call of the compiled loop (:func:`granograph._kernels.granular.granular_run`): a box
  ramp, a relaxation at fixed box, or a ramp stopped at a pressure;
- :func:`compression_schedule`: the stages of the decelerating isotropic compression;
- :func:`frictional_contacts`: the frictional :class:`~granograph.ContactNetwork` of a packing made by
  :func:`granograph.frictional_fixed_phi` or :func:`granograph.frictional_jam`, rebuilt from its positions
  and the tangential history in its metadata.

The law and its conventions: :mod:`granograph._kernels.granular` and docs/generate.md, "Frictional packings".
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _pool
from ..box import Box
from .._kernels.cells import pair_geometry
from .._kernels.granular import (CONVERGED, DIVERGED, DONE, MAX_STEPS, NO_CONTACTS, PRESSURE, contact_law_forces,
                                 granular_run)
from ..contacts import ContactNetwork, contacts, find_pairs
from ..errors import ConvergenceError, ValidationError
from ..packing import Packing
from .settings import ContactLaw, FrictionalSettings

__all__ = ["GranularState", "run_stage", "compression_schedule", "frictional_contacts", "history_record", "torque_residual",
           "STAGE_STATUSES", "FORCE_FLOOR"]

#: Kernel status code -> the name a stage records.
STAGE_STATUSES = {DONE: "done", MAX_STEPS: "max_steps", PRESSURE: "pressure", CONVERGED: "converged",
                  DIVERGED: "diverged", NO_CONTACTS: "no-contacts"}
#: Mean contact force (in units of kn x the large diameter) below which a relaxation counts as unjammed: the
#: overlaps are at the round-off of float64 positions of size 1 (16 eps).
FORCE_FLOOR = 16.0 * float(np.finfo(np.float64).eps)


@dataclass
class GranularState:
    """The mutable state of a granular run (internal to the frictional protocols).

    ``pos`` (N, 2), ``vel`` (N, 2), ``omega`` (N,), the box sides ``lx``, ``ly``, the tangential history as
    sorted ``keys`` (``min(i, j) N + max(i, j)``) and ``vals``, and the counts of steps and neighbour-list
    builds so far.
    """

    pos: np.ndarray
    radii: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    lx: float
    ly: float
    vel: np.ndarray = None
    omega: np.ndarray = None
    keys: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    vals: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float64))
    steps: int = 0
    builds: int = 0

    @classmethod
    def at_rest(cls, packing: Packing, law: ContactLaw) -> "GranularState":
        """A state at ``packing``'s wrapped positions, at rest, without history."""
        radii = np.ascontiguousarray(packing.radii, dtype=np.float64)
        mass = law.density * np.pi * radii * radii
        inertia = 0.5 * mass * radii * radii
        pos = np.ascontiguousarray(packing.box.wrap(packing.positions) - np.asarray(packing.box.origin), np.float64)
        pos = np.where(pos >= packing.box.lengths, 0.0, np.where(pos < 0.0, 0.0, pos))
        n = packing.n
        return cls(np.ascontiguousarray(pos), radii, mass, inertia, float(packing.box.lx), float(packing.box.ly),
                   np.zeros((n, 2)), np.zeros(n))

    @property
    def phi(self) -> float:
        return float(np.pi * np.sum(self.radii ** 2) / (self.lx * self.ly))


def run_stage(state: GranularState, law: ContactLaw, settings: FrictionalSettings, *, box=None, n_ramp=0,
              max_steps=None, tol=0.0, p_stop=0.0) -> dict:
    """One call of the compiled loop on ``state`` (updated in place); returns the stage's record.

    ``box = (lx1, ly1)`` with ``n_ramp`` steps: an affine ramp of the box to those sides (then the stage
    ends after ``max_steps``, default ``n_ramp``); ``tol > 0``: a relaxation at fixed box that stops when the
    static residual (force and torque over radius, relative to the mean contact force) is below ``tol`` (or
    both absolutely below the floor :meth:`FrictionalSettings.floor` of the box), when
    the mean contact force falls below :data:`FORCE_FLOOR` (no contact left: unjammed), or after
    ``max_steps``; ``p_stop > 0``: stop when the pressure reaches it.

    The record: ``kind``, ``status`` (:data:`STAGE_STATUSES`), ``steps``, ``builds``, ``phi`` at the end,
    ``pressure`` (of the last step, damping included), ``fmax``, ``tmax``, ``fmean`` (the last static check,
    None without one), ``n_contacts`` and ``n_sliding`` (touching pairs and pairs held on the Coulomb limit
    in the last step).
    """
    lx1, ly1 = (state.lx, state.ly) if box is None else box
    n_ramp = int(n_ramp)
    max_steps = n_ramp if max_steps is None else int(max_steps)
    status, steps, builds, lx, ly, keys, vals, stats = granular_run(
        (state.pos, state.vel, state.omega), (state.radii, state.mass, state.inertia),
        (np.ascontiguousarray(state.keys, np.int64), np.ascontiguousarray(state.vals, np.float64)), law.kernel(),
        settings.kernel_run(), (state.lx, state.ly, float(lx1), float(ly1), n_ramp),
        (max_steps, float(tol), int(settings.check_every), float(p_stop), FORCE_FLOOR * law.kn,
         settings.floor(Box(state.lx, state.ly), state.radii, law) if tol > 0.0 else 0.0))
    state.lx, state.ly, state.keys, state.vals = float(lx), float(ly), keys, vals
    state.steps += int(steps)
    state.builds += int(builds)
    name = STAGE_STATUSES[int(status)]
    if name == "diverged":
        raise ConvergenceError(f"the granular dynamics diverged (non-finite forces) after {steps} steps; "
                               "lower dt", status="diverged")
    checked = stats[0] >= 0.0
    return {"status": name, "steps": int(steps), "builds": int(builds), "phi": state.phi,
            "pressure": float(stats[3]), "fmax": float(stats[0]) if checked else None,
            "tmax": float(stats[1]) if checked else None, "fmean": float(stats[2]) if checked else None,
            "n_contacts": int(stats[4]), "n_sliding": int(stats[5])}


def compression_schedule(l0: tuple, l1: tuple, settings: FrictionalSettings, n_first: int | None = None):
    """The stages ``[(lx, ly, steps), ...]`` of the compression from box sides ``l0`` to ``l1``.

    At constant rate over 90 % of the change in ``n_first`` steps (default ``settings.compress_steps``), then
    ``settings.tail_stages`` stages that each remove half of what is left in ``n_first // 18`` steps (so the
    first runs at the constant rate and each next one at half the rate before), and a last stage of
    ``n_first // 18`` steps to exactly ``l1`` (the schedule of ``shared/peers/frictional_packing.in``).
    """
    n_first = settings.compress_steps if n_first is None else int(n_first)
    n_tail = max(1, n_first // 18)
    (ax, ay), (bx, by) = l0, l1
    dx, dy = ax - bx, ay - by
    stages = [(bx + 0.1 * dx, by + 0.1 * dy, n_first)]
    for k in range(1, settings.tail_stages + 1):
        f = 0.1 * 0.5 ** k
        stages.append((bx + f * dx, by + f * dy, n_tail))
    stages.append((bx, by, n_tail))
    return stages


def history_record(keys, vals, n: int, order=None) -> dict:
    """The tangential history as recorded in ``metadata["tangential_history"]``: ``pairs`` ``[[i, j], ...]``
    (``i < j``, sorted) and ``xi``, in the numbering where grain ``k`` was grain ``order[k]`` of the run."""
    keys = np.asarray(keys, np.int64)
    vals = np.asarray(vals, np.float64)
    i, j = keys // n, keys % n
    if order is not None:
        new = np.empty(n, np.int64)
        new[np.asarray(order)] = np.arange(n)
        i, j = new[i], new[j]
        i, j = np.minimum(i, j), np.maximum(i, j)
        sort = np.lexsort((j, i))
        i, j, vals = i[sort], j[sort], vals[sort]
    return {"pairs": np.stack([i, j], axis=1).tolist(), "xi": vals.tolist()}


def _law_of(packing: Packing) -> ContactLaw:
    meta = packing.metadata
    rec = meta.get("contact_law")
    if rec is None or "tangential_history" not in meta:
        raise ValidationError("the packing has no contact law and tangential history in its metadata (it was not "
                              "made by frictional_fixed_phi or frictional_jam); gg.contacts gives frictionless "
                              "forces, and imported frictional forces come with their reader")
    fields = {k: rec[k] for k in ("mu", "kn", "kt", "eta_n", "x_gamma_t", "density")}
    return ContactLaw(**fields)


def frictional_contacts(packing: Packing) -> ContactNetwork:
    """The frictional contact network of a packing made by the frictional protocols.

    The contacts are the overlapping pairs (``delta > 0``, found as :func:`granograph.contacts` finds them);
    the force grain i exerts on grain j is ``F_n n + F_t t`` with ``F_n = kn delta`` and ``F_t = -kt xi``, the
    tangential displacement ``xi`` of the pair from ``metadata["tangential_history"]`` (0 for a pair it does
    not list), held to the Coulomb limit ``|F_t| <= mu F_n`` (the static forces of the contact law at rest).
    Contact points in the middle of the overlap lens (DESIGN §3, the torque arm of the law).

    Parameters
    ----------
    packing : Packing
        From :func:`granograph.frictional_fixed_phi` or :func:`granograph.frictional_jam` (or read back from
        their ``.npz`` file).

    Returns
    -------
    ContactNetwork
        ``frictional`` True, rattler threshold 2, ``mu`` of the law (so :attr:`~ContactNetwork.n_mobilised`
        and the generalized isostatic :attr:`~ContactNetwork.jammed` apply); at ``mu = 0`` a frictionless
        network (its forces are normal: the frictionless rattlers and isostatic count); ``potential`` ``"linear-spring"``
        when ``kn == 1`` (the normal part of the energy), metadata ``{"source": "frictional contact law",
        "n_sliding": ...}`` (the contacts held on the limit).

    Raises
    ------
    ValidationError
        When the packing carries no contact law and history.

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.frictional_fixed_phi(64, 0.86, 0.5, rng=1, compress_steps=2000, tail_stages=4)
    >>> net = gg.frictional_contacts(pk)
    >>> net.frictional, net.mu, bool(net.residual <= 1e-11)
    (True, 0.5, True)
    """
    if not isinstance(packing, Packing):
        raise ValidationError(f"frictional_contacts needs a Packing, got {type(packing).__name__}")
    law = _law_of(packing)
    hist = packing.metadata["tangential_history"]
    n = packing.n
    pairs = np.asarray(hist["pairs"], dtype=np.int64).reshape(-1, 2)
    xi_rec = np.asarray(hist["xi"], dtype=np.float64).reshape(-1)
    if pairs.shape[0] != xi_rec.shape[0]:
        raise ValidationError(f"tangential_history has {pairs.shape[0]} pairs but {xi_rec.shape[0]} values")
    edges, shifts = find_pairs(packing, 0.0)
    pk = packing
    _, delta, _, _, _ = pair_geometry(pk.positions, pk.radii, edges, shifts, pk.box.lx, pk.box.ly, buf=_pool)
    keep = delta > 0.0
    edges, shifts = np.ascontiguousarray(edges[keep]), np.ascontiguousarray(shifts[keep])
    keys = pairs[:, 0] * n + pairs[:, 1]
    order = np.argsort(keys, kind="stable")
    keys, xi_rec = keys[order], xi_rec[order]
    want = edges[:, 0] * n + edges[:, 1]
    at = np.searchsorted(keys, want)
    at = np.minimum(at, max(keys.size - 1, 0))
    xi = np.where((keys.size > 0) & (keys[at] == want), xi_rec[at] if keys.size else 0.0, 0.0)
    forces = np.empty((edges.shape[0], 2))
    nslide, bad = contact_law_forces(np.ascontiguousarray(pk.positions), pk.radii, (edges, shifts),
                                     (float(pk.box.lx), float(pk.box.ly)), np.ascontiguousarray(xi), law.kernel(),
                                     forces)
    if bad >= 0:
        raise ValidationError(f"contact {bad} of the packing does not overlap")
    # at mu = 0 the Coulomb limit leaves no tangential force: the contacts are frictionless, and so are the
    # rattlers and the isostatic count (a rotation is then a trivial zero mode, not a degree of freedom)
    frictional = law.mu > 0.0
    return ContactNetwork.from_forces(pk, edges, forces, shifts, frictional=frictional,
                                      mu=law.mu if frictional else None, potential=law.potential,
                                      metadata={"source": "frictional contact law", "n_sliding": int(nslide)})


def carried_network(packing: Packing, potential: str | None = None) -> ContactNetwork:
    """The contact network a packing carries: :func:`frictional_contacts` for one made by the frictional
    protocols (it records its contact law and tangential history), else :func:`granograph.contacts`.

    What reads packing files into networks (``open_ensemble``, ``analyze``, ``info``) calls this, so that a
    frictional packing is never analysed with its normal forces alone.
    """
    meta = packing.metadata
    if potential is None and "contact_law" in meta and "tangential_history" in meta:
        return frictional_contacts(packing)
    return contacts(packing, potential)


def torque_residual(net: ContactNetwork) -> float:
    """``max_i |tau_i| / R_i`` over the mean contact force (0 for an empty network)."""
    tq = net.net_torques()
    worst = float(np.max(np.abs(tq) / net.packing.radii)) if tq.size else 0.0
    mf = net.mean_force
    if mf == 0.0:
        return 0.0 if worst == 0.0 else float("inf")
    return worst / mf
