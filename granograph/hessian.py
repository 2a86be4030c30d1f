"""The Hessian of a packing's pair energy: :func:`hessian`, :class:`Hessian` and its zero modes.

The dynamical matrix of a packing of frictionless disks (unit masses): its
eigenvectors are the vibrational modes, its eigenvalues the squared
frequencies, and its null space tells rigid from floppy. For the pair
potential V(r_ij) of contact c between grains i and j (branch vector
``b_ij = x_j + shift L - x_i``, ``r = |b_ij|``, ``n = b_ij / r``) the 2 x 2 block

    K_c = k n n^T - (f / r) (I - n n^T)

(``k = V''``: ``1 / sigma^2`` for soft-sphere, 1 for linear-spring; ``f`` the
repulsive force magnitude) adds to the diagonal blocks (i, i) and (j, j) and
is subtracted from (i, j) and (j, i). Every contact is one term, so a pair
that touches through two periodic images adds two (the contacts of
:meth:`granograph.ContactNetwork.graph` with ``multi=True``). The tension term
``-(f / r)(I - n n^T)`` is the "stress" part; without it (``stressed=False``)
the matrix is the stiffness matrix ``R^T k R`` of the contact network (R the
rigidity matrix), whose null space is exactly the network's floppy modes plus
the rigid translations.

Sign: for net forces F (the force on each grain), ``dF = -H dx``; the Newton
step of the minimizer solves ``H dx = F``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ._kernels.hessian import hessian_triplets
from ._value import FrozenValue
from .contacts import ContactNetwork, _ro, contacts
from .errors import ValidationError
from .packing import Packing
from .potentials import DEFAULT_POTENTIAL, potential_code

__all__ = ["Hessian", "ZeroModes", "hessian", "DENSE_LIMIT"]

#: Largest matrix (rows) whose spectrum :meth:`Hessian.zero_modes` takes with a dense
#: ``numpy.linalg.eigvalsh``; larger ones use shift-invert ``scipy.sparse.linalg.eigsh``.
DENSE_LIMIT = 2000


def csr_from_triplets(rows, cols, vals, n_dof):
    """A symmetric CSR matrix (duplicates summed, indices sorted) of shape (n_dof, n_dof) from COO triplets."""
    m = sp.coo_matrix((vals, (rows, cols)), shape=(n_dof, n_dof)).tocsr()
    # the duplicates of (a, b) and (b, a) are summed in different orders: average them, so that the
    # matrix is symmetric to the last bit (what eigsh and a Cholesky-type solver assume)
    m = (m + m.T) * 0.5
    m.sum_duplicates()
    m.sort_indices()
    return m


def contact_terms(net: ContactNetwork, potential: str):
    """Branch vectors, stiffness and force magnitude of every contact of ``net`` ((M,) arrays each)."""
    b = net.branches
    sig = net.packing.radii[net.edges[:, 0]] + net.packing.radii[net.edges[:, 1]]
    k = 1.0 / (sig * sig) if potential_code(potential) == 0 else np.ones(sig.shape[0])
    # the force magnitudes the network carries (formed from the precise positions when it has them)
    f = np.hypot(net.forces[:, 0], net.forces[:, 1])
    return (np.ascontiguousarray(b[:, 0]), np.ascontiguousarray(b[:, 1]), np.ascontiguousarray(k),
            np.ascontiguousarray(f))


@dataclass(frozen=True, eq=False)
class ZeroModes(FrozenValue):
    """The low end of a Hessian's spectrum (result of :meth:`Hessian.zero_modes`).

    Attributes
    ----------
    eigenvalues : ndarray (K,) float64
        The smallest eigenvalues found, ascending (all of them for the dense
        method), in units of stiffness (energy / length^2).
    tol : float
        An eigenvalue with ``|lambda| <= tol`` counts as zero.
    n_zero : int
        Eigenvalues with ``|lambda| <= tol``.
    n_translations : int
        The two rigid translations of a periodic box (always zero modes).
    n_extra : int
        ``n_zero - n_translations``: floppy modes (and, for the stressed
        Hessian, modes whose stiffness the prestress cancels).
    n_negative : int
        Eigenvalues below ``-tol``: directions of falling energy (not a
        minimum).
    method : str
        ``"dense eigvalsh"`` or ``"shift-invert eigsh"``.
    """

    eigenvalues: np.ndarray
    tol: float
    n_zero: int
    n_translations: int
    n_extra: int
    n_negative: int
    method: str

    def __post_init__(self):
        object.__setattr__(self, "eigenvalues", _ro(self.eigenvalues, np.float64, "eigenvalues",
                                                    (np.shape(self.eigenvalues)[0],)))

    @property
    def rigid(self) -> bool:
        """No zero mode besides the translations and no negative eigenvalue (a stable, rigid packing)."""
        return self.n_extra == 0 and self.n_negative == 0


@dataclass(frozen=True, eq=False)
class Hessian(FrozenValue):
    """The sparse Hessian of a packing's pair energy (build it with :func:`hessian`).

    Attributes
    ----------
    grains : ndarray (N',) int64
        The grain of every 2 x 2 block row: rows ``2 b`` and ``2 b + 1`` are
        the x and y displacement of grain ``grains[b]``.
    data, indices, indptr : ndarray
        The CSR arrays of the (2 N', 2 N') symmetric matrix (read-only);
        :attr:`matrix` wraps them.
    potential : str
    stressed : bool
        Whether the tension term ``-(f / r)(I - n n^T)`` is included.
    n_contacts : int
        Contacts that entered the matrix.
    """

    grains: np.ndarray
    data: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    potential: str
    stressed: bool
    n_contacts: int

    def __post_init__(self):
        g = _ro(self.grains, np.int64, "grains", (np.shape(self.grains)[0],))
        object.__setattr__(self, "grains", g)
        nnz = np.shape(self.data)[0]
        object.__setattr__(self, "data", _ro(self.data, np.float64, "data", (nnz,)))
        indices = _ro(self.indices, np.int64, "indices", (nnz,))
        indptr = _ro(self.indptr, np.int64, "indptr", (2 * g.shape[0] + 1,))
        if nnz and (indices.min() < 0 or indices.max() >= 2 * g.shape[0]):
            raise ValidationError("Hessian.indices out of range")
        object.__setattr__(self, "indices", indices)
        object.__setattr__(self, "indptr", indptr)
        potential_code(self.potential)

    def __repr__(self):
        return (f"Hessian(n_dof={self.n_dof}, nnz={self.data.shape[0]}, n_contacts={self.n_contacts}, "
                f"potential={self.potential!r}, stressed={self.stressed})")

    @property
    def n_dof(self) -> int:
        """Rows of the matrix, 2 N'."""
        return 2 * int(self.grains.shape[0])

    @property
    def matrix(self) -> sp.csr_matrix:
        """The matrix as ``scipy.sparse.csr_matrix`` (a view on the read-only arrays, not a copy)."""
        return sp.csr_matrix((self.data, self.indices, self.indptr), shape=(self.n_dof, self.n_dof), copy=False)

    def zero_modes(self, tol: float | None = None, k: int = 12) -> ZeroModes:
        """Count the zero modes: the two translations and any further ones.

        Up to :data:`DENSE_LIMIT` rows the whole spectrum is taken with a
        dense ``numpy.linalg.eigvalsh`` (exact and quick there). Larger
        matrices use ``scipy.sparse.linalg.eigsh`` in shift-invert mode
        around ``sigma = -s`` with ``s = 1e-6 * max |H_aa|``, slightly below
        zero: ``H - sigma I`` is then positive definite for a stable packing,
        so its factorization never meets the exact zero modes, and the
        eigenvalues nearest sigma are the smallest ones. It asks for ``k``
        eigenvalues and doubles ``k`` while all of them count as zero.

        Parameters
        ----------
        tol : float, optional
            Zero threshold on ``|lambda|``; default ``1e-10 * max |H_aa|``
            (the largest diagonal entry: the scale of the stiffest mode). Near
            jamming the lowest non-zero eigenvalues scale with the pressure
            and the prestress term with the overlaps: use the unstressed
            matrix (``hessian(..., stressed=False)``) to count floppy modes
            independently of the pressure.
        k : int
            Eigenvalues to ask for in the sparse method (12).

        Returns
        -------
        ZeroModes

        Examples
        --------
        A 3 x 3 square lattice of touching disks counts as jammed (18
        contacts for 9 grains) but is floppy: each row and column slides
        freely, 6 zero modes of which 2 are the translations.

        >>> import granograph as gg
        >>> xs = [[0.5 + 0.9 * a, 0.5 + 0.9 * b] for a in range(3) for b in range(3)]
        >>> pk = gg.Packing(xs, [0.5] * 9, gg.Box(2.7, 2.7))
        >>> zm = gg.hessian(pk, stressed=False).zero_modes()
        >>> gg.contacts(pk).jammed, zm.n_translations, zm.n_extra, zm.rigid
        (True, 2, 4, False)
        """
        from scipy.sparse.linalg import eigsh

        n = self.n_dof
        diag = float(np.max(np.abs(self.data))) if self.data.size else 0.0
        if tol is None:
            tol = 1e-10 * diag
        else:
            try:
                tol = float(tol)
            except (TypeError, ValueError):
                raise ValidationError(f"tol must be a number >= 0, got {tol!r}") from None
            if not (math.isfinite(tol) and tol >= 0):
                raise ValidationError(f"tol must be finite and >= 0, got {tol!r}")
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValidationError(f"k must be a positive integer, got {k!r}")
        if n == 0:
            return ZeroModes(np.zeros(0), tol, 0, 0, 0, 0, "dense eigvalsh")
        if n <= DENSE_LIMIT:
            ev = np.linalg.eigvalsh(self.matrix.toarray())
            method = "dense eigvalsh"
        else:
            shift = 1e-6 * diag
            kk = min(int(k), n - 2)
            while True:
                ev = np.sort(eigsh(self.matrix, k=kk, sigma=-shift, which="LM", return_eigenvectors=False))
                if np.any(np.abs(ev) > tol) or kk >= n - 2:
                    break
                kk = min(2 * kk, n - 2)
            method = "shift-invert eigsh"
        n_zero = int(np.count_nonzero(np.abs(ev) <= tol))
        n_neg = int(np.count_nonzero(ev < -tol))
        n_tr = min(2, n_zero)
        return ZeroModes(ev, tol, n_zero, n_tr, n_zero - n_tr, n_neg, method)


def hessian(packing, potential: str | None = None, *, include_rattlers: bool = False,
            stressed: bool = True) -> Hessian:
    """The sparse Hessian ``d^2 E / dx dx`` of a packing's pair energy.

    Parameters
    ----------
    packing : Packing or ContactNetwork
        A packing in a periodic box (its contacts are found with
        :func:`granograph.contacts`), or a contact network made by
        :func:`granograph.contacts` (its forces give the tension term).
    potential : str, optional
        ``"soft-sphere"`` or ``"linear-spring"``; default the network's or
        the packing's recorded potential, else ``"soft-sphere"``.
    include_rattlers : bool
        False (default): the non-rattlers and the contacts between them
        (``network.active``), the usual rigidity problem. True: every grain
        and every contact (then the matrix is the Hessian of the whole
        energy, rattlers' empty rows included).
    stressed : bool
        True (default): the full Hessian with the tension term. False: the
        stiffness matrix ``k n n^T`` only.

    Returns
    -------
    Hessian
        A (2 N', 2 N') symmetric CSR matrix, blocks in the order of
        ``Hessian.grains`` (ascending grain index); units of stiffness.

    Raises
    ------
    ValidationError
        An open box, a network with imported (frictional or potential-less)
        forces, or a bad argument.

    Examples
    --------
    Two overlapping disks (soft-sphere, sigma = 1, overlap 0.1): along the
    branch vector the stiffness is 1, across it ``-f / r = -0.1 / 0.9``.

    >>> import granograph as gg
    >>> pk = gg.Packing([[1.0, 1.0], [1.9, 1.0]], [0.5, 0.5], gg.Box(5.0, 5.0))
    >>> h = gg.hessian(pk, include_rattlers=True)
    >>> h.matrix.shape, round(float(h.matrix[0, 0]), 12), round(float(h.matrix[1, 1]), 12)
    ((4, 4), 1.0, -0.111111111111)
    """
    if isinstance(packing, ContactNetwork):
        net = packing
        if net.frictional or net.potential is None:
            raise ValidationError("hessian needs a network made by gg.contacts (frictionless forces of a potential)")
        potential = potential or net.potential
    elif isinstance(packing, Packing):
        potential = potential or packing.potential or DEFAULT_POTENTIAL
        potential_code(potential)
        net = None
    else:
        raise ValidationError(f"hessian needs a Packing or a ContactNetwork, got {type(packing).__name__}")
    potential_code(potential)
    pk = packing if net is None else net.packing
    if not pk.box.periodic:
        raise ValidationError("hessian needs a periodic box (an open packing has no confinement to expand about)")
    if net is None:
        net = contacts(pk, potential)
    elif potential != net.potential:
        raise ValidationError(f"potential {potential!r} differs from the network's {net.potential!r}")
    if include_rattlers:
        grains = np.arange(pk.n, dtype=np.int64)
        use = np.ones(net.edges.shape[0], dtype=bool)
    else:
        grains = np.flatnonzero(~net.rattlers).astype(np.int64)
        use = np.asarray(net.active)
    block = np.full(pk.n, -1, dtype=np.int64)
    block[grains] = np.arange(grains.size, dtype=np.int64)
    bx, by, k, f = contact_terms(net, potential)
    e = net.edges[use]
    rows, cols, vals, t = hessian_triplets(np.ascontiguousarray(block[e[:, 0]]), np.ascontiguousarray(block[e[:, 1]]),
                                           bx[use], by[use], k[use], f[use], bool(stressed))
    m = csr_from_triplets(rows[:t], cols[:t], vals[:t], 2 * grains.size)
    return Hessian(grains, m.data, m.indices.astype(np.int64), m.indptr.astype(np.int64), potential,
                   bool(stressed), int(np.count_nonzero(use)))
