"""The one way a user's ``rng`` argument (``int | SeedSequence | Generator | None``) becomes a generator.

numpy's :func:`numpy.random.default_rng` does the work; these add the recorded seed (so every generated
packing can be made again bit for bit from its metadata) and one clear error for a bad value.
"""
from __future__ import annotations

import numpy as np

from .errors import ValidationError

__all__ = ["generator", "seeded"]


def generator(rng) -> np.random.Generator:
    """A :class:`numpy.random.Generator` from an int seed (>= 0), a SeedSequence, a Generator (used as
    given) or None (fresh entropy)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, np.random.SeedSequence):
        return np.random.default_rng(rng)
    return np.random.default_rng(_seed(rng))


def seeded(rng):
    """``(Generator, seed)``: as :func:`generator`, and the int seed to record.

    ``None`` draws fresh entropy and records it; a Generator is used as given and its seed recorded as
    None; a SeedSequence is recorded as None too.
    """
    if rng is None:
        seed = int(np.random.SeedSequence().entropy)
        return np.random.default_rng(seed), seed
    if isinstance(rng, (np.random.Generator, np.random.SeedSequence)):
        return generator(rng), None
    seed = _seed(rng)
    return np.random.default_rng(seed), seed


def _seed(rng) -> int:
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, (bool, np.bool_)):
        if rng < 0:
            raise ValidationError(f"rng seed must be >= 0, got {rng}")
        return int(rng)
    raise ValidationError(f"rng must be an int seed, a numpy.random.Generator or None, got {type(rng).__name__}")
