"""granograph: statistical mechanics of static granular packings.

Pipeline: ``Packing -> ContactNetwork -> VoidGraph -> HeightField -> stresses,
clusters -> ensemble statistics``. See ``docs/`` and DESIGN conventions in
``docs/conventions.md``.
"""

from ._provenance import VERSION
from .box import Box
from .contacts import ContactNetwork, contacts, find_pairs
from .errors import (ClosureWarning, ConvergenceError, DamagedFrameWarning, FormatError, GranographError,
                     InsufficientDataError, PrecisionWarning, TopologyError, ValidationError)
from .packing import Packing
from .potentials import DEFAULT_POTENTIAL, POTENTIALS
from .voids import VoidGraph, void_graph
from .heights import HeightField, expected_jumps, height_field
from .stress import GrainCells, grain_cells, grain_stresses, stress_invariants, total_stress
from .clusters import (Cluster, ClusterSet, cluster_areas, cluster_gamma, cluster_kappa, cluster_stresses,
                       cluster_tile_areas, sample_clusters)
from .summary import summarize
from .hessian import Hessian, ZeroModes, hessian
from .generate import FireParams, fixed_phi, jam, relax
from .generate import make_ensemble
from .generate import frictional_contacts, frictional_fixed_phi, frictional_jam
from .ensemble import Ensemble, GammaSamples, Trajectory, open_and_sample, open_ensemble, open_trajectory
from .analysis import Analysis, GroupResult, analyze
from .fne import FNESamples, ForcePolytope, force_polytope, sample_force_network_ensemble
from . import fne  # the force network ensemble (docs/fne.md)
from ._pool import buffer_pool_info, reuse_buffers
from . import io, plot, study  # readers and writers (gg.io, docs/io.md); figures (gg.plot)
from . import stats  # estimators of the stress ensemble (gg.stats, docs/stats.md)

__version__ = VERSION

load = Packing.load

__all__ = [
    "Box", "Packing", "ContactNetwork", "contacts", "find_pairs", "load",
    "GranographError", "ValidationError", "FormatError", "ConvergenceError", "TopologyError", "InsufficientDataError",
    "PrecisionWarning", "ClosureWarning", "DamagedFrameWarning", "POTENTIALS", "DEFAULT_POTENTIAL", "__version__",
    "VoidGraph", "void_graph", "HeightField", "height_field", "expected_jumps",
    "GrainCells", "grain_cells", "grain_stresses", "total_stress", "stress_invariants",
    "Cluster", "ClusterSet", "sample_clusters", "cluster_stresses", "cluster_gamma", "cluster_kappa", "cluster_areas",
    "cluster_tile_areas",
    "summarize", "Hessian", "ZeroModes", "hessian", "fixed_phi", "jam", "relax", "FireParams",
    "make_ensemble", "Ensemble", "GammaSamples", "open_ensemble", "open_and_sample", "Trajectory",
    "open_trajectory", "Analysis", "GroupResult", "analyze",
    "reuse_buffers", "buffer_pool_info",
    "FNESamples", "ForcePolytope", "force_polytope", "sample_force_network_ensemble",
    "frictional_fixed_phi", "frictional_jam", "frictional_contacts",
]
