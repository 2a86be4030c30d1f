"""Photoelastic experiments: PeGS (Photoelastic Grain Solver) particle and adjacency tables.

What is read (PeGS 2, github.com/XD1729/PeGS2, after J. Kollmer's PeGS,
github.com/jekollmer/PEGS; files written with Matlab ``writematrix``, comma
separated, no header):

- **particles** (``*_centers.txt``): ``x, y, r, edge`` in pixels, one row per
  disk, ids 1..N in row order; or the tracked layout ``frame, id, x, y, r,
  edge``. ``edge`` says which wall the disk touches: ``1`` -> +x (contact
  angle 0), ``-1`` -> -x (pi), ``2`` -> +y (pi/2), ``-2`` -> -y (-pi/2),
  ``0`` none.
- **adjacency list** (``*_Adjacency.txt``, ``Adjacency_list.txt``): ``frame,
  id1, id2, tangential, normal`` per contact as seen from ``id1``; ``id2 =
  -1`` is a wall. An optional sixth column is the contact angle ``beta`` of
  the contact point on ``id1`` (radians, from +x towards +y, as PeGS's
  ``betas``).

Either table may instead start with a header line naming its columns
(``id, x, y, r, edge, frame``; ``frame, id1, id2, tangential, normal, beta``).

Force convention. For a row ``(a, b, ft, fn)`` with ``e`` the unit vector
from the centre of a towards the contact (``x_b - x_a``, or ``beta`` when
given) and ``t = e`` rotated by +90 degrees, the force ON ``a`` is
``-fn e + ft t`` (``fn > 0`` compressive). The force ``a`` exerts on ``b``
is its negative. PeGS lists a contact from both sides: the two rows are
merged, and must agree within ``rtol`` of the force magnitude (PeGS fits
each disk on its own, so real data need a tolerance of a few per cent; the
merged force is the mean). Wall rows become external loads, acting at
``x_a + r_a e``.

Positions and radii are multiplied by ``scale`` (length per pixel; forces
are kept in the file's unit). The box is open (``Box(periodic=False)``),
the bounding box of the disks. Photoelastic disks are frictional: the
network has ``frictional=True`` and rattler threshold 2.

A frame of the particle table that has no row in an adjacency list holding
other frames has no contacts (PeGS writes no row for an image in which it
found none); an adjacency list holding a frame the particle table lacks is
a FormatError naming both files.

Image series. The tables of a whole series (one particle table, one
adjacency list, a ``frame`` column in each) are a trajectory:
:func:`~granograph.io.iter_frames` streams it a frame at a time through
:func:`locate_frames` and :func:`load_frame`:

- a frame is a run of consecutive rows with the same ``frame`` number;
  ``index`` counts the runs (0, 1, 2, ... in file order) and ``timestep``
  is the frame number. A frame whose rows are not together (frame 3, then
  4, then 3 again) is a FormatError: sort the table by frame. A particle
  table without a ``frame`` column is one frame, at timestep 0 (read as
  ``read_pegs(path, contacts)`` reads it).
- the adjacency list holds the particle table's frames in the same order;
  a frame it skips has no contacts, a frame number the particle table
  lacks (or holds elsewhere in the order) is a FormatError naming both
  files. Without a ``frame`` column it goes with a particle table of one
  frame.
- damage: a file that ends inside its last line (no line end: the writer
  was killed mid-row), a row with the wrong number of fields, an unreadable
  frame number, a blank line among the rows, or (when the frame is read) a
  number that does not convert, makes that frame damaged; the frames before
  it, and after a garbled row, stay usable. A last row cut inside its frame
  number counts with the frame before it when it could be one of its rows
  (``"1"`` of ``"12"``), else it begins a damaged frame. The frames of the
  particle table after the end of an adjacency list cut short are damaged
  (their contacts are lost), and so are the frames of the adjacency list
  after the end of a particle table cut short. A file cut exactly at a line
  end cannot be told from a complete one: a particle table that lacks the
  adjacency list's last frames is then a FormatError, and the frames after
  the end of such an adjacency list read as frames without contacts.
"""
from __future__ import annotations

import math
import os
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from ..box import Box
from ..contacts import ContactNetwork
from ..errors import FormatError, ValidationError
from ..packing import Packing
from ._ids import ids_metadata, indices_of
from .frames import Frame, FrameLocator, selected
from ._text import TextFile, integer_option, is_integer, is_number, open_bytes

__all__ = ["read_pegs", "locate_frames", "load_frame", "WALL"]

#: Id of a wall in the adjacency list.
WALL = -1
_EDGE_ANGLE = {1: 0.0, -1: math.pi, 2: math.pi / 2, -2: -math.pi / 2}


@dataclass(frozen=True)
class _Spec:
    """One kind of PeGS table: its column roles, headerless layouts, and the roles converted (in order)."""

    what: str
    roles: dict
    layouts: dict
    required: tuple
    convert: tuple
    integer: frozenset


_PARTICLES = _Spec(
    "particle",
    {"frame": ("frame",), "id": ("id",), "x": ("x",), "y": ("y",), "r": ("r", "radius"), "edge": ("edge",)},
    {4: ["x", "y", "r", "edge"], 6: ["frame", "id", "x", "y", "r", "edge"]},
    ("x", "y", "r"), ("x", "y", "r", "edge", "id", "frame"), frozenset({"edge", "id", "frame"}))
_ADJACENCY = _Spec(
    "adjacency",
    {"frame": ("frame",), "id1": ("id1", "i"), "id2": ("id2", "j"),
     "ft": ("tangential", "ft", "ftan", "f_t"), "fn": ("normal", "fn", "fnorm", "f_n"),
     "beta": ("beta", "angle", "contact_angle")},
    {5: ["frame", "id1", "id2", "ft", "fn"], 6: ["frame", "id1", "id2", "ft", "fn", "beta"]},
    ("id1", "id2", "ft", "fn"), ("id1", "id2", "ft", "fn", "beta", "frame"), frozenset({"id1", "id2", "frame"}))


# ---- the shared parsing: one table's layout, its rows as arrays, a frame's packing and network -------------

def _layout(f: TextFile, k0: int, spec: _Spec):
    """(column of each role, column names, separator, whether line ``k0`` is a header) of a table.

    ``k0`` is the table's first non-blank line: a header, or its first row.
    """
    head = f.lines[k0 - 1]
    sep = "," if "," in head else None
    tokens = [t.strip() for t in (head.split(",") if sep else head.split())]
    header = not all(is_number(t) for t in tokens)
    if header:
        names = tokens
        if spec is _PARTICLES and {"id1", "id2"} <= {n.lower() for n in names}:
            raise f.error("this is an adjacency list (id1, id2): read the particle table and give this file as "
                          "its contacts (contacts=, --contacts)", k0)
    else:
        names = spec.layouts.get(len(tokens))
        if names is None:
            raise f.error(f"{spec.what} table: expected {' or '.join(map(str, sorted(spec.layouts)))} columns "
                          f"(or a header line), got {len(tokens)}", k0)
    col = f.pick_columns(names, spec.roles, k0, required=spec.required)
    return col, names, sep, header


def _table(f: TextFile, spec: _Spec):
    """(column roles, column names, token rows, first row line) of a whole headerless or headed table."""
    body = [k for k in range(1, len(f) + 1) if f.lines[k - 1].strip()]
    if not body:
        raise f.error(f"empty {spec.what} table", 1)
    col, names, sep, header = _layout(f, body[0], spec)
    rows_at = body[1:] if header else body
    if not rows_at:
        raise f.error(f"no {spec.what} rows after the header", body[0])
    f.check_contiguous(rows_at, f"blank line inside the {spec.what} table")
    rows = f.split_rows(rows_at[0], len(rows_at), len(names), spec.what, sep)
    return col, names, rows, rows_at[0]


def _arrays(f: TextFile, spec: _Spec, col, rows, first: int) -> dict:
    """The columns of token ``rows`` (lines ``first``, ``first + 1``, ...) by role, as arrays."""
    roles = [r for r in spec.convert if r in col]
    return dict(zip(roles, f.table(rows, first, [col[r] for r in roles], roles,
                                   [r in spec.integer for r in roles])))


def _no_rows(spec: _Spec, col) -> dict:
    """The columns of a frame without rows (as a table of ``col`` selects them)."""
    return {r: np.zeros(0, np.int64 if r in spec.integer else np.float64) for r in spec.convert if r in col}


def _select_frame(f, a, lines, frame, first, what, known=None):
    """Rows of one frame: ``frame``, else the only one; (columns, lines, frame).

    ``known``: ``(frames, path)`` of the particle table, for the adjacency
    list: a frame without adjacency rows has no contacts when every frame
    of the adjacency list is one of the particle table's.
    """
    if "frame" not in a:
        return a, lines, frame
    frames = np.unique(a["frame"])
    want = frame if frame is not None else (int(frames[0]) if frames.size == 1 else None)
    if want is None:
        raise f.error(f"the {what} table holds frames {frames[:10].tolist()}: choose one (frame)", first)
    pick = np.flatnonzero(a["frame"] == want)
    if not pick.size:
        if known is None:
            raise f.error(f"no {what} row of frame {want} (frames {frames[:10].tolist()})", first)
        stray = frames[~np.isin(frames, known[0])]
        if stray.size:
            raise f.error(f"no {what} row of frame {want}, and frame(s) {stray[:10].tolist()} of this list are not "
                          f"in the particle table {known[1]}: the two files do not go together", first)
    return {k: v[pick] for k, v in a.items()}, lines[pick], int(want)


def _check_options(scale, rtol, mu, contacts) -> None:
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise ValidationError(f"scale must be a finite number > 0, got {scale!r}")
    if not (isinstance(rtol, (int, float)) and rtol >= 0):
        raise ValidationError(f"rtol must be >= 0, got {rtol!r}")
    if mu is not None and contacts is None:
        raise ValidationError("mu is the friction of the contact forces: give the adjacency list (contacts) too")


def read_pegs(path, contacts=None, scale: float = 1.0, frame: int | None = None, rtol: float = 1e-6,
              mu: float | None = None):
    """Read a PeGS particle table and, optionally, its adjacency list.

    Parameters
    ----------
    path : path-like
        Particle table (pixels).
    contacts : path-like, optional
        Adjacency list (see the module notes for the force convention).
    scale : float
        Length per pixel (e.g. metres per pixel); default 1 (pixels).
    frame : int, optional
        Frame number to take from tables that hold several (the ``frame``
        column). Default: the particle table's frame, else the only frame.
        A frame of the particle table without adjacency rows has no
        contacts (when the adjacency list holds only the table's frames).
    rtol : float
        Largest relative disagreement between the two rows of one contact.
    mu : float, optional
        Friction coefficient of the disks (PeGS does not record it): the
        network's ``mu``, so mobilised contacts count in ``jammed``.

    Returns
    -------
    Packing, or ContactNetwork (frictional, open box, wall loads as
    external loads) when ``contacts`` is given.

    Raises
    ------
    FormatError
        Naming the file and line; rows of one contact that disagree name
        both lines.

    See Also
    --------
    granograph.io.iter_frames : every frame of the tables of an image series, streamed.
    """
    _check_options(scale, rtol, mu, contacts)
    frame = integer_option(frame, "frame")
    f = TextFile(path)
    col, _, rows, first = _table(f, _PARTICLES)
    a = _arrays(f, _PARTICLES, col, rows, first)
    known = (np.unique(a["frame"]), os.path.abspath(f.path)) if "frame" in a else None
    a, lines, frame = _select_frame(f, a, first + np.arange(len(rows)), frame, first, "particle")
    pk, edge = _packing(f, a, lines, first, frame, scale)
    if contacts is None:
        return pk
    g = TextFile(contacts)
    col, _, rows, first = _table(g, _ADJACENCY)
    a = _arrays(g, _ADJACENCY, col, rows, first)
    a, lines, _ = _select_frame(g, a, first + np.arange(len(rows)), frame, first, "adjacency", known)
    return _network(g, a, lines, first, pk, edge, rtol, mu)


def _packing(f: TextFile, a: dict, lines, first: int, frame, scale: float):
    """(Packing, edge flag of each grain) of the particle rows ``a`` of one frame (lines ``lines``)."""
    n = a["x"].shape[0]
    ids = a.get("id", np.arange(1, n + 1, dtype=np.int64))
    f.unique_ids(ids, lines, "particle id")
    f.check_positive(a["r"], lines, "radius")
    if "edge" in a:
        bad = np.flatnonzero(~np.isin(a["edge"], [0, 1, -1, 2, -2]))
        if bad.size:
            raise f.error(f"edge flag must be 0, 1, -1, 2 or -2, got {int(a['edge'][bad[0]])}", int(lines[bad[0]]))
    order = np.argsort(ids, kind="stable")
    pos = np.stack([a["x"], a["y"]], axis=1)[order] * scale
    radii = a["r"][order] * scale
    edge = a["edge"][order] if "edge" in a else np.zeros(n, np.int64)
    with np.errstate(over="ignore", invalid="ignore"):  # huge values: reported below, not as numpy warnings
        lo = np.min(pos - radii[:, None], axis=0)
        hi = np.max(pos + radii[:, None], axis=0)
        size = hi - lo
    if not np.all(np.isfinite(size)):
        raise f.error("the grains' extent overflows float64 (coordinates or radii too large)", first)
    meta = {"source": {"program": "PeGS", "format": "pegs", "file": os.path.abspath(f.path), "frame": frame,
                       "scale": float(scale), "length_unit": "pixel" if scale == 1.0 else "pixel * scale"},
            **ids_metadata(ids[order])}
    try:
        pk = Packing(pos, radii, Box(size[0], size[1], False, (lo[0], lo[1])), None, meta)
    except ValueError as exc:
        raise f.error(f"invalid packing: {exc}", first) from None
    return pk, edge


def _network(f: TextFile, a: dict, lines, first: int, pk: Packing, edge, rtol, mu) -> ContactNetwork:
    """The ContactNetwork on ``pk`` of the adjacency rows ``a`` of one frame (lines ``lines``)."""
    i1, i2 = a["id1"], a["id2"]
    bad = np.flatnonzero(i1 == WALL)
    if bad.size:
        raise f.error("id1 must be a particle, not the wall (-1)", int(lines[bad[0]]))
    ga = indices_of(f, pk, i1, lines, "particle id")
    wall = i2 == WALL
    gb = np.full(i2.shape, -1, np.int64)
    gb[~wall] = indices_of(f, pk, i2[~wall], lines[~wall], "particle id")
    same = np.flatnonzero(ga == gb)
    if same.size:
        raise f.error(f"particle {int(i1[same[0]])} is in contact with itself", int(lines[same[0]]))
    x, rad = pk.positions, pk.radii
    if "beta" in a:
        e = np.stack([np.cos(a["beta"]), np.sin(a["beta"])], axis=1)
    else:
        e = np.zeros((ga.shape[0], 2))
        inner = np.flatnonzero(~wall)
        b = x[gb[inner]] - x[ga[inner]]
        r = np.hypot(b[:, 0], b[:, 1])
        if np.any(r == 0):
            k = inner[int(np.flatnonzero(r == 0)[0])]
            raise f.error("two particles of this contact sit at the same position", int(lines[k]))
        e[inner] = b / r[:, None]
        for k in np.flatnonzero(wall):
            flag = int(edge[ga[k]])
            if flag == 0:
                raise f.error(f"wall contact of particle {int(i1[k])}, whose edge flag is 0 and the row has no "
                              "contact angle: cannot tell where the wall is", int(lines[k]))
            e[k] = [math.cos(_EDGE_ANGLE[flag]), math.sin(_EDGE_ANGLE[flag])]
    t = np.stack([-e[:, 1], e[:, 0]], axis=1)
    on_a = -a["fn"][:, None] * e + a["ft"][:, None] * t  # force ON particle a
    point = x[ga] + rad[ga][:, None] * e
    w = np.flatnonzero(wall)
    ext_g, ext_f, ext_p = ga[w], on_a[w], point[w]
    c = np.flatnonzero(~wall)
    ci, cj = np.minimum(ga[c], gb[c]), np.maximum(ga[c], gb[c])
    # f_ij (i = lower index) seen from either row: -on_a when a = i, +on_a when a = j
    fij = np.where((ga[c] == ci)[:, None], -on_a[c], on_a[c])
    pij = point[c]
    key = ci * pk.n + cj
    order = np.argsort(key, kind="stable")
    ks = key[order]
    starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]]) if ks.size else np.zeros(0, np.int64)
    sizes = np.diff(np.r_[starts, ks.size])
    edges, forces, points = [], [], []
    n_merged = 0
    for s0, m in zip(starts, sizes):
        rows_k = order[s0:s0 + m]
        if m > 2:
            raise f.error(f"contact {int(i1[c[rows_k[0]]])}-{int(i2[c[rows_k[0]]])} listed {m} times "
                          f"(lines {[int(lines[c[q]]) for q in rows_k]})", int(lines[c[rows_k[2]]]))
        fv = fij[rows_k]
        if m == 2:
            if ga[c[rows_k[0]]] == ga[c[rows_k[1]]]:
                raise f.error(f"contact {int(i1[c[rows_k[1]]])}->{int(i2[c[rows_k[1]]])} listed twice from the same "
                              f"side (also at line {int(lines[c[rows_k[0]]])})", int(lines[c[rows_k[1]]]))
            scale_f = max(float(np.max(np.hypot(fv[:, 0], fv[:, 1]))), 1e-300)
            diff = float(np.hypot(*(fv[0] - fv[1])))
            if diff > rtol * scale_f:
                l0, l1 = int(lines[c[rows_k[0]]]), int(lines[c[rows_k[1]]])
                raise f.error(f"the two rows of contact {int(i1[c[rows_k[0]]])}-{int(i2[c[rows_k[0]]])} disagree "
                              f"(lines {l0} and {l1}: forces {fv[0].tolist()} vs {fv[1].tolist()}, relative "
                              f"difference {diff / scale_f:.3g} > rtol {rtol:g})", l1)
            n_merged += 1
        edges.append((int(ci[rows_k[0]]), int(cj[rows_k[0]])))
        forces.append(fv.mean(axis=0))
        # contact point in i's frame: the one seen from i when the angle is known, else the lens middle
        from_i = [q for q in rows_k if ga[c[q]] == ci[q]]
        points.append(pij[from_i[0]] if from_i else pij[rows_k[0]])
    cps = np.array(points).reshape(-1, 2) if "beta" in a else None
    meta = {"source": {"program": "PeGS", "format": "pegs-adjacency", "file": os.path.abspath(f.path),
                       "merged_pairs": n_merged, "one_sided_pairs": int(len(edges) - n_merged),
                       "wall_contacts": int(w.size), "rtol": float(rtol)}}
    try:
        return ContactNetwork.from_forces(
            pk, np.array(edges, np.int64).reshape(-1, 2), np.array(forces).reshape(-1, 2), None, cps,
            external_grains=ext_g, external_points=ext_p, external_forces=ext_f, frictional=True, metadata=meta,
            mu=mu)
    except ValueError as exc:
        raise f.error(f"invalid contacts: {exc}", first) from None


# ---- image series: the tables streamed a frame (a run of rows) at a time ------------------------------------

# the characters str.splitlines breaks at: a line ending in one of them has its line end
_BREAKS = ("\n", "\r", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029")
# one line of a table: byte offset of the file line it is on, lines before it there, 1-based number, text, and
# whether it is the file's last line without its line end
_Rec = namedtuple("_Rec", "offset skip number text cut")
_NO_ROWS = (-1, 0, 0)  # ``where`` of a frame without adjacency rows


@dataclass
class _Run:
    """Consecutive rows of one frame: the frame number (None: unreadable, or no frame column), where they begin."""

    value: int | None
    token: str | None
    offset: int
    skip: int
    line: int
    n: int = 1
    lines: list | None = None
    damage: FormatError | None = None
    remnant: bool = False  # a last line cut short inside its frame number: ``token`` is what is left of it

    @property
    def where(self) -> tuple:
        return self.offset, self.skip, self.line


class _Table:
    """A PeGS table read a frame at a time from its open binary file (the lines numbered as read_lines numbers them).

    Parameters
    ----------
    path : path-like
    spec : _Spec
        ``_PARTICLES`` or ``_ADJACENCY``.
    at : (offset, skip, line), optional
        Where a frame begins (``_Run.where``); default the first row.

    Only the frame column of a row is looked at (and its number of fields);
    :meth:`next_run` keeps a run's lines for the one frame read back.
    """

    def __init__(self, path, spec: _Spec, at=None):
        self.path = os.fspath(path)
        self.spec = spec
        self._fh = open_bytes(self.path)
        try:
            self._open(at)
        except BaseException:
            self._fh.close()
            raise

    def _open(self, at) -> None:
        self.seen: set = set()       # frame numbers of the runs read (a number seen again: not sorted by frame)
        self.cut = False             # the file ended inside its last line
        self._back = None            # a line read ahead, to be read again
        self._blank = None           # the first blank line before the line _take returned
        self._tok = self._val = None  # last frame token converted, and its number
        self._it = self._records(0, 0, 1)
        head = self._take()
        if head is None:
            raise FormatError(f"empty {self.spec.what} table", self.path, 1)
        window = TextFile.window(self.path, [head.text], head.number)
        self.col, self.names, self.sep, header = _layout(window, head.number, self.spec)
        self.fcol = self.col.get("frame")
        if at is not None:
            self._it = self._records(*at)
        elif header:
            if self._peek() is None:
                raise FormatError(f"no {self.spec.what} rows after the header", self.path, head.number)
        else:
            self._back = head

    def close(self) -> None:
        self._fh.close()

    def _records(self, offset: int, skip: int, number: int):
        fh = self._fh
        fh.seek(offset)
        for raw in fh:
            text = raw.decode("utf-8", "surrogateescape")
            parts = text.splitlines()
            ended = text.endswith(_BREAKS)
            for s in range(skip, len(parts)):
                yield _Rec(offset, s, number, parts[s], s == len(parts) - 1 and not ended)
                number += 1
            skip = 0
            offset += len(raw)

    def _take(self):
        """The next non-blank line (None at the end), noting the first blank line before it."""
        self._blank = None
        if self._back is not None:
            rec, self._back = self._back, None
            return rec
        for rec in self._it:
            if rec.text.strip():
                self.cut = self.cut or rec.cut
                return rec
            if self._blank is None:
                self._blank = rec.number
        return None

    def _peek(self):
        rec = self._take()
        self._back = rec
        return rec

    def _error(self, message: str, line: int) -> FormatError:
        return FormatError(message, self.path, line)

    def _classify(self, rec):
        """(frame number, token, error, kind) of a row.

        ``kind`` is ``"row"``, ``"garbled"`` (frame unreadable: the row goes
        with the rows before it) or ``"remnant"`` (the last line, cut short
        inside its frame number: ``token`` is what is left of it).
        """
        text, what = rec.text, self.spec.what
        if self.sep is None:
            cut = text.find("#")
            body = text if cut < 0 else text[:cut]
            fields = body.split()
        else:
            body = text
            fields = text.split(self.sep)
        err = None
        if "\0" in text:
            err = self._error("binary data (NUL byte) in a text file", rec.number)
        elif not text.isascii() and any(0xDC80 <= ord(ch) <= 0xDCFF for ch in text):
            err = self._error("not UTF-8 text", rec.number)
        elif rec.cut:
            err = self._error(f"the file ends inside this {what} row (no line end): the frame was cut short",
                              rec.number)
        elif len(fields) != len(self.names):
            err = self._error(f"{what} row: expected {len(self.names)} fields, got {len(fields)}", rec.number)
        c = self.fcol
        if c is None:
            return None, None, err, "row"
        if rec.cut and not (len(fields) > c + 1 or (len(fields) == c + 1 and body != body.rstrip())):
            # "2" may be the start of "25": the number is no evidence
            return None, fields[c].strip() if c < len(fields) else "", err, "remnant"
        if c >= len(fields):
            return None, None, err, "garbled"
        token = fields[c].strip()
        if token == self._tok:  # the rows of a frame repeat its number: convert it once
            return self._val, token, err, "row"
        if not is_integer(token):
            return None, None, err or self._error(f"column 'frame': expected an integer, got {token!r}",
                                                  rec.number), "garbled"
        self._tok, self._val = token, int(token)
        return self._val, token, err, "row"

    def next_run(self, keep: bool = False):
        """The next frame's rows as a :class:`_Run` (its lines in ``lines`` when ``keep``), or None at the end.

        Raises
        ------
        FormatError
            The rows of a frame resume after other frames (the table is not sorted by frame).
        """
        rec = self._take()
        if rec is None:
            return None
        value, token, err, kind = self._classify(rec)
        run = _Run(value, token, rec.offset, rec.skip, rec.number, 1, [rec.text] if keep else None, err)
        if kind == "remnant":
            run.remnant = True
            return run
        while (nxt := self._take()) is not None:
            blank = self._blank
            v, tok, e, kind = self._classify(nxt)
            if kind == "remnant":
                joins = run.token is None or run.token.startswith(tok)
            else:
                joins = kind == "garbled" or self.fcol is None or run.value is None or v == run.value
            if blank is not None and run.damage is None:
                run.damage = self._error(f"blank line inside the {self.spec.what} table", blank)
            if not joins:
                self._back = nxt
                break
            if run.value is None and kind == "row":
                run.value, run.token = v, tok
            run.n += 1
            run.damage = run.damage or e
            if keep:
                run.lines.append(nxt.text)
        if run.value is not None:
            if run.value in self.seen:
                raise self._error(f"the rows of frame {run.value} resume here after other frames: the rows of a "
                                  f"frame must be together (sort the {self.spec.what} table by frame)", run.line)
            self.seen.add(run.value)
        return run


def _options(options: dict, contacts) -> dict:
    """The reader options with their defaults, checked."""
    opts = {"scale": options.get("scale"), "rtol": options.get("rtol"), "mu": options.get("mu")}
    opts["scale"] = 1.0 if opts["scale"] is None else opts["scale"]
    opts["rtol"] = 1e-6 if opts["rtol"] is None else opts["rtol"]
    _check_options(opts["scale"], opts["rtol"], opts["mu"], contacts)
    return opts


def _pairs(p: _Table, a: _Table, prun: _Run, arun: _Run, index: int) -> bool:
    """Whether adjacency run ``arun`` holds the contacts of particle run ``prun`` (frame ``index``)."""
    if p.fcol is None or a.fcol is None:
        return index == 0  # a table without frame column is one frame
    if prun.remnant:  # the particle table cut inside the frame number of this frame's first row
        return arun.value is not None and str(arun.value).startswith(prun.token)
    return prun.value is not None and prun.value == arun.value


def _pending(p: _Table, a: _Table, arun: _Run | None, after: _Run | None):
    """``arun``, the adjacency run next to pair, checked not to be one of the frames the particle table has passed."""
    if arun is not None and p.fcol is not None and arun.value in p.seen:
        place = "" if after is None else f" after frame {after.value}"
        raise FormatError(f"frame {arun.value} comes{place} here but before it in the particle table {p.path}: the "
                          "adjacency list must hold the particle table's frames in the same order", a.path, arun.line)
    return arun


def _paired(p: _Table, a: _Table | None, stop):
    """``(index, timestep, particle run or None, adjacency run or None, damage or None)`` of every frame up to stop.

    A frame beyond the end of a particle table cut short has no particle run
    (it is damaged); one that the adjacency list skips has no adjacency run
    (no contacts), and is damaged when the adjacency list ended cut short
    before it.
    """
    pending = None if a is None else _pending(p, a, a.next_run(), None)
    waiting = False  # frames were given no contacts while `pending` waits for its frame
    lost = False     # the adjacency list ended cut short: the frames after it lost their contacts
    index = 0
    while stop is None or index < stop:
        prun = p.next_run()
        if prun is None:
            break
        timestep = 0 if p.fcol is None else prun.value
        arun, damage = None, prun.damage
        if a is not None:
            if pending is not None and _pairs(p, a, prun, pending, index):
                arun, waiting = pending, False
                if prun.remnant:
                    timestep = arun.value  # the particle table lost it: the adjacency list has it
                pending = _pending(p, a, a.next_run(), arun)
                damage = damage or arun.damage
            elif a.fcol is None and not prun.remnant:
                raise FormatError(f"the adjacency list {a.path} has no frame column: it goes with a particle table of "
                                  "one frame, this one holds several", p.path, prun.line)
            else:
                if pending is not None and pending.value is None and a.fcol is not None:
                    pending, lost = None, True  # a row cut short inside its frame number ends the list
                if lost or (pending is None and a.cut):
                    damage = damage or FormatError(f"the adjacency list {a.path} ends cut short before this frame "
                                                   "(its contacts are lost)", p.path, prun.line)
                waiting = waiting or pending is not None
        yield index, timestep, prun, arun, damage
        index += 1
    else:
        if not waiting or pending is None:
            return
        while (prun := p.next_run()) is not None:  # frames were given no contacts: check that `pending` comes
            if _pairs(p, a, prun, pending, index):
                return
            index += 1
    while a is not None and pending is not None:
        if p.cut:
            damage = FormatError(f"the particle table {p.path} ends cut short before this frame", a.path,
                                 pending.line)
        elif pending.value is None and a.fcol is not None:
            damage = pending.damage  # a row cut short inside its frame number, of a frame after the particle table's
        else:
            whose = (" (which has no frame column: one frame)" if p.fcol is None else
                     " after the frames of this list before it" if p.seen else "")
            raise FormatError(f"frame {pending.value} is not in the particle table {p.path}{whose}: the adjacency "
                              "list must hold the particle table's frames in the same order", a.path, pending.line)
        yield index, pending.value, None, pending, damage
        index += 1
        pending = a.next_run()


def _locator(path, contacts, index, timestep, prun, arun, options, damage) -> FrameLocator:
    where = () if prun is None else prun.where + (_NO_ROWS if arun is None else arun.where)
    return FrameLocator("pegs", path, contacts, index, timestep, where, tuple(sorted(options.items())),
                        _damage_text(damage, path))


def _damage_text(err: FormatError | None, path) -> str:
    """A locator's ``damage``: the reason with its line (and its file, unless the particle table ``path``),
    since read_frame's message names the particle table only."""
    if err is None:
        return ""
    where = f"line {err.line}" if err.path == path else f"{err.path}:{err.line}"
    return f"{where}: {err.reason}"


def locate_frames(path, contacts, selection: slice, timesteps, options: dict):
    """:func:`~granograph.io.index_frames` of a PeGS image series: a locator per selected frame.

    Parameters
    ----------
    path : str
        The particle table (absolute).
    contacts : str or None
        Its adjacency list (absolute).
    selection : slice
        Frame indices (start >= 0, step > 0; stop None or >= 0).
    timesteps : (int or None, int or None)
        Inclusive range of frame numbers.
    options : dict
        ``scale``, ``rtol``, ``mu`` (as for :func:`read_pegs`).

    Yields
    ------
    FrameLocator
        ``where`` is ``(offset, skip, line)`` of the frame's first row in
        the particle table (byte offset of its file line, lines before it
        there, line number) followed by the same for the adjacency list
        (``(-1, 0, 0)``: no adjacency row); empty for a frame beyond the
        end of a particle table cut short. A damaged frame has its reason
        in ``damage``.

    Raises
    ------
    FormatError
        A table that cannot be read, a frame whose rows are not together,
        adjacency frames the particle table lacks or holds in another order
        (naming both files).
    ValidationError
        A bad option.

    Notes
    -----
    One pass over each file, a line at a time, converting only the frame
    numbers (once per frame); the pass ends once past ``selection.stop``
    (read on only to find a frame that the adjacency list holds next).
    """
    opts = _options(options, contacts)
    p = _Table(path, _PARTICLES)
    a = None
    try:
        a = None if contacts is None else _Table(contacts, _ADJACENCY)
        for index, timestep, prun, arun, damage in _paired(p, a, selection.stop):
            if selected(index, timestep, selection, timesteps):
                yield _locator(path, contacts, index, timestep, prun, arun, opts, damage)
    finally:
        p.close()
        if a is not None:
            a.close()


def load_frame(locator: FrameLocator) -> Frame:
    """:func:`~granograph.io.read_frame` of a PeGS frame: its rows read from their byte offsets in both tables.

    Parameters
    ----------
    locator : FrameLocator
        From :func:`locate_frames`.

    Returns
    -------
    Frame
        ``packing`` and ``network`` equal to ``read_pegs(path, contacts,
        scale, frame=timestep, rtol, mu)`` (``frame`` not given for a
        particle table without frame column), bit for bit, metadata included.

    Raises
    ------
    FormatError
        The frame is damaged (a row cut short or garbled, a number that
        does not convert: the file and line are named), or the files
        changed since they were indexed.
    """
    opts = dict(locator.options)
    if not locator.where:  # no offset known: index to it
        only = slice(locator.index, locator.index + 1, 1)
        for loc in locate_frames(locator.path, locator.contacts, only, (None, None), opts):
            if loc.damage:
                raise FormatError(loc.damage, locator.path)
            if loc.timestep == locator.timestep:
                return load_frame(loc)
        raise FormatError(f"frame {locator.index} is not in the file any more (it changed since it was indexed)",
                          locator.path)
    _check_options(opts["scale"], opts["rtol"], opts["mu"], locator.contacts)
    p = _Table(locator.path, _PARTICLES, locator.where[:3])
    try:
        prun = _read_run(p, locator.where[:3], None if p.fcol is None else locator.timestep, locator)
        f, a, lines, frame = _run_arrays(p, prun, None if p.fcol is None else prun.value)
        pk, edge = _packing(f, a, lines, prun.line, frame, opts["scale"])
    finally:
        p.close()
    if locator.contacts is None:
        return Frame(locator.index, locator.timestep, pk, None, locator)
    at = locator.where[3:]
    g = _Table(locator.contacts, _ADJACENCY, None if at == _NO_ROWS else at)
    try:
        if at == _NO_ROWS:
            f, a, lines, first = TextFile.window(g.path, [], 1), _no_rows(_ADJACENCY, g.col), np.zeros(0, int), 1
        else:
            arun = _read_run(g, at, frame if p.fcol is not None and g.fcol is not None else None, locator)
            f, a, lines, _ = _run_arrays(g, arun, frame)
            first = arun.line
    finally:
        g.close()
    net = _network(f, a, lines, first, pk, edge, opts["rtol"], opts["mu"])
    return Frame(locator.index, locator.timestep, pk, net, locator)


def _run_arrays(table: _Table, run: _Run, frame):
    """(window, columns, lines, frame) of the rows of ``run``, converted as read_pegs converts a whole table's."""
    f = TextFile.window(table.path, run.lines, run.line)
    rows = f.split_rows(run.line, run.n, len(table.names), table.spec.what, table.sep)
    a = _arrays(f, table.spec, table.col, rows, run.line)
    a, lines, frame = _select_frame(f, a, run.line + np.arange(run.n), frame, run.line, table.spec.what)
    return f, a, lines, frame


def _read_run(table: _Table, at, value, locator) -> _Run:
    """The rows of the frame at ``at`` (frame number ``value``; None: not checked); FormatError for damage."""
    run = table.next_run(keep=True)
    if run is None or run.line != at[2] or (value is not None and run.value != value):
        raise FormatError(f"frame {locator.index} is not at its place any more (the file changed since it was "
                          "indexed)", table.path, at[2])
    if run.damage is not None:
        raise run.damage
    return run
