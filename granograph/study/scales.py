"""The scales of the study: :class:`Scale` (the ensembles one run of :func:`~granograph.study.reproduce` makes,
and what they are expected to cost) and the named ones, :data:`SCALES`.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from .cost import FIXED_PHI_EXPONENT, JAM_EXPONENT, Calibration

__all__ = ["Scale", "SCALES"]


@dataclass(frozen=True)
class Scale:
    """The ensembles of one scale of :func:`reproduce`."""

    n: tuple            # system sizes N
    jam_count: int      # near-jamming packings per N, Gamma_N log-spaced over gamma_range
    gamma_range: tuple  # (lo, hi) of the target Gamma_N
    phis: tuple         # fixed packing fractions
    phi_count: int      # packings per (phi, N)
    m: tuple            # cluster sizes
    seed: int = 2015

    def jobs(self) -> list:
        """``(name, protocol, count, n, params)`` of every ensemble, in the order :func:`reproduce` makes them."""
        out = []
        for n in self.n:
            out.append((f"jam-N{n}", "jam", self.jam_count, n, dict(target_gamma=self.gamma_range)))
            out += [(f"phi{phi:g}-N{n}", "fixed-phi", self.phi_count, n, dict(phi=phi)) for phi in self.phis]
        return out

    def packing_seconds(self, protocol: str, n: int, calibration: Calibration | None = None) -> float:
        """Expected seconds to make one packing of ``protocol`` at ``n`` grains, in one process.

        With a :class:`Calibration`: its measured cost at its N scaled by
        ``(n / N_cal)^x`` (x = :data:`JAM_EXPONENT` or
        :data:`FIXED_PHI_EXPONENT`). Without: a fixed model, 3 s a jammed
        packing and 0.5 s a fixed-phi one at N = 1024, scaled the same way
        (the timings behind it: docs/tutorial.md; only a calibration speaks
        for the machine at hand).
        """
        if protocol == "jam":
            base, n0, x = (3.0, 1024, JAM_EXPONENT) if calibration is None else \
                (calibration.jam_seconds, calibration.n, JAM_EXPONENT)
        else:
            base, n0, x = (0.5, 1024, FIXED_PHI_EXPONENT) if calibration is None else \
                (calibration.fixed_phi_seconds, calibration.n, FIXED_PHI_EXPONENT)
        return base * (n / n0) ** x

    def expected_seconds(self, workers: int, calibration: Calibration | None = None, todo: dict | None = None
                         ) -> float:
        """Expected wall time with ``workers`` processes.

        Generation: :meth:`packing_seconds` of every packing (only the
        ``todo[name]`` packings still to make of an ensemble, when given);
        the analysis at 0.04 s per packing and m at N = 1024, growing as N;
        both divided among ``min(workers, cores)``. Then the fits and the
        figures, which run in this process: 10 s and 0.3 s per (ensemble, m)
        group with a calibration, a flat 60 s without. Where these numbers
        come from: docs/tutorial.md ("Where the cost model's numbers come
        from").
        """
        gen = ana = 0.0
        jobs = self.jobs()
        for name, protocol, count, n, _ in jobs:
            made = count if todo is None else todo.get(name, count)
            gen += made * self.packing_seconds(protocol, n, calibration)
            ana += count * 0.04 * (n / 1024) * len(self.m)
        rest = 60.0 if calibration is None else 10.0 + 0.3 * len(jobs) * len(self.m)
        return (gen + ana) / max(1, min(workers, os.cpu_count() or 1)) + rest


#: The scales of ``granograph reproduce --scale``.
SCALES = {
    "quick": Scale(n=(512,), jam_count=24, gamma_range=(1e-5, 1e-3), phis=(0.86, 0.88, 0.90, 0.925, 0.95, 1.0),
                   phi_count=6, m=(8, 24)),
    "paper": Scale(n=(1024, 4096), jam_count=64, gamma_range=(1e-5, 1e-3),
                   phis=(0.85, 0.875, 0.90, 0.925, 0.95, 0.975, 1.0), phi_count=24, m=(8, 24, 128)),
}
