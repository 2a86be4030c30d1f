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

This package re-exports, so that ``granograph.ensemble.X`` keeps working, the
names of its four modules, one concept each:

- :mod:`~granograph.ensemble.values`: the value types, :class:`Ensemble` and
  :class:`GammaSamples` (:data:`TABLE_COLUMNS`, which rows are usable);
- :mod:`~granograph.ensemble.reading`: :func:`open_ensemble`, which reads
  folders of packing files into an :class:`Ensemble`;
- :mod:`~granograph.ensemble.trajectory`: :func:`open_trajectory`, the
  frames of one run as a :class:`Trajectory` (an Ensemble with the frame
  index and timestep of each row);
- :mod:`~granograph.ensemble.sampling`: the per-packing chain that fills
  :class:`GammaSamples` (:meth:`Ensemble.samples`, :func:`open_and_sample`,
  :func:`block_side`, :data:`SAMPLE_METHODS`).
"""
from .reading import open_ensemble
from .trajectory import TRAJECTORY_COLUMNS, Trajectory, open_trajectory, open_trajectory_and_sample  # noqa: F401
from .sampling import SAMPLE_METHODS, block_side, open_and_sample, sampling_args  # noqa: F401
from .values import GOOD_STATUS, TABLE_COLUMNS, Ensemble, GammaSamples  # noqa: F401

__all__ = ["Ensemble", "GammaSamples", "open_ensemble", "TABLE_COLUMNS", "SAMPLE_METHODS", "block_side",
           "Trajectory", "open_trajectory", "TRAJECTORY_COLUMNS"]
