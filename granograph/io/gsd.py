"""HOOMD-blue GSD files (optional dependency ``gsd``, installed by ``pip install granograph[gsd]``).

A GSD frame stores positions and diameters in float32 (about 7 digits),
relative to a box centred on the origin. Reading a plain HOOMD file gives a
:class:`~granograph.errors.PrecisionWarning`. :func:`write_gsd` also keeps the
float64 originals in log chunks, which :func:`read_gsd` prefers, so a
granograph -> GSD -> granograph round trip is exact:

=====================================  ==========================================
``log/granograph/positions``  (N, 2)    float64 positions as stored
``log/granograph/radii``      (N,)      float64 radii
``log/granograph/box``        (5,)      ``lx, ly, x0, y0, periodic``
``log/granograph/metadata``   (bytes,)  uint8, the JSON metadata
=====================================  ==========================================

The HOOMD fields are ``particles/position`` (z = 0), ``particles/diameter``,
``particles/typeid`` (= species, type names ``"0"``, ``"1"``, ...),
``configuration/box = [lx, ly, 1, 0, 0, 0]`` and ``dimensions = 2``.
"""
from __future__ import annotations

import json
import os
import warnings

import numpy as np

from ..box import Box
from ..errors import FormatError, PrecisionWarning, ValidationError
from ..packing import Packing
from ..potentials import potential_code

__all__ = ["read_gsd", "write_gsd", "GSD_MAGIC"]

#: First 8 bytes of every GSD file.
GSD_MAGIC = (0x65DF65DF65DF65DF).to_bytes(8, "little")
_LOG = "granograph/"


def _gsd_hoomd(path):
    try:
        import gsd.hoomd
    except ImportError:
        raise FormatError("reading and writing GSD files needs the 'gsd' package: pip install granograph[gsd]",
                          path) from None
    return gsd.hoomd


def read_gsd(path, frame: int | None = None, potential: str | None = None) -> Packing:
    """Read one frame (default: the last) of a HOOMD GSD file.

    Parameters
    ----------
    path : path-like
    frame : int, optional
        Python index of the frame; default -1.
    potential : str, optional
        Pair potential to record.

    Returns
    -------
    Packing
        From the float64 log chunks when granograph wrote the file, else from
        the float32 particle data (positions in HOOMD's centred frame, box
        origin ``(-lx/2, -ly/2)``, periodic).

    Raises
    ------
    FormatError
        Not a GSD file, truncated, no particles, bad frame, no ``gsd`` package.

    Warns
    -----
    PrecisionWarning
        When positions come from float32 data.
    """
    path = os.fspath(path)
    if potential is not None:
        potential_code(potential)
    hoomd = _gsd_hoomd(path)
    idx = -1 if frame is None else int(frame)
    try:
        with hoomd.open(path, mode="r") as traj:
            nfr = len(traj)
            if nfr == 0:
                raise FormatError("no frame in the GSD file", path)
            if not -nfr <= idx < nfr:
                raise FormatError(f"frame {idx} asked for, the file has {nfr} frame(s)", path)
            fr = traj[idx]
            n = int(fr.particles.N)
            pos32 = np.asarray(fr.particles.position, dtype=np.float64).reshape(-1, 3)
            diam = fr.particles.diameter
            diam = None if diam is None else np.asarray(diam, dtype=np.float64).reshape(-1)
            typeid = np.asarray(fr.particles.typeid, dtype=np.int64).reshape(-1)
            box = np.asarray(fr.configuration.box, dtype=np.float64).reshape(-1)
            log = {k[len(_LOG):]: np.asarray(v) for k, v in (fr.log or {}).items() if k.startswith(_LOG)}
    except FormatError:
        raise
    except Exception as exc:  # gsd raises RuntimeError, OSError, ValueError, KeyError ... on bad files
        raise FormatError(f"unreadable GSD file ({type(exc).__name__}: {exc})", path) from None
    where = f"frame {idx % nfr}"
    if n == 0:
        raise FormatError(f"{where}: no particles", path)
    if pos32.shape != (n, 3) or typeid.shape != (n,) or (diam is not None and diam.shape != (n,)):
        raise FormatError(f"{where}: particle arrays do not have N = {n} rows", path)
    if box.shape != (6,) or not np.all(np.isfinite(box)):
        raise FormatError(f"{where}: configuration/box must be 6 finite numbers, got {box.tolist()}", path)
    if np.any(box[3:] != 0.0):
        raise FormatError(f"{where}: tilted box (xy xz yz = {box[3:].tolist()}): only orthogonal boxes are supported",
                          path)
    exact = _from_log(log, n, box, pos32)
    if exact is not None:
        pos, radii, gbox, meta = exact
    else:
        if diam is None or not np.all(np.isfinite(diam) & (diam > 0)):
            raise FormatError(f"{where}: particles/diameter must be finite and > 0", path)
        if not np.all(np.isfinite(pos32[:, :2])):
            raise FormatError(f"{where}: non-finite positions", path)
        warnings.warn(f"{path}: GSD stores float32 positions and diameters (about 7 significant digits)",
                      PrecisionWarning, stacklevel=2)
        try:
            gbox = Box(box[0], box[1], True, (-box[0] / 2, -box[1] / 2))
        except ValueError as exc:
            raise FormatError(f"{where}: {exc}", path) from None
        pos, radii = pos32[:, :2], diam / 2
        meta = {"source": {"program": "HOOMD-blue", "format": "gsd", "file": os.path.abspath(path),
                           "frame": idx % nfr, "n_frames": nfr, "precision": "float32"}}
    if potential is not None:
        meta["potential"] = potential
    if np.any(typeid < 0):
        raise FormatError(f"{where}: negative typeid", path)
    try:
        return Packing(pos, radii, gbox, typeid, meta)
    except ValueError as exc:
        raise FormatError(f"{where}: invalid packing: {exc}", path) from None


def _from_log(log, n, box, pos32):
    """Float64 data from granograph's log chunks, when present and consistent with the float32 frame."""
    need = ("positions", "radii", "box", "metadata")
    if not all(k in log for k in need):
        return None
    pos = np.asarray(log["positions"], dtype=np.float64)
    radii = np.asarray(log["radii"], dtype=np.float64)
    b = np.asarray(log["box"], dtype=np.float64).reshape(-1)
    if pos.shape != (n, 2) or radii.shape != (n,) or b.shape != (5,) or not np.all(np.isfinite(b)):
        return None
    try:
        gbox = Box(b[0], b[1], bool(b[4]), (b[2], b[3]))
        meta = json.loads(np.asarray(log["metadata"], dtype=np.uint8).tobytes().decode("utf-8"))
    except (ValueError, UnicodeDecodeError):
        return None
    if not isinstance(meta, dict) or abs(gbox.lx - box[0]) > 1e-6 * gbox.lx or abs(gbox.ly - box[1]) > 1e-6 * gbox.ly:
        return None
    # the float64 copy must describe the same grains as the float32 frame (another tool may have moved them)
    if not np.all(np.isfinite(pos)):
        return None
    d = _hoomd_positions(pos, gbox)[:, :2] - pos32[:, :2]
    d -= np.rint(d / gbox.lengths) * gbox.lengths
    if np.max(np.abs(d), initial=0.0) > 1e-5 * max(gbox.lx, gbox.ly):
        return None
    return pos, radii, gbox, meta


def _hoomd_positions(pos, box: Box) -> np.ndarray:
    """Positions in HOOMD's frame (box centred on 0), (N, 3)."""
    c = box.wrap(pos) - np.asarray(box.origin) - box.lengths / 2
    return np.concatenate([c, np.zeros((c.shape[0], 1))], axis=1)


def write_gsd(packing: Packing, path) -> None:
    """Write a packing as a one-frame HOOMD GSD file (with float64 log chunks, see the module notes).

    An open box is written as HOOMD's periodic box of the same size (HOOMD
    has no open boxes); the log chunk keeps ``periodic = 0``.
    """
    path = os.fspath(path)
    hoomd = _gsd_hoomd(path)
    pk = packing
    if np.any(pk.species < 0):
        raise ValidationError("GSD type ids are the species: species must be >= 0")
    fr = hoomd.Frame()
    fr.particles.N = pk.n
    fr.particles.position = _hoomd_positions(pk.positions, pk.box).astype(np.float32)
    fr.particles.diameter = (2.0 * pk.radii).astype(np.float32)
    fr.particles.typeid = pk.species.astype(np.uint32)
    fr.particles.types = [str(t) for t in range(int(pk.species.max()) + 1)]
    fr.configuration.box = [pk.box.lx, pk.box.ly, 1.0, 0.0, 0.0, 0.0]
    fr.configuration.dimensions = 2
    b = pk.box
    fr.log[_LOG + "positions"] = np.ascontiguousarray(pk.positions, dtype=np.float64)
    fr.log[_LOG + "radii"] = np.ascontiguousarray(pk.radii, dtype=np.float64)
    fr.log[_LOG + "box"] = np.array([b.lx, b.ly, b.origin[0], b.origin[1], float(b.periodic)])
    fr.log[_LOG + "metadata"] = np.frombuffer(json.dumps(pk.metadata_dict()).encode("utf-8"), dtype=np.uint8).copy()
    with hoomd.open(path, mode="w") as traj:
        traj.append(fr)
