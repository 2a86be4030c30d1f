"""Running the analysis over an ensemble or a run: :func:`analyze` and the checks of its arguments.

:func:`analyze` reads and samples the packings on one engine, groups them
(:mod:`granograph.analysis.groups`), runs the fits of every (group, m) on the same engine
(:mod:`granograph.analysis.fits`) and returns an :class:`~granograph.Analysis`.
"""
from __future__ import annotations

import os

import numpy as np

from .. import stats
from .._parallel import engine, map_items
from ..ensemble import Ensemble, Trajectory, open_and_sample, open_trajectory_and_sample, sampling_args
from ..errors import ValidationError
from .fits import _PIECE_RANK, _GroupPlan, _run_piece
from .groups import group_by_arg, group_rows
from .results import Analysis

__all__ = ["analyze", "constraints_arg", "DEFAULT_M", "NEIGHBOURS", "trajectory_source"]

#: Cluster sizes of ``granograph analyze`` when none are given.
DEFAULT_M = (8, 24, 128)
#: Packings paired with each packing for delta-alpha (its next neighbours in Gamma_N / N').
NEIGHBOURS = 3


def analyze(source, m=DEFAULT_M, *, method: str = "grow", boundary: str = "half", workers: int = 1,
            executor=None, progress: bool = False, neighbours: int = NEIGHBOURS, rng: int = 0,
            constraints: str = "gamma", group_by=None, contacts=None, frames=None, timesteps=None,
            read_options=None) -> Analysis:
    """Run the stress-ensemble test over an ensemble (:mod:`granograph.analysis` says what is fitted).

    Parameters
    ----------
    source : Ensemble, Trajectory, path-like, or sequence of path-like
        An :class:`~granograph.Ensemble` (or :class:`~granograph.Trajectory`),
        folders for :func:`~granograph.open_ensemble`, or one trajectory file
        (a LAMMPS dump, GSD file or PeGS table: every frame of it, through
        :func:`~granograph.open_trajectory`).
    m : int or sequence of int
        Cluster sizes (default 8, 24, 128).
    method, boundary : str
        Cluster sampling and boundary rule (:meth:`Ensemble.samples`).
    workers : int
        Processes for reading and sampling the packings.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Read and sample them there instead (``workers`` must stay 1), e.g. a
        dask cluster's ``client.get_executor()``; the results are the same.
        Nothing is kept between calls: a killed run is started again from the
        packing files (its output files are each replaced atomically).
    progress : bool
        Progress bars on stderr.
    neighbours : int
        Each packing is paired with its next ``neighbours`` packings in
        Gamma_N / N' (>= 1).
    rng : int
        Seed of the disjoint partitions.
    constraints : {"gamma", "gamma,area"}
        ``"gamma,area"`` adds the two-constraint fits (Gamma_m and the tile
        area A_m) and the model test to every group.
    group_by : str, optional
        Which packings are fitted together (:mod:`granograph.analysis.groups`):
        ``"protocol"``, ``"run"``, ``"gamma:K"`` (K bins of Gamma_N / N'),
        ``"phi:K"``. Default: ``"protocol"``; for a trajectory ``"run"``
        unless its frames carry a protocol.
    contacts, frames, timesteps, read_options
        With a trajectory file: its forces file, the frame selection and
        the reader options (a mapping: ``format``, ``potential``,
        ``type_radius`` ...), as :func:`~granograph.open_trajectory` takes them.

    Returns
    -------
    Analysis

    Examples
    --------
    >>> import tempfile, granograph as gg
    >>> d = tempfile.mkdtemp()
    >>> _ = gg.make_ensemble("fixed-phi", 3, d, seed=1, n=128, phi=0.92)
    >>> res = gg.analyze(d, m=[8])
    >>> g = res.groups[0]
    >>> g.n_packings, g.m, 2 < g.a < 20
    (3, 8, True)
    """
    if isinstance(neighbours, bool) or not isinstance(neighbours, (int, np.integer)) or neighbours < 1:
        raise ValidationError(f"neighbours must be an integer >= 1, got {neighbours!r}")
    ms = sampling_args(m, method, boundary)
    constraints = constraints_arg(constraints)
    group_by = group_by_arg(group_by)
    run = None if isinstance(source, Ensemble) else trajectory_source(source)
    if run is None and (contacts, frames, timesteps, read_options) != (None, None, None, None):
        raise ValidationError("contacts, frames and timesteps apply to a trajectory file (a LAMMPS dump, GSD file "
                              "or PeGS table), not to an ensemble or folders")
    with engine(workers, executor) as ex:  # one local pool (when there is one) reads and samples
        if isinstance(source, Ensemble):
            ens = source
            per_m = ens.samples(ms, method=method, boundary=boundary, executor=ex, progress=progress, rng=rng)
        elif run is not None:
            ens, per_m = open_trajectory_and_sample(run, contacts, frames, timesteps=timesteps, m=ms, method=method,
                                                    boundary=boundary, rng=rng, executor=ex, progress=progress,
                                                    **(read_options or {}))
        else:
            # one pass over the files: each is read and its network made once
            dirs = (source,) if isinstance(source, (str, os.PathLike)) else tuple(source)
            ens, per_m = open_and_sample(*dirs, m=ms, method=method, boundary=boundary, rng=rng, executor=ex,
                                         progress=progress)
        t = ens.table
        reasons = (ens.skip_reason(k) for k in range(len(ens)))
        skipped = {k: why for k, why in enumerate(reasons) if why is not None}
        samples = dict(zip(ms, per_m))
        for s in per_m:
            for r, why in s.skipped.items():
                skipped.setdefault(int(r), why)
        groups, labels = group_rows(t, [k for k in range(len(ens)) if k not in skipped], group_by,
                                    trajectory=isinstance(ens, Trajectory))
        # the fits are independent and deterministic: they run on the same engine, in pieces (one task
        # per (group, m) would leave most workers idle)
        plans = [_GroupPlan(key, labels[key], np.array(groups[key], np.int64), samples[mm], t, neighbours,
                            constraints, time=isinstance(ens, Trajectory))
                 for key in groups for mm in ms]
        pieces = [(plan_k, j, piece) for plan_k, plan in enumerate(plans) for j, piece in enumerate(plan.pieces)]
        # the longest first (joint fits, then scaling fits, then pair fits), so that the last to finish are short
        pieces.sort(key=lambda x: _PIECE_RANK[x[2][0]])
        done = map_items(_run_piece, [piece for _, _, piece in pieces], executor=ex,
                         progress=progress and len(pieces) > 1, unit="fit", desc="fits", chunk=1)
        by_plan = [[None] * len(plan.pieces) for plan in plans]
        for (plan_k, j, _), out in zip(pieces, done):
            by_plan[plan_k][j] = out
        results = [plan.assemble(outs) for plan, outs in zip(plans, by_plan)]
    return Analysis(ensemble=ens, samples=samples, groups=tuple(results), skipped=skipped, method=method,
                    boundary=boundary, constraints=constraints)


def constraints_arg(constraints) -> str:
    """``constraints`` ("gamma", "gamma,area" or "area,gamma"; spaces allowed) as one of :data:`stats.CONSTRAINTS`.

    Raises
    ------
    ValidationError
        Anything else (the message lists the choices).
    """
    names = [c.strip() for c in constraints.split(",")] if isinstance(constraints, str) else None
    if names is None or len(set(names)) != len(names) or set(names) not in ({"gamma"}, {"gamma", "area"}):
        raise ValidationError(f"constraints must be one of {stats.CONSTRAINTS}, got {constraints!r}")
    return "gamma" if names == ["gamma"] else "gamma,area"


def trajectory_source(source):
    """The path when ``source`` is one trajectory file (a LAMMPS dump, GSD file or PeGS table), else None."""
    from ..errors import FormatError
    from ..io import trajectory_format

    if not isinstance(source, (str, os.PathLike)):
        items = list(source) if isinstance(source, (list, tuple)) else []
        if len(items) != 1:
            return None
        source = items[0]
    if not os.path.isfile(source):
        return None
    try:
        trajectory_format(source)
    except (FormatError, ValidationError):  # unreadable, or a format of one packing: not a run
        return None
    return source
