"""LAMMPS per-atom dumps (``dump custom``, ``dump atom``): read and write.

Columns are chosen by header name:

- coordinates: ``x y`` (with image flags ``ix iy`` when present), scaled
  ``xs ys``, unwrapped ``xu yu`` or ``xsu ysu`` (first found in that order);
- size: ``radius``, else ``diameter``, else a user ``type_radius`` map;
- ``id`` (rows are sorted by it; file order and ids 1..N when absent),
  ``type`` (species = type - 1). Other columns are ignored.

The default frame is the **last** one (the final state of a minimization or
of a run); choose another with ``frame`` (a Python index) or ``timestep``.
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import ValidationError
from ..packing import Packing
from ..potentials import potential_code
from ._ids import ids_metadata
from ._lammps import choose_frame, frame_box, scan_frames
from ._text import TextFile, coordinate_digits, warn_double_double_output, warn_precision, write_lines

__all__ = ["read_lammps_dump", "write_lammps_dump", "parse_type_radius"]

_ROLES = {
    "id": ("id",), "type": ("type",),
    "x": ("x",), "y": ("y",), "xs": ("xs",), "ys": ("ys",),
    "xu": ("xu",), "yu": ("yu",), "xsu": ("xsu",), "ysu": ("ysu",),
    "ix": ("ix",), "iy": ("iy",),
    "radius": ("radius",), "diameter": ("diameter",),
}
# header-less "ITEM: ATOMS" of old dump atom files
_DUMP_ATOM_COLUMNS = {5: ["id", "type", "xs", "ys", "zs"], 8: ["id", "type", "xs", "ys", "zs", "ix", "iy", "iz"]}


def parse_type_radius(text) -> dict[int, float]:
    """A type -> radius map from ``"1:0.357,2:0.5"`` (or a mapping, returned checked).

    Raises
    ------
    ValidationError
        Unparseable text, a type that is not an integer, a radius that is not
        a finite number > 0.
    """
    if isinstance(text, dict):
        items = list(text.items())
    else:
        items = []
        for part in str(text).replace(";", ",").split(","):
            if not part.strip():
                continue
            if ":" not in part and "=" not in part:
                raise ValidationError(f"type radius map: expected TYPE:RADIUS, got {part.strip()!r}")
            t, r = part.replace("=", ":").split(":", 1)
            items.append((t.strip(), r.strip()))
    out = {}
    for t, r in items:
        try:
            ti, rf = int(t), float(r)
        except (TypeError, ValueError):
            raise ValidationError(f"type radius map: bad entry {t}:{r}") from None
        if not (np.isfinite(rf) and rf > 0):
            raise ValidationError(f"type radius map: radius of type {ti} must be finite and > 0, got {r}")
        out[ti] = rf
    if not out:
        raise ValidationError("type radius map is empty")
    return out


def read_lammps_dump(path, frame: int | None = None, timestep: int | None = None, type_radius=None,
                     potential: str | None = None) -> Packing:
    """Read one frame of a LAMMPS ``dump custom`` / ``dump atom`` file.

    Parameters
    ----------
    path : path-like
    frame : int, optional
        Python index of the frame (default -1, the last).
    timestep : int, optional
        Choose the frame by its timestep instead.
    type_radius : mapping or str, optional
        Radius per atom type (``{1: 0.357, 2: 0.5}`` or ``"1:0.357,2:0.5"``),
        used when the dump has neither ``radius`` nor ``diameter``.
    potential : str, optional
        Pair potential to record (``"linear-spring"`` for the LAMMPS
        reference runs); forces computed later use it.

    Returns
    -------
    Packing
        Positions (N, 2) float64 as written (unwrapped when image flags or
        ``xu`` are given), sorted by atom id; box from ``BOX BOUNDS`` with
        origin = lo and ``pp`` -> periodic, anything else -> open.
        ``metadata["source"]`` records program, file, timestep, time, units,
        frame and the significant digits of the coordinates.

    Raises
    ------
    FormatError
        Anything wrong with the file, naming the file and line; tilted boxes.

    Warns
    -----
    PrecisionWarning
        When the coordinates carry fewer than 10 significant digits.

    Examples
    --------
    >>> import granograph as gg, os, tempfile
    >>> d = tempfile.mkdtemp(); p = os.path.join(d, "a.dump")
    >>> _ = open(p, "w").write("ITEM: TIMESTEP\\n0\\nITEM: NUMBER OF ATOMS\\n1\\nITEM: BOX BOUNDS pp pp pp\\n"
    ...     "0 4\\n0 4\\n-0.5 0.5\\nITEM: ATOMS id type x y radius\\n1 1 1.2500000000000000 2.0000000000000000 0.5\\n")
    >>> gg.io.read_lammps_dump(p).positions.tolist()
    [[1.25, 2.0]]
    """
    f = TextFile(path)
    if potential is not None:
        potential_code(potential)
    frames = scan_frames(f, "ATOMS")
    fr = choose_frame(f, frames, frame, timestep)
    return frame_packing(f, fr, index=frames.index(fr), n_frames=len(frames), type_radius=type_radius,
                         potential=potential)


def frame_packing(f: TextFile, fr, *, index: int, n_frames: int | None, type_radius=None,
                  potential: str | None = None) -> Packing:
    """The Packing of one scanned frame ``fr`` of the dump ``f`` (a whole file or a window on the frame).

    ``index`` is the frame's position in the file and ``n_frames`` the
    file's number of frames (None when not known, as while streaming);
    both go to ``metadata["source"]``. ``potential`` must be checked by the
    caller. Raises FormatError as :func:`read_lammps_dump`.
    """
    box = frame_box(f, fr)
    names = fr.columns or _DUMP_ATOM_COLUMNS.get(_row_width(f, fr), [])
    if not names:
        raise f.error("ITEM: ATOMS without column names and not the 5- or 8-column dump atom layout", fr.header_line)
    col = f.pick_columns(names, _ROLES, fr.header_line)
    for a, b in (("x", "y"), ("xs", "ys"), ("xu", "yu"), ("xsu", "ysu")):
        if a in col and b in col:
            cx, cy, kind = col[a], col[b], a
            break
    else:
        raise f.error(f"no coordinate columns (x y, xs ys, xu yu or xsu ysu) in {names}", fr.header_line)
    if fr.n == 0:
        raise f.error("empty frame (0 atoms)", fr.header_line)
    rows = f.split_rows(fr.first, fr.n, len(names), "atom")
    size_role = "radius" if "radius" in col else ("diameter" if "diameter" in col else None)
    roles = [r for r in ("id", "type", "ix", "iy", size_role) if r in col]
    arrays = dict(zip(roles, f.table(rows, fr.first, [col[r] for r in roles], roles, [r != size_role for r in roles])))
    x, y = f.table(rows, fr.first, [cx, cy], [names[cx], names[cy]])
    lo = np.asarray(box.origin)
    L = box.lengths
    pos = np.stack([x, y], axis=1)
    if kind in ("xs", "xsu"):
        pos = lo + pos * L
    if kind in ("x", "xs") and "ix" in arrays and "iy" in arrays:
        pos = pos + np.stack([arrays["ix"], arrays["iy"]], axis=1) * L
    n = fr.n
    ids = arrays.get("id", np.arange(1, n + 1, dtype=np.int64))
    if "id" in arrays:
        f.unique_ids(ids, fr.first, "atom id")
    types = arrays.get("type")
    if size_role == "radius":
        radii = arrays["radius"]
    elif size_role == "diameter":
        radii = 0.5 * arrays["diameter"]
    else:
        radii = _radii_from_types(f, fr, types, type_radius)
    f.check_positive(radii, fr.first, "radius")
    if types is not None:
        bad = np.flatnonzero(types < 1)
        if bad.size:
            raise f.error(f"atom type must be >= 1, got {int(types[bad[0]])}", fr.first + int(bad[0]))
    order = np.argsort(ids, kind="stable")
    digits = coordinate_digits(rows, cx, cy)
    warn_precision(digits, f.path)
    source = {
        "program": "LAMMPS", "format": "lammps-dump", "file": os.path.abspath(f.path),
        "timestep": fr.timestep, "time": fr.time, "units": fr.units,
        "frame": index, "n_frames": n_frames,
        "coordinates": kind, "significant_digits": digits,
    }
    meta = {"source": source, **ids_metadata(ids[order])}
    if potential is not None:
        meta["potential"] = potential
    species = None if types is None else types[order] - 1
    try:
        return Packing(pos[order], radii[order], box, species, meta)
    except ValueError as exc:
        raise f.error(f"invalid packing: {exc}", fr.header_line) from None


def _row_width(f: TextFile, fr) -> int:
    if fr.n == 0 or fr.first > len(f):
        return 0
    return len(f.lines[fr.first - 1].split())


def _radii_from_types(f: TextFile, fr, types, type_radius) -> np.ndarray:
    if type_radius is None:
        raise f.error("no radius or diameter column: give a type -> radius map (type_radius, --type-radius)",
                      fr.header_line)
    if types is None:
        raise f.error("no radius, diameter or type column: cannot give the grains a size", fr.header_line)
    return radii_of_types(f, types, parse_type_radius(type_radius), fr.first)


def radii_of_types(f: TextFile, types: np.ndarray, tmap: dict[int, float], first: int) -> np.ndarray:
    """Radius of each atom from its type, (N,) float64 (the unit of the map).

    ``types`` (N,) int64 are the atom types of rows ``first, first + 1, ...``;
    ``tmap`` is a checked map from :func:`parse_type_radius`.

    Raises
    ------
    FormatError
        At the row of the first type the map does not hold.
    """
    known = np.array(sorted(tmap), dtype=np.int64)
    pos = np.clip(np.searchsorted(known, types), 0, known.size - 1)
    bad = np.flatnonzero(known[pos] != types)
    if bad.size:
        k = int(bad[0])
        raise f.error(f"atom type {int(types[k])} has no radius in the type -> radius map {tmap}", first + k)
    return np.array([tmap[int(t)] for t in known], dtype=np.float64)[pos]


def write_lammps_dump(packing: Packing, path, timestep: int = 0, append: bool = False) -> None:
    """Write a packing as a one-frame ``dump custom`` file (``id type xu yu radius``, 17 digits).

    With ``append`` the frame is added at the end of ``path`` (made when
    missing): a trajectory, one frame a call, as LAMMPS writes one.

    Positions are written as stored (unwrapped coordinates, hence ``xu yu``),
    ids 1..N in packing order, type = species + 1; the box is ``pp pp pp``
    (periodic) or ``ff ff pp`` (open) with z from -0.5 to 0.5. A
    double-double packing is written as hi + lo rounded to the nearest
    double, with a :class:`~granograph.errors.PrecisionWarning`.
    """
    pk = packing
    warn_double_double_output(pk, path, "a LAMMPS dump")
    box = pk.box
    flag = "pp" if box.periodic else "ff"
    (x0, y0), (lx, ly) = box.origin, (box.lx, box.ly)
    head = [
        "ITEM: TIMESTEP", str(int(timestep)), "ITEM: NUMBER OF ATOMS", str(pk.n),
        f"ITEM: BOX BOUNDS {flag} {flag} pp", f"{x0!r} {x0 + lx!r}", f"{y0!r} {y0 + ly!r}", "-0.5 0.5",
        "ITEM: ATOMS id type xu yu radius",
    ]
    body = [f"{k + 1} {int(s) + 1} {float(p[0])!r} {float(p[1])!r} {float(r)!r}"
            for k, (p, r, s) in enumerate(zip(pk.positions, pk.radii, pk.species))]
    write_lines(path, head + body, append=append)
