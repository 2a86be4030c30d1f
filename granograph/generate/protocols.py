"""The two generation protocols of DESIGN §2, by their old address.

The protocols live in their own modules: :mod:`granograph.generate.fixed_fraction` (:func:`fixed_phi`),
:mod:`granograph.generate.jamming` (:func:`jam`), with the random start in :mod:`granograph.generate.initial`
and the settings in :mod:`granograph.generate.settings`. This module re-exports their public names so that
scripts written against ``granograph.generate.protocols`` keep working.
"""
from .._seeds import seeded as resolve_rng
from .fixed_fraction import fixed_phi
from .initial import bidisperse
from .jamming import JUMP_SLOPES, MAX_COLLAPSES, MAX_RESTARTS, STALLED_TRIALS, jam
from .settings import NUMBERINGS

__all__ = ["fixed_phi", "jam", "bidisperse", "resolve_rng", "NUMBERINGS", "MAX_COLLAPSES", "MAX_RESTARTS",
           "STALLED_TRIALS", "JUMP_SLOPES"]
