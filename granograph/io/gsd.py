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
``configuration/box = [lx, ly, 1, 0, 0, 0]`` (an open packing: a box that holds every
grain) and ``dimensions = 2``.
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
from ._text import integer_option, read_bytes, warn_double_double_output

__all__ = ["read_gsd", "write_gsd", "check_layout", "GSD_MAGIC"]

#: First 8 bytes of every GSD file.
GSD_MAGIC = (0x65DF65DF65DF65DF).to_bytes(8, "little")
_LOG = "granograph/"
_HEADER_BYTES = 256
_INDEX_DTYPE = np.dtype([("frame", "<u8"), ("N", "<u8"), ("location", "<i8"), ("M", "<u4"), ("id", "<u2"),
                         ("type", "u1"), ("flags", "u1")])
#: bytes per element of each gsd_type code (0 and codes above 11 are invalid)
_TYPE_SIZES = np.array([0, 1, 2, 4, 8, 1, 2, 4, 8, 4, 8, 1, 0], dtype=np.int64)


def _gsd_fl(path):
    try:
        import gsd.fl
    except ImportError:
        raise FormatError("reading and writing GSD files needs the 'gsd' package: pip install granograph[gsd]",
                          path) from None
    return gsd.fl


def check_layout(path) -> int:
    """Check the header and chunk index of a GSD file before the ``gsd`` library reads it.

    A damaged file can hold chunk sizes that overflow the library's own
    checks and make it allocate terabytes; here every index entry must lie
    inside the file (exact integer arithmetic).

    Returns
    -------
    int
        The number of used index entries.

    Raises
    ------
    FormatError
        Not a GSD file, truncated, or a header / index entry pointing outside the file.
    """
    raw = read_bytes(path, _HEADER_BYTES)
    if len(raw) < _HEADER_BYTES or not raw.startswith(GSD_MAGIC):
        raise FormatError("not a GSD file (bad magic number or shorter than the GSD header)", path)
    size = os.path.getsize(path)
    index_at, n_index, names_at, n_names = (int(v) for v in np.frombuffer(raw, "<u8", 4, 8))
    if index_at + 32 * n_index > size or names_at + 64 * n_names > size or n_index == 0:
        raise FormatError("damaged GSD file: the chunk index or the name list lies outside the file", path)
    with open(path, "rb") as fh:
        fh.seek(index_at)
        index = np.frombuffer(fh.read(32 * n_index), dtype=_INDEX_DTYPE)
    used = index[index["location"] != 0]
    itemsize = _TYPE_SIZES[np.minimum(used["type"], _TYPE_SIZES.size - 1)]
    if used.size and np.any(itemsize == 0):
        raise FormatError("damaged GSD file: a chunk of unknown data type", path)
    for entry, k in zip(used.tolist(), itemsize.tolist()):
        frame, rows, location, cols = entry[0], entry[1], entry[2], entry[3]
        if location < 0 or location + rows * cols * k > size or frame >= n_index:
            raise FormatError(f"damaged GSD file: a chunk of frame {frame} lies outside the file", path)
    return int(used.size)


def _gsd_hoomd(path):
    _gsd_fl(path)
    import gsd.hoomd

    return gsd.hoomd


def _chunk(fl, idx, name):
    """Chunk ``name`` of frame ``idx``, else of frame 0 (the HOOMD schema's default), else None."""
    for k in (idx, 0):
        if fl.chunk_exists(frame=k, name=name):
            return np.asarray(fl.read_chunk(frame=k, name=name))
    return None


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
        origin ``(-lx/2, -ly/2)``, periodic). A chunk missing from the frame
        is taken from frame 0, as HOOMD does; diameters default to 1.

    Raises
    ------
    FormatError
        Not a GSD file, truncated or damaged, no particles, arrays of the
        wrong size, non-finite values, a tilted box, a bad frame, no ``gsd``
        package.

    Warns
    -----
    PrecisionWarning
        When positions come from float32 data.

    Examples
    --------
    >>> import granograph as gg, os, tempfile
    >>> pk = gg.Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], gg.Box(4.0, 4.0))
    >>> p = os.path.join(tempfile.mkdtemp(), "a.gsd")
    >>> gg.io.write_gsd(pk, p)
    >>> gg.io.read_gsd(p) == pk      # exact, from the float64 log chunks
    True
    """
    path = os.fspath(path)
    if potential is not None:
        potential_code(potential)
    fl_mod = _gsd_fl(path)
    check_layout(path)
    frame = integer_option(frame, "frame")
    idx = -1 if frame is None else frame
    try:
        with fl_mod.open(path, mode="r") as fl:
            nfr = int(fl.nframes)
            if nfr == 0:
                raise FormatError("no frame in the GSD file", path)
            if not -nfr <= idx < nfr:
                raise FormatError(f"frame {idx} asked for, the file has {nfr} frame(s)", path)
            idx %= nfr
            got = {name: _chunk(fl, idx, name) for name in
                   ("particles/N", "particles/position", "particles/diameter", "particles/typeid",
                    "configuration/box")}
            log = {name[len("log/" + _LOG):]: _chunk(fl, idx, name)
                   for name in fl.find_matching_chunk_names("log/" + _LOG)}
    except FormatError:
        raise
    except Exception as exc:  # gsd raises RuntimeError, OSError, ValueError, KeyError ... on bad files
        raise FormatError(f"unreadable GSD file ({type(exc).__name__}: {exc})", path) from None
    where = f"frame {idx}"
    n_arr = got["particles/N"]
    if n_arr is None or n_arr.size != 1 or n_arr.dtype.kind not in "iu":
        raise FormatError(f"{where}: no particles/N", path)
    n = int(n_arr.reshape(-1)[0])
    if n == 0:
        raise FormatError(f"{where}: no particles", path)
    pos32 = got["particles/position"]
    if pos32 is None or pos32.shape != (n, 3):
        raise FormatError(f"{where}: particles/position must have shape ({n}, 3), got "
                          f"{None if pos32 is None else pos32.shape}", path)
    pos32 = pos32.astype(np.float64)
    if not np.all(np.isfinite(pos32[:, :2])):
        raise FormatError(f"{where}: non-finite positions", path)
    diam = got["particles/diameter"]
    diam = np.ones(n) if diam is None else diam.astype(np.float64).reshape(-1)
    typeid = got["particles/typeid"]
    if typeid is not None and typeid.dtype.kind not in "iu":
        raise FormatError(f"{where}: particles/typeid must be integers, got {typeid.dtype}", path)
    typeid = np.zeros(n, np.int64) if typeid is None else typeid.astype(np.int64).reshape(-1)
    if diam.shape != (n,) or typeid.shape != (n,):
        raise FormatError(f"{where}: particle arrays do not have N = {n} rows", path)
    box = got["configuration/box"]
    box = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]) if box is None else box.astype(np.float64).reshape(-1)
    if box.shape != (6,) or not np.all(np.isfinite(box)):
        raise FormatError(f"{where}: configuration/box must be 6 finite numbers, got {box.tolist()}", path)
    if np.any(box[3:] != 0.0):
        raise FormatError(f"{where}: tilted box (xy xz yz = {box[3:].tolist()}): only orthogonal boxes are supported",
                          path)
    if np.any(typeid < 0):
        raise FormatError(f"{where}: negative typeid", path)
    exact = _from_log(log, n, box, pos32)
    if exact is not None:
        pos, radii, gbox, meta = exact
    else:
        if not np.all(np.isfinite(diam) & (diam > 0)):
            raise FormatError(f"{where}: particles/diameter must be finite and > 0", path)
        warnings.warn(f"{path}: GSD stores float32 positions and diameters (about 7 significant digits)",
                      PrecisionWarning, stacklevel=2)
        try:
            gbox = Box(box[0], box[1], True, (-box[0] / 2, -box[1] / 2))
        except ValueError as exc:
            raise FormatError(f"{where}: {exc}", path) from None
        pos, radii = pos32[:, :2], diam / 2
        meta = {"source": {"program": "HOOMD-blue", "format": "gsd", "file": os.path.abspath(path),
                           "frame": idx, "n_frames": nfr, "precision": "float32"}}
    if potential is not None:
        meta["potential"] = potential
    try:
        return Packing(pos, radii, gbox, typeid, meta)
    except ValueError as exc:
        raise FormatError(f"{where}: invalid packing: {exc}", path) from None


def _from_log(log, n, box, pos32):
    """Float64 data from granograph's log chunks, when present and consistent with the float32 frame."""
    kinds = {"positions": np.float64, "radii": np.float64, "box": np.float64, "metadata": np.uint8}
    if not all(log.get(k) is not None and log[k].dtype == t for k, t in kinds.items()):
        return None  # not what granograph writes: damaged, or another program's chunks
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
    if not isinstance(meta, dict) or not np.all(np.isfinite(pos)) or not np.all(np.isfinite(radii)):
        return None
    # the float64 copy must describe the same grains as the float32 frame (another tool may have moved them)
    expect, lengths = _hoomd_frame(pos, radii, gbox)
    if np.any(np.abs(lengths - box[:2]) > 1e-6 * lengths):
        return None
    d = expect[:, :2] - pos32[:, :2]
    d -= np.rint(d / lengths) * lengths
    # float32 keeps about 7 digits of each coordinate
    if np.any(np.abs(d) > 1e-6 * (np.abs(pos32[:, :2]) + lengths)):
        return None
    return pos, radii, gbox, meta


def _hoomd_frame(pos, radii, box: Box) -> tuple[np.ndarray, np.ndarray]:
    """Positions in HOOMD's frame (N, 3) and HOOMD's box sides (2,).

    Periodic: the box itself, centred on 0, positions wrapped into it. Open (HOOMD has no open
    boxes): the smallest box centred on the frame's centre that holds the frame and every grain.
    """
    L = box.lengths
    o = np.asarray(box.origin)
    if box.periodic:
        c = box.wrap(pos) - o - L / 2
    else:
        centre = o + L / 2
        reach = np.max(np.abs(pos - centre) + radii[:, None], axis=0)
        L = np.maximum(L, 2.0 * reach)
        c = pos - centre
    return np.concatenate([c, np.zeros((c.shape[0], 1))], axis=1), L


def write_gsd(packing: Packing, path) -> None:
    """Write a packing as a one-frame HOOMD GSD file (with float64 log chunks, see the module notes).

    HOOMD has no open boxes: an open packing gets the smallest HOOMD box,
    centred on the frame's centre, that holds the frame and every grain; the
    log chunk keeps the frame and ``periodic = 0``. A double-double packing
    is written as hi + lo rounded to the nearest double (float64 log chunk),
    with a :class:`~granograph.errors.PrecisionWarning`.

    Raises
    ------
    ValidationError
        Negative species (GSD type ids are unsigned).
    FormatError
        No ``gsd`` package.
    """
    path = os.fspath(path)
    hoomd = _gsd_hoomd(path)
    pk = packing
    warn_double_double_output(pk, path, "GSD")
    if np.any(pk.species < 0):
        raise ValidationError("GSD type ids are the species: species must be >= 0")
    fr = hoomd.Frame()
    fr.particles.N = pk.n
    hpos, hbox = _hoomd_frame(pk.positions, pk.radii, pk.box)
    fr.particles.position = hpos.astype(np.float32)
    fr.particles.diameter = (2.0 * pk.radii).astype(np.float32)
    fr.particles.typeid = pk.species.astype(np.uint32)
    fr.particles.types = [str(t) for t in range(int(pk.species.max()) + 1)]
    fr.configuration.box = [float(hbox[0]), float(hbox[1]), 1.0, 0.0, 0.0, 0.0]
    fr.configuration.dimensions = 2
    b = pk.box
    fr.log[_LOG + "positions"] = np.ascontiguousarray(pk.positions, dtype=np.float64)
    fr.log[_LOG + "radii"] = np.ascontiguousarray(pk.radii, dtype=np.float64)
    fr.log[_LOG + "box"] = np.array([b.lx, b.ly, b.origin[0], b.origin[1], float(b.periodic)])
    fr.log[_LOG + "metadata"] = np.frombuffer(json.dumps(pk.metadata_dict()).encode("utf-8"), dtype=np.uint8).copy()
    with hoomd.open(path, mode="w") as traj:
        traj.append(fr)
