"""The Ball–Blumenfeld height field and the force tiling (DESIGN §5).

Walking counterclockwise around grain i, crossing contact c from the void
before it to the void after it, the height rises by the force that i exerts
across c: ``h_after - h_before = f_ij``. The heights come from a BFS over the
void graph from an origin void (height 0). On the torus they live on the
unwrapped plane: the copy of a void moved by ``n_x Lx e_x + n_y Ly e_y`` has
height ``h + n_x H_x + n_y H_y``, with jump vectors fixed by the total stress
(:func:`expected_jumps`). Conventions: ``docs/conventions.md``.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from . import _pool
from ._kernels.csr import shoelace
from ._kernels.heights import corner_heights, half_edge_torques, height_bfs, loose_edges, unwrap_heights
from ._value import FrozenValue
from .contacts import _frozen, _ro
from .errors import ClosureWarning, ValidationError
from .packing import _int_array, _int_value
from .voids import VoidGraph

__all__ = ["HeightField", "height_field", "expected_jumps", "closure_floor", "CLOSURE_TOLERANCE"]

#: Relative closure error (and torque residual, frictional grains) above which
#: :func:`height_field` warns, unless the precision of the positions explains
#: more (:func:`closure_floor`).
CLOSURE_TOLERANCE = 1e-6

_EPS = float(np.finfo(np.float64).eps)


@dataclass(frozen=True, eq=False)
class HeightField(FrozenValue):
    """Height vectors of the voids of a :class:`VoidGraph`.

    Attributes
    ----------
    voids : VoidGraph
    origin : int
        The void at height 0.
    heights : (F, 2) float64
        Height of each void's reference copy (the one at ``voids.centers``);
        same units as the forces.
    jumps : (2, 2) float64
        Rows ``H_x``, ``H_y``: the height gained by moving a void copy by
        ``+Lx e_x`` and ``+Ly e_y`` (zero in an open box).
    closure_error : float
        Largest height mismatch over the non-tree edges of the BFS, relative
        to the mean contact force (0 for perfect force balance).
    torque_residual : float
        Largest net torque on a non-rattler, relative to mean force times
        mean radius (frictional data: part of the closure check).
    """

    voids: VoidGraph
    origin: int
    heights: np.ndarray
    jumps: np.ndarray
    closure_error: float
    torque_residual: float

    def __post_init__(self):
        if not isinstance(self.voids, VoidGraph):
            raise ValidationError("HeightField.voids must be a VoidGraph")
        nf = self.voids.n_voids
        object.__setattr__(self, "heights", _ro(self.heights, np.float64, "heights", (nf, 2)))
        jumps = _ro(self.jumps, np.float64, "jumps", (2, 2))
        object.__setattr__(self, "jumps", jumps)
        object.__setattr__(self, "origin", int(self.origin))
        object.__setattr__(self, "closure_error", float(self.closure_error))
        object.__setattr__(self, "torque_residual", float(self.torque_residual))

    @property
    def network(self):
        """The ContactNetwork the heights belong to."""
        return self.voids.network

    def height_at(self, void: int, image=(0, 0)) -> np.ndarray:
        """Height of the copy of ``void`` moved by ``image`` box vectors, (2,)."""
        n = _int_array(image, "image")
        return self.heights[void] + n @ self.jumps

    @property
    def corner_heights(self) -> np.ndarray:
        """Height of the void of every corner, for the copy next to the corner's grain at its stored position, (H, 2)."""
        v = self.voids
        return corner_heights(v.void_of, v.corner_images, self.heights, self.jumps[0].copy(), self.jumps[1].copy(),
                              buf=_pool)

    def shifted(self, constant) -> "HeightField":
        """The same field with ``constant`` (2,) added to every height (a gauge change)."""
        c = np.asarray(constant, dtype=np.float64).reshape(2)
        return HeightField(self.voids, self.origin, self.heights + c, self.jumps, self.closure_error,
                           self.torque_residual)

    # ---- force tiling (Maxwell–Cremona reciprocal figure) -------------------
    def tiles(self):
        """The force tiling: each grain's tile is the polygon of its voids' heights.

        Returns
        -------
        ptr : (N+1,) int64
        vertices : (H_g, 2) float64
            Tile of grain g: ``vertices[ptr[g]:ptr[g+1]]``, counterclockwise in
            the order of the grain's voids; its edges are the forces the grain
            exerts, in counterclockwise order of its contacts. Rattlers have
            empty tiles.
        """
        v = self.voids
        n = v.network.n_grains
        ptr = v.rotation_ptr[: n + 1]
        return ptr.copy(), self.corner_heights[v.rotation[: ptr[-1]]]

    @property
    def tile_areas(self) -> np.ndarray:
        """Signed area of every grain's force tile, (N,) (force^2 units; 0 for rattlers)."""
        ptr, xy = self.tiles()
        return shoelace(ptr, np.ascontiguousarray(xy))

    def __repr__(self):
        return (f"HeightField(n_voids={self.voids.n_voids}, origin={self.origin}, "
                f"closure_error={self.closure_error:.3g})")


def expected_jumps(stress, box) -> np.ndarray:
    """Jump vectors fixed by the total stress on the torus.

    ``H_x = -T_x``, with ``T_x`` the total force that the grains below a
    horizontal line through the box exert on those above it; ``H_y = T_y``,
    the total force the grains left of a vertical line exert on those right
    of it:

        H_x = -(Sigma_yx, Sigma_yy) / Ly,    H_y = (Sigma_xx, Sigma_xy) / Lx

    with ``Sigma = sum_contacts b_ij (x) f_ij`` (position index first,
    compression positive). The derivation is in ``docs/conventions.md``.

    Parameters
    ----------
    stress : (2, 2) array_like
        Total stress Sigma (force x length).
    box : Box

    Returns
    -------
    (2, 2) float64, rows ``H_x``, ``H_y``.
    """
    s = np.asarray(stress, dtype=np.float64).reshape(2, 2)
    return np.array([-s[1] / box.ly, s[0] / box.lx])


def height_field(voids: VoidGraph, origin: int = 0, *, tol: float = CLOSURE_TOLERANCE) -> HeightField:
    """Heights by BFS over the void graph from ``origin`` (DESIGN §5).

    Parameters
    ----------
    voids : VoidGraph
    origin : int
        The void given height 0.
    tol : float
        Warn (:class:`ClosureWarning`) when the relative closure error
        exceeds ``max(tol, closure_floor(network))`` (the imbalance that the
        precision of the positions explains is no reason to warn), or for
        frictional data when the relative torque residual exceeds ``tol``.

    Returns
    -------
    HeightField
        Periodic box: the jumps are fitted (least squares) to the non-tree
        edges that wrap the box; the closure error is what they leave.

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.Packing([[0.0, 0.0], [0.95, 0.0], [0.475, 0.82]], [0.5] * 3, gg.Box(9.0, 9.0, periodic=False))
    >>> net = gg.ContactNetwork.from_forces(pk, [[0, 1], [1, 2], [0, 2]], [[0.0, 0.0]] * 3, rattler_threshold=0)
    >>> h = gg.height_field(gg.void_graph(net))
    >>> h.closure_error, h.heights.shape
    (0.0, (2, 2))
    """
    if not isinstance(voids, VoidGraph):
        raise ValidationError(f"height_field needs a VoidGraph, got {type(voids).__name__}")
    nf = voids.n_voids
    origin = _int_value(origin, "origin", "a void index")
    if not 0 <= origin < nf:
        raise ValidationError(f"origin void {origin} out of range 0..{nf - 1}")
    v = voids
    hp, img, reached, tree = height_bfs(v.void_ptr, v.void_corners, v.void_of, v.corner_images, v.half_shifts,
                                        v.half_forces, origin, buf=_pool)
    if not reached.all():
        raise ValidationError("the void graph is disconnected; build it with void_graph()")
    wrap, resid, worst = loose_edges(v.void_of, v.corner_images, v.half_shifts, v.half_forces, img, hp, tree)
    jumps = np.zeros((2, 2))
    if wrap.shape[0]:  # only on the torus
        jumps, *_ = np.linalg.lstsq(wrap.astype(np.float64), resid, rcond=None)
        left = resid - wrap @ jumps
        worst = max(worst, float(np.sqrt(np.max(np.einsum("ij,ij->i", left, left)))))
    net = v.network
    mf = net.mean_force
    closure = worst / mf if mf > 0 else (0.0 if worst == 0.0 else float("inf"))
    torque = _torque_residual(v, mf)
    heights = unwrap_heights(hp, img, jumps[0].copy(), jumps[1].copy(), buf=_pool)
    limit = max(tol, closure_floor(net)) if closure > tol else tol
    if closure > limit:
        warnings.warn(f"height field is multivalued: closure error {closure:.3g} (relative to the mean force) "
                      f"exceeds the tolerance {limit:.3g} (the larger of tol and what the {net.packing.precision} "
                      "positions explain); some grains are out of force balance", ClosureWarning, stacklevel=2)
    if net.frictional and torque > tol:
        warnings.warn(f"grains are out of torque balance: torque residual {torque:.3g} (relative to mean force "
                      f"times mean radius) exceeds the tolerance {tol:g}", ClosureWarning, stacklevel=2)
    return HeightField(voids, origin, _frozen(heights), jumps, closure, torque)


def closure_floor(network) -> float:
    """The relative closure error that the precision of the positions explains.

    Forces made from positions by a potential can balance only as well as
    the positions resolve them. Per grain that floor is

    - float64 positions: ``f_0 = 8 eps max(lx, ly) k``, the minimizer's own
      floor (:func:`granograph.generate.minimize.default_atol`; k the largest
      contact stiffness): a coordinate of size L is known to eps L;
    - double-double positions: ``f_0 = 8 eps max_c |f_c| + eps * (the float64
      floor)``: the positions are known to about eps^2 L, and what remains
      is the float64 rounding of each contact's overlap and normal, eps |f|
      per contact.

    A non-tree edge of the height BFS closes a loop whose mismatch is the
    sum of the net forces on the grains inside it; with independent
    round-off per grain that sum grows like the square root of their number,
    at most ``sqrt(N')``. So the floor is ``sqrt(N') f_0 / <|f|>`` (N' the
    non-rattlers, ``<|f|>`` the mean contact force), in the units of
    :attr:`HeightField.closure_error`. Imported forces (``network.potential``
    None) were not made from the positions: their floor is 0.

    Parameters
    ----------
    network : ContactNetwork

    Returns
    -------
    float
        0 for imported forces and for networks without force.

    Examples
    --------
    >>> import numpy as np, granograph as gg
    >>> pk = gg.fixed_phi(64, 0.9, rng=1)
    >>> f64 = gg.heights.closure_floor(gg.contacts(pk))
    >>> dd = gg.heights.closure_floor(gg.contacts(pk.replace(positions_lo=np.zeros((64, 2)))))
    >>> 1e-13 < f64 < 1e-9, dd < f64 / 100
    (True, True)
    """
    # minimize sits above this module (generate -> contacts -> heights): imported on use
    from .generate.minimize import default_atol

    net = network
    mf = net.mean_force
    if net.potential is None or mf == 0.0:
        return 0.0
    pk = net.packing
    f0 = default_atol(pk.box, pk.radii, net.potential)
    if pk.positions_lo is not None:
        act = net.forces[net.active]
        f0 = 8.0 * _EPS * float(np.sqrt(np.max(np.einsum("ij,ij->i", act, act)))) + _EPS * f0
    return float(np.sqrt(max(net.n_nonrattlers, 1)) * f0 / mf)


def _torque_residual(v: VoidGraph, mean_force: float) -> float:
    """Largest net torque on an embedded grain, relative to mean force times mean radius."""
    net = v.network
    n = net.n_grains
    if mean_force == 0.0 or v.n_edges == 0:
        return 0.0
    tau = half_edge_torques(n, v.half_grains, v.half_points, v.half_forces, net.packing.positions, buf=_pool)
    grains = v.rotation_ptr[1:n + 1] > v.rotation_ptr[:n]  # grains with embedded contacts
    return float(np.max(np.abs(tau[grains])) / (mean_force * np.mean(net.packing.radii[grains])))
