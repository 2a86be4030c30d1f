"""CSV tables: grains (``id, x, y, radius[, species]``) and contacts (``i, j, fx, fy[, px, py]``).

The layout is documented in ``docs/io.md``. In short, a grains file::

    # box 26.88 26.88 periodic 0 0      <- LX LY [periodic|open] [X0 Y0]
    # potential linear-spring           <- optional
    # metadata {"seed": 3}              <- optional, JSON (written by granograph)
    id,x,y,radius,species
    1,13.72,25.02,0.357,0

and a contacts file (``f`` = the force grain ``i`` exerts ON grain ``j``;
``-1`` stands for the outside: a row ``-1, g, fx, fy, px, py`` is an external
load, the force the outside exerts on grain ``g`` at point ``(px, py)``)::

    # frictional false                  <- optional; rattler_threshold N and mu X (friction) too
    i,j,fx,fy,px,py,sx,sy
    1,2,0.001,0.0,13.9,25.0,0,0

Columns are found by header name (case-insensitive): ``id``; ``x``, ``y``;
``radius`` (or ``r``), else ``diameter`` (or ``d``); ``species`` (or
``type``); ``i``, ``j``; ``fx``, ``fy``; contact point ``px``, ``py``; image
shift of j ``sx``, ``sy``. Fields are separated by commas, or by white space
when the header line has no comma. Grains are sorted by id.
"""
from __future__ import annotations

import json
import os

import numpy as np

from ..box import Box
from ..contacts import ContactNetwork
from ..errors import ValidationError
from ..packing import Packing
from ..potentials import potential_code
from ._ids import ids_metadata, indices_of, packing_ids
from ._text import TextFile, coordinate_digits, warn_double_double_output, warn_precision, write_lines

__all__ = ["read_csv", "write_csv", "parse_box", "contacts_path_for"]

_GRAIN_ROLES = {"id": ("id",), "x": ("x",), "y": ("y",), "radius": ("radius", "r"),
                "diameter": ("diameter", "d"), "species": ("species", "type")}
_CONTACT_ROLES = {"i": ("i",), "j": ("j",), "fx": ("fx",), "fy": ("fy",), "px": ("px",), "py": ("py",),
                  "sx": ("sx",), "sy": ("sy",)}
OUTSIDE = -1


def parse_box(text) -> Box:
    """A Box from ``"LX LY [periodic|open] [X0 Y0]"`` (a Box is returned as is).

    Raises
    ------
    ValidationError
        On anything else.
    """
    if isinstance(text, Box):
        return text
    words = str(text).replace(",", " ").split()
    periodic = True
    kinds = [w for w in words if w.lower() in ("periodic", "open")]
    if len(kinds) > 1:
        raise ValidationError(f"box {text!r}: say periodic or open once")
    if kinds:
        periodic = kinds[0].lower() == "periodic"
        words.remove(kinds[0])
    if len(words) not in (2, 4):
        raise ValidationError(f"box {text!r}: expected 'LX LY [periodic|open] [X0 Y0]'")
    try:
        nums = [float(w) for w in words]
    except ValueError:
        raise ValidationError(f"box {text!r}: expected numbers") from None
    origin = tuple(nums[2:]) if len(nums) == 4 else (0.0, 0.0)
    return Box(nums[0], nums[1], periodic, origin)


def _directives(f: TextFile):
    """``# key value`` lines before the header: {key: (value, line)}, and the header line number."""
    out = {}
    k = 1
    while k <= len(f):
        text = f.lines[k - 1].strip()
        if not text:
            k += 1
            continue
        if not text.startswith("#"):
            return out, k
        words = text[1:].strip().split(None, 1)
        if words:
            out[words[0].lower()] = (words[1] if len(words) > 1 else "", k)
        k += 1
    raise f.error("no header line (column names) in the file", len(f) + 1)


def _rows(f: TextFile, header_line: int, what: str):
    head = f.lines[header_line - 1]
    sep = "," if "," in head else None
    names = [n.strip() for n in (head.split(",") if sep else head.split())]
    body = [k for k in range(header_line + 1, len(f) + 1)
            if f.lines[k - 1].strip() and not f.lines[k - 1].lstrip().startswith("#")]
    if not body:
        raise f.error(f"no {what} rows after the header", header_line)
    f.check_contiguous(body, f"blank or comment line inside the {what} table")
    return names, f.split_rows(body[0], len(body), len(names), what, sep), body[0]


def read_csv(path, contacts=None, box=None, potential: str | None = None):
    """Read a grains CSV file, and optionally a contacts CSV file.

    Parameters
    ----------
    path : path-like
        The grains table.
    contacts : path-like, optional
        The contacts table (forces i on j, see the module notes).
    box : Box or str, optional
        The box (``"LX LY [periodic|open] [X0 Y0]"``); overrides the file's
        ``# box`` line. One of the two is required.
    potential : str, optional
        Pair potential to record; overrides ``# potential``.

    Returns
    -------
    Packing, or ContactNetwork when ``contacts`` is given.

    Raises
    ------
    FormatError
        Naming the file and line.
    """
    f = TextFile(path)
    d, header_line = _directives(f)
    names, rows, first = _rows(f, header_line, "grain")
    if {"i", "j", "fx", "fy"} <= {n.lower() for n in names} and "x" not in {n.lower() for n in names}:
        raise f.error("this is a contacts table (i, j, fx, fy): read the grains table and give this file as its "
                      "contacts (contacts=, --contacts)", header_line)
    col = f.pick_columns(names, _GRAIN_ROLES, header_line, required=("x", "y"))
    if "radius" not in col and "diameter" not in col:
        raise f.error(f"no radius (or diameter) column in the header {names}", header_line)
    size = "radius" if "radius" in col else "diameter"
    roles = ["x", "y", size] + [r for r in ("id", "species") if r in col]
    a = dict(zip(roles, f.table(rows, first, [col[r] for r in roles], roles,
                                [r in ("id", "species") for r in roles])))
    n = len(rows)
    ids = a.get("id", np.arange(1, n + 1, dtype=np.int64))
    f.unique_ids(ids, first, "grain id")
    f.check_positive(a[size], first, size)
    radii = a[size] * (0.5 if size == "diameter" else 1.0)
    if "metadata" in d:
        try:
            meta = json.loads(d["metadata"][0])
            if not isinstance(meta, dict):
                raise ValueError("not an object")
        except ValueError as exc:
            raise f.error(f"# metadata: expected a JSON object ({exc})", d["metadata"][1]) from None
    else:
        digits = coordinate_digits(rows, col["x"], col["y"])
        warn_precision(digits, f.path)
        meta = {"source": {"format": "csv", "file": os.path.abspath(f.path), "significant_digits": digits}}
    order = np.argsort(ids, kind="stable")
    meta.pop("ids", None)
    meta.update(ids_metadata(ids[order]))
    pot = potential or (d["potential"][0].strip() if "potential" in d else None)
    if pot is not None:
        try:
            potential_code(pot)
        except ValidationError as exc:
            if potential is not None:
                raise
            raise f.error(str(exc), d["potential"][1]) from None
        meta["potential"] = pot
    if box is None:
        if "box" not in d:
            raise f.error("no box: add a '# box LX LY [periodic|open] [X0 Y0]' line or give one (--box)", 1)
        try:
            box = parse_box(d["box"][0])
        except ValidationError as exc:
            raise f.error(str(exc), d["box"][1]) from None
    else:
        box = parse_box(box)
    species = a["species"][order] if "species" in a else None
    try:
        pk = Packing(np.stack([a["x"], a["y"]], axis=1)[order], radii[order], box, species, meta)
    except ValueError as exc:
        raise f.error(f"invalid packing: {exc}", header_line) from None
    if contacts is None:
        return pk
    return read_csv_contacts(contacts, pk)


def read_csv_contacts(path, packing: Packing) -> ContactNetwork:
    """The contacts table of a packing (see :func:`read_csv`)."""
    f = TextFile(path)
    d, header_line = _directives(f)
    names, rows, first = _rows(f, header_line, "contact")
    col = f.pick_columns(names, _CONTACT_ROLES, header_line, required=("i", "j", "fx", "fy"))
    roles = [r for r in ("i", "j", "sx", "sy", "fx", "fy", "px", "py") if r in col]
    a = dict(zip(roles, f.table(rows, first, [col[r] for r in roles], roles,
                                [r in ("i", "j", "sx", "sy") for r in roles])))
    for pair in (("px", "py"), ("sx", "sy")):
        if (pair[0] in a) != (pair[1] in a):
            raise f.error(f"column {pair[0]} without {pair[1]} (or the other way round)", header_line)
    i, j = a["i"], a["j"]
    both_out = np.flatnonzero((i == OUTSIDE) & (j == OUTSIDE))
    if both_out.size:
        raise f.error("a row joins the outside (-1) to itself", first + int(both_out[0]))
    ext = (i == OUTSIDE) | (j == OUTSIDE)
    inner = np.flatnonzero(~ext)
    gi = indices_of(f, packing, i[inner], first + inner, "grain id")
    gj = indices_of(f, packing, j[inner], first + inner, "grain id")
    same = np.flatnonzero(gi == gj)
    if same.size:
        raise f.error(f"grain {int(i[inner[same[0]]])} is in contact with itself", first + int(inner[same[0]]))
    force = np.stack([a["fx"], a["fy"]], axis=1)
    cp = np.stack([a["px"], a["py"]], axis=1) if "px" in a else None
    shifts = np.stack([a["sx"], a["sy"]], axis=1)[inner] if "sx" in a else None
    eidx = np.flatnonzero(ext)
    eg_ids = np.where(i[eidx] == OUTSIDE, j[eidx], i[eidx])
    eg = indices_of(f, packing, eg_ids, first + eidx, "grain id")
    # the outside's force ON the grain: +f when the outside is i, -f when it is j
    ef = np.where((i[eidx] == OUTSIDE)[:, None], force[eidx], -force[eidx])
    if cp is not None:
        ep = cp[eidx]
    else:
        mag = np.hypot(ef[:, 0], ef[:, 1])
        unit = ef / np.where(mag > 0, mag, 1.0)[:, None]
        ep = packing.positions[eg] - packing.radii[eg][:, None] * unit
    frictional = _flag(f, d, "frictional")
    thr = None
    if "rattler_threshold" in d:
        thr = f.count(d["rattler_threshold"][0].strip(), d["rattler_threshold"][1], "rattler_threshold")
    mu = f.float(d["mu"][0].strip(), d["mu"][1], "mu") if "mu" in d else None
    meta = {"source": {"format": "csv", "file": os.path.abspath(f.path)}}
    try:
        return ContactNetwork.from_forces(
            packing, np.stack([gi, gj], axis=1), force[inner], shifts, None if cp is None else cp[inner],
            external_grains=eg, external_points=ep, external_forces=ef, frictional=frictional,
            rattler_threshold=thr, potential=packing.potential, metadata=meta, mu=mu)
    except ValueError as exc:
        raise f.error(f"invalid contacts: {exc}", header_line) from None


def _flag(f: TextFile, d, key):
    if key not in d:
        return None
    v = d[key][0].strip().lower()
    if v not in ("true", "false"):
        raise f.error(f"# {key}: expected true or false, got {v!r}", d[key][1])
    return v == "true"


def contacts_path_for(path) -> str:
    """Where :func:`write_csv` puts the contacts of ``path``: ``x.csv`` -> ``x.contacts.csv``."""
    path = os.fspath(path)
    stem = path[:-4] if path.lower().endswith(".csv") else path
    return stem + ".contacts.csv"


def write_csv(obj: Packing | ContactNetwork, path, contacts_path=None) -> None:
    """Write a packing (and a network's contacts) as CSV tables, 17 significant digits.

    A double-double packing is written as hi + lo rounded to the nearest
    double, with a :class:`~granograph.errors.PrecisionWarning`.

    Parameters
    ----------
    obj : Packing or ContactNetwork
    path : path-like
        The grains table (with ``# box``, ``# potential`` and ``# metadata``).
    contacts_path : path-like, optional
        For a network: where the contacts table goes (default
        :func:`contacts_path_for`). It holds every contact (rattlers' too)
        with ``px py`` (contact point) and ``sx sy`` (image shift), and every
        external load as a ``-1, g`` row, so reading both back gives the
        same network.
    """
    net = obj if isinstance(obj, ContactNetwork) else None
    pk = obj.packing if net is not None else obj
    warn_double_double_output(pk, path, "CSV")
    box = pk.box
    meta = pk.metadata_dict()
    ids = packing_ids(pk)
    lines = [f"# box {box.lx!r} {box.ly!r} {'periodic' if box.periodic else 'open'} "
             f"{box.origin[0]!r} {box.origin[1]!r}"]
    if pk.potential is not None:
        lines.append(f"# potential {pk.potential}")
    lines.append("# metadata " + json.dumps(meta, allow_nan=True))
    lines.append("id,x,y,radius,species")
    lines += [f"{int(g)},{float(p[0])!r},{float(p[1])!r},{float(r)!r},{int(s)}"
              for g, p, r, s in zip(ids, pk.positions, pk.radii, pk.species)]
    if net is not None:
        cpath = contacts_path or contacts_path_for(path)
        c = [f"# frictional {'true' if net.frictional else 'false'}", f"# rattler_threshold {net.rattler_threshold}",
             *([] if net.mu is None else [f"# mu {net.mu!r}"]), "i,j,fx,fy,px,py,sx,sy"]
        for (a, b), fv, p, s in zip(net.edges, net.forces, net.contact_points, net.shifts):
            c.append(f"{int(ids[a])},{int(ids[b])},{float(fv[0])!r},{float(fv[1])!r},{float(p[0])!r},"
                     f"{float(p[1])!r},{int(s[0])},{int(s[1])}")
        for g, p, fv in zip(net.external_grains, net.external_points, net.external_forces):
            c.append(f"{OUTSIDE},{int(ids[g])},{float(fv[0])!r},{float(fv[1])!r},{float(p[0])!r},{float(p[1])!r},0,0")
        write_lines(cpath, c)
    write_lines(path, lines)
