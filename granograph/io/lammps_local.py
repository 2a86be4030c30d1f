"""LAMMPS ``dump local`` files of contact forces, matched to a per-atom dump.

The usual input makes them with::

    compute pa all property/local patom1 patom2
    compute pl all pair/local dist eng force fx fy
    dump    dl all local 1 contacts.dump index c_pa[1] c_pa[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4] c_pl[5]

Conventions (LAMMPS documentation of ``compute pair/local``): ``(fx, fy)``
is the force ON atom ``patom1`` (i) DUE TO atom ``patom2`` (j). granograph's
``f_ij`` is the force that i exerts on j, so ``f_ij = -(fx, fy)``; for a
repulsive contact it points along ``b_ij = x_j - x_i``. Branch vectors are
recomputed from the positions with the minimum image; ``dx dy`` columns are
never used (their sign changed between LAMMPS versions).

Column roles and how they are found:

=========  ==================================================================
role       header names (case-insensitive), else found by value
=========  ==================================================================
``i, j``   ``patom1 patom2`` (also ``id1 id2``, ``atom1 atom2``, ``i j``);
           else the first two integer-valued columns after ``index``
``fx fy``  ``fx fy``; else the one pair of columns parallel to the branch
           vectors (frictionless data only)
``ftx fty``  optional tangential (shear) force on i due to j, added to
           ``fx fy`` (``ftx fty``, ``fsx fsy``, ``shear_x shear_y``)
``eng``    ``eng``; else the column equal to the pair energy of the
           packing's recorded potential
``dist``   ``dist``; else the column equal to ``|x_j - x_i|``
=========  ==================================================================

(``force``, the magnitude, is recognised too.) Anonymous compute columns
(``c_pl[4]``) of frictional runs cannot be recognised by value: when roles
are found by value and two or more columns are left unexplained (they could
be a tangential force), the reader refuses; name the roles with
``columns={"fx": "c_pl[4]", ...}`` (CLI ``--columns fx=c_pl[4],fy=c_pl[5]``).
Rows whose force is exactly zero (pairs inside the cutoff but not touching)
are dropped.
"""
from __future__ import annotations

import math
import os
import warnings

import numpy as np

from ..contacts import ContactNetwork
from ..errors import PrecisionWarning, ValidationError
from ..packing import Packing
from ..potentials import pair_energy
from ._ids import indices_of
from ._lammps import choose_frame, frame_box, scan_frames
from ._text import TextFile, is_integer, significant_digits, write_lines

__all__ = ["read_lammps_local", "write_lammps_local", "parse_columns"]

_ROLES = {
    "i": ("patom1", "id1", "atom1", "i"), "j": ("patom2", "id2", "atom2", "j"),
    "fx": ("fx",), "fy": ("fy",),
    "ftx": ("ftx", "fsx", "shear_x", "fs_x"), "fty": ("fty", "fsy", "shear_y", "fs_y"),
    "eng": ("eng",), "dist": ("dist",), "force": ("force",), "index": ("index",),
}
_REL = 1e-8


def parse_columns(text) -> dict[str, str]:
    """A role -> header-name map from ``"fx=c_pl[4],fy=c_pl[5]"`` (or a mapping, checked)."""
    if isinstance(text, dict):
        items = list(text.items())
    else:
        items = []
        for part in str(text).split(","):
            if not part.strip():
                continue
            if "=" not in part:
                raise ValidationError(f"columns: expected ROLE=NAME, got {part.strip()!r}")
            items.append(tuple(s.strip() for s in part.split("=", 1)))
    out = {}
    for role, name in items:
        if role not in _ROLES:
            raise ValidationError(f"columns: unknown role {role!r}; roles are {sorted(_ROLES)}")
        out[role] = str(name)
    return out


def read_lammps_local(path, packing: Packing, columns=None, frame: int | None = None,
                      timestep: int | None = None, mu: float | None = None) -> ContactNetwork:
    """Contact forces of a ``dump local`` file, on a packing read from the per-atom dump.

    Parameters
    ----------
    path : path-like
    packing : Packing
        The grains (ids from its metadata, 1..N by default). Its recorded
        potential, if any, becomes the network's potential (for the energy).
    columns : mapping or str, optional
        Role -> header name, for anonymous columns (see the module notes).
    frame, timestep : int, optional
        Which frame. Default: the one at the packing's timestep
        (``metadata["source"]["timestep"]``) when known, else the last.
    mu : float, optional
        Friction coefficient of the run (the ``pair_style granular`` or
        ``gran/*`` setting; the dump does not hold it): sets the network's
        ``mu``, so mobilised contacts count in ``jammed``.

    Returns
    -------
    ContactNetwork
        ``forces[c] = f_ij`` (i on j, DESIGN §3), shifts from the minimum
        image, frictional when any tangential part is present. The sum of
        the ``eng`` column, when there is one, is ``metadata["energy"]``.

    Raises
    ------
    FormatError
        Bad file, ids that are not grains of the packing, a pair listed twice
        with different forces, columns that cannot be identified.
    """
    f = TextFile(path)
    override = parse_columns(columns) if columns else {}
    frames = scan_frames(f, "ENTRIES")
    if frame is None and timestep is None:
        timestep = (packing.metadata.get("source") or {}).get("timestep")
        if timestep is not None and not any(fr.timestep == timestep for fr in frames):
            raise f.error(f"no frame at the per-atom dump's timestep {timestep} "
                          f"(this file has {[fr.timestep for fr in frames][:10]})", 1)
    fr = choose_frame(f, frames, frame, timestep)
    return frame_network(f, fr, packing, override=override, mu=mu)


def frame_network(f: TextFile, fr, packing: Packing, *, override=None, mu: float | None = None) -> ContactNetwork:
    """The ContactNetwork of one scanned frame ``fr`` of the dump local ``f`` (a whole file or a window).

    ``override`` is a checked role -> header map (:func:`parse_columns`).
    Raises FormatError as :func:`read_lammps_local`.
    """
    override = override or {}
    box = frame_box(f, fr)
    pk_box = packing.box
    if (box.periodic != pk_box.periodic or abs(box.lx - pk_box.lx) > 1e-12 * pk_box.lx
            or abs(box.ly - pk_box.ly) > 1e-12 * pk_box.ly):
        raise f.error(f"box {box.lx} x {box.ly} (periodic {box.periodic}) differs from the packing's "
                      f"{pk_box.lx} x {pk_box.ly} (periodic {pk_box.periodic})", fr.box_line)
    names = fr.columns
    if not names:
        raise f.error("ITEM: ENTRIES without column names", fr.header_line)
    col = f.pick_columns(names, _ROLES, fr.header_line, override=override)
    rows = f.split_rows(fr.first, fr.n, len(names), "entry")
    how = "header" if ("fx" in col and "fy" in col) else "values"
    if "i" not in col or "j" not in col:
        col.update(_id_columns(f, fr, names, rows, col))
    ai, aj = f.table(rows, fr.first, [col["i"], col["j"]], [names[col["i"]], names[col["j"]]], [True, True])
    gi = indices_of(f, packing, ai, fr.first, "atom id")
    gj = indices_of(f, packing, aj, fr.first, "atom id")
    same = np.flatnonzero(gi == gj)
    if same.size:
        raise f.error(f"atom {int(ai[same[0]])} is paired with itself", fr.first + int(same[0]))
    b, _ = packing.box.minimum_image(packing.positions[gj] - packing.positions[gi])
    r = np.hypot(b[:, 0], b[:, 1])
    tol = _tolerances(rows, packing)
    by_value = {}  # the unnamed columns as floats, converted once for the searches below
    if not {"fx", "fy", "dist", "eng"} <= set(col):
        by_value = _float_columns(rows, _anonymous(names, col))
    if "fx" not in col or "fy" not in col:
        col.update(_force_columns(f, fr, by_value, b, r, tol))
    if "dist" not in col or "eng" not in col:
        col.update(_scalar_columns(_unclaimed(by_value, col), col, packing, gi, gj, r, tol))
    if how == "values":
        # found by value: a leftover column pair could be a tangential force we would silently drop
        left = [names[c] for c in _anonymous(names, col)]
        if len(left) >= 2:
            raise f.error(f"columns {left} are not recognised (tangential forces?): name the roles, e.g. "
                          "columns fx=NAME,fy=NAME,ftx=NAME,fty=NAME", fr.header_line)
    roles = [k for k in ("fx", "fy", "ftx", "fty", "eng", "dist") if k in col]
    vals = dict(zip(roles, f.table(rows, fr.first, [col[k] for k in roles], [names[col[k]] for k in roles],
                                   nan=[k in _FORCE_ROLES for k in roles])))
    f_on_i = np.stack([vals["fx"], vals["fy"]], axis=1)
    if "ftx" in vals and "fty" in vals:
        f_on_i = f_on_i + np.stack([vals["ftx"], vals["fty"]], axis=1)
    n_nan = _touching_nan_rows(f, fr, f_on_i, vals, r, packing.radii[gi] + packing.radii[gj], tol,
                               {role: names[c] for role, c in col.items()})
    if "dist" in vals:
        bad = np.flatnonzero(np.abs(vals["dist"] - r) > tol[0] * r + 2.0 * tol[1])
        if bad.size:
            k = int(bad[0])
            raise f.error(f"dist {float(vals['dist'][k])!r} of atoms {int(ai[k])}, {int(aj[k])} differs from their "
                          f"minimum-image distance {float(r[k])!r} in the per-atom dump (wrong dump or timestep?)",
                          fr.first + k)
    keep = np.flatnonzero(np.any(f_on_i != 0.0, axis=1))
    lines = fr.first + keep
    gi, gj, ai, aj, f_on_i = gi[keep], gj[keep], ai[keep], aj[keep], f_on_i[keep]
    forces = -f_on_i  # f_ij: the force i exerts on j = -(force on i due to j)
    gi, gj, forces, lines = _merge_duplicates(f, gi, gj, forces, lines)
    meta = {"source": {"program": "LAMMPS", "format": "lammps-local", "file": os.path.abspath(f.path),
                       "timestep": fr.timestep, "columns": {k: names[v] for k, v in col.items()},
                       "columns_found_by": how, "dropped_zero_rows": int(fr.n - keep.size - n_nan),
                       "dropped_nan_rows": n_nan}}
    if "eng" in vals:
        meta["energy"] = float(np.sum(vals["eng"][keep]))
    try:
        return ContactNetwork.from_forces(packing, np.stack([gi, gj], axis=1), forces,
                                          potential=packing.potential, metadata=meta, mu=mu)
    except ValueError as exc:
        raise f.error(f"invalid contacts: {exc}", fr.header_line) from None


def _merge_duplicates(f, gi, gj, forces, lines):
    """One row per unordered pair; a repeated pair must carry the same f_ij."""
    lo, hi = np.minimum(gi, gj), np.maximum(gi, gj)
    sign = np.where(gi < gj, 1.0, -1.0)[:, None]
    key = lo * (max(int(hi.max(initial=0)), 0) + 1) + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    rep = np.flatnonzero(ks[1:] == ks[:-1])
    if not rep.size:
        return gi, gj, forces, lines
    fo = (sign * forces)[order]
    for d in rep:
        a, c = fo[d], fo[d + 1]
        if np.max(np.abs(a - c)) > _REL * max(np.max(np.abs(a)), np.max(np.abs(c)), 1e-300):
            raise f.error(f"pair listed twice with different forces (also at line {int(lines[order[d]])})",
                          int(lines[order[d + 1]]))
    drop = np.zeros(gi.shape[0], bool)
    drop[order[rep + 1]] = True
    return gi[~drop], gj[~drop], forces[~drop], lines[~drop]


def _anonymous(names, col):
    taken = set(col.values())
    return [c for c, n in enumerate(names) if c not in taken and n.lower() != "index"]


def _id_columns(f, fr, names, rows, col):
    """The first two integer-valued columns (patom1 patom2 of property/local)."""
    picked = []
    for c in _anonymous(names, col):
        if all(is_integer(r[c]) for r in rows[:200]):
            picked.append(c)
        if len(picked) == 2:
            return {"i": picked[0], "j": picked[1]}
    raise f.error(f"cannot tell which columns hold the atom ids in {names}: name them "
                  "(columns i=NAME,j=NAME) or use patom1/patom2 headers", fr.header_line)


_FORCE_ROLES = ("fx", "fy", "ftx", "fty")


def _touching_nan_rows(f, fr, f_on_i, vals, r, sigma, tol, header) -> int:
    """Set to zero, in place, the NaN forces of pairs that touch at round-off with zero energy; their count.

    LAMMPS's ``pair_style harmonic/cut`` writes ``-nan`` for the force of a
    pair exactly at its cutoff (0 / 0 in ``compute pair/local``): no
    overlap, no force. Such a row (energy 0 when there is an ``eng``
    column, distance equal to the sum of the radii within the file's
    precision) counts as a pair that does not touch, with a
    :class:`~granograph.errors.PrecisionWarning`; any other NaN force is a
    FormatError at its line.
    """
    bad = ~np.all(np.isfinite(f_on_i), axis=1)
    if not bad.any():
        return 0
    ok = bad & (np.abs(r - sigma) <= tol[0] * r + 2.0 * tol[1])
    if "eng" in vals:
        ok &= vals["eng"] == 0.0
    wrong = np.flatnonzero(bad & ~ok)
    if wrong.size:
        k = int(wrong[0])
        role = next(role for role in _FORCE_ROLES if role in vals and not np.isfinite(vals[role][k]))
        raise f.error(f"column {header[role]!r}: expected a finite number, got NaN (not a pair touching at its "
                      f"cutoff with zero energy)", fr.first + k)
    f_on_i[ok] = 0.0
    n = int(np.count_nonzero(ok))
    warnings.warn(f"{f.path}: {n} pair(s) at exactly their contact distance have a NaN force (LAMMPS's 0 / 0 at the "
                  "cutoff, e.g. pair_style harmonic/cut): read as not touching", PrecisionWarning, stacklevel=4)
    return n


def _float_columns(rows, cands):
    out = {}
    for c in cands:
        try:
            v = np.array([r[c] for r in rows], dtype=np.float64)
        except ValueError:
            continue
        if np.all(np.isfinite(v)):
            out[c] = v
    return out


def _tolerances(rows, packing):
    """(relative, absolute) tolerances for comparing file values with values from the positions.

    Full-precision files: 1e-6 relative. Files written with ``%g`` (LAMMPS's default, 6 digits):
    the rounding of the dump local values (relative) and of the per-atom coordinates (absolute).
    """
    # %g strips trailing zeros, so a few short values can show fewer digits than the writer used: at least 6
    digits_file = max(significant_digits(t for row in rows[:200] for t in row), 6)
    rel = max(1e-6, 4.0 * 10.0 ** (1 - digits_file))
    digits_pos = max(int((packing.metadata.get("source") or {}).get("significant_digits") or 17), 6)
    scale = float(np.max(np.abs(packing.positions)))
    return rel, 10.0 ** (1 - min(digits_pos, 17)) * scale


def _unclaimed(vals, col):
    """The columns of ``vals`` (column -> values) that play no role in ``col`` yet."""
    taken = set(col.values())
    return {c: v for c, v in vals.items() if c not in taken}


def _force_columns(f, fr, vals, b, r, tol):
    """The one adjacent column pair (of ``vals``: column -> values) parallel to the branch vectors, not of length r."""
    keys = sorted(vals)
    hits = []
    for a, c in zip(keys, keys[1:]):
        fx, fy = vals[a], vals[c]
        mag = np.hypot(fx, fy)
        if not np.any(mag > 0):
            continue
        cross = np.abs(fx * b[:, 1] - fy * b[:, 0])
        parallel = np.all(cross <= tol[0] * mag * r + 2.0 * tol[1] * mag + 1e-300)
        is_dx = np.all(np.abs(mag - r) <= tol[0] * r + 2.0 * tol[1])
        if parallel and not is_dx:
            hits.append((a, c))
    if len(hits) != 1:
        why = "none is" if not hits else f"{len(hits)} are"
        raise f.error(f"cannot tell which columns hold fx, fy ({why} parallel to the branch vectors; frictional "
                      f"data are never guessed): name them, e.g. columns fx=NAME,fy=NAME", fr.header_line)
    out = {"fx": hits[0][0], "fy": hits[0][1]}
    mag = np.hypot(vals[hits[0][0]], vals[hits[0][1]])
    for c, v in vals.items():
        if c not in hits[0] and np.all(np.abs(np.abs(v) - mag) <= tol[0] * np.max(mag)):
            out["force"] = c  # the magnitude column of pair/local 'force'
            break
    return out


def _scalar_columns(vals, col, packing, gi, gj, r, tol):
    """``dist`` and ``eng`` recognised by value among the remaining columns ``vals`` (column -> values)."""
    out = {}
    sigma = packing.radii[gi] + packing.radii[gj]
    eng = None
    if packing.potential is not None:
        delta = np.maximum(sigma - r, 0.0)
        eng = pair_energy(delta, sigma, packing.potential)
        eng_slope = float(np.max(delta / np.where(packing.potential == "soft-sphere", sigma * sigma, 1.0),
                                 initial=0.0))  # |dV/dr|
    for c, v in vals.items():
        if "dist" not in col and "dist" not in out and np.all(np.abs(v - r) <= tol[0] * r + 2.0 * tol[1]):
            out["dist"] = c
        elif (eng is not None and "eng" not in col and "eng" not in out and np.any(eng > 0)
              and np.all(np.abs(v - eng) <= tol[0] * np.max(eng) + 2.0 * tol[1] * eng_slope)):
            out["eng"] = c
    return out


def write_lammps_local(network: ContactNetwork, path, timestep: int = 0, append: bool = False) -> None:
    """Write a network's contact forces as a one-frame ``dump local`` (the layout of the input above).

    Columns ``index patom1 patom2 dist eng force fx fy``, 17 digits: ids
    1..N in packing order, ``(fx, fy) = -f_ij`` (the force on ``patom1``
    due to ``patom2``, LAMMPS's sign), ``eng`` the pair energy of the
    network's potential (0 when it has none), the box as
    :func:`~granograph.io.write_lammps_dump` writes it. With ``append``
    the frame is added at the end of ``path``: the dump local of a
    trajectory, written beside ``write_lammps_dump(..., append=True)`` at the same timesteps.
    ``io.read(dump, contacts=path)`` gives the network back (its forces bit for bit).
    """
    net = network
    if not isinstance(net, ContactNetwork):
        raise ValidationError(f"write_lammps_local needs a ContactNetwork, got {type(net).__name__}")
    pk = net.packing
    box = pk.box
    flag = "pp" if box.periodic else "ff"
    (x0, y0), (lx, ly) = box.origin, (box.lx, box.ly)
    r = pk.radii
    sigma = r[net.edges[:, 0]] + r[net.edges[:, 1]]
    eng = (pair_energy(np.maximum(net.overlaps, 0.0), sigma, net.potential) if net.potential
           else np.zeros(len(net.edges)))
    forces = np.asarray(net.forces, np.float64)
    head = ["ITEM: TIMESTEP", str(int(timestep)), "ITEM: NUMBER OF ENTRIES", str(len(net.edges)),
            f"ITEM: BOX BOUNDS {flag} {flag} pp", f"{x0!r} {x0 + lx!r}", f"{y0!r} {y0 + ly!r}", "-0.5 0.5",
            "ITEM: ENTRIES index patom1 patom2 dist eng force fx fy"]
    body = [f"{c + 1} {int(i) + 1} {int(j) + 1} {float(d)!r} {float(e)!r} {float(math.hypot(f[0], f[1]))!r} "
            f"{float(-f[0])!r} {float(-f[1])!r}"
            for c, ((i, j), d, e, f) in enumerate(zip(net.edges, net.distances, eng, forces))]
    write_lines(path, head + body, append=append)
