"""LAMMPS data files (``read_data`` / ``write_data``), atom styles ``atomic`` and ``sphere``.

Atoms lines::

    atomic:  id type x y z [ix iy iz]
    sphere:  id type diameter density x y z [ix iy iz]

The style comes from the ``Atoms # style`` comment, else from ``atom_style``,
else from the number of columns (5 or 8: atomic, 7 or 10: sphere). Positions
are ``x + ix * L`` (unwrapped) when image flags are given. ``atomic`` files
carry no sizes: give a type -> radius map, or read a file written by
granograph, whose title line records it (``type_radius 1:... 2:...``).
Data files do not say whether the box is periodic: ``periodic`` does
(default True, or open when the title line of a granograph file says so).
"""
from __future__ import annotations

import os
import re

import numpy as np

from ..errors import ValidationError
from ..packing import Packing
from ..potentials import potential_code
from ._ids import ids_metadata
from ._lammps import orthogonal_box
from ._text import TextFile, coordinate_digits, warn_double_double_output, warn_precision, write_lines
from .lammps_dump import parse_type_radius, radii_of_types

__all__ = ["read_lammps_data", "write_lammps_data", "ATOM_STYLES"]

ATOM_STYLES = ("atomic", "sphere")
_WIDTHS = {"atomic": (5, 8), "sphere": (7, 10)}
_HEADER = re.compile(r"^\s*([-+0-9.eE]+(?:\s+[-+0-9.eE]+)*)\s+([a-z][a-z ]*[a-z])\s*$")
_TITLE_MAP = re.compile(r"type_radius\s+(\S+)")
_TITLE_OPEN = re.compile(r"written by granograph .*\bopen box\b")


def read_lammps_data(path, atom_style: str | None = None, type_radius=None, periodic: bool | None = None,
                     potential: str | None = None) -> Packing:
    """Read a LAMMPS data file (``atomic`` or ``sphere`` atoms).

    Parameters
    ----------
    path : path-like
    atom_style : {"atomic", "sphere"}, optional
        Default: from the ``Atoms #`` comment or the column count.
    type_radius : mapping or str, optional
        Radius per type, required for ``atomic`` files not written by granograph.
    periodic : bool, optional
        Whether the box is periodic (data files do not say). Default: as the
        title line of a file written by granograph says (``open box``), else
        True.
    potential : str, optional
        Pair potential to record.

    Returns
    -------
    Packing
        Sorted by atom id, species = type - 1, radius = diameter / 2
        (sphere) or from the type map, box origin = (xlo, ylo).

    Raises
    ------
    FormatError
        Naming the file and line.
    """
    f = TextFile(path)
    if potential is not None:
        potential_code(potential)
    if atom_style is not None and atom_style not in ATOM_STYLES:
        raise ValidationError(f"atom_style must be one of {ATOM_STYLES}, got {atom_style!r}")
    head, sections = _layout(f)
    if "atoms" not in head:
        raise f.error("no 'N atoms' line in the header", 2)
    n, n_line = head["atoms"]
    if len(n) != 1:
        raise f.error(f"expected one number before 'atoms', got {len(n)}", n_line)
    n = f.count(n[0], n_line, "atoms")
    for key in ("xlo xhi", "ylo yhi"):
        if key not in head:
            raise f.error(f"no '{key}' line in the header", 2)
    bounds = (_header_numbers(f, head, "xlo xhi"), _header_numbers(f, head, "ylo yhi"))
    tilt, tilt_line = [], None
    if "xy xz yz" in head:
        tilt, tilt_line = _header_numbers(f, head, "xy xz yz"), head["xy xz yz"][1]
    if periodic is None:
        periodic = _TITLE_OPEN.search(f.lines[0] if len(f) else "") is None
    box = orthogonal_box(f, bounds, tilt, bool(periodic), head["xlo xhi"][1], tilt_line)
    if "Atoms" not in sections:
        raise f.error("no Atoms section", len(f))
    k0, comment = sections["Atoms"]
    style = atom_style or (comment if comment in ATOM_STYLES else None)
    if comment and comment not in ATOM_STYLES and atom_style is None:
        raise f.error(f"atom style {comment!r}: only {', '.join(ATOM_STYLES)} are supported", k0)
    first = k0 + 1
    while first <= len(f) and not f.lines[first - 1].strip():
        first += 1
    if n == 0:
        raise f.error("no atoms (0 atoms)", head["atoms"][1])
    width = len(f.line(first, "the Atoms rows").split("#")[0].split())
    if style is None:
        style = next((s for s, w in _WIDTHS.items() if width in w), None)
        if style is None:
            raise f.error(f"cannot tell the atom style from {width} columns (say atom_style)", first)
    if width not in _WIDTHS[style]:
        raise f.error(f"atom style {style}: expected {' or '.join(map(str, _WIDTHS[style]))} columns, got {width}",
                      first)
    rows = f.split_rows(first, n, width, "Atoms")
    if first + n <= len(f) and f.lines[first + n - 1].split("#")[0].strip() and \
            f.lines[first + n - 1].strip()[0] in "+-0123456789":
        raise f.error(f"more Atoms rows than the {n} atoms of the header", first + n)
    xcol = 2 if style == "atomic" else 4
    cols = [0, 1, xcol, xcol + 1]
    names = ["id", "type", "x", "y"]
    ints = [True, True, False, False]
    if style == "sphere":
        cols += [2]; names += ["diameter"]; ints += [False]
    if width in (8, 10):
        cols += [width - 3, width - 2]; names += ["ix", "iy"]; ints += [True, True]
    a = dict(zip(names, f.table(rows, first, cols, names, ints)))
    ids, types = a["id"], a["type"]
    f.unique_ids(ids, first, "atom id")
    bad = np.flatnonzero(types < 1)
    if bad.size:
        raise f.error(f"atom type must be >= 1, got {int(types[bad[0]])}", first + int(bad[0]))
    pos = np.stack([a["x"], a["y"]], axis=1)
    if "ix" in a:
        pos = pos + np.stack([a["ix"], a["iy"]], axis=1) * box.lengths
    if style == "sphere":
        radii = 0.5 * a["diameter"]
    else:
        if type_radius is not None:
            tmap = parse_type_radius(type_radius)  # the caller's map: a bad one is a ValidationError
        else:
            m = _TITLE_MAP.search(f.lines[0] if len(f) else "")
            if m is None:
                raise f.error("atomic style has no sizes: give a type -> radius map (type_radius, --type-radius)", k0)
            try:
                tmap = parse_type_radius(m.group(1))
            except ValidationError as exc:
                raise f.error(str(exc), 1) from None
        radii = radii_of_types(f, types, tmap, first)
    f.check_positive(2.0 * radii, first, "diameter")
    digits = coordinate_digits(rows, xcol, xcol + 1)
    if "written by granograph" not in (f.lines[0] if len(f) else ""):  # granograph writes repr: exact
        warn_precision(digits, f.path)
    order = np.argsort(ids, kind="stable")
    meta = {"source": {"program": "LAMMPS", "format": "lammps-data", "file": os.path.abspath(f.path),
                       "atom_style": style, "title": f.lines[0][:200] if len(f) else "",
                       "significant_digits": digits}, **ids_metadata(ids[order])}
    if potential is not None:
        meta["potential"] = potential
    try:
        return Packing(pos[order], radii[order], box, types[order] - 1, meta)
    except ValueError as exc:
        raise f.error(f"invalid packing: {exc}", first) from None


def looks_like_data(lines) -> bool:
    """Whether text ``lines`` open a data file: a title, then header lines up to ``N atoms``."""
    for ln in lines[1:]:
        text = ln.split("#")[0].strip()
        if not text:
            continue
        m = _HEADER.match(text)
        if not m:
            return False
        if m.group(2) == "atoms":
            return True
    return False


def _header_numbers(f: TextFile, head, key) -> list[float]:
    """The finite numbers of header line ``key`` (as many as the keyword has words)."""
    tokens, k = head[key]
    want = len(key.split())
    if len(tokens) != want:
        raise f.error(f"expected {want} numbers before {key!r}, got {len(tokens)}", k)
    return [f.float(t, k, key) for t in tokens]


def _layout(f: TextFile):
    """Header keywords (``{"atoms": (tokens, line), "xlo xhi": ...}``) and section lines.

    The first line is the title. Header lines are numbers followed by a
    keyword; the first line starting with a letter opens the sections.
    """
    head = {}
    sections = {}
    k = 2
    while k <= len(f):
        text = f.lines[k - 1].split("#")[0].strip()
        if not text:
            k += 1
            continue
        if text[0].isalpha():
            break
        m = _HEADER.match(text)
        if not m:
            raise f.error(f"expected a header line like '1024 atoms', got {text[:40]!r}", k)
        key = m.group(2)
        if key in head:
            raise f.error(f"header keyword {key!r} appears twice (also at line {head[key][1]})", k)
        head[key] = (m.group(1).split(), k)
        k += 1
    while k <= len(f):
        raw = f.lines[k - 1]
        text = raw.split("#")[0].strip()
        if text and text[0].isalpha():
            name = text
            comment = raw.split("#", 1)[1].strip() if "#" in raw else ""
            if name in sections:
                raise f.error(f"section {name!r} appears twice", k)
            sections[name] = (k, comment)
        k += 1
    return head, sections


def write_lammps_data(packing: Packing, path, atom_style: str = "sphere", density: float = 1.0) -> None:
    """Write a packing as a LAMMPS data file that ``read_data`` accepts.

    Parameters
    ----------
    packing : Packing
    path : path-like
    atom_style : {"sphere", "atomic"}
        ``sphere``: ``id type diameter density x y z``. ``atomic``:
        ``id type x y z`` with a Masses section of 1.0; needs one radius per
        species (the map goes to the title line so granograph reads it back).
    density : float
        Density column of ``sphere`` atoms.

    Notes
    -----
    Ids are 1..N in packing order, type = species + 1, positions as stored
    (LAMMPS remaps atoms outside a periodic box itself), z = 0, box z from
    -0.5 to 0.5, 17 significant digits. Use ``dimension 2`` and
    ``boundary p p p`` (or ``f f p`` for an open packing) in the input.
    A double-double packing is written as hi + lo rounded to the nearest
    double, with a :class:`~granograph.errors.PrecisionWarning`.
    """
    pk = packing
    warn_double_double_output(pk, path, "a LAMMPS data file")
    if atom_style not in ATOM_STYLES:
        raise ValidationError(f"atom_style must be one of {ATOM_STYLES}, got {atom_style!r}")
    if np.any(pk.species < 0):
        raise ValidationError("LAMMPS types are species + 1: species must be >= 0")
    types = pk.species + 1
    ntypes = int(types.max())
    title = f"LAMMPS data file written by granograph ({pk.n} disks, {'periodic' if pk.box.periodic else 'open'} box)"
    if atom_style == "atomic":
        tmap = {}
        for t, r in zip(types, pk.radii):
            if tmap.setdefault(int(t), float(r)) != float(r):
                raise ValidationError(f"species {int(t) - 1} has several radii: atomic style cannot store them "
                                      "(use atom_style='sphere')")
        title += " type_radius " + ",".join(f"{t}:{r!r}" for t, r in sorted(tmap.items()))
    (x0, y0) = pk.box.origin
    lines = [title, "", f"{pk.n} atoms", f"{ntypes} atom types", "",
             f"{x0!r} {x0 + pk.box.lx!r} xlo xhi", f"{y0!r} {y0 + pk.box.ly!r} ylo yhi", "-0.5 0.5 zlo zhi", ""]
    if atom_style == "atomic":
        lines += ["Masses", ""] + [f"{t} 1.0" for t in range(1, ntypes + 1)] + [""]
    lines += [f"Atoms # {atom_style}", ""]
    dens = repr(float(density))
    for k, (p, r, t) in enumerate(zip(pk.positions, pk.radii, types)):
        xy = f"{float(p[0])!r} {float(p[1])!r} 0.0"
        if atom_style == "sphere":
            lines.append(f"{k + 1} {int(t)} {2.0 * float(r)!r} {dens} {xy}")
        else:
            lines.append(f"{k + 1} {int(t)} {xy}")
    write_lines(path, lines)
