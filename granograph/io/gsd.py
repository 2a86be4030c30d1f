"""HOOMD-blue GSD files (writing needs the optional ``gsd`` package, ``pip install granograph[gsd]``; reading does not).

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
grain), ``configuration/step`` and ``dimensions = 2``.

Trajectories
------------
``write_gsd(..., append=True, step=...)`` adds a frame at the end of a file;
:func:`~granograph.io.iter_frames`, :func:`~granograph.io.index_frames` and
:func:`~granograph.io.read_frame` read the frames one by one (the frame's
timestep is its ``configuration/step``). A GSD file is a 256-byte header, a
chunk index (32 bytes an entry: frame, shape, type, byte location of the
data, sorted by frame), a name list and the data chunks. Files are read here
without the ``gsd`` library, chunk by chunk through that index: the library
refuses a whole file when a chunk lies past its end, while a file cut short
(an interrupted copy, a full disk) loses only the frames whose chunks were
cut. (A writer killed mid-run leaves a sound file: gsd updates the index
after the data, so the frames it had not flushed are just absent.) A frame is
damaged when one of its chunks lies outside the file or has an unknown type,
or when its arrays are missing, of the wrong shape or not finite; the frames
before it stay readable. A header, name list or index that cannot be read
(gsd moves its index to the end of the file as it grows: a cut there loses
the file), or an index out of order, makes the whole file a
:class:`~granograph.errors.FormatError`.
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
from ._text import integer_option, open_bytes, warn_double_double_output
from .frames import Frame, FrameLocator, selected

__all__ = ["read_gsd", "write_gsd", "check_layout", "locate_frames", "load_frame", "GSD_MAGIC"]

#: First 8 bytes of every GSD file.
GSD_MAGIC = (0x65DF65DF65DF65DF).to_bytes(8, "little")
_LOG = "granograph/"
_HEADER_BYTES = 256
_ENTRY_BYTES = 32
_INDEX_DTYPE = np.dtype([("frame", "<u8"), ("N", "<u8"), ("location", "<i8"), ("M", "<u4"), ("id", "<u2"),
                         ("type", "u1"), ("flags", "u1")])
#: numpy type of each gsd_type code (0 is invalid; 11 is GSD_TYPE_CHARACTER, bytes)
_TYPES = (None, "<u1", "<u2", "<u4", "<u8", "<i1", "<i2", "<i4", "<i8", "<f4", "<f8", "<i1")
_CHARACTER = 11
#: index entries read at a time while scanning (128 KiB)
_BLOCK = 4096
_STEP = "configuration/step"
_FRAME_CHUNKS = ("particles/N", "particles/position", "particles/diameter", "particles/typeid", "configuration/box")


def _gsd_fl(path):
    try:
        import gsd.fl
    except ImportError:
        raise FormatError("writing GSD files needs the 'gsd' package: pip install granograph[gsd]", path) from None
    return gsd.fl


def _gsd_hoomd(path):
    _gsd_fl(path)
    import gsd.hoomd

    return gsd.hoomd


class _GSDFile:
    """A GSD file open for reading, chunk by chunk: the header and name list read, the index left on disk.

    The index is searched on disk (it is sorted by frame), so reading a frame
    costs a few small reads whatever the size of the file. Each chunk is
    checked against the file's size before it is read: a chunk past the end
    is an error of that chunk, not of the file.

    Raises
    ------
    FormatError
        From the constructor: not a GSD file, an unsupported version, or a
        header whose index or name list lies outside the file.
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        self._fh = open_bytes(self.path)
        try:
            self._open()
        except BaseException:
            self._fh.close()
            raise
        self._frames = {}  # frame -> {chunk id: entry}, for frame 0 and the last frame asked

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()

    def _error(self, reason):
        return FormatError(reason, self.path)

    def _read(self, at: int, n: int) -> bytes:
        try:
            self._fh.seek(at)
            return self._fh.read(n)
        except OSError as exc:
            raise self._error(f"cannot read: {exc.strerror or exc}") from None

    def _open(self):
        raw = self._read(0, _HEADER_BYTES)
        if len(raw) < _HEADER_BYTES or not raw.startswith(GSD_MAGIC):
            raise self._error("not a GSD file (bad magic number or shorter than the GSD header)")
        self.size = os.fstat(self._fh.fileno()).st_size
        index_at, n_index, names_at, n_names = (int(v) for v in np.frombuffer(raw, "<u8", 4, 8))
        version = int(np.frombuffer(raw, "<u4", 1, 44)[0])
        major, minor = version >> 16, version & 0xFFFF
        if not (1 <= major <= 2 or (major, minor) == (0, 3)):  # the versions the gsd library reads
            raise self._error(f"unsupported GSD file layer version {major}.{minor}")
        if n_index == 0 or index_at < _HEADER_BYTES or index_at + _ENTRY_BYTES * n_index > self.size:
            raise self._error("damaged GSD file: the chunk index lies outside the file")
        if names_at < _HEADER_BYTES or names_at + 64 * n_names > self.size:
            raise self._error("damaged GSD file: the name list lies outside the file")
        self._index_at, self._n_index = index_at, n_index
        self.names = self._read_names(names_at, 64 * n_names, fixed=major < 2)
        self._ids = {}
        for i, name in enumerate(self.names):
            self._ids.setdefault(name, i)
        self.n_entries = self._count_entries()
        self.nframes = int(self._entries(self.n_entries - 1, 1)["frame"][0]) + 1 if self.n_entries else 0

    def _read_names(self, at: int, reserved: int, fixed: bool) -> list[str]:
        """The chunk names: NUL-terminated strings (GSD 1: in 64-byte slots) up to an empty one."""
        names, data, start = [], b"", 0
        while start < reserved:
            end = data.find(b"\0", start)
            if end < 0:
                more = self._read(at + len(data), min(4096, reserved - len(data)))
                if not more:
                    raise self._error("damaged GSD file: the name list does not end in a NUL byte")
                data += more
                continue
            if end == start:
                break
            if fixed and end - start >= 64:
                raise self._error("damaged GSD file: a chunk name fills its 64-byte slot")
            try:
                names.append(data[start:end].decode("utf-8"))
            except UnicodeDecodeError:
                raise self._error("damaged GSD file: a chunk name is not UTF-8 text") from None
            start = start + 64 if fixed else end + 1
        return names

    def _entries(self, first: int, count: int) -> np.ndarray:
        raw = self._read(self._index_at + _ENTRY_BYTES * first, _ENTRY_BYTES * count)
        if len(raw) != _ENTRY_BYTES * count:
            raise self._error("the GSD file is shorter than its chunk index (it changed while being read)")
        return np.frombuffer(raw, _INDEX_DTYPE)

    def _count_entries(self) -> int:
        """The used index entries: those before the first with location 0 (a binary search, as gsd does)."""
        if self._entries(0, 1)["location"][0] == 0:
            return 0
        lo, hi = 0, self._n_index  # entry lo is used; hi is empty or the end
        while hi - lo > 1:
            m = (lo + hi) // 2
            if self._entries(m, 1)["location"][0] != 0:
                lo = m
            else:
                hi = m
        return hi

    def blocks(self):
        """``(first entry, entries)`` over the whole used index, in blocks, checking that it is in order.

        Raises
        ------
        FormatError
            An empty entry among the used ones, a frame number that
            decreases or is not below the index's size (the gsd library's
            rules): the index itself is damaged.
        """
        last = np.uint64(0)
        for first in range(0, self.n_entries, _BLOCK):
            block = self._entries(first, min(_BLOCK, self.n_entries - first))
            frames = block["frame"]
            before = np.concatenate([np.array([last], np.uint64), frames[:-1]])
            bad = (block["location"] == 0) | (frames >= self._n_index) | (frames < before)
            if np.any(bad):
                at = first + int(np.argmax(bad))
                raise self._error(f"damaged GSD file: chunk index entry {at} is out of order or empty")
            last = frames[-1]
            yield first, block

    def frames(self):
        """``(frame, entries)`` for every frame in order, frames without chunks (HOOMD's copies of frame 0) included.

        ``entries`` are the frame's index entries as tuples.
        """
        k, current = 0, []
        for _, block in self.blocks():
            for e in block.tolist():
                while e[0] > k:
                    yield k, current
                    k, current = k + 1, []
                current.append(e)
        if self.nframes:
            yield k, current

    def frame_entries(self, frame: int) -> dict:
        """``{chunk id: entry}`` of one frame, found by a binary search of the index on disk."""
        if frame in self._frames:
            return self._frames[frame]
        lo, hi = 0, self.n_entries  # the first entry of a frame >= `frame` is in [lo, hi]
        while lo < hi:
            m = (lo + hi) // 2
            if int(self._entries(m, 1)["frame"][0]) < frame:
                lo = m + 1
            else:
                hi = m
        found = {}
        while lo < self.n_entries:
            block = self._entries(lo, min(32, self.n_entries - lo)).tolist()
            mine = [e for e in block if e[0] == frame]
            found.update((e[4], e) for e in mine)
            if len(mine) < len(block):
                break
            lo += len(block)
        self._frames = {k: v for k, v in self._frames.items() if k == 0}
        self._frames[frame] = found
        return found

    def entry_damage(self, entry) -> str:
        """Why the chunk of an index entry cannot be read (``""`` if it can): unknown type or name, outside the file."""
        _, rows, location, cols, cid, ctype, _ = entry
        if cid >= len(self.names):
            return f"an index entry names chunk id {cid}, the name list has {len(self.names)} names"
        name = self.names[cid]
        if ctype >= len(_TYPES) or _TYPES[ctype] is None:
            return f"chunk {name} has an unknown data type (code {ctype})"
        nbytes = rows * cols * np.dtype(_TYPES[ctype]).itemsize
        if location < _HEADER_BYTES or location + nbytes > self.size:
            return (f"chunk {name} (bytes {location} to {location + nbytes}) lies outside the file "
                    f"({self.size} bytes): the file is cut short or its index is damaged")
        return ""

    def frame_damage(self, entries) -> str:
        """The first reason one of a frame's entries cannot be read, ``""`` when all can."""
        for e in entries:
            reason = self.entry_damage(e)
            if reason:
                return reason
        return ""

    def read(self, frame: int, name: str):
        """Chunk ``name`` of ``frame`` as gsd.fl reads it ((N, M) array, (N,) when M = 1), or None when absent.

        Raises
        ------
        FormatError
            The chunk cannot be read (see :meth:`entry_damage`).
        """
        cid = self._ids.get(name)
        entry = None if cid is None else self.frame_entries(frame).get(cid)
        if entry is None:
            return None
        reason = self.entry_damage(entry)
        if reason:
            raise self._error(reason)
        _, rows, location, cols, _, ctype, _ = entry
        shape = (cols, rows) if ctype == _CHARACTER else (rows, cols)  # gsd.fl's layout of text chunks
        out = np.empty(shape, _TYPES[ctype])
        if out.nbytes:
            self._fh.seek(location)
            try:
                got = self._fh.readinto(memoryview(out).cast("B"))
            except OSError as exc:
                raise self._error(f"cannot read: {exc.strerror or exc}") from None
            if got != out.nbytes:
                raise self._error(f"chunk {name} is cut short (the file changed while being read)")
        if cols != 1:
            return out
        if ctype == _CHARACTER:
            return out.tobytes().split(b"\0", 1)[0].decode("utf-8", errors="replace")
        return out.reshape(rows)

    def timestep(self, frame: int) -> tuple:
        """``(timestep, damage)`` of a frame: its ``configuration/step``, else frame 0's, else 0.

        ``timestep`` is None when the step cannot be read; ``damage`` says
        why (``""`` otherwise).
        """
        for k in (frame, 0):
            try:
                step = self.read(k, _STEP)
            except FormatError as exc:
                return None, exc.reason if k == frame else f"{exc.reason} (frame 0's, the default of frame {frame})"
            if step is None:
                continue
            step = np.asarray(step)
            if step.size != 1 or step.dtype.kind not in "iu":
                why = f"{_STEP} must be one integer, got {step.dtype} of shape {step.shape}"
                return None, why if k == frame else f"{why} (frame 0's, the default of frame {frame})"
            return int(step.reshape(-1)[0]), ""
        return 0, ""


def check_layout(path) -> int:
    """Check the header, name list and chunk index of a GSD file (the structure of the whole file).

    The chunks themselves are checked one frame at a time when read: a chunk
    that lies outside the file damages its frame only.

    Returns
    -------
    int
        The number of used index entries.

    Raises
    ------
    FormatError
        Not a GSD file, an unsupported version, a header whose index or name
        list lies outside the file, an index out of order.
    """
    with _GSDFile(path) as fl:
        for _ in fl.blocks():
            pass
        return fl.n_entries


def _chunk(fl: _GSDFile, idx: int, name: str, where: str):
    """Chunk ``name`` of frame ``idx``, else of frame 0 (the HOOMD schema's default), else None."""
    for k in (idx, 0):
        try:
            data = fl.read(k, name)
        except FormatError as exc:
            raise FormatError(where + exc.reason + ("" if k == idx else f" (frame 0's, the default of frame {idx})"),
                              fl.path) from None
        if isinstance(data, str) or (data is not None and data.dtype.kind not in "iuf"):
            raise FormatError(f"{where}chunk {name} holds text where numbers belong", fl.path)
        if data is not None:
            return data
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
        Not a GSD file, a damaged header or chunk index, no particles, a
        frame with a chunk outside the file (cut short), arrays of the wrong
        size, non-finite values, a tilted box, a bad frame. A damaged frame
        does not keep the other frames from being read.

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
    frame = integer_option(frame, "frame")
    with _GSDFile(path) as fl:
        for _ in fl.blocks():  # the whole index is checked, as the gsd library does when it opens a file
            pass
        nfr = fl.nframes
        if nfr == 0:
            raise FormatError("no frame in the GSD file", path)
        idx = -1 if frame is None else frame
        if not -nfr <= idx < nfr:
            raise FormatError(f"frame {idx} asked for, the file has {nfr} frame(s)", path)
        idx %= nfr
        return _read_frame(fl, idx, potential, f"frame {idx}: ", stacklevel=3)


def _read_frame(fl: _GSDFile, idx: int, potential, where: str, stacklevel: int) -> Packing:
    """The packing of frame ``idx`` of an open GSD file; ``where`` prefixes every error's reason.

    Raises
    ------
    FormatError
        The frame is damaged (one of its chunks cannot be read, or its arrays are wrong).
    """
    path = fl.path
    reason = fl.frame_damage(fl.frame_entries(idx).values())
    if reason:
        raise FormatError(where + reason, path)
    got = {name: _chunk(fl, idx, name, where) for name in _FRAME_CHUNKS}
    log = {name[len("log/" + _LOG):]: _chunk(fl, idx, name, where)
           for name in fl.names if name.startswith("log/" + _LOG)}
    n_arr = got["particles/N"]
    if n_arr is None or n_arr.size != 1 or n_arr.dtype.kind not in "iu":
        raise FormatError(f"{where}no particles/N", path)
    n = int(n_arr.reshape(-1)[0])
    if n == 0:
        raise FormatError(f"{where}no particles", path)
    pos32 = got["particles/position"]
    if pos32 is None or pos32.shape != (n, 3):
        raise FormatError(f"{where}particles/position must have shape ({n}, 3), got "
                          f"{None if pos32 is None else pos32.shape}", path)
    diam, box = got["particles/diameter"], got["configuration/box"]
    with np.errstate(invalid="ignore"):  # damaged float32 data may hold signalling NaNs: rejected below, not warned
        pos32 = pos32.astype(np.float64)
        diam = np.ones(n) if diam is None else diam.astype(np.float64).reshape(-1)
        box = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]) if box is None else box.astype(np.float64).reshape(-1)
    if not np.all(np.isfinite(pos32[:, :2])):
        raise FormatError(f"{where}non-finite positions", path)
    typeid = got["particles/typeid"]
    if typeid is not None and typeid.dtype.kind not in "iu":
        raise FormatError(f"{where}particles/typeid must be integers, got {typeid.dtype}", path)
    typeid = np.zeros(n, np.int64) if typeid is None else typeid.astype(np.int64).reshape(-1)
    if diam.shape != (n,) or typeid.shape != (n,):
        raise FormatError(f"{where}particle arrays do not have N = {n} rows", path)
    if box.shape != (6,) or not np.all(np.isfinite(box)):
        raise FormatError(f"{where}configuration/box must be 6 finite numbers, got {box.tolist()}", path)
    if np.any(box[3:] != 0.0):
        raise FormatError(f"{where}tilted box (xy xz yz = {box[3:].tolist()}): only orthogonal boxes are supported",
                          path)
    if np.any(typeid < 0):
        raise FormatError(f"{where}negative typeid", path)
    exact = _from_log(log, n, box, pos32)
    if exact is not None:
        pos, radii, gbox, meta = exact
    else:
        if not np.all(np.isfinite(diam) & (diam > 0)):
            raise FormatError(f"{where}particles/diameter must be finite and > 0", path)
        warnings.warn(f"{path}: GSD stores float32 positions and diameters (about 7 significant digits)",
                      PrecisionWarning, stacklevel=stacklevel)
        try:
            gbox = Box(box[0], box[1], True, (-box[0] / 2, -box[1] / 2))
        except ValueError as exc:
            raise FormatError(f"{where}{exc}", path) from None
        pos, radii = pos32[:, :2], diam / 2
        meta = {"source": {"program": "HOOMD-blue", "format": "gsd", "file": os.path.abspath(path),
                           "frame": idx, "n_frames": fl.nframes, "precision": "float32"}}
    if potential is not None:
        meta["potential"] = potential
    try:
        return Packing(pos, radii, gbox, typeid, meta)
    except ValueError as exc:
        raise FormatError(f"{where}invalid packing: {exc}", path) from None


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


def write_gsd(packing: Packing, path, append: bool = False, step: int | None = None) -> None:
    """Write a packing as a HOOMD GSD frame (with float64 log chunks, see the module notes).

    HOOMD has no open boxes: an open packing gets the smallest HOOMD box,
    centred on the frame's centre, that holds the frame and every grain; the
    log chunk keeps the frame and ``periodic = 0``. A double-double packing
    is written as hi + lo rounded to the nearest double (float64 log chunk),
    with a :class:`~granograph.errors.PrecisionWarning`.

    Parameters
    ----------
    packing : Packing
    path : path-like
    append : bool, default False
        Add the frame at the end of ``path`` (created when missing) instead
        of writing a one-frame file: a trajectory, frame by frame, that
        :func:`~granograph.io.iter_frames` reads. As HOOMD does, the chunks
        equal to frame 0's are not written again (the log chunks always are).
    step : int, optional
        The frame's ``configuration/step`` (its timestep in a trajectory);
        default 0.

    Raises
    ------
    ValidationError
        Negative species (GSD type ids are unsigned), a step that is not an
        integer >= 0.
    FormatError
        No ``gsd`` package; with ``append``, an existing file that is not a
        HOOMD GSD file, or whose first or last frame has a chunk outside the
        file (cut short: the damaged frame would end up inside the trajectory).

    Examples
    --------
    >>> import granograph as gg, os, tempfile
    >>> pk = gg.Packing([[0.5, 0.5], [1.4, 0.5]], [0.5, 0.5], gg.Box(4.0, 4.0))
    >>> p = os.path.join(tempfile.mkdtemp(), "run.gsd")
    >>> for t in (0, 100, 200):
    ...     gg.io.write_gsd(pk, p, append=True, step=t)
    >>> [(fr.index, fr.timestep) for fr in gg.io.iter_frames(p, frames="1:")]
    [(1, 100), (2, 200)]
    """
    path = os.fspath(path)
    hoomd = _gsd_hoomd(path)
    step = 0 if step is None else integer_option(step, "step")
    if not 0 <= step < 2**64:
        raise ValidationError(f"step must be in [0, 2**64) (GSD stores it as uint64), got {step}")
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
    fr.configuration.step = step
    b = pk.box
    fr.log[_LOG + "positions"] = np.ascontiguousarray(pk.positions, dtype=np.float64)
    fr.log[_LOG + "radii"] = np.ascontiguousarray(pk.radii, dtype=np.float64)
    fr.log[_LOG + "box"] = np.array([b.lx, b.ly, b.origin[0], b.origin[1], float(b.periodic)])
    fr.log[_LOG + "metadata"] = np.frombuffer(json.dumps(pk.metadata_dict()).encode("utf-8"), dtype=np.uint8).copy()
    if not append:
        with hoomd.open(path, mode="w") as traj:
            traj.append(fr)
        return
    if os.path.exists(path):
        with _GSDFile(path) as fl:
            # a file cut short has a damaged last frame, that appending would bury inside the trajectory; HOOMD
            # reads frame 0 to leave out the chunks equal to it (the index is not scanned: appending stays cheap)
            for k in sorted({0, fl.nframes - 1}) if fl.nframes else ():
                reason = fl.frame_damage(fl.frame_entries(k).values())
                if reason:
                    raise FormatError(f"cannot append to a damaged GSD file: frame {k}: {reason}", path)
    try:
        with hoomd.open(path, mode="a") as traj:
            traj.append(fr)
    except (RuntimeError, OSError, ValueError, KeyError) as exc:  # gsd's errors for a file it cannot extend
        raise FormatError(f"cannot append to the GSD file ({type(exc).__name__}: {exc})", path) from None


def locate_frames(path, contacts, selection: slice, timesteps, options: dict):
    """:func:`~granograph.io.index_frames` of a GSD file: a locator per selected frame, from its chunk index.

    One pass over the index (and the 8-byte ``configuration/step`` of each
    selected frame); no particle array is read. A frame with a chunk outside
    the file or of an unknown type, or whose step cannot be read, is listed
    with its ``damage``. The locators' ``where`` is empty: :func:`load_frame`
    finds a frame by its index.

    Raises
    ------
    FormatError
        Not a GSD file, a damaged header, name list or chunk index.
    ValidationError
        A contacts file (GSD holds no forces), an unknown potential.
    """
    if contacts is not None:
        raise ValidationError("GSD trajectories take no contacts file (GSD holds no forces: make the contacts "
                              "from the packing and its potential)")
    potential = options.get("potential")
    if potential is not None:
        potential_code(potential)
    frozen = (("potential", potential),)
    everything = (None, None)
    with _GSDFile(path) as fl:
        for k, entries in fl.frames():
            if selection.stop is not None and k >= selection.stop:
                return
            if not selected(k, None, selection, everything):
                continue
            damage = fl.frame_damage(entries)
            timestep, why = fl.timestep(k)
            damage = damage or why
            if selected(k, timestep, selection, timesteps):
                yield FrameLocator("gsd", path, None, k, timestep, (), frozen, damage)


def load_frame(locator: FrameLocator) -> Frame:
    """:func:`~granograph.io.read_frame` of a GSD frame: only that frame's chunks (and frame 0's defaults) are read.

    The packing is the one ``read_gsd(path, frame=index, potential=...)``
    reads; the frame's ``network`` is None (make the contacts from the
    packing and its potential).

    Raises
    ------
    FormatError
        The frame is damaged, or the file changed since it was indexed (the
        frame is gone or at another step).
    """
    potential = dict(locator.options).get("potential")
    k = locator.index
    with _GSDFile(locator.path) as fl:
        if k >= fl.nframes:
            raise FormatError(f"frame {k} is not in the file any more (it has {fl.nframes} frame(s): it changed "
                              "since it was indexed)", locator.path)
        timestep, why = fl.timestep(k)
        if why:
            raise FormatError(why, locator.path)
        if timestep != locator.timestep:
            raise FormatError(f"frame {k} is at step {timestep}, indexed at {locator.timestep} (the file changed "
                              "since it was indexed)", locator.path)
        packing = _read_frame(fl, k, potential, "", stacklevel=5)
    return Frame(k, timestep, packing, None, locator)
