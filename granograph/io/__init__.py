"""Readers and writers. ``read`` detects the format from the content."""
from __future__ import annotations

import os

from ..errors import FormatError
from ..packing import Packing

__all__ = ["read", "write", "detect_format", "FORMATS"]

FORMATS = ("npz",)


def detect_format(path) -> str:
    """Name of the format of ``path``, from its content (and then its extension)."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except FileNotFoundError:
        raise FormatError("no such file", path) from None
    except IsADirectoryError:
        raise FormatError("is a directory", path) from None
    except OSError as exc:
        raise FormatError(f"cannot read: {exc.strerror}", path) from None
    if head.startswith(b"PK"):
        return "npz"
    raise FormatError("unrecognised file format (name one with --format)", path)


def read(path, contacts=None, format=None):
    """Read a packing (or a contact network, when the input carries forces).

    Returns a :class:`~granograph.Packing` or a :class:`~granograph.ContactNetwork`.
    """
    fmt = format or detect_format(path)
    if fmt == "npz":
        return Packing.load(path)
    raise FormatError(f"unknown format {fmt!r}; known: {', '.join(FORMATS)}", os.fspath(path))


def write(obj, path, format=None):
    """Write a packing (or a network's packing) in ``format`` (default from the extension)."""
    fmt = format or ("npz" if os.fspath(path).endswith(".npz") else None)
    pk = obj if isinstance(obj, Packing) else obj.packing
    if fmt == "npz":
        pk.save(path)
        return
    raise FormatError(f"cannot tell the output format from {os.fspath(path)!r} (name one with --format)")
