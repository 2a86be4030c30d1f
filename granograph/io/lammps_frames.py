"""Every frame of a LAMMPS text dump, streamed (with its ``dump local`` in step).

:func:`iter_lammps_frames` reads a ``dump custom`` / ``dump atom`` file
from its open handle one frame at a time: the lines of one frame are
collected, parsed by the same code as :func:`~granograph.io.read_lammps_dump`
(through a :meth:`TextFile.window` numbered as the file), and dropped
before the next frame is read, so memory does not grow with the number of
frames. A ``dump local`` given with it is read the same way, one frame for
each dump frame, and must hold the same timesteps in the same order.

A damaged frame (a run killed mid-write leaves the last one cut short; a
disk error garbles a line) is reported with its index and timestep; the
frames before it have been yielded already. ``on_damage="stop"`` raises
the FormatError, ``"skip"`` warns with
:class:`~granograph.errors.DamagedFrameWarning` and resumes at the next
frame header.
"""
from __future__ import annotations

import itertools
import os

from ..errors import FormatError, ValidationError
from ..potentials import potential_code
from ._lammps import is_rows_item, scan_frames
from ._text import TextFile, integer_option, is_integer, open_bytes
from .lammps_dump import frame_packing, parse_type_radius
from .frames import Frame, FrameLocator, check_on_damage, parse_frames, parse_timesteps, report, selected
from .lammps_local import frame_network, parse_columns

__all__ = ["Frame", "iter_lammps_frames", "parse_frames", "locate_frames", "load_frame"]

# the items a frame may begin with (LAMMPS writes UNITS, TIME, TIMESTEP in this order)
_STARTS = ("ITEM: UNITS", "ITEM: TIME", "ITEM: TIMESTEP")
# a sound frame header has 13 lines (UNITS, TIME, TIMESTEP, count, box); more without the rows item is damage
_MAX_HEADER = 32


def iter_lammps_frames(dump, local=None, *, frames=None, timesteps=None, on_damage: str = "stop",
                       type_radius=None, potential: str | None = None, columns=None, mu: float | None = None):
    """The frames of a LAMMPS dump (and of its ``dump local``), one at a time, with bounded memory.

    Parameters
    ----------
    dump : path-like
        A ``dump custom`` / ``dump atom`` file with any number of frames.
    local : path-like, optional
        The ``dump local`` of pair forces written at the same timesteps:
        frame k of it goes with frame k of ``dump``.
    frames : slice or str, optional
        Which frames, by index: a ``slice`` or its text (``"100::10"``,
        ``":50"``, ``"3:4"``). Start and stop are >= 0 and the step > 0 (a
        stream does not know the number of frames before its end); the
        iteration ends once past ``stop``, without reading the rest.
    timesteps : (int or None, int or None), optional
        Inclusive range of timesteps (None: open on that side); with
        ``frames`` a frame must be in both. The file is read to its end
        (timesteps need not grow: ``reset_timestep``).
    on_damage : {"stop", "skip"}
        What a damaged frame does (see below).
    type_radius, potential
        As for :func:`~granograph.io.read_lammps_dump`.
    columns, mu
        As for :func:`~granograph.io.read_lammps_local` (need ``local``).

    Yields
    ------
    Frame
        ``(index, timestep, packing, network)``: ``packing`` equals
        ``read_lammps_dump(dump, frame=index)`` (the same arrays, bit for
        bit, and metadata, but ``metadata["source"]["n_frames"]`` is None);
        ``network`` equals ``io.read(dump, contacts=local, frame=index)``,
        or is None without ``local``.

    Raises
    ------
    FormatError
        At the call: a file that cannot be opened. While iterating: a damaged frame with ``on_damage="stop"``, after the frames before
        it were yielded: the message names the frame index, its timestep
        (``unreadable`` when the damage hides it), the file and line. Always,
        whatever ``on_damage``: the dump local at another timestep than the
        dump's frame of the same index, a dump local that ends two or more
        frames before the dump or goes on two or more frames after it; the
        message names both files and the timesteps. (One frame more or
        less at the end is a killed run's damage of that last frame.)
    ValidationError
        A bad ``frames``, ``timesteps``, ``on_damage``, ``type_radius`` or
        ``potential`` (raised at the call, before any file is read).

    Warns
    -----
    DamagedFrameWarning
        With ``on_damage="skip"``, once per damaged frame (the message as
        the FormatError's); the iteration goes on at the next frame header
        (the next ``ITEM: TIMESTEP``, with the ``ITEM: UNITS`` / ``ITEM:
        TIME`` before it).
    PrecisionWarning
        As :func:`~granograph.io.read_lammps_dump`.

    Notes
    -----
    A frame is damaged when its header is malformed or incomplete, when it
    has fewer rows than its count (the file ends, or a new ``ITEM:`` line
    comes first), when the file ends inside its last line (no line end:
    the writer was killed mid-line), or, for the frames yielded, when a row
    does not convert (a garbled number). Frames that are not selected are
    checked for a sound header and their number of rows only; their
    numbers are not converted. Damaged frames keep their index, so the
    indices of the frames after one are those of the file. An empty file
    yields no frame.

    Examples
    --------
    >>> import granograph as gg, os, tempfile
    >>> d = tempfile.mkdtemp(); p = os.path.join(d, "run.dump")
    >>> frame = ("ITEM: TIMESTEP\\n{}\\nITEM: NUMBER OF ATOMS\\n1\\nITEM: BOX BOUNDS pp pp pp\\n0 4\\n0 4\\n"
    ...          "-0.5 0.5\\nITEM: ATOMS id type x y radius\\n1 1 1.2500000000000000 2.0000000000000000 0.5\\n")
    >>> _ = open(p, "w").write("".join(frame.format(t) for t in (0, 100, 200)))
    >>> [(fr.index, fr.timestep) for fr in gg.io.iter_lammps_frames(p, frames="1:")]
    [(1, 100), (2, 200)]
    """
    selection = parse_frames(frames) or slice(0, None, 1)
    span = parse_timesteps(timesteps)
    check_on_damage(on_damage)
    options = _options(dump, local, type_radius, potential, columns, mu)
    return _frames((os.fspath(dump), None if local is None else os.fspath(local)), selection, span, on_damage,
                   options)


def _options(dump, local, type_radius, potential, columns, mu) -> dict:
    """The reader options checked (``type_radius`` and ``columns`` parsed), the files opened once."""
    if potential is not None:
        potential_code(potential)
    tmap = None if type_radius is None else parse_type_radius(type_radius)
    override = parse_columns(columns) if columns else {}
    if local is None and (columns is not None or mu is not None):
        raise ValidationError("columns and mu apply to the dump local forces: give the local file too")
    for path in (dump, local):
        if path is not None:
            open_bytes(path).close()  # a missing file fails here, not at the first frame
    return {"type_radius": tmap, "potential": potential, "override": override, "mu": mu}


def _frozen(options: dict) -> tuple:
    """The options as a sorted tuple of (name, value), mappings as sorted item tuples (a locator's options)."""
    return tuple(sorted((k, tuple(sorted(v.items())) if isinstance(v, dict) else v) for k, v in options.items()))


def _thawed(options: tuple) -> dict:
    out = dict(options)
    out["type_radius"] = None if out.get("type_radius") is None else dict(out["type_radius"])
    out["override"] = dict(out.get("override") or ())
    return out


def _convert(raw, lraw, options):
    """The (packing, network) of a raw dump frame and its raw local frame (None without a local)."""
    index, _, window, fr, _ = raw
    pk = frame_packing(window, fr, index=index, n_frames=None, type_radius=options["type_radius"],
                       potential=options["potential"])
    net = None if lraw is None else frame_network(lraw[2], lraw[3], pk, override=options["override"],
                                                  mu=options["mu"])
    return pk, net


def _locator(paths, raw, lraw, where, options, err) -> FrameLocator:
    return FrameLocator("lammps-dump", os.path.abspath(paths[0]),
                        None if paths[1] is None else os.path.abspath(paths[1]), raw[0], raw[1], where,
                        _frozen(options), "" if err is None else err.reason)


def _frames(paths, selection: slice, timesteps, on_damage: str, options):
    for raw, lraw, where, err in _paired(paths, selection):
        if err is None and selected(raw[0], raw[1], selection, timesteps):
            try:
                pk, net = _convert(raw, lraw, options)
            except FormatError as exc:
                err = exc
            else:
                yield Frame(raw[0], raw[1], pk, net, _locator(paths, raw, lraw, where, options, None))
                continue
        if err is not None:
            report(err, raw[0], raw[1], on_damage)


def locate_frames(path, contacts, selection: slice, timesteps, options: dict):
    """:func:`~granograph.io.index_frames` of a LAMMPS dump: a locator per selected frame, no number converted."""
    paths = (path, contacts)
    options = _options(path, contacts, **{k: options.get(k) for k in ("type_radius", "potential", "columns", "mu")})
    for raw, lraw, where, err in _paired(paths, selection):
        if selected(raw[0], raw[1], selection, timesteps):
            yield _locator(paths, raw, lraw, where, options, err)


def load_frame(locator: FrameLocator) -> Frame:
    """:func:`~granograph.io.read_frame` of a LAMMPS frame: the dump (and local) read from the frame's offsets."""
    paths = (locator.path, locator.contacts)
    options = _thawed(locator.options)
    if not locator.where:  # no offset known: stream to it
        only = slice(locator.index, locator.index + 1, 1)
        for raw, lraw, where, err in _paired(paths, only):
            if raw[0] == locator.index:
                return _checked_frame(locator, raw, lraw, where, err, options)
        raise FormatError(f"frame {locator.index} is not in the file any more (it changed since it was indexed)",
                          locator.path)
    offset, line, loffset, lline = locator.where
    for path, at in ((paths[0], offset), (paths[1], loffset)):
        if path is not None and not _begins_frame(path, at):
            raise FormatError(f"frame {locator.index} is not at its place any more (no 'ITEM:' line at byte {at}): "
                              "the file changed since it was indexed", path)
    streams = [_Stream(paths[0], "ATOMS", (offset, line, locator.index)), None]
    try:
        if paths[1] is not None:
            streams[1] = _Stream(paths[1], "ENTRIES", (loffset, lline, locator.index))
        raw = streams[0].read()
        lraw = None if streams[1] is None else streams[1].read()
        if raw is None or (streams[1] is not None and lraw is None):
            raise FormatError(f"frame {locator.index} is not at its place any more (the file changed since it "
                              "was indexed)", locator.path)
        err = raw[4]
        if lraw is not None:
            _check_pair(streams[0], streams[1], raw, lraw)
            err = err or lraw[4]
        return _checked_frame(locator, raw, lraw, locator.where, err, options)
    finally:
        for s in streams:
            if s is not None:
                s.close()


def _begins_frame(path, offset: int) -> bool:
    """Whether a frame's first line (``ITEM: ...``) begins at byte ``offset`` of ``path``."""
    with open_bytes(path) as fh:
        fh.seek(offset)
        return fh.read(5) == b"ITEM:"


def _checked_frame(locator, raw, lraw, where, err, options) -> Frame:
    if raw[1] != locator.timestep:
        # what lies at the frame's offset is not the frame indexed there (unreadable, or another timestep)
        raise FormatError(f"frame {locator.index} was indexed at timestep {locator.timestep}, read at "
                          f"{'an unreadable one' if raw[1] is None else raw[1]}: the file changed since it "
                          "was indexed", locator.path)
    if err is not None:
        raise err
    pk, net = _convert(raw, lraw, options)
    return Frame(raw[0], raw[1], pk, net, _locator((locator.path, locator.contacts), raw, lraw, where, options,
                                                   None))


def _paired(paths, selection: slice):
    """``(raw dump frame, raw local frame or None, where, error or None)`` of every frame up to ``selection.stop``.

    ``where`` is ``(dump offset, dump line, local offset, local line)`` of
    the frame's first lines, or ``()`` when an offset is not known. A
    local that misses the dump's last frame, or has one more (a run killed
    between the two writes), gives that frame an error; pairing faults
    beyond that raise.
    """
    streams = [_Stream(paths[0], "ATOMS"), None]
    try:
        if paths[1] is not None:
            streams[1] = _Stream(paths[1], "ENTRIES")
        dump, local = streams
        damaged_last = local_ended = False
        while selection.stop is None or dump.index < selection.stop:
            raw, lraw = dump.read(), None if local is None else local.read()
            if raw is None:
                if lraw is not None and not damaged_last:
                    # the local's extra frame is damage of a frame the dump lacks (or a mismatch: raises)
                    yield (lraw[0], lraw[1], None, None, None), None, (), _dump_ended(dump, local, lraw)
                return
            index, ts, _, _, err = raw
            where = (dump.start, dump.start_line) + ((0, 0) if local is None else (local.start, local.start_line))
            if local is not None:
                if lraw is None and err is None:
                    # one frame short: the run was killed between the two writes; more is a mismatch
                    missing = FormatError(f"ends before timestep {ts} (frame {index} of the dump {dump.path})",
                                          local.path)
                    if local_ended:
                        raise missing
                    local_ended, err = True, missing
                elif lraw is not None:
                    _check_pair(dump, local, raw, lraw)
                    err = err or lraw[4]
            damaged_last = err is not None
            yield raw, lraw, where if None not in where else (), err
    finally:
        for s in streams:
            if s is not None:
                s.close()


def _dump_ended(dump, local, lraw) -> FormatError:
    """The dump has ended and its local has frame ``lraw`` more: the error of that frame's damage if it is the
    local's last, else raises the mismatch."""
    index, ts = lraw[0], lraw[1]
    if local.read() is None:  # one frame more: the run was killed between the two writes
        return FormatError(f"the dump {dump.path} ends before this frame's timestep {ts}", local.path)
    raise FormatError(f"frame {index} at timestep {ts} has no frame in the dump {dump.path} "
                      f"(which ends after {dump.index} frames)", local.path)


def _check_pair(dump, local, raw, lraw) -> None:
    """FormatError when the dump local frame of the same index is at another timestep."""
    index, ts = raw[0], raw[1]
    if ts is not None and lraw[1] is not None and lraw[1] != ts:
        raise FormatError(f"frame {index} is at timestep {lraw[1]} here but at timestep {ts} in the dump "
                          f"{dump.path}: a dump local must hold the dump's timesteps in the same order", local.path)


class _Lines:
    """The lines of an open binary file, one at a time, numbered from 1, with push-back.

    Lines are split as :func:`~granograph.io._text.read_lines` splits the
    whole text (so the numbers are the same); ``cut`` says whether the last
    line returned is the file's last and lacks its line end.
    """

    def __init__(self, fh, next_line: int = 1):
        self._fh = fh
        self._pending: list[str] = []   # reversed: the next line is the last
        self.next_line = next_line       # number of the line next() returns
        self._ended = True

    def tell(self) -> int | None:
        """Byte offset of the line next() returns; None when it was read already (pushed back, split)."""
        return None if self._pending else self._fh.tell()

    def next(self) -> str | None:
        if not self._pending:
            raw = self._fh.readline()
            if not raw:
                return None
            self._ended = raw.endswith(b"\n")
            self._pending = raw.decode("utf-8", "surrogateescape").splitlines()[::-1] or [""]
        self.next_line += 1
        return self._pending.pop()

    def take(self, n: int) -> list[str]:
        """The next ``n`` lines (fewer at the end of the file), the bulk of them read at once."""
        out = []
        while self._pending and len(out) < n:
            out.append(self._pending.pop())
        if len(out) < n:
            raw = list(itertools.islice(self._fh, n - len(out)))
            if raw:
                self._ended = raw[-1].endswith(b"\n")
                lines = b"".join(raw).decode("utf-8", "surrogateescape").splitlines()
                k = n - len(out)
                out.extend(lines[:k])
                self._pending = lines[k:][::-1]
        self.next_line += len(out)
        return out

    def push_back(self, lines: list[str]) -> None:
        """Give back ``lines``, the last ones next() returned, to be read again."""
        self._pending.extend(reversed(lines))
        self.next_line -= len(lines)

    @property
    def cut(self) -> bool:
        return not self._ended and not self._pending


class _Stream:
    """One dump (``kind`` ``"ATOMS"``) or dump local (``"ENTRIES"``) file, read a frame at a time."""

    def __init__(self, path, kind: str, at=None):
        """``at``: ``(byte offset, line number, frame index)`` of a frame to start at (default: the file's start)."""
        self.path = os.fspath(path)
        self.kind = kind
        self.count_item = "ITEM: NUMBER OF ATOMS" if kind == "ATOMS" else "ITEM: NUMBER OF ENTRIES"
        self._fh = open_bytes(self.path)
        offset, line, self.index = (0, 1, 0) if at is None else at
        if offset:
            self._fh.seek(offset)
        self._src = _Lines(self._fh, line)
        self.start = self.start_line = None  # where the frame read last begins

    def close(self):
        self._fh.close()

    def read(self):
        """The next frame as ``(index, timestep, window, scanned frame, error)``, or None at the end.

        ``error`` is the FormatError of a damaged frame (then ``window`` and
        the scanned frame are None, and ``timestep`` is None when it cannot
        be read); the stream has then moved on to the next frame header.
        Only the header and the number of rows are checked here: the rows
        are converted by the caller, for the frames it wants.
        """
        src = self._src
        self.start = src.tell()
        t = src.next()
        while t is not None and not t.strip():  # blank lines between frames
            self.start = src.tell()
            t = src.next()
        if t is None:
            return None
        first = self.start_line = src.next_line - 1
        lines = [t]
        header_done = is_rows_item(t.strip(), self.kind)
        while not header_done and len(lines) <= _MAX_HEADER:
            t = src.next()
            if t is None:
                break
            lines.append(t)
            header_done = is_rows_item(t.strip(), self.kind)
        index, self.index = self.index, self.index + 1
        window = TextFile.window(self.path, lines, first)
        try:
            if header_done:
                self._read_rows(lines, self._count(lines))
            _check_text(window, lines, first)
            fr = scan_frames(window, self.kind, start=first)[0]
            if src.cut:
                raise window.error("the file ends inside a line: the frame was cut short", first + len(lines) - 1)
        except FormatError as exc:
            # a last line cut short (no line end) is no evidence: "3" may be the start of "300"
            timestep = _timestep_of(lines[:-1] if src.cut else lines)
            self._resync(lines)
            return index, timestep, None, None, exc
        return index, fr.timestep, window, fr, None

    def _count(self, lines) -> int:
        """The row count of a frame header (the last count item wins, as in :func:`scan_frames`); 0 if unreadable."""
        n = 0
        for a, b in zip(lines, lines[1:]):
            if a.strip() == self.count_item and is_integer(b):
                n = int(b)
        return n

    def _read_rows(self, lines, n: int) -> None:
        """Append the ``n`` row lines to ``lines``; fewer at the end of the file (scan_frames says so)."""
        src = self._src
        rows = src.take(n)
        if "ITEM:" in "\n".join(rows):
            got = next((k for k, t in enumerate(rows) if t.lstrip().startswith("ITEM:")), None)
            if got is not None:  # a row never is: the frame was cut short, a new one begins
                lines.extend(rows[:got])
                src.push_back(rows[got:])
                raise FormatError(f"the frame ends after {got} of its {n} rows: a new frame begins here",
                                  self.path, src.next_line)
        lines.extend(rows)

    def _resync(self, lines) -> None:
        """Move on to the next frame header after a damaged frame whose lines were ``lines``.

        The lines after the frame's own ``ITEM: TIMESTEP`` (after its first
        line when it has none) are read again up to the next ``ITEM:
        TIMESTEP``, which is given back with the ``ITEM: UNITS`` / ``ITEM:
        TIME`` pairs just before it: the next frame starts there.
        """
        src = self._src
        head = next((k for k, t in enumerate(lines) if t.strip() == "ITEM: TIMESTEP"), 0)
        src.push_back(lines[head + 1:])
        recent: list[str] = []
        while (t := src.next()) is not None:
            if t.strip() == "ITEM: TIMESTEP":
                back = [t]
                for item in ("ITEM: TIME", "ITEM: UNITS"):
                    if len(recent) >= 2 and recent[-2].strip() == item:
                        back, recent = recent[-2:] + back, recent[:-2]
                src.push_back(back)
                return
            recent = (recent + [t])[-4:]


def _check_text(window: TextFile, lines, first: int) -> None:
    """FormatError at the first line with a NUL byte or bytes that are not UTF-8 (as :func:`read_lines`)."""
    text = "\n".join(lines)
    if "\0" not in text and text.isascii():
        return
    for k, t in enumerate(lines):
        if "\0" in t:
            raise window.error("binary data (NUL byte) in a text file", first + k)
        if not t.isascii() and any(0xDC80 <= ord(c) <= 0xDCFF for c in t):
            raise window.error("not UTF-8 text", first + k)


def _timestep_of(lines) -> int | None:
    """The timestep of a (damaged) frame's lines, None when it cannot be read."""
    for a, b in zip(lines, lines[1:]):
        if a.strip() == "ITEM: TIMESTEP" and is_integer(b):
            return int(b)
    return None
