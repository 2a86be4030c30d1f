"""The values of an ensemble of packings: :class:`Ensemble` (the files and their table) and :class:`GammaSamples`.

An :class:`Ensemble` is a set of packing files with one row per file in
:attr:`Ensemble.table` (:func:`~granograph.ensemble.open_ensemble` builds it,
:mod:`granograph.ensemble.reading`); a :class:`GammaSamples` holds the
Gamma_m (and kappa_m, A_m, the deviatoric parts of Sigma_A) of the clusters of
many packings as arrays keyed by packing (:meth:`Ensemble.samples` fills it,
:mod:`granograph.ensemble.sampling`). Which rows are analysed is decided here
(:meth:`Ensemble.skip_reason`), once for every reader of the table.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .._value import FrozenValue, freeze_fields
from ..contacts import ContactNetwork

__all__ = ["Ensemble", "GammaSamples", "TABLE_COLUMNS", "GOOD_STATUS"]

#: Columns of :attr:`Ensemble.table`, in order.
TABLE_COLUMNS = ("file", "n", "n_nonrattlers", "phi", "gamma", "pressure", "z", "residual", "jammed", "status",
                 "protocol", "seed", "potential", "target_gamma", "target_pressure", "error", "mu")
#: Minimizer statuses of a packing that can be analysed (imported packings have none).
GOOD_STATUS = ("converged", None)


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

    def _part(self, column: np.ndarray, k: int) -> np.ndarray:
        """The rows of ``column`` that belong to the ``k``-th packing."""
        return column[self.offsets[k]:self.offsets[k + 1]]

    def gamma_of(self, k: int) -> np.ndarray:
        """Gamma_m of the clusters of the ``k``-th packing of these samples."""
        return self._part(self.gamma, k)

    def kappa_of(self, k: int) -> np.ndarray:
        """kappa_m of the clusters of the ``k``-th packing."""
        return self._part(self.kappa, k)

    def area_of(self, k: int) -> np.ndarray:
        """Force-tile areas A_m of the clusters of the ``k``-th packing."""
        return self._part(self.area, k)

    def shear_of(self, k: int) -> np.ndarray:
        """Shear ``(Sigma_xy + Sigma_yx) / 2`` of the clusters of the ``k``-th packing."""
        return self._part(self.shear, k)

    def normal_diff_of(self, k: int) -> np.ndarray:
        """Normal difference ``(Sigma_xx - Sigma_yy) / 2`` of the clusters of the ``k``-th packing."""
        return self._part(self.normal_diff, k)

    def blocks_of(self, k: int) -> np.ndarray:
        """Spatial block labels of the clusters of the ``k``-th packing."""
        return self._part(self.blocks, k)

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
        ``target_pressure`` (NaN unless made by ``jam`` or ``frictional-jam``); ``error`` (why a
        file could not be read, else ``""``); ``mu`` (the friction coefficient of a
        frictional network, NaN for a frictionless one). Numbers are NaN for unreadable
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
        from .reading import _load_network

        return _load_network(*self.source(k))

    def source(self, k: int) -> tuple:
        """What row ``k`` is read from: ``(packing file, contacts file or None)`` (a trajectory: ``(FrameLocator, None)``)."""
        return self.files[k], self.contacts_files[k]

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
        from .sampling import ensemble_samples

        return ensemble_samples(self, m, method=method, boundary=boundary, packings=packings, workers=workers,
                                executor=executor, progress=progress, rng=rng, block_size=block_size)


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
