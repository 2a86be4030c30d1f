"""Readers and writers of packings and contact networks (``docs/io.md``).

========================  ======================================  =========================
format                    read                                    write
========================  ======================================  =========================
``npz``                   :meth:`Packing.load` (native)            :meth:`Packing.save`
``lammps-dump``           :func:`read_lammps_dump`                 :func:`write_lammps_dump`
  every frame             :func:`iter_lammps_frames` (streamed)    ``write_lammps_dump(append=True)``
  + ``lammps-local``      :func:`read_lammps_local` (contacts)     :func:`write_lammps_local`
``lammps-data``           :func:`read_lammps_data`                 :func:`write_lammps_data`
``csv``                   :func:`read_csv` (+ contacts table)      :func:`write_csv`
``gsd``                   :func:`read_gsd` (+ every frame)         :func:`write_gsd` (needs ``gsd``)
``pegs``                  :func:`read_pegs` (+ adjacency list)     --
========================  ======================================  =========================

:func:`read` detects the format from the content, :func:`write` from the
file extension; both take ``format=`` to say it. Every reader raises
:class:`~granograph.errors.FormatError` naming the file (and line) for bad
input, and warns with :class:`~granograph.errors.PrecisionWarning` for
low-precision coordinates.

Trajectories (a LAMMPS dump with its dump local, a GSD file, a PeGS table
over an image series) are read a frame at a time by :func:`iter_frames`,
indexed by :func:`index_frames` and read back a frame at a time by
:func:`read_frame` (:mod:`granograph.io.frames`).
"""
from __future__ import annotations

import os
import warnings

from ..contacts import ContactNetwork
from ..errors import FormatError, ValidationError
from ..packing import Packing
from ..potentials import potential_code
from .csv import contacts_path_for, parse_box, read_csv, write_csv
from .formats import FORMATS, canonical, detect_format
from .gsd import read_gsd, write_gsd
from .lammps_data import read_lammps_data, write_lammps_data
from .lammps_dump import parse_type_radius, read_lammps_dump, write_lammps_dump
from .frames import (TRAJECTORY_FORMATS, Frame, FrameLocator, index_frames, iter_frames, parse_frames,
                     parse_timesteps, read_frame, trajectory_format)
from .lammps_frames import iter_lammps_frames
from .lammps_local import parse_columns, read_lammps_local, write_lammps_local
from .pegs import read_pegs

__all__ = [
    "read", "write", "detect_format", "FORMATS", "WRITERS", "READ_OPTIONS",
    "read_lammps_dump", "write_lammps_dump", "read_lammps_local", "write_lammps_local", "iter_lammps_frames",
    "iter_frames", "index_frames", "read_frame", "Frame", "FrameLocator", "parse_frames", "parse_timesteps",
    "TRAJECTORY_FORMATS", "trajectory_format",
    "read_lammps_data", "write_lammps_data",
    "read_csv", "write_csv", "read_gsd", "write_gsd", "read_pegs",
    "parse_type_radius", "parse_columns", "parse_box", "contacts_path_for",
]

#: Formats :func:`write` knows, and the extensions that select them.
WRITERS = {"npz": (".npz",), "lammps-dump": (".dump", ".lammpstrj"), "lammps-data": (".data", ".lmp"),
           "csv": (".csv",), "gsd": (".gsd",)}
#: Options each reader takes (besides ``contacts``).
READ_OPTIONS = {
    "npz": ("potential",),
    "lammps-dump": ("frame", "timestep", "type_radius", "potential", "columns", "mu"),
    "lammps-data": ("atom_style", "type_radius", "periodic", "potential"),
    "csv": ("box", "potential"),
    "gsd": ("frame", "potential"),
    "pegs": ("scale", "frame", "rtol", "mu"),
}
_WRITE_OPTIONS = {"npz": (), "lammps-dump": ("timestep", "append"), "lammps-data": ("atom_style", "density"),
                  "csv": ("contacts_path",), "gsd": ("append", "step")}

def _options(fmt: str, table, options) -> dict:
    given = {k: v for k, v in options.items() if v is not None}
    extra = sorted(set(given) - set(table[fmt]))
    if extra:
        raise ValidationError(f"option(s) {', '.join(extra)} do not apply to the {fmt} format")
    return given


def read(path, contacts=None, format=None, **options):
    """Read a packing, or a contact network when ``contacts`` (the file of its forces) is given.

    Parameters
    ----------
    path : path-like
    contacts : path-like, optional
        The forces that go with ``path``: a ``dump local`` file for a LAMMPS
        dump, a contacts table for CSV, an adjacency list for PeGS.
    format : str, optional
        One of :data:`FORMATS` (default: detected from the content).
    **options
        Reader options (None values are ignored): ``frame``, ``timestep``,
        ``type_radius``, ``potential``, ``columns`` (LAMMPS dump / dump
        local); ``atom_style``, ``periodic`` (LAMMPS data); ``box`` (CSV);
        ``scale``, ``rtol`` (PeGS); ``mu``, the friction coefficient of the
        contact forces (dump local, PeGS). See :data:`READ_OPTIONS`.

    Returns
    -------
    Packing or ContactNetwork

    Raises
    ------
    FormatError
        Unreadable or malformed input (names the file and line).
    ValidationError
        An unknown format, or an option the format does not take.

    Examples
    --------
    >>> import granograph as gg, os, tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "a.csv")
    >>> _ = open(p, "w").write("# box 4 4 periodic\\nid,x,y,radius\\n1,1.0,1.0,0.5\\n2,1.9,1.0,0.5\\n")
    >>> gg.io.read(p).n
    2
    """
    fmt = canonical(format) if format else detect_format(path)
    if fmt == "lammps-local":
        raise FormatError("a dump local file holds contacts only: read the per-atom dump and pass this file "
                          "as its contacts (--contacts)", os.fspath(path))
    opts = _options(fmt, READ_OPTIONS, options)
    if "potential" in opts:
        potential_code(opts["potential"])
    if fmt == "npz":
        if contacts is not None:
            raise ValidationError("npz packings take no contacts file")
        obj = Packing.load(path)
        if "potential" in opts:
            obj = obj.replace(metadata={"potential": opts["potential"]})
        return obj
    if fmt == "lammps-dump":
        columns = opts.pop("columns", None)
        mu = opts.pop("mu", None)
        pk = read_lammps_dump(path, **opts)
        if contacts is None:
            if columns is not None:
                raise ValidationError("columns names the dump local columns: give the contacts file too")
            if mu is not None:
                raise ValidationError("mu is the friction of the contact forces: give the contacts file too")
            return pk
        cfmt = detect_format(contacts)
        if cfmt != "lammps-local":
            raise FormatError(f"the contacts of a LAMMPS dump must be a dump local file, this looks like {cfmt}",
                              os.fspath(contacts))
        return read_lammps_local(contacts, pk, columns=columns, mu=mu)
    if fmt == "lammps-data":
        if contacts is not None:
            raise ValidationError("LAMMPS data files take no contacts file")
        return read_lammps_data(path, **opts)
    if fmt == "csv":
        return read_csv(path, contacts=contacts, **opts)
    if fmt == "gsd":
        if contacts is not None:
            raise ValidationError("GSD packings take no contacts file")
        return read_gsd(path, **opts)
    return read_pegs(path, contacts=contacts, **opts)


def write(obj, path, format=None, **options) -> None:
    """Write a packing (or a contact network) in ``format`` (default: from the extension).

    Only ``csv`` stores contact forces; the other formats write the
    network's packing and warn that the forces are left out.

    Parameters
    ----------
    obj : Packing or ContactNetwork
    path : path-like
    format : str, optional
        One of :data:`WRITERS`.
    **options
        ``timestep``, ``append`` (lammps-dump: one frame more at the end);
        ``append``, ``step`` (gsd); ``atom_style``, ``density``
        (lammps-data); ``contacts_path`` (csv). None values are ignored.

    Raises
    ------
    ValidationError
        Unknown format or extension, an option the format does not take.
    """
    path = os.fspath(path)
    if format:
        fmt = canonical(format)
    else:
        low = path.lower()
        fmt = next((name for name, exts in WRITERS.items() if low.endswith(exts)), None)
        if fmt is None:
            raise ValidationError(f"cannot tell the output format from {path!r}: name one "
                                  f"({', '.join(WRITERS)}) with format= / --to")
    if fmt not in WRITERS:
        raise ValidationError(f"granograph reads {fmt} but does not write it; writable: {', '.join(WRITERS)}")
    opts = _options(fmt, _WRITE_OPTIONS, options)
    if not isinstance(obj, (Packing, ContactNetwork)):
        raise ValidationError(f"write takes a Packing or a ContactNetwork, got {type(obj).__name__}")
    if fmt == "csv":
        write_csv(obj, path, **opts)
        return
    pk = obj
    if isinstance(obj, ContactNetwork):
        pk = obj.packing
        warnings.warn(f"{fmt} files hold no contact forces: writing the packing only (use csv to keep them)",
                      UserWarning, stacklevel=2)
    if fmt == "npz":
        pk.save(path)
    elif fmt == "lammps-dump":
        write_lammps_dump(pk, path, **opts)
    elif fmt == "lammps-data":
        write_lammps_data(pk, path, **opts)
    else:
        write_gsd(pk, path, **opts)
