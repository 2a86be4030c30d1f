"""The stress-ensemble test over ensembles of packings: :func:`analyze` (``granograph analyze``).

Packings are grouped by protocol, potential, N and phi (the ``jam`` packings
of one N and potential form one near-jamming group whatever their phi_J).
For every group and cluster size m:

- the scaling form: ``x = N' Gamma_m / Gamma_N`` (N' = non-rattlers) of all
  clusters, and the maximum-likelihood ``a`` of ``P_m(x) = C x^{m a} exp(-a x)``
  (:func:`granograph.stats.fit_gamma_law`), pooled over the group and per
  packing, errors from spatial blocks (cluster-robust);
- delta-alpha of pairs of packings neighbouring in Gamma_N / N' by the
  exponential tilt (:func:`granograph.stats.delta_alpha_tilt`), alpha_p up to
  one constant by least squares over the graph of pairs and by one joint
  multinomial fit (:func:`granograph.stats.alphas_joint`);
- where the group spans a range of Gamma_N, the equation of state
  ``alpha = C + b N' / Gamma_N`` (:func:`granograph.stats.fit_alpha_gamma`),
  the constant fixed by the scaling form's ``alpha = a N' / Gamma_N``.

- the deviatoric parts of Sigma_A (shear, normal difference) at fixed
  Gamma_m: means and variances in bins of Gamma_m, their correlation with it
  and a Gaussianity test (:func:`granograph.stats.deviatoric_stats`);
- with ``constraints="gamma,area"``: the two-constraint tilts
  (delta-alpha, delta-alpha_A) of the same pairs, the joint two-constraint
  fit and the model test of one constraint against two
  (:func:`granograph.stats.constraint_test`).

Unusable packings (unreadable, not converged, unjammed) and fits that lack
data (pairs that do not overlap, groups of one packing) are skipped and
counted with their reason, never fitted silently.

This package re-exports, so that ``granograph.analysis.X`` keeps working, the
names of its five modules, one concept each:

- :mod:`~granograph.analysis.results`: the values, :class:`Analysis` and
  :class:`GroupResult` (with their JSON form, ``to_dict``);
- :mod:`~granograph.analysis.run`: :func:`analyze`,
  :func:`constraints_arg`, :data:`DEFAULT_M`;
- :mod:`~granograph.analysis.groups`: which packings are fitted together
  (``group_by``: :data:`GROUP_BY`, :func:`group_key`, :class:`GroupBy`);
- :mod:`~granograph.analysis.fits`: the fits of one (group, m) and the
  counting of skipped fits (their limits, ``JOINT_MAX`` ... ``PAIRS_PER_TASK``,
  are read from that module: a change must be made there);
- :mod:`~granograph.analysis.output`: the result files, :func:`format_table`
  and :func:`group_bins`.
"""
from .output import format_table, group_bins
from .results import X_NOTE, Analysis, GroupResult
from .groups import GROUP_BY, GroupBy, group_key
from .run import DEFAULT_M, analyze, constraints_arg
# the limits of the fits, importable here as before (analyze reads them from .fits and .run)
from .fits import DEVIATORIC_BINS, JOINT_MAX, JOINT_MAX_AREA, MODEL_TEST_LEVEL, PAIRS_PER_TASK, SPAN  # noqa: F401
from .run import NEIGHBOURS  # noqa: F401

__all__ = ["analyze", "Analysis", "GroupResult", "group_key", "group_bins", "format_table", "constraints_arg",
           "DEFAULT_M", "X_NOTE", "GROUP_BY", "GroupBy"]
