"""granograph.plot: the field's standard figures, built from the pipeline's values.

Every function draws on ``ax`` (a new pyplot figure's axes when None),
returns that Axes (the artists it added are named in each docstring), never
calls ``plt.show()`` and never picks a backend (``matplotlib.use`` is the
application's call; the CLI makes it); matplotlib is imported only when a
function is called, so ``import granograph`` does not import it. Colours are
the Okabe–Ito palette and the "cividis" colour map (both colour-blind safe).
Guide: ``docs/plot.md``.

- graphs of one packing: :func:`force_chains`, :func:`grain_cells`,
  :func:`force_tiling`, :func:`height_map`, :func:`height_space`;
- ensemble statistics (arrays or :mod:`granograph.stats` results):
  :func:`gamma_distributions`, :func:`ratio_test`, :func:`rescaled`,
  :func:`scaling_collapse`, :func:`alpha_vs_gamma`, :func:`a_vs_z`;
- a run at a glance (a :class:`~granograph.Trajectory` or its table):
  :func:`run_series`, :func:`jamming_scaling`, :func:`trajectory_overview`.
"""
from ._common import CMAP, MARKERS, OKABE_ITO
from .graphs import force_chains, force_tiling, grain_cells, height_map, height_space
from .stats import a_vs_z, alpha_vs_gamma, gamma_distributions, ratio_test, rescaled, scaling_collapse
from .trajectory import jamming_scaling, run_series, trajectory_overview

__all__ = ["force_chains", "grain_cells", "force_tiling", "height_map", "height_space",
           "gamma_distributions", "ratio_test", "rescaled", "scaling_collapse", "alpha_vs_gamma", "a_vs_z",
           "run_series", "jamming_scaling", "trajectory_overview", "OKABE_ITO", "MARKERS", "CMAP"]
