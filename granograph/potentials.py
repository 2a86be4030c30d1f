"""The two pair potentials of the model system (DESIGN §2).

``soft-sphere`` (default): V = (1/2)(1 - r/sigma)^2 for r < sigma = R_i + R_j,
force magnitude delta / sigma^2 with delta = sigma - r.

``linear-spring``: V = (1/2) delta^2, force magnitude delta (k = 1); the
LAMMPS reference data use this one.

Energy is in units of the interaction strength, lengths in units of the large
diameter.
"""
from __future__ import annotations

import numpy as np

from .errors import ValidationError

__all__ = ["POTENTIALS", "DEFAULT_POTENTIAL", "potential_code", "pair_force", "pair_energy"]

#: Names of the supported potentials mapped to the integer code the kernels use.
POTENTIALS = {"soft-sphere": 0, "linear-spring": 1}
DEFAULT_POTENTIAL = "soft-sphere"


def potential_code(name: str | None) -> int:
    """Kernel code of potential ``name`` (None means the default).

    Raises
    ------
    ValidationError
        For an unknown name.
    """
    if name is None:
        name = DEFAULT_POTENTIAL
    try:
        return POTENTIALS[name]
    except (KeyError, TypeError):
        raise ValidationError(f"unknown potential {name!r}; choose one of {sorted(POTENTIALS)}") from None


def pair_force(delta, sigma, potential: str | None = None):
    """Repulsive force magnitude for overlap ``delta`` and contact distance ``sigma``."""
    delta = np.asarray(delta, dtype=np.float64)
    if potential_code(potential) == 0:
        return delta / (np.asarray(sigma, dtype=np.float64) ** 2)
    return delta.copy()


def pair_energy(delta, sigma, potential: str | None = None):
    """Pair energy for overlap ``delta`` and contact distance ``sigma``."""
    delta = np.asarray(delta, dtype=np.float64)
    if potential_code(potential) == 0:
        return 0.5 * (delta / np.asarray(sigma, dtype=np.float64)) ** 2
    return 0.5 * delta * delta
