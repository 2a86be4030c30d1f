"""The cost model of :func:`~granograph.study.reproduce`: what a packing costs on a machine, and how it grows with N.

A :class:`Calibration` holds the measured seconds per packing of a scale's two
protocols at a small N (:func:`~granograph.study.calibrate` measures it);
:meth:`Scale.packing_seconds <granograph.study.Scale.packing_seconds>` scales
them to any N with the exponents here. Where the exponents come from:
docs/tutorial.md ("Where the cost model's numbers come from").
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Calibration", "JAM_EXPONENT", "FIXED_PHI_EXPONENT"]

#: Seconds per jammed packing grow as N^JAM_EXPONENT (the bisection's re-minimizations slow down with N).
#: The timings it was fitted to: docs/tutorial.md ("Where the cost model's numbers come from").
JAM_EXPONENT = 2.2
#: Seconds per fixed-phi packing (one minimization) grow as N^FIXED_PHI_EXPONENT (fitted as JAM_EXPONENT).
FIXED_PHI_EXPONENT = 1.5


@dataclass(frozen=True)
class Calibration:
    """Measured seconds per packing of a scale's two protocols at a small N on one machine (:func:`calibrate`).

    ``jam_seconds`` is the mean over jammed packings at the low, middle
    (geometric) and high target Gamma_N of the scale's range (a failed one
    counts with the time it took); ``fixed_phi_seconds`` the mean over one
    packing at each of the scale's phi; ``seconds`` what the calibration took
    in all, loading the compiled kernels included; ``machine`` names the
    machine (host, CPU, core count) and the granograph version.
    """

    n: int
    jam_seconds: float
    fixed_phi_seconds: float
    seconds: float
    machine: dict

    def to_dict(self) -> dict:
        return {"n": self.n, "jam_seconds": self.jam_seconds, "fixed_phi_seconds": self.fixed_phi_seconds,
                "seconds": self.seconds, "machine": dict(self.machine)}

    @classmethod
    def from_dict(cls, d: dict) -> "Calibration":
        return cls(int(d["n"]), float(d["jam_seconds"]), float(d["fixed_phi_seconds"]), float(d["seconds"]),
                   dict(d["machine"]))

    def describe(self) -> str:
        """One line for the log: ``"jam T s, fixed-phi T s a packing at N = n"``, the times to two digits."""
        return (f"jam {self.jam_seconds:.2g} s, fixed-phi {self.fixed_phi_seconds:.2g} s a packing at "
                f"N = {self.n}")
