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
"""
from __future__ import annotations

import math
import os

import numpy as np

from ..box import Box
from ..contacts import ContactNetwork
from ..errors import ValidationError
from ..packing import Packing
from ._ids import ids_metadata, indices_of
from ._text import TextFile, integer_option, is_number

__all__ = ["read_pegs", "WALL"]

#: Id of a wall in the adjacency list.
WALL = -1
_EDGE_ANGLE = {1: 0.0, -1: math.pi, 2: math.pi / 2, -2: -math.pi / 2}
_P_ROLES = {"frame": ("frame",), "id": ("id",), "x": ("x",), "y": ("y",), "r": ("r", "radius"), "edge": ("edge",)}
_A_ROLES = {"frame": ("frame",), "id1": ("id1", "i"), "id2": ("id2", "j"),
            "ft": ("tangential", "ft", "ftan", "f_t"), "fn": ("normal", "fn", "fnorm", "f_n"),
            "beta": ("beta", "angle", "contact_angle")}
_P_LAYOUT = {4: ["x", "y", "r", "edge"], 6: ["frame", "id", "x", "y", "r", "edge"]}
_A_LAYOUT = {5: ["frame", "id1", "id2", "ft", "fn"], 6: ["frame", "id1", "id2", "ft", "fn", "beta"]}


def _table(f: TextFile, roles, layouts, required, what, particles=False):
    """(column roles, token rows, first row line) of a headerless or headed table.

    ``particles``: this is the particle table, so a headed adjacency list given instead is named as such.
    """
    body = [k for k in range(1, len(f) + 1) if f.lines[k - 1].strip()]
    if not body:
        raise f.error(f"empty {what} table", 1)
    k0 = body[0]
    head = f.lines[k0 - 1]
    sep = "," if "," in head else None
    tokens = [t.strip() for t in (head.split(",") if sep else head.split())]
    if all(is_number(t) for t in tokens):
        names = layouts.get(len(tokens))
        if names is None:
            raise f.error(f"{what} table: expected {' or '.join(map(str, sorted(layouts)))} columns "
                          f"(or a header line), got {len(tokens)}", k0)
        first = k0
    else:
        names = tokens
        first = k0 + 1
        if first > len(f) or not any(f.lines[k - 1].strip() for k in range(first, len(f) + 1)):
            raise f.error(f"no {what} rows after the header", k0)
    rows_at = [k for k in range(first, len(f) + 1) if f.lines[k - 1].strip()]
    f.check_contiguous(rows_at, f"blank line inside the {what} table")
    if particles and first > k0 and {"id1", "id2"} <= {n.lower() for n in names}:
        raise f.error("this is an adjacency list (id1, id2): read the particle table and give this file as its "
                      "contacts (contacts=, --contacts)", k0)
    col = f.pick_columns(names, roles, max(first - 1, 1), required=required)
    rows = f.split_rows(rows_at[0], len(rows_at), len(names), what, sep)
    return col, names, rows, rows_at[0]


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
    """
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise ValidationError(f"scale must be a finite number > 0, got {scale!r}")
    if not (isinstance(rtol, (int, float)) and rtol >= 0):
        raise ValidationError(f"rtol must be >= 0, got {rtol!r}")
    frame = integer_option(frame, "frame")
    if mu is not None and contacts is None:
        raise ValidationError("mu is the friction of the contact forces: give the adjacency list (contacts) too")
    f = TextFile(path)
    col, names, rows, first = _table(f, _P_ROLES, _P_LAYOUT, ("x", "y", "r"), "particle", particles=True)
    roles = [r for r in ("x", "y", "r", "edge", "id", "frame") if r in col]
    a = dict(zip(roles, f.table(rows, first, [col[r] for r in roles], roles,
                                [r in ("edge", "id", "frame") for r in roles])))
    a, lines, frame = _select_frame(f, a, first + np.arange(len(rows)), frame, first, "particle")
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
    if contacts is None:
        return pk
    return _read_adjacency(contacts, pk, edge, frame, rtol, mu)


def _select_frame(f, a, lines, frame, first, what):
    """Rows of one frame: ``frame``, else the only one; (columns, lines, frame)."""
    if "frame" not in a:
        return a, lines, frame
    frames = np.unique(a["frame"])
    want = frame if frame is not None else (int(frames[0]) if frames.size == 1 else None)
    if want is None:
        raise f.error(f"the {what} table holds frames {frames[:10].tolist()}: choose one (frame)", first)
    pick = np.flatnonzero(a["frame"] == want)
    if not pick.size:
        raise f.error(f"no {what} row of frame {want} (frames {frames[:10].tolist()})", first)
    return {k: v[pick] for k, v in a.items()}, lines[pick], int(want)


def _read_adjacency(path, pk: Packing, edge, frame, rtol, mu) -> ContactNetwork:
    f = TextFile(path)
    col, names, rows, first = _table(f, _A_ROLES, _A_LAYOUT, ("id1", "id2", "ft", "fn"), "adjacency")
    roles = [r for r in ("id1", "id2", "ft", "fn", "beta", "frame") if r in col]
    a = dict(zip(roles, f.table(rows, first, [col[r] for r in roles], roles,
                                [r in ("id1", "id2", "frame") for r in roles])))
    a, lines, _ = _select_frame(f, a, first + np.arange(len(rows)), frame, first, "adjacency")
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
