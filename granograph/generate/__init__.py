"""Packing generators: energy minimization and the two protocols of DESIGN §2.

- :func:`relax` — FIRE 2.0 minimization of any periodic packing;
- :func:`fixed_phi` — random start at a packing fraction, then relax;
- :func:`jam` — compress/decompress and re-minimize until jammed at a target
  Gamma_N or pressure;
- :func:`make_ensemble` — many packings, one file each, resumable.

See ``docs/generate.md``.
"""
from .minimize import FireParams, relax
from .protocols import bidisperse, fixed_phi, jam
from .ensemble import make_ensemble, member_seed, member_target

__all__ = ["FireParams", "relax", "fixed_phi", "jam", "bidisperse", "make_ensemble", "member_seed", "member_target"]
