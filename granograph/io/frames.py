"""The frames of a trajectory file, of any format that holds several: iterated, indexed, and read one by one.

A trajectory is one file (with, for LAMMPS and PeGS, the file of its forces)
that holds many frames: a LAMMPS ``dump custom`` with its ``dump local``, a
HOOMD GSD file, a PeGS particle table with its adjacency list over an image
series. Three calls serve every format:

- :func:`iter_frames` streams the frames in order, one at a time, with
  bounded memory (:class:`Frame` each);
- :func:`index_frames` reads the file once without converting its numbers
  and returns a :class:`FrameLocator` per frame: a small record (file,
  index, timestep, where the frame begins) that travels to other processes;
- :func:`read_frame` reads the one frame a locator names, directly.

A damaged frame (a run killed mid-write leaves its last frame cut short) is
reported with its index and timestep; the frames before it stay usable.

Each format's module provides ``locate_frames(path, contacts, selection,
timesteps, options)`` (an iterator of locators, damaged frames included with
their ``damage``) and ``load_frame(locator)`` (the :class:`Frame`, raising
:class:`~granograph.errors.FormatError` for damage), registered in
:data:`_HANDLERS`.
"""
from __future__ import annotations

import os
import warnings
from dataclasses import dataclass

from ..contacts import ContactNetwork
from ..errors import DamagedFrameWarning, FormatError, ValidationError
from ..packing import Packing
from ._text import integer_option

__all__ = ["Frame", "FrameLocator", "iter_frames", "index_frames", "read_frame", "parse_frames",
           "parse_timesteps", "trajectory_format", "TRAJECTORY_FORMATS"]

#: Formats that hold several frames, and the reader options each takes.
TRAJECTORY_FORMATS = {
    "lammps-dump": ("type_radius", "potential", "columns", "mu"),
    "gsd": ("potential",),
    "pegs": ("scale", "rtol", "mu"),
}
ON_DAMAGE = ("stop", "skip")


@dataclass(frozen=True)
class FrameLocator:
    """Where one frame of a trajectory is, so that :func:`read_frame` reads it (in any process).

    Attributes
    ----------
    format : str
        One of :data:`TRAJECTORY_FORMATS`.
    path : str
        The trajectory file (absolute).
    contacts : str or None
        The file of its forces (dump local, adjacency list), absolute.
    index : int
        Position of the frame in the file (0-based; damaged frames count).
    timestep : int or None
        The frame's timestep (LAMMPS ``ITEM: TIMESTEP``, GSD
        ``configuration/step``, the PeGS ``frame`` column); None when damage hides it.
    where : tuple of int
        The format's own position of the frame: byte offsets and line
        numbers in the files (LAMMPS, PeGS; empty when only a scan from the
        start finds it), empty for GSD (whose chunk index finds a frame by its index).
    options : tuple of (str, value)
        The reader options (sorted by name).
    damage : str
        Why the frame cannot be read, as far as indexing saw; ``""`` when sound.
    """

    format: str
    path: str
    contacts: str | None
    index: int
    timestep: int | None
    where: tuple = ()
    options: tuple = ()
    damage: str = ""

    @property
    def label(self) -> str:
        """``"run.dump#12"``: the file name and the frame index (for tables and messages)."""
        return f"{os.path.basename(self.path)}#{self.index}"


@dataclass(frozen=True)
class Frame:
    """One frame of a trajectory.

    Attributes
    ----------
    index : int
        Position of the frame in the file (0-based; damaged frames count).
    timestep : int
        The frame's timestep (see :class:`FrameLocator`).
    packing : Packing
        As the one-frame reader reads frame ``index`` (for LAMMPS
        ``metadata["source"]["n_frames"]`` is None: a stream does not know it).
    network : ContactNetwork or None
        The forces of the frame from the contacts file; None without one.
    locator : FrameLocator or None
        Where the frame is (:func:`read_frame` reads it again).
    """

    index: int
    timestep: int
    packing: Packing
    network: ContactNetwork | None = None
    locator: FrameLocator | None = None


def parse_frames(frames) -> slice | None:
    """A frame selection as a slice: a ``slice``, its text ``"start:stop:step"``, or None (all).

    Start and stop must be >= 0 and the step > 0: a stream does not know
    the number of frames until it ends, so indices from the end are refused.

    Raises
    ------
    ValidationError
        Text that is not a slice, a negative start or stop, a step <= 0.
    """
    if frames is None:
        return None
    if isinstance(frames, str):
        parts = frames.strip().split(":")
        if not 2 <= len(parts) <= 3:
            raise ValidationError(f"frames: expected start:stop[:step], got {frames!r}")
        try:
            values = [int(p) if p.strip() else None for p in parts]
        except ValueError:
            raise ValidationError(f"frames: expected integers in start:stop[:step], got {frames!r}") from None
        frames = slice(*values)
    if not isinstance(frames, slice):
        raise ValidationError(f"frames must be a slice or its text 'start:stop:step', got {frames!r}")
    start, stop, step = (integer_option(v, "frames") for v in (frames.start, frames.stop, frames.step))
    if (start is not None and start < 0) or (stop is not None and stop < 0):
        raise ValidationError(f"frames {frames}: indices from the end are not supported while streaming "
                              "(the number of frames is known only at the end of the file)")
    if step is not None and step <= 0:
        raise ValidationError(f"frames {frames}: the step must be > 0")
    return slice(start or 0, stop, step or 1)


def parse_timesteps(timesteps) -> tuple:
    """An inclusive timestep range ``(lo, hi)`` (None: open on that side), or ``(None, None)`` for None.

    Text ``"lo:hi"`` (either side may be empty) is taken too.

    Raises
    ------
    ValidationError
        Not a pair of integers (or None).
    """
    if timesteps is None:
        return None, None
    if isinstance(timesteps, str):
        parts = timesteps.split(":")
        if len(parts) != 2:
            raise ValidationError(f"timesteps: expected lo:hi, got {timesteps!r}")
        try:
            timesteps = tuple(int(p) if p.strip() else None for p in parts)
        except ValueError:
            raise ValidationError(f"timesteps: expected integers in lo:hi, got {timesteps!r}") from None
    try:
        lo, hi = timesteps
    except (TypeError, ValueError):
        raise ValidationError(f"timesteps must be a (lo, hi) pair (inclusive, None for open), got {timesteps!r}") \
            from None
    return integer_option(lo, "timesteps lo"), integer_option(hi, "timesteps hi")


def selected(index: int, timestep, selection: slice, timesteps) -> bool:
    """Whether frame ``index`` at ``timestep`` is in the selection (an unknown timestep passes the range)."""
    lo, hi = timesteps
    if index < selection.start or (index - selection.start) % selection.step:
        return False
    if selection.stop is not None and index >= selection.stop:
        return False
    return timestep is None or ((lo is None or timestep >= lo) and (hi is None or timestep <= hi))


def damaged(err: FormatError, index: int, timestep) -> FormatError:
    """The FormatError that says frame ``index`` (at ``timestep``) is damaged, with ``err``'s reason and place."""
    when = "unreadable" if timestep is None else timestep
    return FormatError(f"frame {index} (timestep {when}) is damaged: {err.reason}", err.path, err.line)


def report(err: FormatError, index: int, timestep, on_damage: str, stacklevel: int = 3) -> None:
    """Raise (``stop``) or warn (``skip``) that frame ``index`` is damaged."""
    exc = damaged(err, index, timestep)
    if on_damage == "stop":
        raise exc from None
    warnings.warn(str(exc), DamagedFrameWarning, stacklevel=stacklevel)


def check_on_damage(on_damage) -> str:
    if on_damage not in ON_DAMAGE:
        raise ValidationError(f"on_damage must be 'stop' or 'skip', got {on_damage!r}")
    return on_damage


def trajectory_format(path, format=None) -> str:
    """The trajectory format of ``path`` (``format``, else detected); ValidationError for a one-packing format."""
    from .formats import canonical, detect_format

    fmt = detect_format(path) if format is None else canonical(format)
    if fmt not in TRAJECTORY_FORMATS:
        raise ValidationError(f"{os.fspath(path)}: a {fmt} file holds one packing, not a trajectory "
                              f"(trajectory formats: {', '.join(TRAJECTORY_FORMATS)})")
    return fmt


def _handlers(fmt: str):
    """``(locate_frames, load_frame)`` of format ``fmt``."""
    if fmt == "lammps-dump":
        from .lammps_frames import load_frame, locate_frames
    elif fmt == "gsd":
        from .gsd import load_frame, locate_frames
    else:
        from .pegs import load_frame, locate_frames
    return locate_frames, load_frame


def _checked_options(fmt: str, options: dict) -> dict:
    given = {k: v for k, v in options.items() if v is not None}
    extra = sorted(set(given) - set(TRAJECTORY_FORMATS[fmt]))
    if extra:
        raise ValidationError(f"option(s) {', '.join(extra)} do not apply to a {fmt} trajectory")
    return given


def index_frames(path, contacts=None, *, format: str | None = None, frames=None, timesteps=None,
                 **options) -> list[FrameLocator]:
    """A :class:`FrameLocator` for every selected frame of a trajectory, from one pass that converts no number.

    Parameters
    ----------
    path : path-like
        The trajectory: a LAMMPS dump, a GSD file, a PeGS particle table.
    contacts : path-like, optional
        The file of its forces: the ``dump local`` (LAMMPS) or the
        adjacency list (PeGS), with the same frames.
    format : str, optional
        The trajectory's format (default: detected from its content).
    frames, timesteps
        As for :func:`iter_frames`.
    **options
        The reader options of the format (:data:`TRAJECTORY_FORMATS`).

    Returns
    -------
    list of FrameLocator
        In file order; a damaged frame has its reason in ``damage`` (it is
        listed when its index is selected, whatever its unreadable timestep).

    Raises
    ------
    FormatError
        A file that cannot be opened or is not a trajectory of its format,
        or forces that do not pair with the frames (another timestep at the
        same index, several frames more or fewer).
    ValidationError
        A bad selection or option.
    """
    fmt = trajectory_format(path, format)
    selection = parse_frames(frames) or slice(0, None, 1)
    span = parse_timesteps(timesteps)
    locate, _ = _handlers(fmt)
    return list(locate(os.path.abspath(os.fspath(path)),
                       None if contacts is None else os.path.abspath(os.fspath(contacts)),
                       selection, span, _checked_options(fmt, options)))


def read_frame(locator: FrameLocator) -> Frame:
    """The frame a :class:`FrameLocator` names, read directly (without the frames before it).

    Raises
    ------
    FormatError
        The frame is damaged (the message names its index, timestep, file
        and line), or the file changed since it was indexed.
    """
    if not isinstance(locator, FrameLocator):
        raise ValidationError(f"read_frame needs a FrameLocator, got {type(locator).__name__}")
    if locator.damage:
        raise damaged(FormatError(locator.damage, locator.path), locator.index, locator.timestep)
    _, load = _handlers(locator.format)
    try:
        return load(locator)
    except FormatError as exc:
        if exc.reason.startswith(f"frame {locator.index} "):
            raise
        raise damaged(exc, locator.index, locator.timestep) from None


def iter_frames(path, contacts=None, *, format: str | None = None, frames=None, timesteps=None,
                on_damage: str = "stop", **options):
    """The frames of a trajectory, one at a time, with bounded memory.

    Parameters
    ----------
    path : path-like
        A LAMMPS dump, a GSD file or a PeGS particle table with any number of frames.
    contacts : path-like, optional
        The forces written with it: a LAMMPS ``dump local`` at the same
        timesteps, a PeGS adjacency list with the same ``frame`` numbers.
    format : str, optional
        Default: detected from the content.
    frames : slice or str, optional
        Which frames by index: a ``slice`` or its text (``"100::10"``);
        start and stop >= 0, step > 0.
    timesteps : (int or None, int or None) or str, optional
        Inclusive timestep range (``"1000:5000"``); with ``frames`` a frame must be in both.
    on_damage : {"stop", "skip"}
        A damaged frame raises its FormatError (``"stop"``, after the frames
        before it were yielded) or is skipped with a
        :class:`~granograph.errors.DamagedFrameWarning` (``"skip"``).
    **options
        The format's reader options (:data:`TRAJECTORY_FORMATS`).

    Yields
    ------
    Frame
        With its ``locator``.

    Examples
    --------
    >>> import granograph as gg, os, tempfile
    >>> d = tempfile.mkdtemp(); p = os.path.join(d, "run.dump")
    >>> pk = gg.Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], gg.Box(4.0, 4.0))
    >>> for t in (0, 100, 200):
    ...     gg.io.write_lammps_dump(pk, p, timestep=t, append=t > 0)
    >>> [(fr.index, fr.timestep) for fr in gg.io.iter_frames(p, frames="1:")]
    [(1, 100), (2, 200)]
    """
    fmt = trajectory_format(path, format)
    check_on_damage(on_damage)
    if fmt == "lammps-dump":
        from .lammps_frames import iter_lammps_frames

        return iter_lammps_frames(path, contacts, frames=frames, timesteps=timesteps, on_damage=on_damage,
                                  **_checked_options(fmt, options))
    locators = index_frames(path, contacts, format=fmt, frames=frames, timesteps=timesteps, **options)
    return _loaded(locators, on_damage)


def _loaded(locators, on_damage):
    for loc in locators:
        try:
            frame = read_frame(loc)
        except FormatError as exc:
            if on_damage == "stop":
                raise
            warnings.warn(str(exc), DamagedFrameWarning, stacklevel=2)
            continue
        yield frame
