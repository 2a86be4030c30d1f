"""The FNE polytope of a frictionless network: :func:`force_polytope`.

The balance matrix ``A`` of the active contacts, one dense SVD for the null
space of ``[A; r^T]`` and its orthonormal basis, the particular force set with
the prescribed virial, and a strictly interior start (the network's own
forces, or their midpoint with the max-min point of a linear program when
those touch the boundary).
"""
from __future__ import annotations

import time

import numpy as np

from .._checks import positive_number
from ..contacts import ContactNetwork
from ..errors import ValidationError
from .values import ForcePolytope

__all__ = ["force_polytope", "INTERIOR_MARGIN"]

#: A start point is strictly inside when its smallest force is at least this times the mean force.
INTERIOR_MARGIN = 1e-9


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
    ``B``. Cost ``O(Nc^3)`` time and ``8 Nc^2`` bytes, so a few thousand
    grains is the practical limit (measured times: ``docs/fne.md``).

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
    gamma = positive_number("gamma", gamma)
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
