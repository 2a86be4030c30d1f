"""Spatial block labels for correlated cluster samples (DESIGN §7).

Clusters grown from every seed overlap their neighbours, so their Gamma_m are
correlated over a few cluster radii. Grouping the seeds into a coarse grid of
the periodic box gives blocks that are nearly independent of each other; the
estimators resample or cluster on these labels.
"""
from __future__ import annotations

import numpy as np

from ..packing import _int_value
from ._common import ValidationError

__all__ = ["spatial_blocks"]


def spatial_blocks(points, lengths, n_side: int, origin=(0.0, 0.0)) -> np.ndarray:
    """Labels of an ``n_side`` x ``n_side`` grid of the periodic box for each point.

    Points are first wrapped into the box [origin, origin + lengths); the
    cell of a point is (ix, iy) = floor(n_side * wrapped / lengths) and its
    label is iy * n_side + ix.

    Parameters
    ----------
    points : (K, 2) array
        Positions (e.g. the seed grain of each cluster), length units.
    lengths : (2,) array
        Box sides Lx, Ly (> 0).
    n_side : int
        Cells per side (>= 1); n_side**2 blocks.
    origin : (2,) array
        Lower corner of the box.

    Returns
    -------
    labels : (K,) int64
        In 0 .. n_side**2 - 1.

    Examples
    --------
    >>> from granograph.stats import spatial_blocks
    >>> spatial_blocks([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9], [1.1, -0.9]], [1.0, 1.0], 2).tolist()
    [0, 1, 2, 0]
    """
    try:
        pts = np.asarray(points, dtype=np.float64)
        box = np.asarray(lengths, dtype=np.float64)
        corner = np.asarray(origin, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError("points, lengths and origin must be numeric") from None
    if pts.size == 0:
        pts = pts.reshape(0, 2)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValidationError(f"points must have shape (K, 2), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValidationError("points must be finite")
    if box.shape != (2,) or not np.all(np.isfinite(box) & (box > 0)):
        raise ValidationError(f"lengths must be two finite numbers > 0, got {lengths!r}")
    if corner.shape != (2,) or not np.all(np.isfinite(corner)):
        raise ValidationError(f"origin must be two finite numbers, got {origin!r}")
    k = _int_value(n_side, "n_side")
    if k < 1:
        raise ValidationError(f"n_side must be an integer >= 1, got {n_side!r}")
    frac = np.mod((pts - corner) / box, 1.0)
    # mod can return exactly 1.0 for tiny negative fractions: that point belongs to the last cell
    cell = np.minimum(np.floor(frac * k).astype(np.int64), k - 1)
    return cell[:, 1] * k + cell[:, 0]
