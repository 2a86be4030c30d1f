"""Which format a file is in: the names granograph knows (:data:`FORMATS`) and :func:`detect_format`."""
from __future__ import annotations

import os

from ..errors import FormatError, ValidationError
from .gsd import GSD_MAGIC
from .lammps_data import looks_like_data
from ._text import is_number, read_bytes

__all__ = ["FORMATS", "canonical", "detect_format"]

#: Formats :func:`read` knows (``lammps-local`` only as the contacts of a ``lammps-dump``).
FORMATS = ("npz", "lammps-dump", "lammps-local", "lammps-data", "csv", "gsd", "pegs")
_ALIASES = {"lammps": "lammps-dump", "dump": "lammps-dump", "data": "lammps-data", "hoomd": "gsd",
            "photoelastic": "pegs", "peg": "pegs"}


def canonical(fmt: str) -> str:
    """The format name ``fmt`` stands for (aliases: ``lammps``, ``dump``, ``data``, ``hoomd`` ...); ValidationError
    for an unknown one."""
    name = _ALIASES.get(str(fmt).lower(), str(fmt).lower())
    if name not in FORMATS:
        raise ValidationError(f"unknown format {fmt!r}; known: {', '.join(FORMATS)}")
    return name


def detect_format(path) -> str:
    """Name of the format of ``path``, from its content.

    Raises
    ------
    FormatError
        Unreadable file, or content that matches no format (name one with
        ``format=`` / ``--format``).
    """
    path = os.fspath(path)
    head = read_bytes(path, 8192)
    if head.startswith(b"PK"):
        return "npz"
    if head.startswith(GSD_MAGIC):
        return "gsd"
    lines = [ln.strip() for ln in head.decode("utf-8", "replace").splitlines()]
    text = [ln for ln in lines if ln]
    if not text:
        raise FormatError("empty file: cannot tell its format", path, 1)
    if text[0].startswith("ITEM:"):
        items = " ".join(ln for ln in text if ln.startswith("ITEM:"))
        if "ENTRIES" in items:
            return "lammps-local"
        return "lammps-dump"
    if looks_like_data(lines):
        return "lammps-data"
    body = [ln for ln in text if not ln.startswith("#")]
    if body:
        first = [t.strip().lower() for t in (body[0].split(",") if "," in body[0] else body[0].split())]
        numeric = all(is_number(t) for t in first)
        if not numeric and "x" in first and "y" in first:
            return "pegs" if ("edge" in first or "frame" in first) else "csv"
        if not numeric and {"i", "j", "fx", "fy"} <= set(first):
            return "csv"  # a contacts table: read_csv says it needs the grains table
        if not numeric and {"id1", "id2"} <= set(first):
            return "pegs"  # an adjacency list: read_pegs says it needs the particle table
        if numeric and len(first) in (4, 6) and len(text) == len(body):
            return "pegs"
    if any(ln.startswith("# box") for ln in text):
        return "csv"
    first_line = next(k for k, ln in enumerate(lines, 1) if ln)
    raise FormatError("unrecognised file format (name one with --format: " + ", ".join(FORMATS) + ")", path,
                      first_line)
