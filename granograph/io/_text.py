"""Shared pieces of the text parsers: lines with numbers, tokens, tables, columns.

Every parser in :mod:`granograph.io` reads its file through :func:`read_lines`
and converts tokens with the helpers here, so every problem becomes a
:class:`~granograph.errors.FormatError` that names the file and the 1-based
line, and the numeric checks (finite values, integer ids, significant digits)
are written once.
"""
from __future__ import annotations

import math
import os
from collections import abc
import re
import warnings
from typing import Iterable, Mapping, Sequence

import numpy as np

from .._atomic import atomic_open
from ..errors import FormatError, PrecisionWarning, ValidationError

__all__ = ["TextFile", "read_bytes", "open_bytes", "read_lines", "write_lines", "is_number", "is_integer", "significant_digits",
           "coordinate_digits", "warn_precision", "integer_option", "row_line", "FULL_PRECISION_DIGITS"]

#: Coordinates with fewer significant digits than this trigger a PrecisionWarning.
FULL_PRECISION_DIGITS = 10

_MANTISSA = re.compile(r"^[+-]?(\d*)\.?(\d*)(?:[eE][+-]?\d+)?$")
# ASCII number syntax (Python's float() and numpy also take "1_0" and non-ASCII digits: files do not)
_INT_RE = r"[+-]?[0-9]+"
_FLOAT_RE = r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:inf|infinity|nan)"
_INT = re.compile(_INT_RE, re.ASCII)
_INTS = re.compile(f"{_INT_RE}(?:\n{_INT_RE})*", re.ASCII)
_FLOAT = re.compile(_FLOAT_RE, re.ASCII | re.IGNORECASE)
_FLOATS = re.compile(f"(?:{_FLOAT_RE})(?:\n(?:{_FLOAT_RE}))*", re.ASCII | re.IGNORECASE)


def read_bytes(path, limit: int = -1) -> bytes:
    """The bytes of a file (the first ``limit`` only, when given), or a FormatError.

    Raises
    ------
    FormatError
        Missing file, a folder, or unreadable.
    """
    path = os.fspath(path)
    with open_bytes(path) as fh:
        try:
            return fh.read(limit)
        except OSError as exc:
            raise FormatError(f"cannot read: {exc.strerror or exc}", path) from None


def open_bytes(path):
    """The file opened to read bytes (a stream for readers that go frame by frame), or a FormatError.

    Raises
    ------
    FormatError
        Missing file, a folder, or unreadable.
    """
    path = os.fspath(path)
    try:
        return open(path, "rb")
    except FileNotFoundError:
        raise FormatError("no such file", path) from None
    except IsADirectoryError:
        raise FormatError("is a directory, not a file", path) from None
    except OSError as exc:
        raise FormatError(f"cannot read: {exc.strerror or exc}", path) from None


def integer_option(value, name: str) -> int | None:
    """A reader option that must be an integer (``frame``, ``timestep``), or None.

    Raises
    ------
    ValidationError
        For anything that is not an integer (``True`` and ``2.5`` included).
    """
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValidationError(f"{name} must be an integer, got {value!r}")
    return int(value)


def is_number(token: str) -> bool:
    """Whether ``token`` is a number (ASCII decimal syntax, ``inf`` and ``nan`` included)."""
    return bool(_FLOAT.fullmatch(token.strip()))


def is_integer(token: str) -> bool:
    """Whether ``token`` is an integer (ASCII digits with an optional sign, no fraction or exponent)."""
    return bool(_INT.fullmatch(token.strip()))


def read_lines(path) -> list[str]:
    """The lines of a text file (no line ends), or a FormatError.

    Raises
    ------
    FormatError
        Missing file, a folder, unreadable, binary (NUL bytes) or not UTF-8;
        the line of the first bad byte is named.
    """
    path = os.fspath(path)
    raw = read_bytes(path)
    nul = raw.find(b"\0")
    if nul >= 0:
        raise FormatError("binary data (NUL byte) in a text file", path, raw.count(b"\n", 0, nul) + 1)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError("not UTF-8 text", path, raw.count(b"\n", 0, exc.start) + 1) from None
    return text.splitlines()


class TextFile:
    """A text file as lines, with conversions that fail as FormatError at a line.

    Parameters
    ----------
    path : path-like
        The file; read at once with :func:`read_lines`.

    Attributes
    ----------
    path : str
    lines : list of str
        Line ``k`` of the file (1-based) is ``lines[k - 1]``.
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        self.lines = read_lines(self.path)

    @classmethod
    def window(cls, path, lines: Sequence[str], first: int) -> "TextFile":
        """Some lines of a file, numbered as in the file: ``lines[0]`` is line ``first``.

        The streaming readers parse one frame at a time through this, with
        the conversions and messages (file:line) of a whole file; a line
        before the window is an IndexError, ``len()`` is the window's last
        line.
        """
        f = cls.__new__(cls)
        f.path = os.fspath(path)
        f.lines = _Window(lines, first)
        return f

    def __len__(self):
        return len(self.lines)

    def error(self, message: str, line: int | None) -> FormatError:
        """A FormatError at 1-based ``line`` (clamped to the file; 1 for an empty file)."""
        if line is None or line < 1:
            line = 1
        return FormatError(message, self.path, min(line, max(len(self.lines), 1)))

    def line(self, k: int, what: str) -> str:
        """Line ``k`` (1-based), or a FormatError saying the file ended before ``what``."""
        if k > len(self.lines):
            raise self.error(f"file ends before {what}", len(self.lines) + 1)
        return self.lines[k - 1]

    # ---- scalars -------------------------------------------------------------
    def float(self, token: str, k: int, what: str) -> float:
        """``token`` (at line ``k``) as a finite float."""
        if not isinstance(token, str) or not _FLOAT.fullmatch(token.strip()):
            raise self.error(f"{what}: expected a number, got {token!r}", k)
        v = float(token)
        if not math.isfinite(v):
            raise self.error(f"{what}: expected a finite number, got {token!r}", k)
        return v

    def int(self, token: str, k: int, what: str) -> int:
        """``token`` (at line ``k``) as an integer (no fraction, no exponent)."""
        if not isinstance(token, str) or not _INT.fullmatch(token.strip()):
            raise self.error(f"{what}: expected an integer, got {token!r}", k)
        return int(token)

    def count(self, token: str, k: int, what: str) -> int:
        """A non-negative integer count."""
        v = self.int(token, k, what)
        if v < 0:
            raise self.error(f"{what}: expected a count >= 0, got {v}", k)
        return v

    # ---- tables --------------------------------------------------------------
    def split_rows(self, first: int, n_rows: int, n_cols: int, what: str, sep: str | None = None) -> list[list[str]]:
        """Tokens of ``n_rows`` lines starting at line ``first``, each with ``n_cols`` fields.

        ``sep=None`` splits on white space (a trailing ``#`` comment is
        dropped); otherwise on ``sep`` with fields stripped.
        """
        last = first + n_rows - 1
        if last > len(self.lines):
            raise self.error(f"file ends after {len(self.lines) - first + 1} of the {n_rows} {what} rows",
                             len(self.lines) + 1)
        rows = []
        for k in range(first, last + 1):
            text = self.lines[k - 1]
            if sep is None:
                cut = text.find("#")
                fields = (text if cut < 0 else text[:cut]).split()
            else:
                fields = [f.strip() for f in text.split(sep)]
            if len(fields) != n_cols:
                raise self.error(f"{what} row: expected {n_cols} fields, got {len(fields)}", k)
            rows.append(fields)
        return rows

    def check_contiguous(self, rows_at: Sequence[int], message: str) -> None:
        """FormatError ``message`` at a gap in a table: the line before the rows resume.

        ``rows_at`` are the (sorted, 1-based) lines of the table's rows; they
        must follow one another so that row ``k`` is line ``rows_at[0] + k``.
        """
        if rows_at and rows_at[-1] - rows_at[0] + 1 != len(rows_at):
            gap = next(k for a, k in zip(rows_at, rows_at[1:]) if k != a + 1)
            raise self.error(message, gap - 1)

    def table(self, rows: Sequence[Sequence[str]], first: int, cols: Sequence[int], names: Sequence[str],
              integer: Sequence[bool] | None = None, nan: Sequence[bool] | None = None) -> list[np.ndarray]:
        """Columns ``cols`` of token ``rows`` (file lines ``first``, ``first + 1``, ...) as arrays.

        Float columns must be finite (``nan[k]`` True: finite or NaN, for the
        caller to judge); integer columns (``integer[k]`` True) must hold
        integers. Returns one array per column (float64 or int64).
        """
        integer = [False] * len(cols) if integer is None else list(integer)
        nan = [False] * len(cols) if nan is None else list(nan)
        out = []
        for c, name, is_int, may_nan in zip(cols, names, integer, nan):
            tokens = [r[c] for r in rows]
            what = f"column {name!r}"
            one, many = (_INT, _INTS) if is_int else (_FLOAT, _FLOATS)
            if tokens and not many.fullmatch("\n".join(tokens)):
                k = next(k for k, t in enumerate(tokens) if not one.fullmatch(t))
                raise self.error(f"{what}: expected {'an integer' if is_int else 'a number'}, got {tokens[k]!r}",
                                 first + k)
            try:
                arr = np.array(tokens, dtype=np.int64 if is_int else np.float64)
            except OverflowError:
                k = next(k for k, t in enumerate(tokens) if abs(int(t)) >= 2**63)
                raise self.error(f"{what}: integer {tokens[k]!r} is out of range", first + k) from None
            if not is_int and arr.size and not np.all(np.isfinite(arr) | (may_nan & np.isnan(arr))):
                k = int(np.flatnonzero(~(np.isfinite(arr) | (may_nan & np.isnan(arr))))[0])
                raise self.error(f"{what}: expected a finite number, got {tokens[k]!r}", first + k)
            out.append(arr)
        return out

    def check_positive(self, values: np.ndarray, lines, what: str) -> None:
        """FormatError at the first of ``values`` (N,) that is not > 0 (NaN included).

        ``lines`` is the line of each value, or that of the first when the
        rows are contiguous.
        """
        bad = np.flatnonzero(~(values > 0))
        if bad.size:
            k = int(bad[0])
            raise self.error(f"{what} must be > 0, got {float(values[k])!r}", row_line(lines, k))

    def unique_ids(self, ids: np.ndarray, lines, what: str = "id") -> None:
        """FormatError at the first repeated id.

        ``lines`` is the line of each id, or that of the first when the rows
        are contiguous.
        """
        order = np.argsort(ids, kind="stable")
        s = ids[order]
        dup = np.flatnonzero(s[1:] == s[:-1])
        if dup.size:
            k = int(order[dup[0] + 1])
            k0 = int(order[dup[0]])
            raise self.error(f"{what} {int(ids[k])} appears twice (also at line {row_line(lines, k0)})",
                             row_line(lines, k))

    # ---- columns -------------------------------------------------------------
    def pick_columns(self, names: Sequence[str], roles: Mapping[str, Iterable[str]], k: int,
                     required: Iterable[str] = (), override: Mapping[str, str] | None = None) -> dict[str, int]:
        """Index of the column that plays each role, chosen by header name.

        Parameters
        ----------
        names : sequence of str
            The header names, in file order.
        roles : mapping role -> aliases
            The first alias present (case-insensitive) names the column.
        k : int
            Line of the header (for errors).
        required : roles that must be found.
        override : mapping role -> header name, optional
            The user's choice, which wins over the aliases.

        Returns
        -------
        dict role -> column index, for the roles found.
        """
        lower = [n.lower() for n in names]
        seen = {}
        for c, n in enumerate(lower):
            if n in seen:
                raise self.error(f"column {names[c]!r} appears twice in the header", k)
            seen[n] = c
        found = {}
        for role, aliases in roles.items():
            for a in aliases:
                if a.lower() in seen:
                    found[role] = seen[a.lower()]
                    break
        for role, name in (override or {}).items():
            if name.lower() not in seen:
                raise self.error(f"column {name!r} (asked for as {role!r}) is not in the header {list(names)}", k)
            found[role] = seen[name.lower()]
        missing = [r for r in required if r not in found]
        if missing:
            raise self.error(f"no column for {', '.join(missing)} in the header {list(names)}", k)
        return found


class _Window(abc.Sequence):
    """Lines ``first, first + 1, ...`` of a file, indexed (0-based) as the whole file's list would be."""

    def __init__(self, lines: Sequence[str], first: int):
        self._lines, self._skip = lines, first - 1

    def __len__(self):
        return self._skip + len(self._lines)

    def __getitem__(self, k):
        if not isinstance(k, int):
            raise TypeError("a line window takes integer indices")
        k = k - self._skip if k >= 0 else k
        if k < 0 and -k > len(self._lines) or k >= len(self._lines):
            raise IndexError("line outside the window")
        return self._lines[k]


def row_line(lines, k: int) -> int:
    """File line of row ``k``: ``lines[k]`` (one line per row), or ``lines + k`` (the first of contiguous rows)."""
    return int(lines[k]) if np.ndim(lines) else int(lines) + k


def coordinate_digits(rows: Sequence[Sequence[str]], cx: int, cy: int) -> int:
    """:func:`significant_digits` of the coordinate tokens (columns ``cx``, ``cy``) of the first 2000 rows."""
    return significant_digits(t for r in rows[:2000] for t in (r[cx], r[cy]))


def significant_digits(tokens: Iterable[str]) -> int:
    """The largest number of significant decimal digits among number tokens.

    ``"0.35714285714285715"`` has 17, ``"13.7206"`` has 6, ``"0.5"`` has 1
    (so the maximum over many values is what tells the writer's precision).
    """
    best = 0
    for t in tokens:
        m = _MANTISSA.match(t.strip())
        if not m:
            continue
        digits = (m.group(1) + m.group(2)).lstrip("0")
        best = max(best, len(digits.rstrip("0")) if "." not in t and "e" not in t.lower() else len(digits))
    return best


def warn_precision(digits: int, path: str, what: str = "coordinates") -> None:
    """Warn (PrecisionWarning) when ``digits`` is below :data:`FULL_PRECISION_DIGITS`."""
    if digits < FULL_PRECISION_DIGITS:
        warnings.warn(
            f"{path}: {what} carry at most {digits} significant digits (float64 analysis near jamming "
            f"needs ~16; in LAMMPS use dump_modify format float %.17g)",
            PrecisionWarning, stacklevel=4)


def warn_double_double_output(packing, path, fmt: str) -> None:
    """Warn (PrecisionWarning) that a double-double packing is written with one double per coordinate.

    The file gets ``positions`` (hi + lo rounded to the nearest double, since
    packings are renormalised) and reads back as a float64 packing.
    """
    if packing.positions_lo is not None:
        warnings.warn(
            f"{path}: {fmt} holds one double per coordinate: the double-double positions are written as "
            "hi + lo rounded to the nearest double and read back as float64 (save as .npz to keep them)",
            PrecisionWarning, stacklevel=3)


def write_lines(path, lines: Iterable[str], append: bool = False) -> None:
    """Write text lines (each ended by a newline) to ``path``, atomically, or append them (``append``).

    The text goes to a temporary file in the same folder that is then
    renamed, so a failed writer never leaves a truncated file behind. An
    append (one frame more of a trajectory) is one write at the file's
    end: a writer killed during it leaves a last frame cut short, which the
    frame readers report as that frame's damage.
    """
    if append:
        with open(path, "a", encoding="utf-8") as fh:
            fh.write("".join(line + "\n" for line in lines))
        return
    with atomic_open(path, "w") as fh:
        for line in lines:
            fh.write(line)
            fh.write("\n")
