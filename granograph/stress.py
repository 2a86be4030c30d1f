"""Exact grain stresses, the total stress and the grain cells (DESIGN §3, §5).

Grain stress, compression positive, position index first:

    from forces:   sigma_i = sum_j d_ij (x) f_ij
    from heights:  sigma_i = sum_k (p_{c_k} - p_{c_{k+1}}) (x) h_{mu_k}

(contacts c_k counterclockwise around i, void mu_k between c_k and c_{k+1}).
The two agree to round-off plus the closure error (summation by parts). Only
the contacts between non-rattlers count (the ones the void graph embeds), and
an external load F on grain g (open packings) counts as a contact at which g
exerts ``-F``. Conventions: ``docs/conventions.md``.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import _pool
from ._kernels.faces import cell_areas, cell_polygons
from ._kernels.heights import force_stresses, height_stresses
from ._value import FrozenValue
from .contacts import ContactNetwork, _frozen, _ro
from .errors import ValidationError
from .heights import HeightField
from .voids import VoidGraph

__all__ = ["grain_stresses", "total_stress", "stress_invariants", "GrainCells", "grain_cells"]


def grain_stresses(source) -> np.ndarray:
    """Stress (virial) of every grain, (N, 2, 2); zero for rattlers.

    Parameters
    ----------
    source : ContactNetwork or HeightField
        A network: ``sigma_i = sum_j d_ij (x) f_ij`` from the forces. A height
        field: ``sigma_i = sum_k (p_{c_k} - p_{c_{k+1}}) (x) h_{mu_k}`` from the
        heights of the grain's voids.

    Returns
    -------
    ndarray (N, 2, 2) float64
        ``out[i, a, b] = sum d_a f_b`` (force x length; compression positive).

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.Packing([[0.0, 0.0], [0.9, 0.0]], [0.5, 0.5], gg.Box(5.0, 5.0, periodic=False))
    >>> net = gg.ContactNetwork.from_forces(pk, [[0, 1]], [[0.1, 0.0]], rattler_threshold=0)
    >>> gg.grain_stresses(net)[0].round(6).tolist()
    [[0.045, 0.0], [0.0, 0.0]]
    """
    if isinstance(source, HeightField):
        v = source.voids
        j = source.jumps
        corners = (v.rotation_ptr, v.rotation, v.rotation_next, v.void_of, v.corner_images, v.half_points)
        return height_stresses(v.network.n_grains, corners, (source.heights, j[0].copy(), j[1].copy()), buf=_pool)
    if isinstance(source, ContactNetwork):
        net = source
        pk = net.packing
        keep = ~net.rattlers[net.external_grains]
        loads = (net.external_grains[keep], np.ascontiguousarray(net.external_points[keep]),
                 np.ascontiguousarray(net.external_forces[keep]))
        return force_stresses(net.n_grains, (net.edges, net.shifts, net.forces, net.contact_points), net.active,
                              pk.positions, (pk.box.lx, pk.box.ly), loads, buf=_pool)
    raise ValidationError(f"grain_stresses needs a ContactNetwork or a HeightField, got {type(source).__name__}")


def total_stress(source) -> np.ndarray:
    """Total stress ``Sigma = sum_i sigma_i`` over the non-rattlers, (2, 2).

    On the torus this is ``sum_contacts b_ij (x) f_ij`` over the active
    contacts (``ContactNetwork.stress`` also counts contacts of rattlers,
    which carry no force in a balanced packing). ``Gamma_N = trace(Sigma)``.
    """
    return grain_stresses(source).sum(axis=0)


def stress_invariants(sigma, area: float) -> dict:
    """``gamma`` = trace, ``kappa`` = det, ``pressure`` = gamma / (2 area) of a stress (2, 2)."""
    s = np.asarray(sigma, dtype=np.float64).reshape(2, 2)
    g = float(np.trace(s))
    return {"gamma": g, "kappa": float(np.linalg.det(s)), "pressure": g / (2.0 * float(area))}


@dataclass(frozen=True, eq=False)
class GrainCells(FrozenValue):
    """Grain cells: polygons through a grain's contact points and void centres in turn.

    Attributes
    ----------
    voids : VoidGraph
    ptr : (N+1,) int64
    areas : (N,) float64
        Signed areas (counterclockwise positive).
    region_area : float
        The area the cells tile: the box area on the torus; for an open
        packing with external loads the area inside the loop of load points
        and boundary-void centres; ``nan`` for an open packing without loads.
    vertices : (2 H_g, 2) float64
        Cell of grain g: ``vertices[ptr[g]:ptr[g+1]]`` = ``p_{c_1}, v_{mu_1},
        p_{c_2}, v_{mu_2}, ...`` counterclockwise, in g's image frame.
        Rattlers have empty cells. Built on first use (the areas do not need
        it), then kept.
    """

    voids: VoidGraph
    ptr: np.ndarray
    areas: np.ndarray
    region_area: float

    def __post_init__(self):
        n = self.voids.network.n_grains
        object.__setattr__(self, "ptr", _ro(self.ptr, np.int64, "ptr", (n + 1,)))
        object.__setattr__(self, "areas", _ro(self.areas, np.float64, "areas", (n,)))
        object.__setattr__(self, "region_area", float(self.region_area))

    @cached_property
    def vertices(self) -> np.ndarray:
        v = self.voids
        n = v.network.n_grains
        box = v.network.packing.box
        xy = cell_polygons(n, v.rotation_ptr, v.rotation, v.half_points, (v.void_of, v.corner_images, v.centers),
                           (box.lx, box.ly), buf=_pool)
        return _frozen(xy)

    @property
    def area_error(self) -> float:
        """``|sum of cell areas - region_area| / region_area`` (nan when there is no region or it has no area)."""
        if not self.region_area > 0.0:  # open packing without loads, or loads enclosing no area (a chain)
            return float("nan")
        return abs(float(np.sum(self.areas)) - self.region_area) / self.region_area

    def polygon(self, grain: int) -> np.ndarray:
        """Vertices of one grain's cell, (2 z, 2)."""
        return self.vertices[self.ptr[grain]:self.ptr[grain + 1]]

    def to_shapely(self, grains=None) -> list:
        """Shapely polygons of the cells of ``grains`` (default: all non-rattlers)."""
        import shapely

        if grains is None:
            grains = np.flatnonzero(np.diff(self.ptr) > 0)
        return [shapely.Polygon(self.polygon(int(g))) for g in np.asarray(grains).reshape(-1)]


def grain_cells(voids: VoidGraph) -> GrainCells:
    """Grain cells and their signed areas; they tile the box exactly (DESIGN §5).

    Examples
    --------
    >>> import granograph as gg
    >>> import numpy as np
    >>> x = np.array([[i + 0.5 * (j % 2), j * 3 ** 0.5 / 2] for j in range(4) for i in range(4)])
    >>> pk = gg.Packing(x, [0.505] * 16, gg.Box(4.0, 2 * 3 ** 0.5))
    >>> cells = gg.grain_cells(gg.void_graph(gg.contacts(pk)))
    >>> round(float(cells.areas.sum() / pk.box.area), 12)
    1.0
    """
    if not isinstance(voids, VoidGraph):
        raise ValidationError(f"grain_cells needs a VoidGraph, got {type(voids).__name__}")
    v = voids
    n = v.network.n_grains
    box = v.network.packing.box
    voids_of_corners = (v.void_of, v.corner_images, v.centers)
    areas = cell_areas(n, v.rotation_ptr, v.rotation, v.half_points, voids_of_corners, (box.lx, box.ly), buf=_pool)
    ptr = 2 * v.rotation_ptr[: n + 1]
    if box.periodic:
        region = box.area
    elif v.externals.size:
        # the outside's own "cell" runs around the region the other way
        outside = v.rotation_ptr[n:n + 2] - v.rotation_ptr[n]
        region = -float(cell_areas(1, outside, v.rotation[v.rotation_ptr[n]:], v.half_points, voids_of_corners,
                                   (box.lx, box.ly))[0])
    else:
        region = float("nan")
    return GrainCells(v, *_frozen(ptr, areas), region)
