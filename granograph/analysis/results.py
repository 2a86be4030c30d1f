"""The values that :func:`~granograph.analyze` returns: :class:`Analysis` and its :class:`GroupResult` s.

Both are frozen; ``to_dict`` gives the JSON object of ``granograph analyze
--json`` (docs/analysis.md), :meth:`Analysis.write` the result files
(written by :mod:`granograph.analysis.output`). The fits that fill them are
in :mod:`granograph.analysis.fits`, the run over an ensemble in
:mod:`granograph.analysis.run`.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field, fields

import numpy as np

from .._value import FrozenValue, freeze_fields
from ..ensemble import Ensemble
from .output import X_NOTE, write_files

__all__ = ["Analysis", "GroupResult", "X_NOTE"]

#: How the scaling variable is defined (reported with every result).
@dataclass(frozen=True, eq=False)
class GroupResult(FrozenValue):
    """Results of one group of packings at one cluster size m.

    Attributes
    ----------
    key : tuple
        :func:`group_key` of the group; ``label`` its text.
    m : int
    rows : (P,) int64
        Table rows of the packings used.
    phi, phi_range, z : float, (2,), float
        Mean packing fraction, its range, mean contact number of the non-rattlers.
    a, a_err, gof : float
        Pooled scaling-form fit; ``scaling_fit`` is the
        :class:`granograph.stats.GammaLawFit` itself (None when it failed).
    a_p, a_p_err, x_mean : (P,) float
        Per-packing fits and the mean of x.
    gamma_n, n_nonrattlers, closure_error : (P,)
        Gamma_N, N' and the height field's closure error of each packing.
    alpha, alpha_err : (P,) float
        alpha_p from the pairs, in the gauge of the scaling form (NaN when not connected).
    alpha_joint, alpha_joint_err : (P,) float
        alpha_p from the joint fit (same gauge; NaN for packings left out of it).
    pairs : (K, 2) int64, delta_alpha, delta_alpha_err : (K,)
        Pairs (indices into ``rows``) with their tilt estimates.
    b, b_err, C, C_err : float
        ``alpha = C + b N' / Gamma_N`` from the pair alphas (NaN unless the group spans Gamma_N).
    b_joint, b_joint_err, C_joint, C_joint_err : float
        The same from the joint fit.
    skipped : mapping
        Kind of fit (``"pair"``, ``"joint fit"``, ``"scaling fit"`` ...) ->
        how many were left out for lack of data.
    skip_reasons : mapping
        Kind -> the first reason given (an :class:`InsufficientDataError` message).
    constraints : str
        ``"gamma"`` or ``"gamma,area"`` (:data:`granograph.stats.CONSTRAINTS`).
    two_constraints : mapping
        With ``"gamma,area"``: the JSON-ready two-constraint results
        (``alpha_A``, ``model_test``; docs/analysis.md); empty otherwise.
    deviatoric_fit : DeviatoricStats or None
        The deviatoric statistics of the group's pooled clusters.
    trajectory : mapping
        For frames of one run (a :class:`~granograph.Trajectory`): the
        autocorrelation times along the frames, the blocks of consecutive
        frames the errors come from and the effective number of frames
        (docs/analysis.md, "Trajectories"); empty otherwise.
    """

    key: tuple
    label: str
    m: int
    rows: np.ndarray
    phi: float
    phi_range: tuple
    z: float
    a: float
    a_err: float
    gof: float
    a_p: np.ndarray
    a_p_err: np.ndarray
    x_mean: np.ndarray
    gamma_n: np.ndarray
    n_nonrattlers: np.ndarray
    closure_error: np.ndarray
    alpha: np.ndarray
    alpha_err: np.ndarray
    alpha_joint: np.ndarray
    alpha_joint_err: np.ndarray
    pairs: np.ndarray
    delta_alpha: np.ndarray
    delta_alpha_err: np.ndarray
    spans_gamma: bool
    b: float = math.nan
    b_err: float = math.nan
    C: float = math.nan
    C_err: float = math.nan
    b_joint: float = math.nan
    b_joint_err: float = math.nan
    C_joint: float = math.nan
    C_joint_err: float = math.nan
    skipped: dict = field(default_factory=dict)
    skip_reasons: dict = field(default_factory=dict)
    scaling_fit: object = None
    constraints: str = "gamma"
    two_constraints: dict = field(default_factory=dict)
    deviatoric_fit: object = None
    trajectory: dict = field(default_factory=dict)

    def __post_init__(self):
        # read-only like every value: arrays not writeable, the skip counts a read-only mapping
        freeze_fields(self, *(f.name for f in fields(self)))

    @property
    def n_packings(self) -> int:
        return int(self.rows.size)

    def to_dict(self) -> dict:
        """The JSON object of ``granograph analyze --json`` for this group and m."""
        d = {"group": self.label, "protocol": self.key[0], "potential": self.key[1] or None, "n": self.key[2],
             "m": self.m, "n_packings": self.n_packings, "z": _num(self.z), "a": _num(self.a),
             "a_err": _num(self.a_err), "gof": _num(self.gof), "x": X_NOTE}
        if self.phi_range[1] - self.phi_range[0] > 1e-9:
            d["phi"] = [_num(self.phi_range[0]), _num(self.phi_range[1])]
        else:
            d["phi"] = _num(self.phi)
        d["n_pairs"] = int(self.pairs.shape[0])
        d["closure_error_max"] = _num(self.closure_error.max()) if self.closure_error.size else None
        if self.spans_gamma:
            d["gamma_n_range"] = [_num(self.gamma_n.min()), _num(self.gamma_n.max())]
            d.update(b=_num(self.b), b_err=_num(self.b_err), C=_num(self.C), C_err=_num(self.C_err),
                     b_joint=_num(self.b_joint), b_joint_err=_num(self.b_joint_err), C_joint=_num(self.C_joint),
                     C_joint_err=_num(self.C_joint_err))
        d["deviatoric"] = _deviatoric_dict(self.deviatoric_fit)
        if len(self.key) > 4:
            d["group_by"] = self.key[3]
            d["bin"] = [_num(self.key[5]), _num(self.key[6])]
        if self.trajectory:
            d["trajectory"] = _thaw(self.trajectory)
        if self.constraints != "gamma":
            d["constraints"] = self.constraints
            d.update(_thaw(self.two_constraints))
        d["skipped"] = dict(self.skipped)
        d["skip_reasons"] = dict(self.skip_reasons)
        return d


def _thaw(obj):
    """A frozen mapping / tuple / array as plain JSON values (dicts, lists, numbers or None)."""
    if isinstance(obj, dict) or hasattr(obj, "items"):
        return {k: _thaw(v) for k, v in obj.items()}
    if isinstance(obj, (tuple, list, np.ndarray)):
        return [_thaw(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _num(obj)
    return obj


_COMPONENT_KEYS = ("mean", "mean_err", "sd", "skewness", "skewness_err", "kurtosis", "kurtosis_err", "statistic",
                   "p_value")


def _deviatoric_dict(fit):
    """The ``deviatoric`` object of a group's JSON (None when the statistics could not be computed)."""
    if fit is None:
        return None
    d = {name: {k: _num(getattr(getattr(fit, name), k)) for k in _COMPONENT_KEYS} for name in ("shear", "normal_diff")}
    d.update(corr_magnitude=_num(fit.corr_magnitude), corr_magnitude_err=_num(fit.corr_magnitude_err),
             n_bins=int(fit.count.size), n_blocks=fit.n_blocks)
    return d


def _num(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass(frozen=True, eq=False)
class Analysis(FrozenValue):
    """What :func:`analyze` found: the ensemble, the samples, and one :class:`GroupResult` per (group, m).

    Attributes
    ----------
    ensemble : Ensemble
    samples : mapping of int to GammaSamples
    groups : tuple of GroupResult
    skipped : mapping
        Table row -> reason, for every packing not analysed.
    method, boundary : str
    constraints : str
        ``"gamma"`` or ``"gamma,area"``.
    """

    ensemble: Ensemble
    samples: dict
    groups: tuple
    skipped: dict
    method: str
    boundary: str
    constraints: str = "gamma"

    def __post_init__(self):
        freeze_fields(self, "samples", "groups", "skipped")

    def to_dict(self) -> dict:
        """The JSON object of ``granograph analyze --json``: ``packings`` and ``groups``."""
        reasons = Counter(_reason_kind(r) for r in self.skipped.values())
        used = sorted({int(r) for g in self.groups for r in g.rows})
        return {
            "packings": {"total": len(self.ensemble), "used": len(used), "skipped": len(self.skipped),
                         "reasons": dict(sorted(reasons.items()))},
            "m": sorted(self.samples), "method": self.method, "boundary": self.boundary,
            "constraints": self.constraints, "x": X_NOTE,
            "groups": [g.to_dict() for g in self.groups],
        }

    def write(self, out_dir) -> list[str]:
        """Write ``results.json``, ``packings.csv``, ``alphas.csv``, ``pairs.csv`` and ``histograms.csv``.

        ``packings.csv``: the ensemble table plus ``group`` and ``skipped``
        (the reason). ``alphas.csv``: one row per (packing, m) with ``a``,
        ``a_err``, ``x_mean``, ``alpha``, ``alpha_err`` (pairs),
        ``alpha_joint``, ``alpha_joint_err``, ``closure_error``. ``pairs.csv``: delta-alpha of every
        pair and m. ``histograms.csv``: counts of Gamma_m and of x per
        (group, m, packing) on the bins shared by the group (:func:`group_bins`) (``variable`` is
        ``gamma`` or ``x``; bins are ``lo``..``hi``). ``deviatoric.csv``: per
        (group, m, Gamma_m bin) the count, mean Gamma_m, mean and variance of
        the shear and the normal difference (means with jackknife errors) and
        the mean magnitude. Returns the paths.
        """

        return write_files(self, out_dir)


def _reason_kind(reason: str) -> str:
    """The kind of a skip reason for the counts: the text before its first ':'."""
    return reason.split(":")[0].strip()
