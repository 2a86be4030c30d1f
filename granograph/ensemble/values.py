"""Ensembles of packings as a value: :func:`open_ensemble`, its table, and Gamma_m samples.

An :class:`Ensemble` is a set of packing files (what :func:`make_ensemble`
writes, or any files :func:`granograph.io.read` takes) with one row per file
in :attr:`Ensemble.table`. :meth:`Ensemble.samples` runs the per-packing
chain (contacts, void graph, heights, clusters) on every usable packing and
returns the Gamma_m (and kappa_m = det Sigma_A, the force-tile area A_m and
the deviatoric parts of Sigma_A) of its clusters as a
:class:`GammaSamples`, arrays keyed by packing, in parallel with ``workers``.

Clusters grown from every seed overlap, so their Gamma_m are correlated; each
sample carries the label of the spatial block of the box its cluster's
centroid lies in, for the block bootstrap and the cluster-robust errors of
:mod:`granograph.stats`.
"""
from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ._parallel import map_items
from ._value import FrozenValue, freeze_fields
from .clusters import BOUNDARY_RULES, cluster_gamma, cluster_stresses, cluster_tile_areas, sample_clusters
from .contacts import ContactNetwork, contacts
from .errors import ClosureWarning, GranographError, ValidationError
from .heights import height_field
from .packing import _int_value
from .stats import spatial_blocks
from .voids import void_graph

__all__ = ["Ensemble", "GammaSamples", "open_ensemble", "TABLE_COLUMNS", "SAMPLE_METHODS", "block_side"]

#: Columns of :attr:`Ensemble.table`, in order.
TABLE_COLUMNS = ("file", "n", "n_nonrattlers", "phi", "gamma", "pressure", "z", "residual", "jammed", "status",
                 "protocol", "seed", "potential", "target_gamma", "target_pressure", "error")
#: Cluster sampling methods of :meth:`Ensemble.samples` (those of :func:`granograph.sample_clusters`).
SAMPLE_METHODS = ("grow", "disjoint")
#: Minimizer statuses of a packing that can be analysed (imported packings have none).
GOOD_STATUS = ("converged", None)

_CONTACT_SUFFIXES = ("_contacts", ".contacts", "-contacts")


def block_side(m: int, n_nonrattlers: int, area: float) -> float:
    """Side of the square spatial blocks used for the errors of m-grain cluster samples.

    Two cluster diameters, ``2 * 2 sqrt(m A / (pi N'))``: a cluster's Gamma_m is
    correlated with those of clusters whose seeds lie within about one
    diameter, so blocks this size are nearly independent.
    """
    return 4.0 * math.sqrt(m * area / (math.pi * max(n_nonrattlers, 1)))


def _column(values, dtype):
    a = np.array(values, dtype=dtype)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class GammaSamples(FrozenValue):
    """Gamma_m and kappa_m of the clusters of many packings, for one cluster size m.

    Samples of packing ``k`` (row ``packings[k]`` of the ensemble table) are
    ``gamma[offsets[k]:offsets[k + 1]]``.

    Attributes
    ----------
    m : int
        Grains per cluster.
    method : str
        ``"grow"`` (a cluster from every non-rattler seed) or ``"disjoint"``.
    boundary : str
        How boundary contacts count in Gamma_m (:func:`granograph.cluster_gamma`).
    packings : (P,) int64
        Rows of the ensemble table.
    offsets : (P + 1,) int64
    gamma : (T,) float64
        Gamma_m (force x length) of every cluster.
    kappa : (T,) float64
        kappa_m = det Sigma_A of every cluster.
    area : (T,) float64
        A_m, the force-tile area of every cluster (force^2;
        :func:`granograph.cluster_tile_areas`, from its boundary heights).
    shear, normal_diff : (T,) float64
        The deviatoric parts of Sigma_A (force x length): the shear
        ``(Sigma_xy + Sigma_yx) / 2`` and the normal difference
        ``(Sigma_xx - Sigma_yy) / 2`` (:func:`granograph.stats.deviatoric`).
    blocks : (T,) int64
        Spatial block of the cluster's seed (method "grow") or centroid
        ("disjoint") within its packing (an
        ``n x n`` grid of the box, cells of about :func:`block_side`, n >= 2;
        :func:`granograph.stats.spatial_blocks`).
    n_nonrattlers : (P,) int64
        N' of each packing.
    gamma_n : (P,) float64
        Gamma_N of each packing (sum over its contacts of ``r_ij |f|``).
    closure_error : (P,) float64
        The height field's closure error (largest mismatch over non-tree
        edges relative to the mean force): how far from force balance the
        packing is; the boundary sums carry errors of this relative size.
    skipped : mapping
        Table row -> reason, for the packings asked for whose clusters could
        not be sampled (e.g. ``m > N'``).
    """

    m: int
    method: str
    boundary: str
    packings: np.ndarray
    offsets: np.ndarray
    gamma: np.ndarray
    kappa: np.ndarray
    area: np.ndarray
    shear: np.ndarray
    normal_diff: np.ndarray
    blocks: np.ndarray
    n_nonrattlers: np.ndarray
    gamma_n: np.ndarray
    closure_error: np.ndarray
    skipped: Mapping[int, str] = field(default_factory=dict)

    def __post_init__(self):
        freeze_fields(self, "packings", "offsets", "gamma", "kappa", "area", "shear", "normal_diff", "blocks",
                      "n_nonrattlers", "gamma_n", "closure_error", "skipped")

    def __len__(self) -> int:
        return int(self.packings.size)

    def gamma_of(self, k: int) -> np.ndarray:
        """Gamma_m of the clusters of the ``k``-th packing of these samples."""
        return self.gamma[self.offsets[k]:self.offsets[k + 1]]

    def kappa_of(self, k: int) -> np.ndarray:
        """kappa_m of the clusters of the ``k``-th packing."""
        return self.kappa[self.offsets[k]:self.offsets[k + 1]]

    def area_of(self, k: int) -> np.ndarray:
        """Force-tile areas A_m of the clusters of the ``k``-th packing."""
        return self.area[self.offsets[k]:self.offsets[k + 1]]

    def shear_of(self, k: int) -> np.ndarray:
        """Shear ``(Sigma_xy + Sigma_yx) / 2`` of the clusters of the ``k``-th packing."""
        return self.shear[self.offsets[k]:self.offsets[k + 1]]

    def normal_diff_of(self, k: int) -> np.ndarray:
        """Normal difference ``(Sigma_xx - Sigma_yy) / 2`` of the clusters of the ``k``-th packing."""
        return self.normal_diff[self.offsets[k]:self.offsets[k + 1]]

    def blocks_of(self, k: int) -> np.ndarray:
        """Spatial block labels of the clusters of the ``k``-th packing."""
        return self.blocks[self.offsets[k]:self.offsets[k + 1]]

    def x_of(self, k: int) -> np.ndarray:
        """``x = N' Gamma_m / Gamma_N`` of the clusters of the ``k``-th packing (N': non-rattlers)."""
        return self.n_nonrattlers[k] * self.gamma_of(k) / self.gamma_n[k]

    @property
    def x(self) -> np.ndarray:
        """``x = N' Gamma_m / Gamma_N`` of every sample, (T,)."""
        counts = np.diff(self.offsets)
        return np.repeat(self.n_nonrattlers / self.gamma_n, counts) * self.gamma


@dataclass(frozen=True, eq=False)
class Ensemble(FrozenValue):
    """A set of packing files with a table of their properties.

    Build it with :func:`open_ensemble`.

    Attributes
    ----------
    files : tuple of str
        Packing files, one per table row.
    contacts_files : tuple of (str or None)
        The forces that go with each file (LAMMPS dump local, CSV contacts),
        when the directory has them.
    table : mapping of str to (P,) array
        One column per name of :data:`TABLE_COLUMNS`: ``file``; ``n`` (N);
        ``n_nonrattlers`` (N'); ``phi``; ``gamma`` (Gamma_N); ``pressure``
        (Gamma_N / (2 lx ly)); ``z`` (mean contacts per non-rattler);
        ``residual`` (max net force / mean contact force); ``jammed``;
        ``status`` (the minimizer's, ``""`` for imported files);
        ``protocol`` (``"fixed-phi"``, ``"jam"``, or ``""``); ``seed``
        (a Python int up to 2**64, None when unknown); ``potential``; ``target_gamma``,
        ``target_pressure`` (NaN unless made by ``jam``); ``error`` (why a
        file could not be read, else ``""``). Numbers are NaN for unreadable
        files.
    metadata : tuple of mapping
        Each file's provenance (``Packing.metadata``, read-only), empty when unreadable.
    """

    files: tuple
    contacts_files: tuple
    table: Mapping[str, np.ndarray]
    metadata: tuple

    def __post_init__(self):
        freeze_fields(self, "files", "contacts_files", "table", "metadata")

    def __len__(self) -> int:
        return len(self.files)

    @property
    def usable(self) -> np.ndarray:
        """(P,) bool: readable, jammed, and converged (or imported) packings."""
        return np.array([self.skip_reason(k) is None for k in range(len(self))], dtype=bool)

    def network(self, k: int) -> ContactNetwork:
        """The contact network of row ``k`` (read from its file, with its contacts file when there is one)."""
        return _load_network(self.files[k], self.contacts_files[k])

    def skip_reason(self, k: int) -> str | None:
        """Why row ``k`` is not analysed (``None`` when it is usable): unreadable, not converged, or unjammed."""
        t = self.table
        return _skip_reason(t["error"][k], t["status"][k], t["jammed"][k])

    def samples(self, m, *, method: str = "grow", boundary: str = "half", packings=None, workers: int = 1,
                executor=None, progress: bool = False, rng=0, block_size: float | None = None):
        """Gamma_m (and kappa_m) of m-grain clusters of every usable packing.

        Parameters
        ----------
        m : int or sequence of int
            Cluster size(s). One chain per packing serves every m.
        method : {"grow", "disjoint"}
            ``"grow"``: one cluster from every non-rattler seed (compact,
            overlapping); ``"disjoint"``: a partition into m-grain clusters
            (independent samples, fewer of them). See
            :func:`granograph.sample_clusters`.
        boundary : {"half", "full", "drop"}
            How contacts crossing the cluster boundary count in Gamma_m
            (:func:`granograph.cluster_gamma`; ``"half"`` is DESIGN §6).
        packings : array_like of int, optional
            Rows of :attr:`table` to use (default: the :attr:`usable` ones).
        workers : int
            Processes (this one and ``workers - 1`` spawned); 1 runs here. Results do not depend on it.
        executor : concurrent.futures.Executor or distributed.Client, optional
            Run the packings there instead (``workers`` must stay 1), e.g. a
            dask cluster's client (docs/cluster.md); the same results.
        progress : bool
            A progress bar on stderr.
        rng : int
            Seed of the disjoint partitions (packing ``k`` uses
            ``SeedSequence([rng, k])``); the grown clusters use no randomness.
        block_size : float, optional
            Side of the spatial blocks (default :func:`block_side`).

        Returns
        -------
        GammaSamples, or a tuple of them (one per m, in order) when ``m`` is a sequence.

        Examples
        --------
        >>> import tempfile, granograph as gg
        >>> d = tempfile.mkdtemp()
        >>> _ = gg.make_ensemble("fixed-phi", 2, d, seed=1, n=64, phi=0.92)
        >>> s = gg.open_ensemble(d).samples(8)
        >>> len(s), bool(s.gamma.size == s.n_nonrattlers.sum())
        (2, True)
        """
        many = np.ndim(m) > 0
        ms = sampling_args(m, method, boundary)
        if block_size is not None and not (np.isfinite(block_size) and block_size > 0):
            raise ValidationError(f"block_size must be a positive length, got {block_size!r}")
        rng = _int_value(rng, "rng")
        rows = np.flatnonzero(self.usable) if packings is None else np.asarray(packings, np.int64).reshape(-1)
        if rows.size and (rows.min() < 0 or rows.max() >= len(self)):
            raise ValidationError(f"packings must be table rows 0..{len(self) - 1}")
        items = [(self.files[r], self.contacts_files[r], int(r), tuple(ms), method, boundary, rng, block_size)
                 for r in rows]
        results = map_items(_sample_one, items, workers=workers, executor=executor, progress=progress, unit="packing",
                            desc="clusters m=" + ",".join(map(str, ms)))
        return _samples_per_m(results, rows, ms, method, boundary, many)


def _skip_reason(error, status, jammed) -> str | None:
    """Why a table row is not analysed, from its ``error``, ``status`` and ``jammed`` (None: usable)."""
    if error:
        return f"unreadable: {error}"
    status = status or None
    if status not in GOOD_STATUS:
        return f"status {status}"
    if not jammed:
        return "unjammed"
    return None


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


def _read(path, contacts_path):
    from . import io

    return io.read(path, contacts=contacts_path)


def _network(obj) -> ContactNetwork:
    return obj if isinstance(obj, ContactNetwork) else contacts(obj)


def _load_network(path, contacts_path) -> ContactNetwork:
    """The contact network of a packing file (its own forces when it has them, else the potential's)."""
    return _network(_read(path, contacts_path))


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


def _describe(path, contacts_path):
    """One table row for ``path`` (a dict) and its metadata, never raising for a bad file."""
    return _describe_network(path, contacts_path)[:2]


def _describe_and_sample(path, contacts_path, row, ms, method, boundary, rng, block_size):
    """:func:`_describe` and, for a usable packing, :func:`_sample_one`, from one reading of the file."""
    described, meta, net = _describe_network(path, contacts_path)
    # an unreadable file has its error in the row, so the skip reason covers it
    if _skip_reason(described["error"], described["status"], described["jammed"]) is not None:
        return described, meta, None
    return described, meta, _sample_network(net, row, ms, method, boundary, rng, block_size)


def _describe_network(path, contacts_path):
    """The table row, the metadata and the contact network (None when unreadable) of ``path``."""
    row = dict.fromkeys(TABLE_COLUMNS)
    row.update(file=path, error="", status="", protocol="", potential="", jammed=False)
    try:
        obj = _read(path, contacts_path)
        net = _network(obj)
    except (GranographError, OSError) as exc:
        row["error"] = str(exc) or type(exc).__name__
        return row, {}, None
    pk = net.packing
    meta = pk.metadata_dict()
    params = meta.get("protocol_params") or {}
    seed = meta.get("seed")
    row.update(n=pk.n, n_nonrattlers=net.n_nonrattlers, phi=pk.phi, gamma=net.gamma, pressure=net.pressure,
               z=net.z, residual=net.residual, jammed=net.jammed, status=meta.get("status") or "",
               protocol=meta.get("protocol") or "", seed=seed if isinstance(seed, int) else None,
               potential=net.potential or meta.get("potential") or "",
               target_gamma=params.get("target_gamma"), target_pressure=params.get("target_pressure"))
    return row, meta, net


_DTYPES = {"file": object, "n": np.float64, "n_nonrattlers": np.float64, "phi": np.float64,
           "gamma": np.float64, "pressure": np.float64, "z": np.float64, "residual": np.float64,
           "jammed": bool, "status": object, "protocol": object, "seed": object, "potential": object,
           "target_gamma": np.float64, "target_pressure": np.float64, "error": object}


def _table(rows) -> dict:
    table = {}
    for name in TABLE_COLUMNS:
        values = [r[name] for r in rows]
        if _DTYPES[name] is np.float64:
            values = [np.nan if v is None else float(v) for v in values]
        table[name] = _column(values, _DTYPES[name])
    return table


def _pair_contacts(names: Sequence[str]) -> tuple[list, dict]:
    """Split a folder listing into packing files and a map packing -> its contacts file.

    ``x_contacts.dump`` (also ``x.contacts.*``, ``x-contacts.*``) goes with
    ``x.dump`` (or any ``x.*``); a contacts file without its packing is dropped.
    """
    stems = {}
    for name in names:
        stems.setdefault(os.path.splitext(name)[0], []).append(name)
    contacts_of, packing_names = {}, []
    for name in names:
        stem, ext = os.path.splitext(name)
        owner = next((stem[: -len(s)] for s in _CONTACT_SUFFIXES if stem.endswith(s)), None)
        if owner is not None:
            if owner in stems:
                cands = [c for c in stems[owner] if os.path.splitext(c)[1] == ext] or stems[owner]
                contacts_of[cands[0]] = name
            continue
        packing_names.append(name)
    return packing_names, contacts_of


def open_ensemble(*dirs, pattern: str | None = None, workers: int = 1, executor=None,
                  progress: bool = False) -> Ensemble:
    """The packings in one or more folders, with a row of properties per file.

    Parameters
    ----------
    *dirs : path-like
        Folders (not searched recursively) or single packing files. Every
        regular file whose name does not start with ``.`` and that
        :func:`granograph.io.read` can read becomes a row; files named
        ``x_contacts.*`` (or ``x.contacts.*``) are read as the forces of
        ``x.*``. Files that cannot be read get a row with the reason in
        ``table["error"]`` (except files that are plainly not packings:
        names ending ``.json``, ``.md``, ``.txt``, ``.log``, ``.in``, ``.png``, ``.pdf``).
    pattern : str, optional
        A glob (``fnmatch``) that file names must match, e.g. ``"*.npz"``.
    workers : int
        Processes that read and describe the files.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Read them there instead (``workers`` must stay 1).
    progress : bool
        A progress bar on stderr.

    Raises
    ------
    ValidationError
        A folder that does not exist, or no packing file at all.

    Examples
    --------
    >>> import tempfile, granograph as gg
    >>> d = tempfile.mkdtemp()
    >>> _ = gg.make_ensemble("fixed-phi", 2, d, seed=1, n=64, phi=0.92)
    >>> ens = gg.open_ensemble(d)
    >>> len(ens), ens.table["protocol"].tolist(), bool(ens.usable.all())
    (2, ['fixed-phi', 'fixed-phi'], True)
    """
    items = _ensemble_files(dirs, pattern)
    described = map_items(_describe, items, workers=workers, executor=executor, progress=progress, unit="file",
                          desc="reading")
    return _ensemble(items, described)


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
    many = np.ndim(m) > 0
    ms = sampling_args(m, method, boundary)
    rng = _int_value(rng, "rng")
    items = _ensemble_files(dirs, pattern)
    work = [(path, contacts, k, tuple(ms), method, boundary, rng, None) for k, (path, contacts) in enumerate(items)]
    done = map_items(_describe_and_sample, work, workers=workers, executor=executor, progress=progress,
                     unit="packing", desc="reading, clusters m=" + ",".join(map(str, ms)))
    ens = _ensemble(items, [(row, meta) for row, meta, _ in done])
    rows = np.flatnonzero(ens.usable)
    results = [done[r][2] for r in rows]
    return ens, _samples_per_m(results, rows, ms, method, boundary, many)


def _ensemble(items, described) -> Ensemble:
    return Ensemble(files=tuple(p for p, _ in items), contacts_files=tuple(c for _, c in items),
                    table=_table([r for r, _ in described]), metadata=tuple(m for _, m in described))


def _ensemble_files(dirs, pattern):
    """``(packing file, contacts file or None)`` of every packing in ``dirs`` (folders or files), in order."""
    import fnmatch

    if not dirs:
        raise ValidationError("open_ensemble needs at least one folder")
    items = []
    for d in dirs:
        d = os.fspath(d)
        if os.path.isfile(d):
            items.append((d, None))
            continue
        if not os.path.isdir(d):
            raise ValidationError(f"no such folder: {d!r}")
        names = sorted(n for n in os.listdir(d) if not n.startswith(".") and os.path.isfile(os.path.join(d, n))
                       and not n.lower().endswith(_NOT_PACKINGS))
        if pattern is not None:
            names = [n for n in names if fnmatch.fnmatch(n, pattern)]
        packing_names, contacts_of = _pair_contacts(names)
        items += [(os.path.join(d, n), os.path.join(d, contacts_of[n]) if n in contacts_of else None)
                  for n in packing_names]
    if not items:
        raise ValidationError(f"no packing files in {', '.join(map(os.fspath, dirs))}")
    return items


_NOT_PACKINGS = (".json", ".md", ".txt", ".log", ".in", ".png", ".pdf", ".csv.gz", ".table")
