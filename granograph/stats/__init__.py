"""Estimators of the stress ensemble (DESIGN §7): plain functions over arrays of Gamma_m samples.

- bins: :func:`shared_bins`, :func:`histograms` (:class:`Histograms`), :func:`bin_index`
- blocks: :func:`spatial_blocks` (labels of correlated samples)
- resample: :func:`bootstrap_counts` (block bootstrap of histograms)
- pairs: :func:`ratio_test` (:class:`RatioTest`), :func:`delta_alpha_binned`,
  :func:`delta_alpha_tilt` (:class:`DeltaAlpha`), :func:`rescaling_test` (:class:`Rescaling`)
- group: :func:`alphas_from_pairs`, :func:`alphas_joint` (:class:`Alphas`),
  :func:`fit_alpha_gamma` (:class:`AlphaGammaFit`)
- scaling: :func:`scaling_x`, :func:`fit_gamma_law` (:class:`GammaLawFit`)
- constraints (Gamma_m and the tile area A_m): :func:`delta_alphas_tilt` (:class:`DeltaAlphas`),
  :func:`alphas_joint_area` (:class:`AlphasArea`), :func:`constraint_test` (:class:`ConstraintTest`)
- tensorial: :func:`deviatoric` (:class:`DeviatoricParts`), :func:`deviatoric_stats`
  (:class:`DeviatoricStats`, :class:`ComponentStats`)
- autocorrelation (correlated frames of one run): :func:`integrated_autocorrelation_time`
  (:class:`AutocorrelationTime`), :func:`block_length`, :func:`time_blocks`, :func:`block_mean_error`

Formulas, assumptions and how each error is computed: docs/stats.md.
"""
from .bins import Histograms, bin_index, histograms, shared_bins
from .blocks import spatial_blocks
from .group import AlphaGammaFit, Alphas, alphas_from_pairs, alphas_joint, fit_alpha_gamma
from .pairs import DeltaAlpha, RatioTest, Rescaling, delta_alpha_binned, delta_alpha_tilt, ratio_test, rescaling_test
from .resample import bootstrap_counts
from .scaling import GammaLawFit, fit_gamma_law, scaling_x
from .constraints import (CONSTRAINTS, AlphasArea, ConstraintTest, DeltaAlphas, alphas_joint_area, constraint_test,
                          delta_alphas_tilt)
from .tensorial import ComponentStats, DeviatoricParts, DeviatoricStats, deviatoric, deviatoric_stats
from .autocorrelation import (AutocorrelationTime, block_length, block_mean_error, integrated_autocorrelation_time,
                              time_blocks)

__all__ = [
    "Histograms", "shared_bins", "histograms", "bin_index",
    "spatial_blocks", "bootstrap_counts",
    "RatioTest", "DeltaAlpha", "Rescaling", "ratio_test", "delta_alpha_binned", "delta_alpha_tilt", "rescaling_test",
    "Alphas", "AlphaGammaFit", "alphas_from_pairs", "alphas_joint", "fit_alpha_gamma",
    "GammaLawFit", "scaling_x", "fit_gamma_law",
    "CONSTRAINTS", "DeltaAlphas", "AlphasArea", "ConstraintTest", "delta_alphas_tilt", "alphas_joint_area",
    "constraint_test",
    "DeviatoricParts", "DeviatoricStats", "ComponentStats", "deviatoric", "deviatoric_stats",
    "AutocorrelationTime", "integrated_autocorrelation_time", "block_length", "time_blocks", "block_mean_error",
]
