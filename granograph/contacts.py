"""The contact graph: :class:`ContactNetwork` and :func:`contacts`.

Sign conventions (DESIGN §3, stated once in ``docs/conventions.md``):

- contact c joins grains ``i < j``; ``shifts[c]`` is the integer image shift
  of j relative to i, so the branch vector is ``b_ij = x_j + shift * L - x_i``;
- ``forces[c]`` is ``f_ij``, the force that grain i exerts ON grain j
  (repulsive frictionless contacts: ``f_ij = +|f| n_ij``);
- ``contact_points[c] = x_i + d_ij`` with ``d_ij = (R_i - delta/2) n_ij`` unless
  the input gives contact points; it is expressed in the image frame of grain i;
- grain stress (compression positive) ``sigma_i = sum_j d_ij (x) f_ij``.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from . import _pool
from ._kernels.cells import (cell_pairs, contact_forces, contact_forces_dd, contact_stress, pair_branches_dd,
                             pair_geometry, wrap_positions)
from ._kernels.rattlers import remove_rattlers
from ._value import FrozenValue
from .errors import ValidationError
from .packing import Packing, _freeze_json, _int_array, _int_value, _thaw_json
from .potentials import DEFAULT_POTENTIAL, pair_energy, potential_code

__all__ = ["ContactNetwork", "contacts", "find_pairs", "FRICTIONLESS_THRESHOLD", "FRICTIONAL_THRESHOLD"]

#: Rattler threshold for frictionless disks in 2D (d + 1 contacts).
FRICTIONLESS_THRESHOLD = 3
#: Rattler threshold for frictional disks (two opposite collinear forces balance).
FRICTIONAL_THRESHOLD = 2


def _frozen_already(a, dtype) -> bool:
    """Whether ``a`` is a C-contiguous ``dtype`` array that nobody can write (itself and every base)."""
    if not (isinstance(a, np.ndarray) and a.dtype == dtype and a.flags.c_contiguous):
        return False
    while isinstance(a, np.ndarray):
        if a.flags.writeable:
            return False
        a = a.base
    return True


def _frozen(*arrays):
    """Mark freshly built arrays read-only, with the arrays they view, so value types share them.

    Only for arrays nobody else holds (results of a kernel, slices of them).
    """
    for a in arrays:
        while isinstance(a, np.ndarray):
            a.setflags(write=False)
            a = a.base
    return arrays[0] if len(arrays) == 1 else arrays


def _ro(a, dtype, name, shape):
    """A read-only, C-contiguous ``dtype`` array of ``shape`` from ``a``, validated.

    Arrays that are already read-only all the way down (see :func:`_frozen`)
    are shared, anything else is copied, so a value type never aliases memory
    its caller can still write.
    """
    shared = _frozen_already(a, dtype)
    if shared:
        arr = a
    else:
        if np.dtype(dtype) == np.int64:  # whole numbers only: nothing truncated on the way
            arr = _int_array(a, name)
        else:
            try:
                arr = np.array(a, dtype=dtype, copy=True)
            except (TypeError, ValueError) as exc:
                raise ValidationError(f"{name} must be numeric: {exc}") from None
    if arr.size == 0:
        arr = arr.reshape(shape)
    if arr.shape != shape:
        raise ValidationError(f"{name} must have shape {shape}, got {arr.shape}")
    # shared arrays were computed from validated values: no second finiteness scan
    if not shared and arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr).reshape(arr.shape[0], -1).all(axis=1))[0])
        raise ValidationError(f"{name} must be finite; row {bad} is {arr[bad].tolist()}")
    arr = np.ascontiguousarray(arr)
    arr.setflags(write=False)
    return arr


def _rows(a, name, integer=False):
    """``a`` as an (M, 2) int64 (``integer``) or float64 array, or a ValidationError naming ``name``."""
    if integer:
        arr = _int_array(a, name)
    else:
        try:
            arr = np.array(a, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValidationError(f"{name} must be numbers") from None
    if arr.size % 2:
        raise ValidationError(f"{name} must have shape (M, 2), got {arr.shape}")
    return arr.reshape(-1, 2)


def _grain_frame(packing: Packing):
    """Positions shifted into the kernel frame and the integer wrap per grain.

    Periodic: wrapped = positions + wrap * L with wrapped in [0, L) (wrap is
    None when no grain moved). Open: positions shifted so the minimum is 0
    (wrap None). The frame is float64 from the high parts of double-double
    positions: it only serves the cell search, whose shifts ``wrap`` carries
    back to the stored positions as whole images, so the forces, formed
    from the stored hi + lo, never see a rounded frame.
    """
    box = packing.box
    pos = packing.positions
    if box.periodic:
        frame, wrap, moved = wrap_positions(pos, box.origin[0], box.origin[1], box.lx, box.ly, buf=_pool)
        return frame, (wrap if moved else None), float(box.lx), float(box.ly)
    lo = pos.min(axis=0)
    frame = np.ascontiguousarray(pos - lo)
    ext = frame.max(axis=0) + 1e-12
    return frame, None, float(max(ext[0], 1e-12)), float(max(ext[1], 1e-12))


def find_pairs(packing: Packing, extra: float = 0.0):
    """Pairs of grains closer than ``R_i + R_j + extra``.

    Parameters
    ----------
    packing : Packing
    extra : float
        Added to the contact distance (a Verlet skin); 0 finds overlaps.

    Returns
    -------
    edges : ndarray (M, 2) int64, i < j, sorted
    shifts : ndarray (M, 2) int64, image shift of j relative to i in the
        packing's stored (possibly unwrapped) coordinates.

    Raises
    ------
    ValidationError
        If a periodic box is smaller than twice the largest interaction range
        (a pair could then touch through two images).
    """
    box = packing.box
    cutoff = 2.0 * float(np.max(packing.radii)) + float(extra)
    if box.periodic and (box.lx < 2.0 * cutoff or box.ly < 2.0 * cutoff):
        raise ValidationError(
            f"box {box.lx:g} x {box.ly:g} is smaller than twice the interaction range {cutoff:g}: "
            "pairs would touch through more than one image")
    frame, wrap, lx, ly = _grain_frame(packing)
    edges, shifts = cell_pairs(frame, packing.radii, lx, ly, box.periodic, float(extra), buf=_pool)
    if wrap is not None:
        # convert the shift between wrapped images to one between stored positions
        shifts += wrap[edges[:, 1]] - wrap[edges[:, 0]]
    return edges, shifts


@dataclass(frozen=True, eq=False)
class ContactNetwork(FrozenValue):
    """Contacts of a packing with their forces (structure of arrays).

    Build one with :func:`contacts` (forces from overlaps and a potential) or
    :meth:`ContactNetwork.from_forces` (given forces, e.g. imported data).

    Attributes
    ----------
    packing : Packing
    edges : ndarray (M, 2) int64
        Contact end points ``(i, j)``, ``i < j``.
    shifts : ndarray (M, 2) int64
        Image shift of j relative to i.
    forces : ndarray (M, 2) float64
        ``f_ij``, the force grain i exerts on grain j (normal + tangential).
    contact_points : ndarray (M, 2) float64
        Contact points, in the image frame of grain i.
    rattlers : ndarray (N,) bool
        Iteratively removed grains (fewer than ``rattler_threshold`` contacts).
    active : ndarray (M,) bool
        Contacts between two non-rattlers.
    potential : str or None
        The pair potential that made the forces (None for imported forces).
    frictional : bool
        Whether forces carry tangential parts.
    rattler_threshold : int
        3 for frictionless, 2 for frictional grains (DESIGN §2).
    external_grains : ndarray (K,) int64
        Grains that carry an external load (wall contacts, boundary forces).
    external_points : ndarray (K, 2) float64
        Where each external load acts.
    external_forces : ndarray (K, 2) float64
        The force the outside exerts ON the grain.
    metadata : mapping
        JSON-able provenance (source file, program, ...).
    mu : float or None
        Friction coefficient of the contacts, >= 0, when known (None: unknown).
        It decides which contacts are mobilised (:attr:`n_mobilised`) and so
        the frictional :attr:`jammed` count.
    """

    packing: Packing
    edges: np.ndarray
    shifts: np.ndarray
    forces: np.ndarray
    contact_points: np.ndarray
    rattlers: np.ndarray
    active: np.ndarray
    potential: str | None = None
    frictional: bool = False
    rattler_threshold: int = FRICTIONLESS_THRESHOLD
    external_grains: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    external_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    external_forces: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    metadata: Mapping[str, Any] = field(default_factory=dict)
    mu: float | None = None

    def __post_init__(self):
        if not isinstance(self.packing, Packing):
            raise ValidationError("ContactNetwork.packing must be a Packing")
        n = self.packing.n
        edges = _ro(self.edges, np.int64, "edges", (np.shape(self.edges)[0] if np.ndim(self.edges) else 0, 2))
        m = edges.shape[0]
        if m and (edges.min() < 0 or edges.max() >= n):
            raise ValidationError(f"contact grain index out of range 0..{n - 1}")
        if m and np.any(edges[:, 0] >= edges[:, 1]):
            bad = int(np.flatnonzero(edges[:, 0] >= edges[:, 1])[0])
            raise ValidationError(f"contacts must have i < j; contact {bad} is {edges[bad].tolist()}")
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "shifts", _ro(self.shifts, np.int64, "shifts", (m, 2)))
        object.__setattr__(self, "forces", _ro(self.forces, np.float64, "forces", (m, 2)))
        object.__setattr__(self, "contact_points", _ro(self.contact_points, np.float64, "contact_points", (m, 2)))
        object.__setattr__(self, "rattlers", _ro(self.rattlers, np.bool_, "rattlers", (n,)))
        object.__setattr__(self, "active", _ro(self.active, np.bool_, "active", (m,)))
        eg = _ro(self.external_grains, np.int64, "external_grains", (np.shape(self.external_grains)[0],))
        k = eg.shape[0]
        if k and (eg.min() < 0 or eg.max() >= n):
            raise ValidationError(f"external load grain index out of range 0..{n - 1}")
        object.__setattr__(self, "external_grains", eg)
        object.__setattr__(self, "external_points", _ro(self.external_points, np.float64, "external_points", (k, 2)))
        object.__setattr__(self, "external_forces", _ro(self.external_forces, np.float64, "external_forces", (k, 2)))
        if self.potential is not None:
            potential_code(self.potential)
        object.__setattr__(self, "mu", _friction_coefficient(self.mu))
        object.__setattr__(self, "metadata", _freeze_json(_thaw_json(dict(self.metadata or {}))))

    # ---- construction -----------------------------------------------------
    @classmethod
    def from_forces(cls, packing: Packing, edges, forces, shifts=None, contact_points=None, *,
                    external_grains=None, external_points=None, external_forces=None,
                    frictional: bool | None = None, rattler_threshold: int | None = None,
                    potential: str | None = None, metadata=None, mu: float | None = None) -> "ContactNetwork":
        """A network from given contact forces (imported or experimental data).

        Parameters
        ----------
        packing : Packing
        edges : array_like (M, 2) int
            Contact pairs. Pairs with ``i > j`` are flipped (and their force
            negated, shift negated) so that ``i < j``.
        forces : array_like (M, 2) float
            Force that grain ``edges[c, 0]`` exerts on grain ``edges[c, 1]``.
        shifts : array_like (M, 2) int, optional
            Image shift of j relative to i. Default: minimum image (periodic)
            or zero (open box).
        contact_points : array_like (M, 2), optional
            Default: middle of the overlap lens (DESIGN §3), in i's frame.
        external_grains, external_points, external_forces : optional
            External loads (open boundaries): the force the outside exerts on
            the grain, and where. Default none.
        frictional : bool, optional
            Default: True when any force has a tangential part larger than
            1e-12 of its magnitude, or when ``mu > 0`` is given (frictional
            grains whose forces happen to be central are still frictional).
        rattler_threshold : int, optional
            Default 2 if frictional else 3.
        potential : str, optional
            The pair potential of the forces, if any (for the energy).
        metadata : mapping, optional
            JSON-able provenance.
        mu : float, optional
            Friction coefficient, >= 0, when known: contacts with
            ``|f_t| >= mu |f_n|`` are mobilised and count as one constraint in
            the frictional :attr:`jammed` check. Default None (unknown: no
            contact counts as mobilised).

        Examples
        --------
        Four grains on a square, contacts along the axes, tangential parts
        0.2, 0.2, 0.5, 0.5 of unit normal forces:

        >>> import granograph as gg
        >>> pk = gg.Packing([[0, 0], [0.9, 0], [0, 0.9], [0.9, 0.9]], [0.5] * 4, gg.Box(5.0, 5.0, periodic=False))
        >>> e = [[0, 1], [0, 2], [1, 3], [2, 3]]
        >>> f = [[1.0, 0.2], [-0.2, 1.0], [-0.5, 1.0], [1.0, 0.5]]
        >>> net = gg.ContactNetwork.from_forces(pk, e, f, mu=0.3)
        >>> net.frictional, net.rattler_threshold, net.mu, net.n_mobilised
        (True, 2, 0.3, 2)
        """
        pk = packing
        e = _rows(edges, "edges", integer=True)
        f = _rows(forces, "forces")
        m = e.shape[0]
        if f.shape[0] != m:
            raise ValidationError(f"forces has {f.shape[0]} rows but edges has {m}")
        if m and (e.min() < 0 or e.max() >= pk.n):
            raise ValidationError(f"contact grain index out of range 0..{pk.n - 1}")
        if m and np.any(e[:, 0] == e[:, 1]):
            bad = int(np.flatnonzero(e[:, 0] == e[:, 1])[0])
            raise ValidationError(f"contact {bad} joins grain {e[bad, 0]} to itself")
        if shifts is None:
            raw = pk.positions[e[:, 1]] - pk.positions[e[:, 0]]
            _, s = pk.box.minimum_image(raw)
        else:
            s = _rows(shifts, "shifts", integer=True)
            if s.shape[0] != m:
                raise ValidationError(f"shifts has {s.shape[0]} rows but edges has {m}")
        cp = None if contact_points is None else _rows(contact_points, "contact_points")
        if cp is not None and cp.shape[0] != m:
            raise ValidationError(f"contact_points has {cp.shape[0]} rows but edges has {m}")
        flip = e[:, 0] > e[:, 1]
        if np.any(flip):
            e = e.copy()
            e[flip] = e[flip][:, ::-1]
            f = f.copy()
            f[flip] = -f[flip]
            s = s.copy()
            s[flip] = -s[flip]
            if cp is not None:
                # the point was in the frame of the old i (new j): move it to new i's frame
                cp = cp.copy()
                cp[flip] = cp[flip] + s[flip] * pk.box.lengths
        key = e[:, 0] * pk.n + e[:, 1]
        if m and np.unique(np.stack([key, s[:, 0], s[:, 1]], 1), axis=0).shape[0] != m:
            raise ValidationError("the same contact (i, j, image) is listed twice")
        order = np.argsort(key, kind="stable")
        e, f, s = e[order], f[order], s[order]
        if cp is not None:
            cp = cp[order]
        n_hat, _, _, lens_points, bad = _pair_geometry(pk, e, s)
        if bad >= 0:
            raise ValidationError(f"contact {bad} joins two grains at the same position")
        if cp is None:
            cp = lens_points
        mu = _friction_coefficient(mu)
        if frictional is None and mu is not None and mu > 0:
            frictional = True
        if frictional is None:
            ft = f[:, 1] * n_hat[:, 0] - f[:, 0] * n_hat[:, 1]
            fmag = np.hypot(f[:, 0], f[:, 1])
            frictional = bool(m and np.any(np.abs(ft) > 1e-12 * np.maximum(fmag, 1e-300)))
        if rattler_threshold is None:
            rattler_threshold = FRICTIONAL_THRESHOLD if frictional else FRICTIONLESS_THRESHOLD
        threshold = _int_value(rattler_threshold, "rattler_threshold", "an integer >= 0")
        if threshold < 0:
            raise ValidationError(f"rattler_threshold must be an integer >= 0, got {rattler_threshold!r}")
        rattler_threshold = threshold
        ext_g = np.zeros(0, np.int64) if external_grains is None else _int_array(external_grains, "external_grains").reshape(-1)
        k = ext_g.shape[0]
        ext_f = np.zeros((0, 2)) if external_forces is None else _rows(external_forces, "external_forces")
        ext_p = np.zeros((0, 2)) if external_points is None else _rows(external_points, "external_points")
        if ext_f.shape[0] != k or ext_p.shape[0] != k:
            raise ValidationError("external_grains, external_points and external_forces must have the same length")
        rat, live = _rattlers(pk.n, e, rattler_threshold, ext_g)
        return cls(pk, e, s, f, cp, rat, live, potential, bool(frictional), rattler_threshold,
                   ext_g, ext_p, ext_f, metadata or {}, mu)

    # ---- derived geometry ---------------------------------------------------
    @property
    def n_grains(self) -> int:
        """Number of grains N, rattlers included."""
        return self.packing.n

    @property
    def n_rattlers(self) -> int:
        """Number of rattlers."""
        return int(np.count_nonzero(self.rattlers))

    @property
    def n_nonrattlers(self) -> int:
        """N', the number of non-rattler grains."""
        return self.n_grains - self.n_rattlers

    @property
    def n_contacts(self) -> int:
        """Contacts between non-rattlers."""
        return int(np.count_nonzero(self.active))

    @property
    def z(self) -> float:
        """Mean number of contacts per non-rattler, ``2 N_c / N'`` (0 when N' = 0)."""
        nn = self.n_nonrattlers
        return 2.0 * self.n_contacts / nn if nn else 0.0

    @property
    def n_mobilised(self) -> int:
        """Active contacts at the Coulomb limit, ``|f_t| >= mu |f_n| (1 - 1e-9)``; 0 when ``mu`` is None.

        The factor ``1 - 1e-9`` lets a contact that a simulation holds at the
        limit (``|f_t| = mu |f_n|`` up to round-off) count as mobilised.
        """
        if self.mu is None or not np.any(self.active):
            return 0
        ft = np.abs(self.tangential_forces[self.active])
        fn = np.abs(self.normal_forces[self.active])
        return int(np.count_nonzero(ft >= self.mu * fn * (1.0 - 1e-9)))

    @property
    def jammed(self) -> bool:
        """Non-empty and at least isostatic (DESIGN §2).

        Frictionless (``frictional`` False), each grain has two translational
        degrees of freedom and each contact fixes one: periodic box at fixed
        volume ``N_c >= 2 (N' - 1) + 1``; open packing held by K external
        loads (on non-rattlers) ``N_c + K >= 2 N'``.

        Frictional, generalized isostaticity (Shundyak, van Hecke and van
        Saarloos 2007; Henkes, van Hecke and van Saarloos 2010): each grain
        has three degrees of freedom (two translations, one rotation), each
        contact fixes two (normal and tangential), a mobilised one
        (:attr:`n_mobilised`, only when ``mu`` is known) one. Periodic:
        ``2 N_c - n_mobilised >= 3 (N' - 1) + 2``, i.e. ``z >= 3`` for large
        N' without sliding contacts; open: ``2 N_c - n_mobilised + 2 K >= 3 N'``
        (both components of each external load count).

        Examples
        --------
        The square of :meth:`from_forces` held by two loads (K = 2): 4
        contacts give ``2 * 4 - n_mobilised + 2 * 2 >= 3 * 4`` only while no
        contact slides; counted frictionless, ``4 + 2 < 2 * 4``.

        >>> import granograph as gg
        >>> pk = gg.Packing([[0, 0], [0.9, 0], [0, 0.9], [0.9, 0.9]], [0.5] * 4, gg.Box(5.0, 5.0, periodic=False))
        >>> e = [[0, 1], [0, 2], [1, 3], [2, 3]]
        >>> f = [[1.0, 0.2], [-0.2, 1.0], [-0.5, 1.0], [1.0, 0.5]]
        >>> loads = dict(external_grains=[0, 3], external_points=[[-0.5, 0.0], [1.4, 0.9]],
        ...              external_forces=[[0.0, 0.0]] * 2)
        >>> [gg.ContactNetwork.from_forces(pk, e, f, mu=mu, **loads).jammed for mu in (None, 0.6, 0.3)]
        [True, True, False]
        >>> gg.ContactNetwork.from_forces(pk, e, f, frictional=False, rattler_threshold=2, **loads).jammed
        False
        """
        nn = self.n_nonrattlers
        if nn == 0:
            return False
        periodic = self.packing.box.periodic
        k = 0 if periodic else int(np.count_nonzero(~self.rattlers[self.external_grains]))
        if self.frictional:
            constraints = 2 * self.n_contacts - self.n_mobilised + 2 * k
            return constraints >= (3 * (nn - 1) + 2 if periodic else 3 * nn)
        if periodic:
            return self.n_contacts >= 2 * (nn - 1) + 1
        return self.n_contacts + k >= 2 * nn

    @property
    def branches(self) -> np.ndarray:
        """Branch vectors ``b_ij = x_j + shift L - x_i``, (M, 2)."""
        pk = self.packing
        if pk.positions_lo is not None:
            return pair_branches_dd(pk.positions, pk.positions_lo, self.edges, self.shifts, pk.box.lx, pk.box.ly)
        return pk.positions[self.edges[:, 1]] + self.shifts * pk.box.lengths - pk.positions[self.edges[:, 0]]

    @property
    def distances(self) -> np.ndarray:
        """Centre distances ``r_ij``, (M,)."""
        b = self.branches
        return np.hypot(b[:, 0], b[:, 1])

    @property
    def normals(self) -> np.ndarray:
        """Unit normals ``n_ij = b_ij / r_ij``, (M, 2)."""
        b = self.branches
        return b / np.hypot(b[:, 0], b[:, 1])[:, None]

    @property
    def overlaps(self) -> np.ndarray:
        """``delta = R_i + R_j - r_ij`` (negative for separated grains), (M,).

        Formed in double-double for a packing with :attr:`~granograph.Packing.positions_lo`.
        """
        if self.packing.positions_lo is not None:
            return _pair_geometry(self.packing, self.edges, self.shifts)[1]
        r = self.packing.radii
        return r[self.edges[:, 0]] + r[self.edges[:, 1]] - self.distances

    @property
    def normal_forces(self) -> np.ndarray:
        """``f_ij . n_ij`` (> 0 repulsive), (M,)."""
        n = self.normals
        return self.forces[:, 0] * n[:, 0] + self.forces[:, 1] * n[:, 1]

    @property
    def tangential_forces(self) -> np.ndarray:
        """``f_ij . t_ij`` with ``t_ij`` the normal rotated by +90 degrees, (M,)."""
        n = self.normals
        return self.forces[:, 1] * n[:, 0] - self.forces[:, 0] * n[:, 1]

    @property
    def lever_arms(self) -> np.ndarray:
        """``d_ij = p_c - x_i``, (M, 2); ``d_ji = d_ij - b_ij``."""
        return self.contact_points - self.packing.positions[self.edges[:, 0]]

    def net_forces(self) -> np.ndarray:
        """Net force on every grain from its contacts and external loads, (N, 2)."""
        n = self.n_grains
        out = np.zeros((n, 2))
        np.add.at(out, self.edges[:, 1], self.forces)
        np.subtract.at(out, self.edges[:, 0], self.forces)
        if self.external_grains.size:
            np.add.at(out, self.external_grains, self.external_forces)
        return out

    def net_torques(self) -> np.ndarray:
        """Net torque (z component) on every grain about its centre, (N,)."""
        n = self.n_grains
        d_ij = self.lever_arms
        d_ji = d_ij - self.branches
        f = self.forces
        out = np.zeros(n)
        # grain j feels +f at p_c, grain i feels -f at p_c
        np.add.at(out, self.edges[:, 1], d_ji[:, 0] * f[:, 1] - d_ji[:, 1] * f[:, 0])
        np.add.at(out, self.edges[:, 0], -(d_ij[:, 0] * f[:, 1] - d_ij[:, 1] * f[:, 0]))
        if self.external_grains.size:
            arm = self.external_points - self.packing.positions[self.external_grains]
            fe = self.external_forces
            np.add.at(out, self.external_grains, arm[:, 0] * fe[:, 1] - arm[:, 1] * fe[:, 0])
        return out

    @property
    def mean_force(self) -> float:
        """Mean contact force magnitude over active contacts (0 if none)."""
        if not np.any(self.active):
            return 0.0
        # |f| = sqrt(fx*fx + fy*fy), each operation rounded on its own (one ufunc each: nothing is fused)
        f = self.forces
        fm = np.multiply(f[:, 0], f[:, 0], out=_pool.empty(f.shape[0]))
        fy2 = np.multiply(f[:, 1], f[:, 1], out=_pool.empty(f.shape[0]))
        np.add(fm, fy2, out=fm)
        np.sqrt(fm, out=fm)
        return float(np.mean(fm if self.active.all() else fm[self.active]))

    @property
    def residual(self) -> float:
        """Relative force residual ``max_i |net force on i| / mean contact force``.

        Over all grains (rattlers included, whose net force should be zero
        too). ``inf`` when there are forces but no active contacts; 0 for an
        empty network.
        """
        nf = self.net_forces()
        worst = float(np.max(np.hypot(nf[:, 0], nf[:, 1]))) if nf.size else 0.0
        mf = self.mean_force
        if mf == 0.0:
            return 0.0 if worst == 0.0 else float("inf")
        return worst / mf

    # ---- stresses (DESIGN §3) -------------------------------------------------
    @property
    def stress(self) -> np.ndarray:
        """Total stress ``Sigma = sum_contacts b_ij (x) f_ij`` (compression positive), (2, 2).

        Over all contacts (those of rattlers too, which carry no force in a
        balanced packing). External loads of open packings are not included:
        :func:`granograph.total_stress` sums the grain stresses, which count
        them.

        Summed by one exact formula, the same on every CPU (each product
        ``b_a f_b`` rounded, added one at a time in contact order; no BLAS, no
        fused multiply-add): the jam search compares Gamma_N with its window
        (docs/generate.md, "The tie rule").
        """
        return contact_stress(self.branches, np.ascontiguousarray(self.forces))

    @property
    def gamma(self) -> float:
        """Internal virial ``Gamma = trace(Sigma) = Sigma_xx + Sigma_yy`` (dimensionless)."""
        s = self.stress
        return float(s[0, 0] + s[1, 1])

    @property
    def kappa(self) -> float:
        """``det(Sigma)``, the second invariant."""
        return float(np.linalg.det(self.stress))

    @property
    def pressure(self) -> float:
        """``P = Gamma / (2 lx ly)``."""
        return self.gamma / (2.0 * self.packing.box.area)

    @property
    def energy(self) -> float:
        """Total pair energy of the overlaps under ``potential`` (nan if unknown)."""
        if self.potential is None:
            return float("nan")
        r = self.packing.radii
        sigma = r[self.edges[:, 0]] + r[self.edges[:, 1]]
        delta = np.maximum(self.overlaps, 0.0)
        return float(np.sum(pair_energy(delta, sigma, self.potential)))

    def graph(self, multi: bool = False):
        """The contact graph of the non-rattlers as a networkx graph (a view, built on request).

        Parameters
        ----------
        multi : bool
            False (default): a ``networkx.Graph``, one edge per pair of grains.
            True: a ``networkx.MultiGraph`` with one edge per active contact,
            keyed by the contact's index into the arrays. They differ only when
            a pair touches through two images, which a periodic box shorter
            than two grain diameters allows.

        Returns
        -------
        networkx.Graph or networkx.MultiGraph
            Nodes: the non-rattlers, attributes ``position`` (2-tuple, stored
            coordinates) and ``radius``. Edges, one per active contact ``c``
            with ``(u, v) = edges[c]``, ``u < v``: ``force`` (the 2-vector
            ``f_uv``, force u exerts on v), ``normal_force`` (``f . n``, > 0
            repulsive), ``contact_point`` (in u's image frame), ``shift``
            (image of v relative to u) and ``contact`` (``c``).

        Raises
        ------
        ValidationError
            With ``multi=False``, when a pair of grains touches through more
            than one image (a Graph would keep one of its contacts and drop
            the others); the message names the pair and its shifts.

        Examples
        --------
        Two grains in a box 2 wide touch twice, directly and across the
        periodic boundary:

        >>> import granograph as gg
        >>> pk = gg.Packing([[0.5, 1.0], [1.5, 1.0]], [0.55, 0.55], gg.Box(2.0, 10.0))
        >>> net = gg.ContactNetwork.from_forces(pk, [[0, 1], [0, 1]], [[1.0, 0.0], [-1.0, 0.0]],
        ...                                     shifts=[[0, 0], [-1, 0]], rattler_threshold=2)
        >>> g = net.graph(multi=True)
        >>> sorted((u, v, k, s) for u, v, k, s in g.edges(keys=True, data="shift"))
        [(0, 1, 0, (0, 0)), (0, 1, 1, (-1, 0))]
        >>> net.graph()
        Traceback (most recent call last):
            ...
        granograph.errors.ValidationError: grains 0 and 1 touch through 2 images (contacts [0, 1], shifts [[0, 0], [-1, 0]]): a networkx.Graph holds one edge per pair; use graph(multi=True)
        """
        import networkx as nx

        act = np.flatnonzero(self.active)
        if not multi and act.size:
            pairs, first, counts = np.unique(self.edges[act], axis=0, return_index=True, return_counts=True)
            if np.any(counts > 1):
                # report the pair that comes first in the contact arrays
                k = int(np.argmin(np.where(counts > 1, first, act.size)))
                i, j = pairs[k].tolist()
                same = act[np.flatnonzero((self.edges[act, 0] == i) & (self.edges[act, 1] == j))]
                raise ValidationError(
                    f"grains {i} and {j} touch through {same.size} images (contacts {same.tolist()}, "
                    f"shifts {self.shifts[same].tolist()}): a networkx.Graph holds one edge per pair; "
                    "use graph(multi=True)")
        g = nx.MultiGraph() if multi else nx.Graph()
        nonr = np.flatnonzero(~self.rattlers)
        pos = self.packing.positions[nonr].tolist()
        rad = self.packing.radii[nonr].tolist()
        g.add_nodes_from((i, {"position": tuple(p), "radius": r}) for i, p, r in zip(nonr.tolist(), pos, rad))
        e = self.edges[act].tolist()
        f = self.forces[act].tolist()
        fn = self.normal_forces[act].tolist()
        cp = self.contact_points[act].tolist()
        sh = self.shifts[act].tolist()
        attrs = ({"force": tuple(fv), "normal_force": n, "contact_point": tuple(p), "shift": tuple(s), "contact": c}
                 for fv, n, p, s, c in zip(f, fn, cp, sh, act.tolist()))
        if multi:
            g.add_edges_from((i, j, a["contact"], a) for (i, j), a in zip(e, attrs))
        else:
            g.add_edges_from((i, j, a) for (i, j), a in zip(e, attrs))
        return g

    def __repr__(self):
        mu = "" if self.mu is None else f", mu={self.mu:g}"
        return (f"ContactNetwork(n_grains={self.n_grains}, n_contacts={self.n_contacts}, "
                f"n_rattlers={self.n_rattlers}, z={self.z:.4g}{mu}, jammed={self.jammed})")


def _friction_coefficient(mu):
    """``mu`` as a float >= 0, or None; a ValidationError naming ``mu`` otherwise."""
    if mu is None:
        return None
    try:
        v = float(mu)
    except (TypeError, ValueError):
        raise ValidationError(f"mu must be a number >= 0 or None, got {mu!r}") from None
    if isinstance(mu, bool) or not math.isfinite(v) or v < 0:
        raise ValidationError(f"mu must be finite and >= 0, got {mu!r}")
    return v


def _pair_geometry(pk: Packing, edges, shifts):
    """:func:`pair_geometry` of the packing's pairs, in double-double when it has a low-order part."""
    return pair_geometry(pk.positions, pk.radii, edges, shifts, pk.box.lx, pk.box.ly, buf=_pool, pos_lo=pk.positions_lo)


def _search_margin(pk: Packing) -> float:
    """How far the float64 pair search may misjudge a pair of double-double positions: 16 eps (|x| + L).

    The search works on wrapped high parts; each of its sums rounds by at
    most half an ulp of the box scale, and the high parts sit within half
    an ulp of the exact positions.
    """
    scale = float(np.max(np.abs(pk.positions))) + pk.box.lx + pk.box.ly
    return 16.0 * np.finfo(np.float64).eps * scale


def _rattlers(n, edges, threshold, external_grains=()):
    """Rattler mask and live-contact mask. External loads count as contacts."""
    ext = np.asarray(external_grains, dtype=np.int64)
    if ext.size:
        # an external load is a contact with a grain that is never removed: index n
        loads = np.stack([ext, np.full(ext.size, n, np.int64)], axis=1)
        rat, live = remove_rattlers(n + 1, np.concatenate([np.asarray(edges, np.int64).reshape(-1, 2), loads]),
                                    threshold, buf=_pool)
        return rat[:n], live[: edges.shape[0]]
    return remove_rattlers(n, np.asarray(edges, np.int64).reshape(-1, 2), threshold, buf=_pool)


def contacts(packing: Packing, potential: str | None = None) -> ContactNetwork:
    """The contact network of a packing, forces from overlaps and a potential.

    Parameters
    ----------
    packing : Packing
    potential : str, optional
        ``"soft-sphere"`` or ``"linear-spring"``. Default: the packing's
        recorded potential, else ``"soft-sphere"``.

    Returns
    -------
    ContactNetwork
        All overlapping pairs, forces ``f_ij = |f| n_ij`` (i on j), contact
        points in the middle of the overlap lens, rattlers removed iteratively
        (threshold 3). For a double-double packing (``packing.positions_lo``)
        every pair's branch vector, distance and overlap are formed in
        double-double and rounded once, so the forces carry float64 round-off
        relative to themselves, not to the box (``docs/conventions.md``,
        Precision); the rest is float64.

    Warns
    -----
    UserWarning
        For a packing made by the frictional protocols (its metadata records
        a contact law and tangential history) without ``potential``: these
        are its normal forces only; :func:`granograph.frictional_contacts`
        gives its frictional network (the file readers of ensembles and
        ``info`` use that one).

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.Packing([[0.0, 0.0], [0.9, 0.0]], [0.5, 0.5], gg.Box(5.0, 5.0))
    >>> net = gg.contacts(pk)
    >>> net.edges.tolist(), round(float(net.normal_forces[0]), 12)
    ([[0, 1]], 0.1)
    """
    if potential is None and "tangential_history" in packing.metadata:
        warnings.warn("the packing was made with friction (it records a contact law and tangential history): "
                      "gg.contacts gives its normal forces only; gg.frictional_contacts(packing) gives its forces",
                      UserWarning, stacklevel=2)
    potential = potential or packing.potential or DEFAULT_POTENTIAL
    potential_code(potential)
    pk = packing
    if pk.positions_lo is None:
        # the search (r^2 < sigma^2 in the wrapped frame) keeps a pair whose overlap sigma - sqrt(r^2) rounds to
        # zero (r^2 one ulp below sigma^2 for some sigma), or, from the other grain or another frame, to a
        # hair below: keep the pairs whose overlap is positive, the contacts the minimizer counts
        edges, shifts = find_pairs(packing, 0.0)
        forces, cp, delta, bad = contact_forces(pk.positions, pk.radii, edges, shifts, pk.box.lx, pk.box.ly,
                                                potential_code(potential), buf=_pool, with_delta=True)
    else:
        # the search may misjudge a pair by round-off of the box scale: search a hair wider, then keep the
        # pairs whose double-double overlap is positive
        edges, shifts = find_pairs(packing, _search_margin(pk))
        forces, cp, delta, bad = contact_forces_dd(pk.positions, pk.positions_lo, pk.radii, edges, shifts, pk.box.lx,
                                                   pk.box.ly, potential_code(potential), buf=_pool)
    keep = delta > 0.0
    if not keep.all():
        edges, shifts, forces, cp = edges[keep], shifts[keep], forces[keep], cp[keep]
        bad = -1 if bad < 0 else int(np.count_nonzero(keep[:bad]))
    if bad >= 0:
        raise ValidationError(f"grains {edges[bad, 0]} and {edges[bad, 1]} sit at the same position")
    rat, live = _rattlers(pk.n, edges, FRICTIONLESS_THRESHOLD)
    return ContactNetwork(pk, *_frozen(edges, shifts, forces, cp, rat, live), potential, False, FRICTIONLESS_THRESHOLD)
