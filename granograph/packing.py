"""The :class:`Packing` value: grain positions, radii, box, species and provenance.

A packing is immutable: its arrays are read-only float64 copies and a changed
packing is a new value (:meth:`Packing.replace`). The native file format is a
compressed ``.npz`` archive (:meth:`Packing.save`, :meth:`Packing.load`) that
round-trips every field bit for bit, including the provenance metadata and
the low-order part of double-double positions (``docs/conventions.md``,
Precision).
"""
from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ._atomic import atomic_open
from ._kernels.ddouble import renorm_into
from ._value import FrozenValue, _freeze_json, _thaw_json
from .box import Box
from .errors import FormatError, ValidationError

__all__ = ["Packing", "FORMAT_NAME", "FORMAT_VERSION", "PRECISIONS"]

#: The two precisions of a packing's positions (:attr:`Packing.precision`).
PRECISIONS = ("float64", "double-double")

FORMAT_NAME = "granograph-packing"
FORMAT_VERSION = 1


def _frozen_array(a, dtype, name):
    try:
        arr = np.array(a, dtype=dtype, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{name} must be numeric: {exc}") from None
    arr = np.ascontiguousarray(arr)
    arr.setflags(write=False)
    return arr


def _int_array(a, name):
    """``a`` as an int64 array, or a ValidationError naming ``name``.

    Every value must be an integer (``3.0`` is, ``1.5`` is not) of size below
    2**63, so that nothing is truncated or wrapped on the way to int64.
    """
    try:
        raw = np.asarray(a)
        if raw.dtype.kind in "bi":  # booleans and signed integers convert exactly
            return raw.astype(np.int64)
        as_float = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValidationError(f"{name} must be integers") from None
    if not np.all((as_float == np.rint(as_float)) & (np.abs(as_float) < 2.0**63)):
        raise ValidationError(f"{name} must be integers")
    return raw.astype(np.int64)


def _int_value(value, name, what="an integer"):
    """One integer (``3.0`` counts, ``1.5`` does not), or a ValidationError naming ``name``."""
    try:
        a = _int_array(value, name)
    except ValidationError:
        a = None
    if a is None or a.ndim != 0:
        raise ValidationError(f"{name} must be {what}, got {value!r}")
    return int(a)


def _renormalised(pos, positions_lo):
    """``(hi, lo)``: read-only copies of the positions and their low parts, renormalised (same sums)."""
    lo = _frozen_array(positions_lo, np.float64, "positions_lo")
    if lo.shape != pos.shape:
        raise ValidationError(f"positions_lo must have shape {pos.shape} to match positions, got {lo.shape}")
    if not np.all(np.isfinite(lo)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(lo), axis=1))[0])
        raise ValidationError(f"positions_lo must be finite; grain {bad} has {lo[bad].tolist()}")
    hi, lo = pos.copy(), lo.copy()
    renorm_into(hi, lo)
    if not np.all(np.isfinite(hi)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(hi), axis=1))[0])
        raise ValidationError(f"positions + positions_lo must be finite; grain {bad} overflows")
    hi.setflags(write=False)
    lo.setflags(write=False)
    return hi, lo


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"metadata value {o!r} of type {type(o).__name__} is not JSON-serialisable")


@dataclass(frozen=True, eq=False)
class Packing(FrozenValue):
    """N disks in a box.

    Parameters
    ----------
    positions : array_like, shape (N, 2)
        Grain centres (length units: large-grain diameter). Stored as given
        (not wrapped); use :meth:`wrapped` for positions inside a periodic box.
    radii : array_like, shape (N,)
        Grain radii, > 0.
    box : Box
        The box.
    species : array_like of int, shape (N,), optional
        Species label per grain (0 = small, 1 = large for the default mixture).
        Defaults to all zeros.
    metadata : mapping, optional
        JSON-able provenance: ``potential``, ``protocol``, ``protocol_params``,
        ``seed``, ``steps``, ``force_evaluations``, ``residual``,
        ``granograph_version``, ``source`` ... Stored read-only (nested
        mappings as :class:`granograph._value.FrozenMap`, lists as tuples), so
        that the packing pickles and deep-copies (see ``docs/conventions.md``).
    positions_lo : array_like, shape (N, 2), optional
        Low-order parts of double-double positions: grain i sits exactly at
        ``positions[i] + positions_lo[i]`` (about 32 significant digits; see
        ``docs/conventions.md``, Precision). The pair is renormalised on
        construction, so that ``positions`` is that sum rounded to the nearest
        float64 and ``|positions_lo| <= ulp(positions) / 2``. Default None:
        float64 positions, exactly as without the field.

    Raises
    ------
    ValidationError
        On wrong shapes, non-finite values, non-positive radii or
        non-JSON-able metadata.

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.Packing([[1.0, 1.0], [2.0, 1.0]], [0.5, 0.5], gg.Box(4.0, 4.0), positions_lo=[[1e-20, 0.0], [0.0, 0.0]])
    >>> pk.precision, float(pk.positions_lo[0, 0]), gg.Packing(pk.positions, pk.radii, pk.box).precision
    ('double-double', 1e-20, 'float64')
    """

    positions: np.ndarray
    radii: np.ndarray
    box: Box
    species: np.ndarray | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)
    positions_lo: np.ndarray | None = None

    def __post_init__(self):
        if not isinstance(self.box, Box):
            raise ValidationError(f"Packing.box must be a granograph.Box, got {type(self.box).__name__}")
        pos = _frozen_array(self.positions, np.float64, "positions")
        if pos.ndim != 2 or pos.shape[1] != 2:
            raise ValidationError(f"positions must have shape (N, 2), got {pos.shape}")
        n = pos.shape[0]
        if n == 0:
            raise ValidationError("a packing needs at least one grain (got N = 0)")
        if not np.all(np.isfinite(pos)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(pos), axis=1))[0])
            raise ValidationError(f"positions must be finite; grain {bad} has {pos[bad].tolist()}")
        rad = _frozen_array(self.radii, np.float64, "radii")
        if rad.shape != (n,):
            raise ValidationError(f"radii must have shape ({n},) to match positions, got {rad.shape}")
        if not np.all(np.isfinite(rad) & (rad > 0)):
            bad = int(np.flatnonzero(~(np.isfinite(rad) & (rad > 0)))[0])
            raise ValidationError(f"radii must be finite and > 0; grain {bad} has {rad[bad]!r}")
        if self.species is None:
            spc = np.zeros(n, dtype=np.int64)
            spc.setflags(write=False)
        else:
            raw = _int_array(self.species, "species")
            if raw.shape != (n,):
                raise ValidationError(f"species must have shape ({n},), got {raw.shape}")
            spc = _frozen_array(raw, np.int64, "species")
        try:
            meta = json.loads(json.dumps(_thaw_json(dict(self.metadata or {})), default=_json_default, allow_nan=True))
        except (TypeError, ValueError) as exc:
            raise ValidationError(f"metadata must be JSON-serialisable: {exc}") from None
        if self.positions_lo is not None:
            pos, lo = _renormalised(pos, self.positions_lo)
            object.__setattr__(self, "positions_lo", lo)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "radii", rad)
        object.__setattr__(self, "species", spc)
        object.__setattr__(self, "metadata", _freeze_json(meta))

    # ---- derived values -------------------------------------------------
    @property
    def n(self) -> int:
        """Number of grains N."""
        return int(self.positions.shape[0])

    @property
    def phi(self) -> float:
        """Packing fraction ``sum(pi R_i^2) / (lx ly)``."""
        return float(np.pi * np.sum(self.radii**2) / self.box.area)

    @property
    def precision(self) -> str:
        """``"double-double"`` when the packing carries :attr:`positions_lo`, else ``"float64"``."""
        return PRECISIONS[self.positions_lo is not None]

    @property
    def potential(self) -> str | None:
        """The pair potential recorded in the metadata, if any."""
        return self.metadata.get("potential")

    def wrapped(self) -> np.ndarray:
        """Positions wrapped into a periodic box, shape (N, 2), float64.

        For double-double positions these are the high parts, wrapped by the
        float64 rule; ``box.wrap(positions, positions_lo)`` wraps both parts
        by whole box lengths, keeping their sum (see :meth:`Box.wrap`).
        """
        return self.box.wrap(self.positions)

    def replace(self, **changes) -> "Packing":
        """A new packing with some fields changed (``metadata`` is merged).

        Pass ``metadata=...`` to update keys; the old keys are kept unless
        overwritten. Use ``replace_metadata=True`` to drop them instead.
        New ``positions`` without ``positions_lo`` drop the low-order part
        (it belonged to the old positions).
        """
        replace_meta = changes.pop("replace_metadata", False)
        fields = {
            "positions": self.positions,
            "radii": self.radii,
            "box": self.box,
            "species": self.species,
            "metadata": self.metadata,
            "positions_lo": self.positions_lo,
        }
        unknown = set(changes) - set(fields)
        if unknown:
            raise ValidationError(f"unknown Packing field(s): {sorted(unknown)}")
        if "metadata" in changes and not replace_meta:
            merged = _thaw_json(self.metadata)
            merged.update(_thaw_json(dict(changes["metadata"])))
            changes["metadata"] = merged
        if "positions" in changes and "positions_lo" not in changes:
            changes["positions_lo"] = None
        fields.update(changes)
        return Packing(**fields)

    def spatially_sorted(self) -> tuple["Packing", np.ndarray]:
        """The same packing with its grains renumbered along a Hilbert curve, and the renumbering.

        Grains close in space get close indices, so the graph chain
        (:func:`granograph.contacts` ... :func:`granograph.grain_cells`) finds
        its data in cache at large N (see ``docs/graphs.md``, Speed). The
        physics is unchanged; only the numbering moves.

        Returns
        -------
        packing : Packing
            Grain k is grain ``order[k]`` of this packing (same positions,
            radii, species, box and metadata).
        order : ndarray (N,) int64, read-only
            A permutation. Map results back with it: for a per-grain array
            ``a`` of the sorted packing, ``b = np.empty_like(a); b[order] = a``
            is the same array in this packing's numbering; a grain index ``k``
            of the sorted packing is ``order[k]`` here.

        Examples
        --------
        >>> import numpy as np, granograph as gg
        >>> pk = gg.Packing([[3.0, 3.0], [0.5, 0.5], [3.0, 0.5], [0.5, 3.0]], [0.5] * 4, gg.Box(4.0, 4.0))
        >>> sorted_pk, order = pk.spatially_sorted()
        >>> order.tolist(), bool(np.array_equal(sorted_pk.positions, pk.positions[order]))
        ([1, 3, 0, 2], True)
        """
        from ._kernels.cells import hilbert_keys

        box = self.box
        if box.periodic:
            frame = box.wrap(self.positions) - np.asarray(box.origin, dtype=np.float64)
            lx, ly = box.lx, box.ly
        else:
            frame = self.positions - self.positions.min(axis=0)
            ext = frame.max(axis=0)
            lx, ly = float(max(ext[0], 1e-300)) * (1 + 1e-12), float(max(ext[1], 1e-300)) * (1 + 1e-12)
        # about one grain per cell of the curve's grid: bits = ceil(log2(n) / 2), in integers (a float log2
        # is a libm or SIMD routine whose last bit may differ between CPUs, and at n = 4^k that bit decides)
        bits = min(31, max(1, ((max(self.n, 2) - 1).bit_length() + 1) // 2))
        keys = hilbert_keys(np.ascontiguousarray(frame), float(lx), float(ly), bits)
        order = np.argsort(keys, kind="stable")
        order.setflags(write=False)
        lo = None if self.positions_lo is None else self.positions_lo[order]
        return Packing(self.positions[order], self.radii[order], box, self.species[order], self.metadata, lo), order

    def metadata_dict(self) -> dict:
        """A plain, mutable deep copy of the metadata."""
        return _thaw_json(self.metadata)

    def __repr__(self):
        kind = "periodic" if self.box.periodic else "open"
        precision = "" if self.positions_lo is None else f", precision={self.precision!r}"
        return (f"Packing(n={self.n}, phi={self.phi:.6g}, box={self.box.lx:.6g}x{self.box.ly:.6g} {kind}, "
                f"potential={self.potential!r}{precision})")

    # ---- native file format ----------------------------------------------
    def save(self, path) -> None:
        """Write the packing to a compressed ``.npz`` file, atomically.

        The file is written to a temporary name in the same folder and then
        renamed, so a killed writer never leaves a truncated file behind. A
        double-double packing stores its low-order part as ``positions_lo``
        (float64 packings write exactly the keys they always did).
        """
        path = os.fspath(path)
        header = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "box": self.box.to_dict(),
            "metadata": self.metadata_dict(),
        }
        arrays = {"positions": self.positions, "radii": self.radii, "species": self.species,
                  "header": np.array(json.dumps(header, allow_nan=True))}
        if self.positions_lo is not None:
            arrays["positions_lo"] = self.positions_lo
        with atomic_open(path, "wb", suffix=".npz") as fh:
            np.savez_compressed(fh, **arrays)

    @classmethod
    def load(cls, path) -> "Packing":
        """Read a packing written by :meth:`save`.

        Raises
        ------
        FormatError
            If the file is missing, truncated, not a granograph archive, or
            holds invalid values.
        """
        path = os.fspath(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                names = set(z.files)
                need = {"positions", "radii", "species", "header"}
                if not need <= names:
                    raise FormatError(f"not a granograph packing archive (missing {sorted(need - names)})", path)
                header = json.loads(str(z["header"][()]))
                positions = z["positions"]
                radii = z["radii"]
                species = z["species"]
                positions_lo = z["positions_lo"] if "positions_lo" in names else None
        except FormatError:
            raise
        except FileNotFoundError:
            raise FormatError("no such file", path) from None
        except IsADirectoryError:
            raise FormatError("is a directory, not a packing file", path) from None
        except PermissionError:
            raise FormatError("permission denied", path) from None
        except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
            raise FormatError(f"unreadable or truncated packing archive ({type(exc).__name__}: {exc})", path) from None
        if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
            raise FormatError(f"not a granograph packing archive (format {header.get('format') if isinstance(header, dict) else None!r})", path)
        if header.get("format_version", 0) > FORMAT_VERSION:
            raise FormatError(f"archive format version {header.get('format_version')} is newer than this granograph reads ({FORMAT_VERSION})", path)
        try:
            box = Box.from_dict(header["box"])
            return cls(positions, radii, box, species, header.get("metadata", {}), positions_lo)
        except (ValidationError, KeyError, TypeError) as exc:
            raise FormatError(f"invalid packing data: {exc}", path) from None
