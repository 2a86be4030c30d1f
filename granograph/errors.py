"""The granograph exception tree.

Every error granograph raises on purpose is a :class:`GranographError`. The
children say what kind of problem it is:

- :class:`ValidationError` — a parameter or value is out of its domain
  (also a :class:`ValueError`).
- :class:`FormatError` — a file cannot be read; names the file and line.
- :class:`ConvergenceError` — a minimizer or protocol did not reach its target.
- :class:`InsufficientDataError` — an estimator has too little data for its
  fit (no shared bins, pairs that do not overlap, a group of one packing);
  analysis code skips and counts these instead of crashing.
- :class:`TopologyError` — a contact network is not a valid embedded graph
  (crossing contacts, Euler-characteristic mismatch); names the grains.

Warnings: :class:`PrecisionWarning` for low-precision input (LAMMPS ``%g``
output, GSD float32) and for double-double packings written to one-double
formats, :class:`ClosureWarning` for a multivalued height field,
:class:`DamagedFrameWarning` for a trajectory frame skipped as damaged.
"""
from __future__ import annotations

__all__ = [
    "GranographError",
    "ValidationError",
    "FormatError",
    "ConvergenceError",
    "TopologyError",
    "InsufficientDataError",
    "PrecisionWarning",
    "ClosureWarning",
    "DamagedFrameWarning",
]


class GranographError(Exception):
    """Base class of every error granograph raises on purpose."""


class ValidationError(GranographError, ValueError):
    """A parameter or a value is invalid; the message names it."""


class FormatError(GranographError):
    """A file cannot be parsed.

    Parameters
    ----------
    message : str
        What was expected and what came instead.
    path : str, optional
        The file.
    line : int, optional
        1-based line number in the file, when it is known.
    """

    def __init__(self, message: str, path: str | None = None, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        self.reason = message
        where = ""
        if self.path is not None:
            where = self.path if line is None else f"{self.path}:{line}"
            where += ": "
        super().__init__(where + message)


class ConvergenceError(GranographError):
    """A minimizer or a protocol did not reach its target.

    ``status`` holds the minimizer's final status string when there is one.
    """

    def __init__(self, message: str, status: str | None = None):
        self.status = status
        super().__init__(message)


class TopologyError(GranographError):
    """The contact network is not a valid embedded graph.

    ``grains`` lists the grain indices involved (may be empty).
    """

    def __init__(self, message: str, grains=()):
        self.grains = tuple(int(g) for g in grains)
        if self.grains:
            shown = ", ".join(str(g) for g in self.grains[:20])
            more = "" if len(self.grains) <= 20 else f", ... ({len(self.grains)} in all)"
            message = f"{message} (grains {shown}{more})"
        super().__init__(message)


class InsufficientDataError(GranographError):
    """An estimator cannot be computed from the data it was given.

    Raised, for example, when two packings share too few non-empty bins,
    when two samples do not overlap, or when a group has one packing. The
    message says what was missing; ``granograph analyze`` skips and counts
    such fits with this message as the reason.
    """


class PrecisionWarning(UserWarning):
    """Input carries fewer significant digits than float64 analysis needs, or output fewer than the packing has.

    Readers warn for low-precision coordinates (LAMMPS ``%g``, GSD float32);
    writers of formats with one double per coordinate warn when they write a
    double-double packing (it reads back as float64; ``.npz`` keeps it).
    """


class ClosureWarning(UserWarning):
    """The height field is multivalued beyond round-off (imperfect force balance)."""


class DamagedFrameWarning(UserWarning):
    """A damaged frame of a trajectory was skipped (``on_damage="skip"``); the message names it.

    It gives the frame's index and timestep, the file and the line, and what
    was wrong (a frame cut short by a run killed mid-write, a garbled line).
    """
