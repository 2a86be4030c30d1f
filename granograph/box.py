"""The simulation box: periodic rectangular (torus) or open (a frame in the plane)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._kernels.ddouble import renorm_into, wrap_dd_into
from .errors import ValidationError

__all__ = ["Box"]


@dataclass(frozen=True)
class Box:
    """A rectangular box ``[x0, x0 + lx) x [y0, y0 + ly)``.

    Parameters
    ----------
    lx, ly : float
        Side lengths (units of the large-grain diameter). Must be finite and > 0.
    periodic : bool
        True (default): periodic in both directions, the packing lives on a
        torus. False: open boundaries; ``lx, ly`` then only describe the frame
        (for plots and the packing fraction) and no minimum image is applied.
    origin : tuple of float
        Lower-left corner ``(x0, y0)``.

    Examples
    --------
    >>> b = Box(10.0, 5.0)
    >>> b.area
    50.0
    """

    lx: float
    ly: float
    periodic: bool = True
    origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        for name in ("lx", "ly"):
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise ValidationError(f"Box.{name} must be a number, got {v!r}") from None
            if not math.isfinite(v) or v <= 0.0:
                raise ValidationError(f"Box.{name} must be finite and > 0, got {v!r}")
            object.__setattr__(self, name, v)
        if not isinstance(self.periodic, (bool, np.bool_)):
            raise ValidationError(f"Box.periodic must be True or False, got {self.periodic!r}")
        object.__setattr__(self, "periodic", bool(self.periodic))
        try:
            ox, oy = (float(c) for c in self.origin)
        except (TypeError, ValueError):
            raise ValidationError(f"Box.origin must be two numbers, got {self.origin!r}") from None
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise ValidationError(f"Box.origin must be finite, got {self.origin!r}")
        object.__setattr__(self, "origin", (ox, oy))

    @classmethod
    def square(cls, length: float, periodic: bool = True) -> "Box":
        """A square box of side ``length``."""
        return cls(length, length, periodic)

    @property
    def lengths(self) -> np.ndarray:
        """``(2,) float64`` array ``[lx, ly]``."""
        return np.array([self.lx, self.ly], dtype=np.float64)

    @property
    def area(self) -> float:
        """Box area ``lx * ly``."""
        return self.lx * self.ly

    def wrap(self, positions, positions_lo=None):
        """Positions wrapped into the box (periodic boxes only; open boxes unchanged).

        Parameters
        ----------
        positions : array_like, shape (N, 2)
        positions_lo : array_like, shape (N, 2), optional
            Low-order parts of double-double positions (the position is
            ``positions + positions_lo``; see ``docs/conventions.md``,
            Precision).

        Returns
        -------
        ndarray, shape (N, 2), float64
            Without ``positions_lo``: the wrapped positions, in ``[o, o + L)``.
        (hi, lo) : tuple of two ndarrays, shape (N, 2), float64
            With ``positions_lo``: the double-double positions moved by whole
            box lengths, exact whenever the wrapped value is a double-double
            (always for grains already inside, and, with the origin at 0, for
            every grain outside except those less than L / 2 below 0), else
            within ``2^-104 L``. The exact
            value lies in ``[o, o + L)``; its high part can round onto ``o + L``.

        Examples
        --------
        >>> import numpy as np
        >>> hi, lo = Box(10.0, 10.0).wrap([[12.5, -3.0]], [[2.0**-60, 0.0]])
        >>> hi.tolist(), bool(lo[0, 0] == 2.0**-60)
        ([[2.5, 7.0]], True)
        """
        if positions_lo is not None:
            return self._wrap_dd(positions, positions_lo)
        p = np.array(positions, dtype=np.float64)
        if not self.periodic:
            return p
        o = np.asarray(self.origin)
        p = o + np.mod(p - o, self.lengths)
        # np.mod can return exactly L for tiny negative inputs.
        p = np.where(p >= o + self.lengths, o, p)
        return p

    def _wrap_dd(self, positions, positions_lo):
        hi = np.array(positions, dtype=np.float64, order="C")
        lo = np.array(positions_lo, dtype=np.float64, order="C")
        if hi.ndim != 2 or hi.shape[1] != 2 or lo.shape != hi.shape:
            raise ValidationError(f"positions and positions_lo must both have shape (N, 2), got {hi.shape} and {lo.shape}")
        renorm_into(hi, lo)
        if not self.periodic:
            return hi, lo
        out_hi, out_lo = np.empty_like(hi), np.empty_like(lo)
        wrap_dd_into(hi, lo, (self.origin[0], self.origin[1]), (self.lx, self.ly), out_hi, out_lo,
                     np.empty(hi.shape, np.int64))
        return out_hi, out_lo

    def minimum_image(self, vectors) -> tuple[np.ndarray, np.ndarray]:
        """Minimum-image separation vectors and the integer image shifts used.

        Parameters
        ----------
        vectors : array_like, shape (M, 2)
            Raw differences ``x_j - x_i``.

        Returns
        -------
        d : ndarray, shape (M, 2), float64
            ``vectors + shifts * [lx, ly]``.
        shifts : ndarray, shape (M, 2), int64
            Image shift of j relative to i (zero for open boxes).
        """
        v = np.asarray(vectors, dtype=np.float64)
        if not self.periodic:
            return v.copy(), np.zeros(v.shape, dtype=np.int64)
        L = self.lengths
        s = -np.rint(v / L)
        return v + s * L, s.astype(np.int64)

    def to_dict(self) -> dict:
        """JSON-able description (for file headers and ``info --json``)."""
        return {"lx": self.lx, "ly": self.ly, "periodic": self.periodic, "origin": list(self.origin)}

    @classmethod
    def from_dict(cls, d) -> "Box":
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(d["lx"], d["ly"], d.get("periodic", True), tuple(d.get("origin", (0.0, 0.0))))
        except (KeyError, TypeError) as exc:
            raise ValidationError(f"bad box description {d!r}: {exc}") from None
