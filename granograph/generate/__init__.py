"""Packing generators: energy minimization and the two protocols of DESIGN §2.

- :func:`relax` — FIRE 2.0 minimization of any periodic packing;
- :func:`fixed_phi` — random start at a packing fraction, then relax;
- :func:`jam` — compress/decompress and re-minimize until jammed at a target
  Gamma_N or pressure;
- :func:`make_ensemble` — many packings, one file each, resumable;
- :func:`dilation_response` — the linear response of a jammed packing to a
  dilation (where ``jam`` starts its decompressions);
- :func:`frictional_fixed_phi`, :func:`frictional_jam` — static frictional
  packings (damped granular dynamics, LAMMPS's ``pair_style granular`` law),
  and :func:`frictional_contacts`, their contact network with full forces.

See ``docs/generate.md``.
"""
from .settings import FireParams, MinimizerSettings, SearchSettings
from .minimize import relax
from .initial import bidisperse
from .fixed_fraction import fixed_phi
from .jamming import jam
from .ensemble import make_ensemble, member_seed, member_target
from .response import DilationResponse, dilation_response
from .settings import ContactLaw, FrictionalSearch, FrictionalSettings
from .frictional import frictional_fixed_phi, frictional_jam
from .granular import frictional_contacts

__all__ = ["FireParams", "MinimizerSettings", "SearchSettings", "relax", "fixed_phi", "jam", "bidisperse", "make_ensemble", "member_seed", "member_target",
           "DilationResponse", "dilation_response", "ContactLaw", "FrictionalSettings", "FrictionalSearch",
           "frictional_fixed_phi", "frictional_jam", "frictional_contacts"]
