"""Gamma_m samples of the packings of an ensemble: the per-packing chain and :class:`GammaSamples` built from it.

Per packing, the chain (contacts, void graph, heights, clusters) gives the
Gamma_m, kappa_m = det Sigma_A, the force-tile area A_m and the deviatoric
parts of Sigma_A of its m-grain clusters; the packings run in parallel with
``workers`` (or on an ``executor``), and their results are gathered into one
:class:`GammaSamples` per m. :meth:`Ensemble.samples` and
:func:`open_and_sample` (reading and sampling in one pass over the files)
run it.

Clusters grown from every seed overlap, so their Gamma_m are correlated; each
sample carries the label of the spatial block of the box its cluster's
centroid lies in (:func:`block_side`), for the block bootstrap and the
cluster-robust errors of :mod:`granograph.stats`.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from .._parallel import map_items
from ..clusters import BOUNDARY_RULES, cluster_gamma, cluster_stresses, cluster_tile_areas, sample_clusters
from ..errors import ClosureWarning, GranographError, ValidationError
from ..heights import height_field
from ..packing import _int_value
from ..stats import spatial_blocks
from ..voids import void_graph
from .reading import _describe_network, _ensemble, _ensemble_files, _load_network
from .values import GammaSamples, _column, _skip_reason

__all__ = ["SAMPLE_METHODS", "block_side", "sampling_args", "open_and_sample", "sample_items"]

#: Cluster sampling methods of :meth:`Ensemble.samples` (those of :func:`granograph.sample_clusters`).
SAMPLE_METHODS = ("grow", "disjoint")


def block_side(m: int, n_nonrattlers: int, area: float) -> float:
    """Side of the square spatial blocks used for the errors of m-grain cluster samples.

    Two cluster diameters, ``2 * 2 sqrt(m A / (pi N'))``: a cluster's Gamma_m is
    correlated with those of clusters whose seeds lie within about one
    diameter, so blocks this size are nearly independent.
    """
    return 4.0 * math.sqrt(m * area / (math.pi * max(n_nonrattlers, 1)))


def ensemble_samples(ensemble, m, *, method, boundary, packings, workers, executor, progress, rng, block_size):
    """:meth:`Ensemble.samples` of ``ensemble``, its parameters checked here."""
    many = np.ndim(m) > 0
    ms = sampling_args(m, method, boundary)
    if block_size is not None and not (np.isfinite(block_size) and block_size > 0):
        raise ValidationError(f"block_size must be a positive length, got {block_size!r}")
    rng = _int_value(rng, "rng")
    rows = np.flatnonzero(ensemble.usable) if packings is None else np.asarray(packings, np.int64).reshape(-1)
    if rows.size and (rows.min() < 0 or rows.max() >= len(ensemble)):
        raise ValidationError(f"packings must be table rows 0..{len(ensemble) - 1}")
    items = [(*ensemble.source(int(r)), int(r), tuple(ms), method, boundary, rng, block_size) for r in rows]
    results = map_items(_sample_one, items, workers=workers, executor=executor, progress=progress, unit="packing",
                        desc="clusters m=" + ",".join(map(str, ms)))
    return _samples_per_m(results, rows, ms, method, boundary, many)


def sampling_args(m, method: str, boundary: str) -> list[int]:
    """The cluster sizes ``m`` (an int or a sequence) as a list, after checking them, ``method`` and ``boundary``.

    Raises
    ------
    ValidationError
        Naming the parameter: m not positive whole numbers, or an unknown method or boundary rule.
    """
    ms = [_int_value(v, "m") for v in (np.asarray(m).reshape(-1) if np.ndim(m) else [m])]
    if not ms or min(ms) < 1:
        raise ValidationError(f"m must be positive cluster sizes, got {m!r}")
    if method not in SAMPLE_METHODS:
        raise ValidationError(f"method must be one of {SAMPLE_METHODS}, got {method!r}")
    if boundary not in BOUNDARY_RULES:
        raise ValidationError(f"boundary must be one of {BOUNDARY_RULES}, got {boundary!r}")
    return ms


def _samples_per_m(results, rows, ms, method, boundary, many):
    """The GammaSamples of each m from the per-packing results of ``rows`` (a tuple, or one when not ``many``)."""
    out = tuple(_collect(results, rows, k, mm, method, boundary) for k, mm in enumerate(ms))
    return out if many else out[0]


def _collect(results, rows, k, m, method, boundary) -> GammaSamples:
    keep, parts, skipped = [], [], {}
    for r, res in zip(rows.tolist(), results):
        if isinstance(res, str):
            skipped[r] = res
        elif isinstance(res[k], str):
            skipped[r] = res[k]
        else:
            keep.append(r)
            parts.append(res[k])
    sizes = [p[0].size for p in parts]
    cat = (lambda i, dt: np.concatenate([p[i] for p in parts]).astype(dt) if parts else np.zeros(0, dt))
    return GammaSamples(
        m=m, method=method, boundary=boundary, packings=_column(keep, np.int64),
        offsets=_column(np.concatenate([[0], np.cumsum(sizes)]), np.int64),
        gamma=_column(cat(0, np.float64), np.float64), kappa=_column(cat(1, np.float64), np.float64),
        area=_column(cat(6, np.float64), np.float64), shear=_column(cat(7, np.float64), np.float64),
        normal_diff=_column(cat(8, np.float64), np.float64),
        blocks=_column(cat(2, np.int64), np.int64),
        n_nonrattlers=_column([p[3] for p in parts], np.int64), gamma_n=_column([p[4] for p in parts], np.float64),
        closure_error=_column([p[5] for p in parts], np.float64), skipped=skipped)


def _sample_one(path, contacts_path, row, ms, method, boundary, rng, block_size):
    """Per packing: ``[(gamma, kappa, blocks, N', Gamma_N, closure, area, shear, normal_diff) or reason, ...]``
    per m, or a reason string."""
    try:
        net = _load_network(path, contacts_path)
    except (GranographError, OSError) as exc:
        return f"chain failed: {exc}"
    return _sample_network(net, row, ms, method, boundary, rng, block_size)


def _sample_network(net, row, ms, method, boundary, rng, block_size):
    """:func:`_sample_one` on a contact network already made."""
    try:
        voids = void_graph(net)
        with warnings.catch_warnings():  # reported per packing as GammaSamples.closure_error instead
            warnings.simplefilter("ignore", ClosureWarning)
            heights = height_field(voids)
    except (GranographError, OSError) as exc:
        return f"chain failed: {exc}"
    box = net.packing.box
    nn = net.n_nonrattlers
    gamma_n = float(np.trace(np.asarray(net.stress)))
    out = []
    for m in ms:
        if m > nn:
            out.append(f"m > N': m = {m}, N' = {nn}")
            continue
        try:
            seeds = np.random.SeedSequence([rng, row]) if method == "disjoint" else None
            cs = sample_clusters(voids, m, rng=np.random.default_rng(seeds), method=method)
            sig = cluster_stresses(heights, cs)  # one boundary pass gives Gamma_m (half rule) and kappa_m
            g = sig[:, 0, 0] + sig[:, 1, 1] if boundary == "half" else cluster_gamma(heights, cs, boundary)
            kap = sig[:, 0, 0] * sig[:, 1, 1] - sig[:, 0, 1] * sig[:, 1, 0]
            area = cluster_tile_areas(heights, cs)
        except GranographError as exc:
            out.append(f"clusters failed: {exc}")
            continue
        side = block_size or block_side(m, nn, box.lx * box.ly)
        # a grown cluster is centred on its seed by construction; a disjoint piece needs its centroid
        where = net.packing.positions[cs.seeds] if method == "grow" else cs.centroids
        out.append((np.asarray(g, np.float64), np.asarray(kap, np.float64), _block_labels(where, box, side), nn,
                    gamma_n, float(heights.closure_error), area, 0.5 * (sig[:, 0, 1] + sig[:, 1, 0]),
                    0.5 * (sig[:, 0, 0] - sig[:, 1, 1])))
    return out


def _block_labels(points, box, side) -> np.ndarray:
    """Spatial block of each point: an n x n grid of the box with cells of about ``side`` (n >= 2)."""
    n_side = max(2, int(min(box.lx, box.ly) // side))
    return spatial_blocks(points, box.lengths, n_side, origin=box.origin)


def _describe_and_sample(path, contacts_path, row, ms, method, boundary, rng, block_size):
    """:func:`_describe` and, for a usable packing, :func:`_sample_one`, from one reading of the file."""
    described, meta, net = _describe_network(path, contacts_path)
    # an unreadable file has its error in the row, so the skip reason covers it
    if _skip_reason(described["error"], described["status"], described["jammed"]) is not None:
        return described, meta, None
    return described, meta, _sample_network(net, row, ms, method, boundary, rng, block_size)


def open_and_sample(*dirs, m, method: str = "grow", boundary: str = "half", rng=0, pattern: str | None = None,
                    workers: int = 1, executor=None, progress: bool = False):
    """:func:`open_ensemble` and :meth:`Ensemble.samples` of its usable packings in one pass over the files.

    Each file is read, and its contact network made, once (the two steps
    apart read it twice); the results are the same as
    ``ens = open_ensemble(*dirs, pattern=pattern); ens.samples(m, ...)``.

    Returns
    -------
    (Ensemble, GammaSamples or tuple of GammaSamples)
        The second as :meth:`Ensemble.samples` returns it for ``m``.
    """
    sampling_args(m, method, boundary)  # bad arguments fail before any file is listed
    items = _ensemble_files(dirs, pattern)
    return sample_items(items, _ensemble, m=m, method=method, boundary=boundary, rng=rng, workers=workers,
                        executor=executor, progress=progress)


def sample_items(items, build, *, m, method, boundary, rng, workers, executor, progress):
    """:func:`open_and_sample` of ``items`` (``(source, contacts)`` pairs): ``build(items, described)`` makes the
    ensemble value (an :class:`Ensemble`, a :class:`~granograph.Trajectory`) from their rows."""
    many = np.ndim(m) > 0
    ms = sampling_args(m, method, boundary)
    rng = _int_value(rng, "rng")
    work = [(path, contacts, k, tuple(ms), method, boundary, rng, None) for k, (path, contacts) in enumerate(items)]
    done = map_items(_describe_and_sample, work, workers=workers, executor=executor, progress=progress,
                     unit="packing", desc="reading, clusters m=" + ",".join(map(str, ms)))
    ens = build(items, [(row, meta) for row, meta, _ in done])
    rows = np.flatnonzero(ens.usable)
    results = [done[r][2] for r in rows]
    return ens, _samples_per_m(results, rows, ms, method, boundary, many)
