"""Validation and small helpers shared by the estimators of granograph.stats.

Samples are 1-D float64 arrays of Gamma_m (or x) values; block labels are one
integer per sample (DESIGN §7, docs/stats.md). Bad arguments raise
ValidationError naming the parameter; data that cannot support a fit raise
InsufficientDataError.
"""
from __future__ import annotations

import numpy as np

from .._seeds import generator
from ..errors import InsufficientDataError, ValidationError
from ..packing import _frozen_array, _int_array, _int_value

__all__ = ["sample", "sample_list", "labels", "label_list", "n_boot_value", "edges_array", "frozen", "rng_of",
           "InsufficientDataError", "ValidationError"]

rng_of = generator


def sample(a, name: str) -> np.ndarray:
    """``a`` as a non-empty, finite, 1-D float64 array, or the error that says why not."""
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be a 1-D array of numbers") from None
    if arr.ndim != 1:
        raise ValidationError(f"{name} must be 1-D, got shape {arr.shape}")
    if arr.size == 0:
        raise InsufficientDataError(f"{name} is empty")
    bad = ~np.isfinite(arr)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValidationError(f"{name} must be finite; element {k} is {arr[k]}")
    return arr


def sample_list(samples, name: str = "samples") -> list[np.ndarray]:
    """A sequence of samples (one per packing), each validated by :func:`sample`."""
    if isinstance(samples, np.ndarray) and samples.ndim == 1 and samples.dtype != object:
        raise ValidationError(f"{name} must be a sequence of 1-D arrays (one per packing), got one 1-D array")
    try:
        items = list(samples)
    except TypeError:
        raise ValidationError(f"{name} must be a sequence of 1-D arrays") from None
    if not items:
        raise InsufficientDataError(f"{name} holds no packings")
    return [sample(s, f"{name}[{k}]") for k, s in enumerate(items)]


def labels(blocks, n: int, name: str) -> np.ndarray:
    """Block labels of ``n`` samples as 0..n_blocks-1 (int64); None: every sample its own block."""
    if blocks is None:
        return np.arange(n, dtype=np.int64)
    lab = _int_array(blocks, name)
    if lab.shape != (n,):
        raise ValidationError(f"{name} must have one label per sample, shape ({n},), got {lab.shape}")
    return np.unique(lab, return_inverse=True)[1].astype(np.int64).reshape(n)


def label_list(blocks, sizes, name: str = "blocks") -> list[np.ndarray]:
    """Per-packing block labels (each 0..n_blocks-1) for samples of the given sizes."""
    if blocks is None:
        return [labels(None, n, name) for n in sizes]
    try:
        items = list(blocks)
    except TypeError:
        raise ValidationError(f"{name} must be a sequence of label arrays, one per packing") from None
    if len(items) != len(sizes):
        raise ValidationError(f"{name} must hold one label array per packing ({len(sizes)}), got {len(items)}")
    return [labels(b, n, f"{name}[{k}]") for k, (b, n) in enumerate(zip(items, sizes))]


def n_boot_value(n_boot) -> int:
    """The number of bootstrap replicates: an integer >= 2 (one replicate has no spread)."""
    n = _int_value(n_boot, "n_boot")
    if n < 2:
        raise ValidationError(f"n_boot must be an integer >= 2, got {n_boot!r}")
    return n


def edges_array(edges) -> np.ndarray:
    """Bin edges as a finite, strictly increasing float64 array of at least two entries."""
    try:
        e = np.asarray(edges, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError("edges must be a 1-D array of numbers") from None
    if e.ndim != 1 or e.size < 2:
        raise ValidationError(f"edges must be 1-D with at least 2 entries, got shape {e.shape}")
    if not np.all(np.isfinite(e)) or not np.all(np.diff(e) > 0):
        raise ValidationError("edges must be finite and strictly increasing")
    return e


def frozen(a, dtype=np.float64, name: str = "array") -> np.ndarray:
    """A read-only copy of ``a`` (NaN allowed: results mark what they could not estimate with it)."""
    return _frozen_array(a, dtype, name)
