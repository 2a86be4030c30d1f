"""The random start of both protocols (DESIGN §2): the binary mixture, its box and uniform random positions.

Positions are drawn as ``rng.uniform(0, [lx, ly], (n, 2))`` after the mixture is laid out (first the small
grains, species 0, then the large ones, species 1), so that with ``rng = numpy.random.default_rng(seed)`` the
initial state is the one the LAMMPS peer scripts use for the same seed. :func:`redraw` draws a fresh start in
the same box from the same stream (the restarts of :func:`granograph.jam`).
"""
from __future__ import annotations

import numpy as np

from .._checks import positive_int, positive_number
from .._seeds import seeded
from ..box import Box
from ..errors import ValidationError
from ..packing import Packing

__all__ = ["bidisperse", "box_for", "initial", "redraw"]


def bidisperse(n, size_ratio=1.4, fraction_small=0.5):
    """Radii and species of the binary mixture: first the small grains, then the large.

    Parameters
    ----------
    n : int
        Number of grains, > 0.
    size_ratio : float
        Large over small diameter, >= 1 (1.4). The large diameter is 1.
    fraction_small : float
        Fraction of small grains by number, in [0, 1] (0.5); the count is
        ``round(n * fraction_small)``.

    Returns
    -------
    radii : ndarray (n,) float64
    species : ndarray (n,) int64, 0 = small, 1 = large
    """
    n = positive_int("n", n)
    size_ratio = positive_number("size_ratio", size_ratio)
    if size_ratio < 1.0:
        raise ValidationError(f"size_ratio is large over small diameter and must be >= 1, got {size_ratio!r}")
    try:
        fs = float(fraction_small)
    except (TypeError, ValueError):
        raise ValidationError(f"fraction_small must be a number, got {fraction_small!r}") from None
    if not (0.0 <= fs <= 1.0):
        raise ValidationError(f"fraction_small must be in [0, 1], got {fraction_small!r}")
    n_small = int(round(n * fs))
    species = np.ones(n, dtype=np.int64)
    species[:n_small] = 0
    diameters = np.where(species == 0, 1.0 / size_ratio, 1.0).astype(np.float64)
    return 0.5 * diameters, species


def box_for(radii, phi, aspect):
    """The periodic box of aspect ratio ``lx / ly = aspect`` in which grains ``radii`` fill fraction ``phi``."""
    area = float(np.sum(np.pi * radii * radii) / phi)
    ly = float(np.sqrt(area / aspect))
    return Box(aspect * ly, ly)


def initial(n, phi, rng, size_ratio, fraction_small, aspect):
    """The uniform random start: ``(Packing, recorded seed, Generator)``; the generator goes on to draw the
    starts of the restarts."""
    radii, species = bidisperse(n, size_ratio, fraction_small)
    phi = positive_number("phi", phi)
    aspect = positive_number("aspect", aspect)
    box = box_for(radii, phi, aspect)
    gen, seed = seeded(rng)
    pos = gen.uniform(0.0, [box.lx, box.ly], size=(n, 2))
    return Packing(pos, radii, box, species), seed, gen


def redraw(start: Packing, gen) -> Packing:
    """A fresh uniform random start in ``start``'s box with its grains, drawn from ``gen``."""
    pos = gen.uniform(0.0, [start.box.lx, start.box.ly], size=(start.n, 2))
    return Packing(pos, start.radii, start.box, start.species)
