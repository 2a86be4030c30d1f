"""A trajectory (every frame of one run) as an ensemble: :func:`open_trajectory` and :class:`Trajectory`.

The frames of a LAMMPS dump (with its dump local), a GSD file or a PeGS
table over an image series (:func:`granograph.io.index_frames`) become the
rows of an :class:`Ensemble` table, with the frame index and timestep added
(:data:`TRAJECTORY_COLUMNS`). Each row is read on its own from its
:class:`~granograph.io.FrameLocator`, in this process or another one, so
memory does not grow with the number of frames and workers read frames in
parallel. The analysis accepts a trajectory where it accepts an ensemble;
frames of one run are correlated, and :func:`granograph.analyze` takes its
errors from blocks of consecutive frames (docs/analysis.md, "Trajectories").
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .._parallel import map_items
from ..errors import ValidationError
from .reading import _describe, _table
from .sampling import sample_items, sampling_args
from .values import TABLE_COLUMNS, Ensemble, _column

__all__ = ["Trajectory", "open_trajectory", "open_trajectory_and_sample", "TRAJECTORY_COLUMNS"]

#: Columns of :attr:`Trajectory.table`: those of an ensemble, then ``frame`` (index in the file), ``timestep``
#: (-1 when damage hides it) and ``frictional`` (the network's forces have tangential parts).
TRAJECTORY_COLUMNS = TABLE_COLUMNS + ("frame", "timestep", "frictional")


@dataclass(frozen=True, eq=False)
class Trajectory(Ensemble):
    """The frames of one run, one table row each, in file order (an :class:`Ensemble`).

    Build it with :func:`open_trajectory`.

    Attributes
    ----------
    files : tuple of str
        ``"run.dump#12"``: the file name and frame index of each row.
    contacts_files : tuple of None
        (The forces are found through the locators.)
    table : mapping of str to (P,) array
        :data:`TRAJECTORY_COLUMNS`: the columns of :attr:`Ensemble.table`
        and ``frame``, ``timestep`` (int64), ``frictional`` (bool).
    metadata : tuple of mapping
        Each frame's packing metadata.
    path, contacts : str, str or None
        The trajectory file and the file of its forces (absolute).
    format : str
        ``"lammps-dump"``, ``"gsd"`` or ``"pegs"``.
    locators : tuple of FrameLocator
        Where each row's frame is (:func:`granograph.io.read_frame`).
    """

    path: str = ""
    contacts: str | None = None
    format: str = ""
    locators: tuple = ()

    def __post_init__(self):
        super().__post_init__()
        if len(self.locators) != len(self.files):
            raise ValidationError("a Trajectory needs one locator per row")

    def source(self, k: int) -> tuple:
        """``(FrameLocator, None)`` of row ``k``."""
        return self.locators[k], None

    def frame(self, k: int):
        """Row ``k`` read again: a :class:`granograph.io.Frame`."""
        from .. import io

        return io.read_frame(self.locators[k])


def _locate(path, contacts, frames, timesteps, format, options):
    from .. import io

    locators = io.index_frames(path, contacts, format=format, frames=frames, timesteps=timesteps, **options)
    if not locators:
        raise ValidationError(f"no frame of {os.fspath(path)} is selected (frames={frames!r}, "
                              f"timesteps={timesteps!r})")
    return locators


def _builder(path, contacts, locators):
    fmt = locators[0].format

    def build(items, described) -> Trajectory:
        table = _table([r for r, _ in described])
        table["frame"] = _column([loc.index for loc in locators], np.int64)
        table["timestep"] = _column([-1 if loc.timestep is None else loc.timestep for loc in locators], np.int64)
        table["frictional"] = _column([bool(r.get("frictional")) for r, _ in described], bool)
        return Trajectory(files=tuple(loc.label for loc in locators), contacts_files=(None,) * len(locators),
                          table=table, metadata=tuple(m for _, m in described), path=os.path.abspath(path),
                          contacts=None if contacts is None else os.path.abspath(contacts), format=fmt,
                          locators=tuple(locators))

    return build


def open_trajectory(path, contacts=None, frames=None, *, timesteps=None, format: str | None = None,
                    workers: int = 1, executor=None, progress: bool = False, **options) -> Trajectory:
    """The frames of a trajectory file as an ensemble, one table row per frame.

    Parameters
    ----------
    path : path-like
        A LAMMPS dump, a GSD file or a PeGS particle table with any number of frames.
    contacts : path-like, optional
        Its forces: the LAMMPS ``dump local`` written at the same
        timesteps, the PeGS adjacency list. Without it the forces are those
        of the recorded (or ``potential=``) pair potential.
    frames : slice or str, optional
        Which frames by index, ``"100::10"`` (:func:`granograph.io.parse_frames`).
    timesteps : (lo, hi) or str, optional
        Inclusive timestep range, ``"1000:5000"``.
    format : str, optional
        Default: detected from the content.
    workers : int
        Processes that read and describe the frames (each reads its own
        frames from their byte offsets).
    executor : concurrent.futures.Executor or distributed.Client, optional
        Read them there instead (``workers`` must stay 1).
    progress : bool
        A progress bar on stderr.
    **options
        Reader options of the format (``type_radius``, ``potential``,
        ``columns``, ``mu`` for LAMMPS; ``potential`` for GSD; ``scale``,
        ``rtol``, ``mu`` for PeGS).

    Returns
    -------
    Trajectory
        A damaged frame is a row with its reason in ``table["error"]``
        (never analysed); the other frames are unaffected.

    Raises
    ------
    FormatError
        A file that cannot be read as a trajectory, forces that do not pair
        with the frames (named with both files and the timestep).
    ValidationError
        A bad selection or option, or no frame selected.

    Examples
    --------
    >>> import granograph as gg, os, tempfile
    >>> d = tempfile.mkdtemp(); run = os.path.join(d, "run.dump")
    >>> pk = gg.fixed_phi(64, 0.92, rng=1)
    >>> for t in range(3):
    ...     gg.io.write_lammps_dump(pk, run, timestep=100 * t, append=t > 0)
    >>> traj = gg.open_trajectory(run, potential="soft-sphere")
    >>> traj.table["frame"].tolist(), traj.table["timestep"].tolist(), bool(traj.usable.all())
    ([0, 1, 2], [0, 100, 200], True)
    """
    locators = _locate(path, contacts, frames, timesteps, format, options)
    items = [(loc, None) for loc in locators]
    described = map_items(_describe, items, workers=workers, executor=executor, progress=progress, unit="frame",
                          desc="reading frames")
    return _builder(path, contacts, locators)(items, described)


def open_trajectory_and_sample(path, contacts=None, frames=None, *, m, method: str = "grow", boundary: str = "half",
                               rng=0, timesteps=None, format: str | None = None, workers: int = 1, executor=None,
                               progress: bool = False, **options):
    """:func:`open_trajectory` and :meth:`Trajectory.samples` in one pass over the frames (each read once).

    Returns
    -------
    (Trajectory, GammaSamples or tuple of GammaSamples)
    """
    sampling_args(m, method, boundary)
    locators = _locate(path, contacts, frames, timesteps, format, options)
    return sample_items([(loc, None) for loc in locators], _builder(path, contacts, locators), m=m, method=method,
                        boundary=boundary, rng=rng, workers=workers, executor=executor, progress=progress)
