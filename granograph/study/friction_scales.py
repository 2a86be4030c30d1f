"""The scales of the study with friction: :class:`FrictionScale` (the ensembles one run of
:func:`~granograph.study.reproduce_friction` makes) and the named ones, :data:`FRICTION_SCALES`.
"""
from __future__ import annotations

from dataclasses import dataclass

from .._checks import positive_int
from ..errors import ValidationError

__all__ = ["FrictionScale", "FRICTION_SCALES"]


@dataclass(frozen=True)
class FrictionScale:
    """The ensembles of one scale of :func:`~granograph.study.reproduce_friction`.

    Parameters
    ----------
    n : tuple of int
        System sizes N.
    mus : tuple of float
        Friction coefficients; 0 is the frictionless reference made with the same contact law and protocol.
    count : int
        Packings per (mu, N), their target pressures log-spaced over ``pressure_range``
        (:func:`~granograph.generate.member_target`).
    pressure_range : (float, float)
        ``(lo, hi)`` of the target pressure ``Gamma_N / (2 lx ly)``, in units of ``kn`` (the overlap scale).
    m : tuple of int
        Cluster sizes.
    seed : int
        Ensemble seed (the same seeds at every mu, so mu = 0.1 and 1.0 start from the same random states).
    compress_steps, tail_stages, frictionless_steps : int
        The generator's compression (:func:`granograph.frictional_jam`): shortened from its defaults
        (200 000 and 20 000 steps) to the settings of the LAMMPS comparison (docs/generate.md).
    """

    n: tuple
    mus: tuple
    count: int
    pressure_range: tuple
    m: tuple
    seed: int = 2015
    compress_steps: int = 20_000
    tail_stages: int = 20
    frictionless_steps: int = 2_000

    def __post_init__(self):
        lo, hi = self.pressure_range
        if not 0 < lo <= hi:
            raise ValidationError(f"pressure_range must be (lo, hi) with 0 < lo <= hi, got {self.pressure_range!r}")
        if any(mu < 0 for mu in self.mus) or not self.mus:
            raise ValidationError(f"mus must be friction coefficients >= 0, got {self.mus!r}")
        positive_int("count", self.count)

    def name(self, mu: float, n: int) -> str:
        """The ensemble folder of (mu, N): ``fric-mu{mu:g}-N{n}``."""
        return f"fric-mu{mu:g}-N{n}"

    def jobs(self) -> list:
        """``(name, protocol, count, n, params)`` of every ensemble, in the order they are made."""
        out = []
        for n in self.n:
            for mu in self.mus:
                out.append((self.name(mu, n), "frictional-jam", self.count, n,
                            dict(mu=float(mu), target_pressure=tuple(self.pressure_range),
                                 compress_steps=self.compress_steps, tail_stages=self.tail_stages,
                                 frictionless_steps=self.frictionless_steps, strict=False)))
        return out


#: The scales of ``granograph reproduce --friction --scale``.
FRICTION_SCALES = {
    "quick": FrictionScale(n=(256,), mus=(0.0, 0.1, 0.5, 1.0), count=8, pressure_range=(1e-4, 1e-2), m=(8, 24)),
    "medium": FrictionScale(n=(512,), mus=(0.0, 0.1, 0.5, 1.0), count=24, pressure_range=(1e-4, 1e-2),
                            m=(8, 24, 64)),
    "paper": FrictionScale(n=(1024,), mus=(0.0, 0.1, 0.5, 1.0), count=32, pressure_range=(1e-4, 1e-2),
                           m=(8, 24, 128)),
}
