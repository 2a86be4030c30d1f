"""Frames of LAMMPS dump files (``dump custom/atom`` and ``dump local``) and their boxes.

A dump file is a sequence of frames, each a run of ``ITEM:`` blocks::

    ITEM: UNITS            (optional)        ITEM: TIME (optional)
    ITEM: TIMESTEP         ITEM: NUMBER OF ATOMS | ENTRIES
    ITEM: BOX BOUNDS [xy xz yz] xx yy zz     (3 lines)
    ITEM: ATOMS | ENTRIES  col1 col2 ...     (N rows)

:func:`scan_frames` walks the headers and skips the rows, so only the chosen
frame is converted to numbers.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ..box import Box
from ._text import TextFile, integer_option

__all__ = ["DumpFrame", "scan_frames", "is_rows_item", "choose_frame", "frame_box", "orthogonal_box"]


@dataclass
class DumpFrame:
    """Header of one dump frame; its rows are lines ``first .. first + n - 1``."""

    timestep: int | None = None
    time: float | None = None
    units: str | None = None
    n: int | None = None
    box_line: int | None = None          # line of "ITEM: BOX BOUNDS"
    box_words: list = field(default_factory=list)
    bounds: list = field(default_factory=list)  # three [lo, hi(, tilt)] rows
    columns: list = field(default_factory=list)
    header_line: int | None = None       # line of "ITEM: ATOMS ..." / "ITEM: ENTRIES ..."
    first: int | None = None             # first row line
    start: int = 1                       # first line of the frame


def scan_frames(f: TextFile, kind: str, start: int = 1) -> list[DumpFrame]:
    """The frames of a dump file from line ``start`` on. ``kind`` is ``"ATOMS"`` or ``"ENTRIES"``.

    Raises
    ------
    FormatError
        Unknown or misplaced items, bad counts, truncated frames, no frame.
    """
    frames: list[DumpFrame] = []
    cur = DumpFrame(start=start)
    k = start
    nlines = len(f)
    count_item = "NUMBER OF ATOMS" if kind == "ATOMS" else "NUMBER OF ENTRIES"
    while k <= nlines:
        text = f.lines[k - 1].strip()
        if not text:
            k += 1
            continue
        if not text.startswith("ITEM:"):
            raise f.error(f"expected an 'ITEM:' line, got {text[:40]!r}", k)
        item = text[5:].strip()
        if item == "UNITS":
            cur.units = f.line(k + 1, "the units").strip()
            k += 2
        elif item == "TIME":
            cur.time = f.float(f.line(k + 1, "the time").strip(), k + 1, "TIME")
            k += 2
        elif item == "TIMESTEP":
            if cur.timestep is not None:
                raise f.error("a second TIMESTEP before the rows of the frame", k)
            cur.timestep = f.int(f.line(k + 1, "the timestep").strip(), k + 1, "TIMESTEP")
            k += 2
        elif item == count_item:
            cur.n = f.count(f.line(k + 1, "the count").strip(), k + 1, count_item)
            k += 2
        elif item.startswith("BOX BOUNDS"):
            cur.box_line = k
            cur.box_words = item.split()[2:]
            rows = []
            for d in range(3):
                words = f.line(k + 1 + d, "the box bounds").split()
                want = 3 if ("xy" in cur.box_words) else 2
                if "abc" in cur.box_words:
                    raise f.error("general triclinic boxes (BOX BOUNDS abc origin) are not supported", k)
                if len(words) != want:
                    raise f.error(f"box bounds: expected {want} numbers, got {len(words)}", k + 1 + d)
                rows.append([f.float(w, k + 1 + d, "box bound") for w in words])
            cur.bounds = rows
            k += 4
        elif is_rows_item(text, kind):
            if cur.n is None or cur.box_line is None or cur.timestep is None:
                missing = [name for name, v in (("TIMESTEP", cur.timestep), (count_item, cur.n),
                                                ("BOX BOUNDS", cur.box_line)) if v is None]
                raise f.error(f"ITEM: {kind} before {', '.join(missing)}", k)
            cur.columns = item.split()[1:]
            cur.header_line = k
            cur.first = k + 1
            if k + cur.n > nlines:
                raise f.error(f"file ends after {nlines - k} of the {cur.n} rows of the frame", nlines + 1)
            frames.append(cur)
            k += cur.n + 1
            cur = DumpFrame(start=k)
        else:
            other = "ENTRIES" if kind == "ATOMS" else "ATOMS"
            hint = f" (a dump {'local' if other == 'ENTRIES' else 'custom/atom'} file?)" if other in item else ""
            raise f.error(f"unknown item {item[:40]!r}{hint}", k)
    if cur.timestep is not None or cur.n is not None:
        raise f.error(f"file ends inside a frame (no ITEM: {kind} rows)", nlines + 1)
    if not frames:
        raise f.error(f"no frame (ITEM: TIMESTEP ... ITEM: {kind}) in the file", max(nlines, 1))
    return frames


def is_rows_item(text: str, kind: str) -> bool:
    """Whether the (stripped) line ``text`` is the ``ITEM: ATOMS ...`` / ``ITEM: ENTRIES ...`` line of the rows."""
    return text.startswith("ITEM:") and text[5:].strip().split(" ")[0] == kind


def choose_frame(f: TextFile, frames: list[DumpFrame], frame: int | None = None,
                 timestep: int | None = None) -> DumpFrame:
    """Frame number ``frame`` (Python index, default -1: the last) or the one at ``timestep``."""
    frame, timestep = integer_option(frame, "frame"), integer_option(timestep, "timestep")
    if timestep is not None:
        hits = [fr for fr in frames if fr.timestep == timestep]
        if not hits:
            have = [fr.timestep for fr in frames][:10]
            raise f.error(f"no frame at timestep {timestep} (the file has timesteps {have})", len(f))
        if len(hits) > 1:
            raise f.error(f"two frames at timestep {timestep}", hits[1].start)
        return hits[0]
    idx = -1 if frame is None else frame
    if not -len(frames) <= idx < len(frames):
        raise f.error(f"frame {idx} asked for, the file has {len(frames)} frame(s)", len(f))
    return frames[idx]


def frame_box(f: TextFile, fr: DumpFrame) -> Box:
    """The granograph Box of a frame: origin = lo, periodic from the ``pp`` flags.

    Restricted triclinic boxes are accepted when all tilts are zero. Old
    dumps without boundary flags are taken as periodic.
    """
    words = list(fr.box_words)
    tilted = words[:3] == ["xy", "xz", "yz"]
    flags = words[3:] if tilted else words
    if not tilted and words and len(words) != 3:
        raise f.error(f"box bounds: expected three boundary flags, got {words}", fr.box_line)
    if flags and len(flags) != 3:
        raise f.error(f"box bounds: expected three boundary flags, got {flags}", fr.box_line)
    px = flags[0] == "pp" if flags else True
    py = flags[1] == "pp" if flags else True
    if px != py:
        raise f.error(f"mixed boundaries {flags[:2]} in x and y: granograph boxes are periodic in both or neither",
                      fr.box_line)
    tilt = [row[2] for row in fr.bounds] if tilted else []
    return orthogonal_box(f, (fr.bounds[0][:2], fr.bounds[1][:2]), tilt, px, fr.box_line)


def orthogonal_box(f: TextFile, bounds, tilt, periodic: bool, line: int, tilt_line: int | None = None) -> Box:
    """The Box of LAMMPS bounds (dump frames and data files): origin ``(xlo, ylo)``, sides ``hi - lo``.

    Parameters
    ----------
    f : TextFile
        The file, for errors.
    bounds : ((xlo, xhi), (ylo, yhi))
        Box bounds, in the file's length unit.
    tilt : sequence of float
        The ``xy xz yz`` tilt factors (empty when the file has none); all must be zero.
    periodic : bool
    line : int
        Line of the bounds; ``tilt_line`` that of the tilts (default ``line``).

    Raises
    ------
    FormatError
        A tilted box, an empty box (``hi <= lo``), or bounds no Box takes.
    """
    if any(t != 0.0 for t in tilt):
        raise f.error(f"tilted (triclinic) box, tilts xy xz yz = {list(tilt)}: only orthogonal boxes are supported",
                      line if tilt_line is None else tilt_line)
    (xlo, xhi), (ylo, yhi) = bounds
    if not (xhi > xlo and yhi > ylo):
        raise f.error(f"empty box: x {xlo}..{xhi}, y {ylo}..{yhi}", line)
    try:
        return Box(xhi - xlo, yhi - ylo, periodic, (xlo, ylo))
    except ValueError as exc:
        raise f.error(str(exc), line) from None
