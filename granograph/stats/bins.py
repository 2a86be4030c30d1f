"""Shared bins and histograms of Gamma_m samples (DESIGN §7).

Packings are compared on one set of bins: a bin edge that differs between two
histograms would put a spurious slope into log(P_p / P_q).
"""
from __future__ import annotations

import builtins
from dataclasses import dataclass

import numpy as np

from .._value import FrozenValue
from ..packing import _int_value
from ._common import InsufficientDataError, ValidationError, edges_array, frozen, sample_list

__all__ = ["Histograms", "shared_bins", "histograms", "bin_index"]


def shared_bins(samples, bins: int = 40, *, range=None, min_count: int = 10) -> np.ndarray:
    """One set of bin edges for all the packings compared.

    The rule: ``bins`` equal-width bins over the pooled range of all samples
    (or over ``range``), then, walking from the left, neighbouring bins are
    merged until each holds at least ``min_count`` pooled samples; a remainder
    at the right end that falls short is merged into the last bin. So there
    are at most ``bins`` bins, no pooled bin holds fewer than ``min_count``
    samples, and the sparse tails get wider bins rather than empty ones.
    ``min_count=0`` keeps the ``bins`` equal-width bins as they are.

    Parameters
    ----------
    samples : sequence of (n_p,) arrays
        Gamma_m samples, one array per packing.
    bins : int
        Number of equal-width bins before merging (>= 1).
    range : (float, float), optional
        Lower and upper edge; samples outside are not counted. Default: the
        pooled minimum and maximum.
    min_count : int
        Fewest pooled samples a bin may hold (>= 0).

    Returns
    -------
    edges : (B + 1,) float64, B <= bins
        Strictly increasing.

    Raises
    ------
    InsufficientDataError
        No samples, samples that span no range, or fewer than ``min_count``
        samples inside the range.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import shared_bins
    >>> rng = np.random.default_rng(0)
    >>> edges = shared_bins([rng.gamma(5.0, 1.0, 500), rng.gamma(5.0, 0.8, 500)], bins=20)
    >>> edges.shape[0] <= 21 and bool(np.all(np.diff(edges) > 0))
    True
    """
    pooled = np.concatenate(sample_list(samples))
    n_bins = _int_value(bins, "bins")
    if n_bins < 1:
        raise ValidationError(f"bins must be an integer >= 1, got {bins!r}")
    need = _int_value(min_count, "min_count")
    if need < 0:
        raise ValidationError(f"min_count must be an integer >= 0, got {min_count!r}")
    if range is None:
        lo, hi = float(pooled.min()), float(pooled.max())
        if not hi > lo:
            raise InsufficientDataError(f"all {pooled.size} samples equal {lo}: no range to bin")
    else:
        try:
            lo, hi = (float(v) for v in range)
        except (TypeError, ValueError):
            raise ValidationError(f"range must be two numbers (low, high), got {range!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            raise ValidationError(f"range must be finite with low < high, got {range!r}")
    equal = np.linspace(lo, hi, n_bins + 1)
    counts = np.histogram(pooled, equal)[0]
    if counts.sum() < builtins.max(need, 1):
        raise InsufficientDataError(f"{counts.sum()} samples inside the range [{lo}, {hi}], "
                                    f"fewer than min_count={need}")
    keep = [0]
    held = 0
    for k in builtins.range(n_bins):
        held += counts[k]
        if held >= need and k < n_bins - 1:
            keep.append(k + 1)
            held = 0
    if held < need and len(keep) > 1:  # the short remainder joins the last full bin
        keep.pop()
    keep.append(n_bins)
    return frozen(equal[keep])


def bin_index(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The bin of each value (``np.histogram`` convention: the last bin is closed), -1 outside.

    Examples
    --------
    >>> from granograph.stats import bin_index
    >>> bin_index([0.0, 0.5, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0]).tolist()
    [0, 0, 1, 1, -1]
    """
    e = edges_array(edges)
    v = np.asarray(x, dtype=np.float64)
    k = np.searchsorted(e, v, side="right") - 1
    k[v == e[-1]] = e.size - 2
    k[(k < 0) | (k >= e.size - 1)] = -1
    return k.astype(np.int64)


@dataclass(frozen=True, eq=False)
class Histograms(FrozenValue):
    """Histograms of several packings on shared bins.

    Attributes
    ----------
    edges : (B + 1,) float64
    counts : (P, B) int64
        Samples of packing p in bin b.
    centers : (B,) float64
    widths : (B,) float64
    density : (P, B) float64
        ``counts / (n * widths)``: each row integrates to 1 over the bins
        (a row of zeros for a packing with no sample inside the edges).
    n : (P,) int64
        Samples of each packing inside the edges.
    """

    edges: np.ndarray
    counts: np.ndarray
    centers: np.ndarray
    widths: np.ndarray
    density: np.ndarray
    n: np.ndarray


def histograms(samples, edges) -> Histograms:
    """Histogram every packing's samples on the same ``edges``.

    Parameters
    ----------
    samples : sequence of (n_p,) arrays
        One array of Gamma_m values per packing.
    edges : (B + 1,) array
        From :func:`shared_bins` (any strictly increasing edges work).

    Returns
    -------
    Histograms

    Examples
    --------
    >>> from granograph.stats import histograms
    >>> h = histograms([[0.5, 1.5, 1.7], [0.2]], [0.0, 1.0, 2.0])
    >>> h.counts.tolist(), h.n.tolist()
    ([[1, 2], [1, 0]], [3, 1])
    >>> float((h.density[0] * h.widths).sum())
    1.0
    """
    e = edges_array(edges)
    arrays = sample_list(samples)
    counts = np.array([np.histogram(s, e)[0] for s in arrays], dtype=np.int64).reshape(len(arrays), e.size - 1)
    n = counts.sum(axis=1)
    widths = np.diff(e)
    density = counts / (np.maximum(n, 1)[:, None] * widths)  # a packing with n = 0 has a row of zeros
    return Histograms(frozen(e), frozen(counts, np.int64), frozen(0.5 * (e[1:] + e[:-1])), frozen(widths),
                      frozen(density), frozen(n, np.int64))
