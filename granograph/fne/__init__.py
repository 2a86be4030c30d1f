"""The force network ensemble (FNE): force sets drawn uniformly on a fixed contact network.

For a frictionless contact network (the geometry of a packing: its contacts
between non-rattlers, unit normals ``n_c`` and centre distances ``r_c``) a
force set is the vector ``f`` (Nc,) of normal force magnitudes with

- ``A f = 0``: every non-rattler in force balance (``A``, 2N' x Nc, holds
  ``+n_c`` in the rows of grain j and ``-n_c`` in those of grain i of contact
  ``c = (i, j)``; ``f_ij = f_c n_c`` is the force i exerts on j);
- ``f >= 0``: repulsive contacts;
- ``sum_c r_c f_c = Gamma_N``: the internal virial (trace of the total stress) fixed.

These force sets form a bounded convex polytope, and the FNE is the uniform
(flat) measure on it (Snoeijer, Vlugt, van Hecke and van Saarloos, PRL 92,
054302 (2004); Tighe, van Eerd and Vlugt, PRL 100, 238001 (2008); Tighe,
Snoeijer, Vlugt and van Hecke, Soft Matter 6, 2908 (2010)): the null model in
which every balanced, repulsive force set of the same geometry and virial is
equally likely. :func:`force_polytope` sets up the polytope (a basis of its
null space), :func:`sample_force_network_ensemble` runs the Markov chain and
returns :class:`FNESamples`, whose :meth:`FNESamples.network` is each sample as
a :class:`~granograph.ContactNetwork` for the rest of the pipeline.
:func:`integrated_autocorrelation_time` and :func:`effective_sample_size`
are the mixing diagnostics. See ``docs/fne.md``.

This package re-exports, so that ``granograph.fne.X`` keeps working, the names
of its four modules, one concept each:

- :mod:`~granograph.fne.values`: the value types, :class:`ForcePolytope` and :class:`FNESamples`;
- :mod:`~granograph.fne.polytope`: :func:`force_polytope`, which sets up the polytope;
- :mod:`~granograph.fne.sampler`: :func:`sample_force_network_ensemble`, the chain
  (:data:`FNE_METHODS`);
- :mod:`~granograph.fne.autocorrelation`: the mixing diagnostics,
  :func:`integrated_autocorrelation_time` and :func:`effective_sample_size`.

The chain's constants (``INTERIOR_MARGIN``, ``MIN_DIAGNOSTIC_SAMPLES``,
``SYNC_SWEEPS``, ``OBSERVABLE_M``) are importable here and read from their
modules: a change must be made there.
"""
from .autocorrelation import effective_sample_size, integrated_autocorrelation_time
from .polytope import INTERIOR_MARGIN, force_polytope  # noqa: F401
from .sampler import FNE_METHODS, sample_force_network_ensemble
# the chain's constants, importable here as before (the sampler reads them from .sampler)
from .sampler import MIN_DIAGNOSTIC_SAMPLES, OBSERVABLE_M, SYNC_SWEEPS  # noqa: F401
from .values import FNESamples, ForcePolytope

__all__ = ["ForcePolytope", "FNESamples", "force_polytope", "sample_force_network_ensemble",
           "integrated_autocorrelation_time", "effective_sample_size", "FNE_METHODS"]
