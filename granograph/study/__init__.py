"""The stress-ensemble study in one call: :func:`reproduce` (``granograph reproduce``) and its figures.

:func:`reproduce` generates a near-jamming ensemble with the jamming protocol
over a range of Gamma_N and compressed ensembles at fixed phi, analyses them
(:func:`granograph.analyze`), draws the field's standard figures
(:func:`draw`, one per name of :data:`FIGURES`) as PNG and PDF, and writes
``results.json`` (every fitted number with its error, beside the study's)
and ``report.md``. Generation is resumable: a killed run picks up the
packings it had not finished.

Layout of the output folder::

    OUT/ensembles/jam-N512/packing-00000.npz ...   near jamming, Gamma_N log-spaced
    OUT/ensembles/phi0.95-N512/...                  fixed phi
    OUT/analysis/{results.json, packings.csv, alphas.csv, pairs.csv, histograms.csv}
    OUT/figures/{height_map, force_chains, ...}.{png, pdf}
    OUT/results.json, OUT/report.md

This package re-exports, so that ``granograph.study.X`` keeps working, the
names of its modules, one concept each:

- :mod:`~granograph.study.scales`: :class:`Scale` and the named :data:`SCALES`;
- :mod:`~granograph.study.cost`: the cost model, :class:`Calibration` and the
  exponents (``JAM_EXPONENT``, ``FIXED_PHI_EXPONENT``);
- :mod:`~granograph.study.calibration`: :func:`calibrate`, which measures it
  on this machine, and the calibration a run records (``CALIBRATION_FILE``);
- :mod:`~granograph.study.figures`: :func:`draw`, :func:`save_figure`, :func:`save_drawn`,
  :func:`draw_all` and the figure names :data:`FIGURES` (the groups they show:
  :mod:`~granograph.study.groups`);
- :mod:`~granograph.study.report`: the reference numbers :data:`STUDY`,
  :func:`delta_alpha_across_m`, ``results.json`` and ``report.md``;
- :mod:`~granograph.study.load`: :func:`load_analysis`;
- :mod:`~granograph.study.run`: :func:`reproduce`;
- the study with friction (docs/friction.md): :mod:`~granograph.study.friction_scales`
  (:class:`FrictionScale`, :data:`FRICTION_SCALES`), :mod:`~granograph.study.friction_report`
  (:func:`jamming_points`, :func:`friction_rows`, its ``report.md``),
  :mod:`~granograph.study.friction_figures` (:data:`FRICTION_FIGURES`, :func:`draw_friction`) and
  :mod:`~granograph.study.friction` (:func:`reproduce_friction`).

The constants are importable here and read from their modules: a change (or a
test's monkeypatch) must be made there, e.g. ``granograph.study.calibration.calibrate``.
"""
from .calibration import CALIBRATION_FILE, CALIBRATION_N, calibrate  # noqa: F401
from .cost import FIXED_PHI_EXPONENT, JAM_EXPONENT, Calibration  # noqa: F401
from .figures import FIGURES, draw, draw_all, save_drawn, save_figure
from .friction import reproduce_friction
from .friction_figures import FRICTION_FIGURES, draw_friction, draw_friction_figures
from .friction_report import friction_rows, jamming_points
from .friction_scales import FRICTION_SCALES, FrictionScale
from .load import load_analysis
from .report import STUDY, delta_alpha_across_m
from .run import reproduce
from .scales import SCALES, Scale

__all__ = ["reproduce", "draw", "draw_all", "save_figure", "save_drawn", "load_analysis", "delta_alpha_across_m", "SCALES",
           "FIGURES", "STUDY", "Scale", "Calibration", "calibrate", "reproduce_friction", "FrictionScale",
           "FRICTION_SCALES", "FRICTION_FIGURES", "draw_friction", "draw_friction_figures", "jamming_points",
           "friction_rows"]
