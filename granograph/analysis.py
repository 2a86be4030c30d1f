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
"""
from __future__ import annotations

import csv
import json
import math
import os
from collections import Counter
from dataclasses import dataclass, field, fields

import numpy as np

from . import stats
from ._parallel import engine, map_items
from ._value import FrozenValue, freeze_fields
from .ensemble import Ensemble, GammaSamples, open_and_sample, sampling_args
from .errors import InsufficientDataError, ValidationError

__all__ = ["analyze", "Analysis", "GroupResult", "group_key", "group_bins", "format_table", "constraints_arg",
           "DEFAULT_M", "X_NOTE"]

#: Cluster sizes of ``granograph analyze`` when none are given.
DEFAULT_M = (8, 24, 128)
#: How the scaling variable is defined (reported with every result).
X_NOTE = "x = N' Gamma_m / Gamma_N with N' the number of non-rattlers and Gamma_N their total virial"
#: Packings paired with each packing for delta-alpha (its next neighbours in Gamma_N / N').
NEIGHBOURS = 3
#: The joint fit takes at most this many packings (evenly spread in Gamma_N / N').
JOINT_MAX = 64
#: A group "spans a range of Gamma_N" when max/min of Gamma_N / N' exceeds this.
SPAN = 2.0
#: The joint two-constraint fit takes at most this many packings (its information is summed exactly).
JOINT_MAX_AREA = 24
#: Significance level of the model test's ``preferred``.
MODEL_TEST_LEVEL = 0.01
#: Gamma_m bins of the deviatoric statistics (fewer for small groups: at least 50 samples per bin).
DEVIATORIC_BINS = 10


def group_key(table, k: int) -> tuple:
    """The group of table row ``k``: ``("jam", potential, N)`` or ``(protocol, potential, N, phi)``.

    phi is rounded to 3 decimals, so imported packings made at one nominal
    packing fraction fall into one group.
    """
    protocol = table["protocol"][k] or "imported"
    n = int(table["n"][k])
    if protocol == "jam":
        return ("jam", table["potential"][k], n)
    return (protocol, table["potential"][k], n, round(float(table["phi"][k]), 3))


def _label(key) -> str:
    text = f"{key[0]} N={key[2]}"
    if len(key) > 3:
        text += f" phi={key[3]:g}"
    return text + (f" {key[1]}" if key[1] else "")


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
        out_dir = os.fspath(out_dir)
        os.makedirs(out_dir, exist_ok=True)
        files = self.ensemble.files
        t = self.ensemble.table
        paths = []

        def table_file(name, header, rows):
            path = os.path.join(out_dir, name)
            tmp = path + ".tmp"
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(header)
                w.writerows(rows)
            os.replace(tmp, path)
            paths.append(path)

        group_of = {}
        for g in self.groups:
            for r in g.rows:
                group_of[int(r)] = g.label
        cols = list(t)
        table_file("packings.csv", cols + ["group", "skipped"],
                   ([_cell(t[c][k]) for c in cols] + [group_of.get(k, ""), self.skipped.get(k, "")]
                    for k in range(len(files))))
        table_file("alphas.csv", ["group", "m", "file", "n_nonrattlers", "gamma_n", "a", "a_err", "x_mean", "alpha",
                                  "alpha_err", "alpha_joint", "alpha_joint_err", "closure_error"],
                   ([g.label, g.m, files[r], int(g.n_nonrattlers[i]), _cell(g.gamma_n[i]), _cell(g.a_p[i]),
                     _cell(g.a_p_err[i]), _cell(g.x_mean[i]), _cell(g.alpha[i]), _cell(g.alpha_err[i]),
                     _cell(g.alpha_joint[i]), _cell(g.alpha_joint_err[i]), _cell(g.closure_error[i])]
                    for g in self.groups for i, r in enumerate(g.rows)))
        table_file("pairs.csv", ["group", "m", "file_p", "file_q", "delta_alpha", "delta_alpha_err"],
                   ([g.label, g.m, files[g.rows[p]], files[g.rows[q]], _cell(d), _cell(e)]
                    for g in self.groups for (p, q), d, e in zip(g.pairs, g.delta_alpha, g.delta_alpha_err)))
        table_file("histograms.csv", ["group", "m", "file", "variable", "lo", "hi", "count"], self._histogram_rows())
        table_file("deviatoric.csv", list(_DEVIATORIC_COLUMNS), _deviatoric_rows(self.groups))
        path = os.path.join(out_dir, "results.json")
        with open(path + ".tmp", "w") as fh:
            json.dump(self.to_dict(), fh, indent=1, allow_nan=False)
        os.replace(path + ".tmp", path)
        paths.append(path)
        return paths

    def _histogram_rows(self):
        files = self.ensemble.files
        for g in self.groups:
            s = self.samples[g.m]
            ks = _sample_index(s, g.rows)
            for variable, values in (("gamma", [s.gamma_of(k) for k in ks]), ("x", [s.x_of(k) for k in ks])):
                edges = group_bins(values, _bin_count(values))
                h = stats.histograms(values, edges)
                for i, r in enumerate(g.rows):
                    for lo, hi, c in zip(edges[:-1], edges[1:], h.counts[i]):
                        yield [g.label, g.m, files[r], variable, _cell(lo), _cell(hi), int(c)]


_DEVIATORIC_COLUMNS = ("group", "m", "gamma_lo", "gamma_hi", "count", "gamma_mean", "shear_mean", "shear_mean_err",
                       "shear_var", "normal_diff_mean", "normal_diff_mean_err", "normal_diff_var", "magnitude_mean")


def _deviatoric_rows(groups):
    for g in groups:
        f = g.deviatoric_fit
        if f is None:
            continue
        for b in range(f.count.size):
            yield [g.label, g.m, _cell(f.edges[b]), _cell(f.edges[b + 1]), int(f.count[b]), _cell(f.bin_gamma[b]),
                   _cell(f.shear.bin_mean[b]), _cell(f.shear.bin_mean_err[b]), _cell(f.shear.bin_var[b]),
                   _cell(f.normal_diff.bin_mean[b]), _cell(f.normal_diff.bin_mean_err[b]),
                   _cell(f.normal_diff.bin_var[b]), _cell(f.bin_magnitude[b])]


def group_bins(values, bins: int) -> np.ndarray:
    """Bins shared by the samples of a group: log-spaced when they span more than a decade, else
    :func:`granograph.stats.shared_bins` (equal width, thin tails merged).

    A near-jamming group spans decades of Gamma_m; equal-width bins would give its low-Gamma packings one or two.
    """
    lo = min(float(v.min()) for v in values)
    hi = max(float(v.max()) for v in values)
    if lo > 0 and hi > 10 * lo:
        return np.geomspace(lo, hi * (1 + 1e-12), bins + 1)
    return stats.shared_bins(values, bins=bins)


def _bin_count(values) -> int:
    n = min(v.size for v in values) if values else 0
    return int(np.clip(round(2 * n ** (1 / 3)), 8, 60))


def _cell(v):
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if math.isfinite(v) else ""
    if isinstance(v, (int, np.integer)):
        return int(v)
    return v


def _reason_kind(reason: str) -> str:
    """The kind of a skip reason for the counts: the text before its first ':'."""
    return reason.split(":")[0].strip()


def _sample_index(s: GammaSamples, rows) -> np.ndarray:
    where = {int(r): k for k, r in enumerate(s.packings)}
    return np.array([where[int(r)] for r in rows], np.int64)


class _Skips:
    """Fits left out, counted by kind (``"pair"``, ``"joint fit"`` ...), with the first reason of each kind."""

    def __init__(self):
        self.counts = Counter()
        self.examples = {}

    def add(self, kind: str, why: str):
        self.counts[kind] += 1
        self.examples.setdefault(kind, why)

    def merge(self, other: "_Skips"):
        """Add ``other``'s counts and first reasons, as if its fits had been counted here."""
        for kind, count in other.counts.items():
            self.counts[kind] += count
            self.examples.setdefault(kind, other.examples[kind])


def _fit(skips: _Skips, kind: str, fn, *args, **kw):
    """``fn(*args, **kw)``, or None with the reason it lacks data counted under ``kind``."""
    try:
        return fn(*args, **kw)
    except InsufficientDataError as exc:
        skips.add(kind, str(exc))
        return None


def _pairs(order: np.ndarray, neighbours: int) -> np.ndarray:
    """Each packing with its next ``neighbours`` in ``order`` (indices into the group)."""
    out = [(order[i], order[j]) for i in range(order.size) for j in range(i + 1, min(order.size, i + 1 + neighbours))]
    return np.array(out, np.int64).reshape(-1, 2)


#: Pair fits per task of the fits stage (a few hundredths of a second each at N = 1024).
PAIRS_PER_TASK = 100


class _Ragged:
    """A list of 1-D arrays kept as one array and its bounds (it travels as two arrays, not many).

    dask serializes every array of a task's arguments as a frame of its own:
    the per-packing lists of a group (hundreds of arrays) cost the client
    several milliseconds each fit task, one array each costs nothing.
    """

    def __init__(self, arrays):
        arrays = list(arrays)
        self.bounds = np.concatenate([[0], np.cumsum([a.size for a in arrays])]).astype(np.int64)
        self.flat = np.concatenate(arrays) if arrays else np.zeros(0)

    def __len__(self):
        return self.bounds.size - 1

    def __getitem__(self, i):
        return self.flat[self.bounds[i]:self.bounds[i + 1]]

    def __iter__(self):
        return (self[i] for i in range(len(self)))


class _GroupPlan:
    """One (group, m) of an analysis, split into independent fits (``pieces``) and their assembly.

    The pieces are ``(function, args)`` of module-level functions, each with
    only the arrays it needs, so that they travel to the engine's workers
    and run there in any order; :meth:`assemble` puts their results
    together here, in the order a single loop would have made them (the
    skipped fits and their first reasons included), so the result does not
    depend on how the pieces were run.
    """

    def __init__(self, key, rows, s: GammaSamples, table, neighbours: int, constraints: str):
        self.key, self.rows, self.s, self.table = key, rows, s, table
        self.constraints = constraints
        ks = _sample_index(s, rows)
        self.ks = ks
        self.nn = s.n_nonrattlers[ks].astype(np.float64)
        self.gn = s.gamma_n[ks]
        P = rows.size
        xs = [s.x_of(k) for k in ks]
        self.x_mean = np.array([x.mean() for x in xs])
        blocks = [s.blocks_of(k) for k in ks]
        gammas = [s.gamma_of(k) for k in ks]
        at = np.concatenate([np.arange(s.offsets[k], s.offsets[k + 1]) for k in ks])
        self.pieces = [(_scaling_piece, (s.m, _Ragged(xs), _Ragged(blocks), s.gamma[at], s.shear[at],
                                         s.normal_diff[at]))]
        self.order = np.argsort(self.gn / self.nn, kind="stable")
        self.n_pair_pieces = 0
        if P >= 2:
            pairs = _pairs(self.order, neighbours)
            for start in range(0, len(pairs), PAIRS_PER_TASK):
                part = pairs[start:start + PAIRS_PER_TASK]
                used = np.unique(part)
                self.pieces.append((_pairs_piece, (part, used, _Ragged(gammas[i] for i in used),
                                                   _Ragged(blocks[i] for i in used))))
                self.n_pair_pieces += 1
            joint = self.order if P <= JOINT_MAX else self.order[
                np.unique(np.linspace(0, P - 1, JOINT_MAX).round().astype(int))]
            self.joint = joint
            self.pieces.append((_joint_piece, (_Ragged(gammas[i] for i in joint), _Ragged(blocks[i] for i in joint))))
            if constraints != "gamma":
                self.pieces.append((_two_constraints_piece, (s, ks, rows, self.order, neighbours, blocks)))

    def assemble(self, results) -> GroupResult:
        """The group's result from the pieces' ``(skips, value)``, in the order of :attr:`pieces`."""
        rows, s, t = self.rows, self.s, self.table
        nn, gn, P = self.nn, self.gn, rows.size
        skips = _Skips()
        results = list(results)
        (scaling_skips, (a_p, a_p_err, pooled, deviatoric)) = results.pop(0)
        skips.merge(scaling_skips)
        a = pooled.a if pooled is not None else math.nan
        extra = {"constraints": self.constraints, "deviatoric_fit": deviatoric}
        phis = t["phi"][rows]
        res = dict(key=self.key, label=_label(self.key), m=s.m, rows=np.asarray(rows, np.int64),
                   phi=float(np.mean(phis)), phi_range=(float(phis.min()), float(phis.max())),
                   z=float(np.mean(t["z"][rows])), a=a, a_err=pooled.a_err if pooled is not None else math.nan,
                   gof=pooled.gof if pooled is not None else math.nan, scaling_fit=pooled, a_p=a_p, a_p_err=a_p_err,
                   x_mean=self.x_mean, gamma_n=gn, n_nonrattlers=nn.astype(np.int64),
                   closure_error=s.closure_error[self.ks],
                   alpha=np.full(P, np.nan), alpha_err=np.full(P, np.nan), alpha_joint=np.full(P, np.nan),
                   alpha_joint_err=np.full(P, np.nan), pairs=np.zeros((0, 2), np.int64), delta_alpha=np.zeros(0),
                   delta_alpha_err=np.zeros(0),
                   spans_gamma=bool(P > 1 and (gn / nn).max() > SPAN * (gn / nn).min()))
        if P < 2:
            skips.add("alpha fits", "a group of one packing has no pairs")
            return GroupResult(**res, **extra, skipped=dict(skips.counts), skip_reasons=skips.examples)
        fitted = []
        for _ in range(self.n_pair_pieces):
            pair_skips, part = results.pop(0)
            skips.merge(pair_skips)
            fitted += part
        pairs = [(p, q) for p, q, _, _ in fitted]
        res.update(pairs=np.array(pairs, np.int64).reshape(-1, 2), delta_alpha=np.array([d for *_, d, _ in fitted]),
                   delta_alpha_err=np.array([e for *_, e in fitted]))
        anchor = a * nn / gn
        if pairs:
            al = _fit(skips, "alphas from pairs", stats.alphas_from_pairs, P, res["pairs"], res["delta_alpha"],
                      res["delta_alpha_err"])
            if al is not None:
                res.update(_gauged(al, anchor, "alpha", skips))
                if res["spans_gamma"]:
                    res.update(_equation_of_state(al, nn, gn, anchor, "", skips))
        else:
            skips.add("alphas from pairs", "no pair of packings overlaps")
        joint_skips, al = results.pop(0)
        skips.merge(joint_skips)
        if al is not None:
            full = _Embedded(al, self.joint, P)
            res.update(_gauged(full, anchor, "alpha_joint", skips))
            if res["spans_gamma"]:
                res.update(_equation_of_state(full, nn, gn, anchor, "_joint", skips))
        if self.constraints != "gamma":
            two_skips, extra["two_constraints"] = results.pop(0)
            skips.merge(two_skips)
        return GroupResult(**res, **extra, skipped=dict(skips.counts), skip_reasons=skips.examples)


def _run_piece(fn, args):
    """One piece of a :class:`_GroupPlan`: ``(skips, value)``."""
    skips = _Skips()
    return skips, fn(skips, *args)


def _scaling_piece(skips, m, xs, blocks, gamma, shear, normal_diff):
    """Scaling fits of every packing and pooled, and the deviatoric statistics of a group."""
    P = len(xs)
    a_p, a_p_err = np.full(P, np.nan), np.full(P, np.nan)
    for i in range(P):
        fit = _fit(skips, "scaling fit of a packing", stats.fit_gamma_law, xs[i], m, blocks=blocks[i])
        if fit is not None:
            a_p[i], a_p_err[i] = fit.a, fit.a_err
    # pooled over packings: (packing, block) labels, so packings and blocks are resampled independently
    width = int(max((b.max() for b in blocks), default=0)) + 1
    pooled_blocks = np.concatenate([i * width + b for i, b in enumerate(blocks)])
    pooled = _fit(skips, "scaling fit", stats.fit_gamma_law, xs.flat, m, blocks=pooled_blocks)
    return a_p, a_p_err, pooled, _deviatoric(gamma, shear, normal_diff, pooled_blocks, skips)


def _pairs_piece(skips, pairs, used, gammas, blocks):
    """``[(p, q, delta_alpha, error)]`` of the pairs whose fit has data (packing ``used[j]``: ``gammas[j]``...)."""
    out = []
    at = {int(i): j for j, i in enumerate(used)}
    for p, q in pairs:
        jp, jq = at[int(p)], at[int(q)]
        d = _fit(skips, "pair", stats.delta_alpha_tilt, gammas[jp], gammas[jq], blocks_p=blocks[jp],
                 blocks_q=blocks[jq])
        if d is not None:
            out.append((int(p), int(q), d.delta_alpha, d.delta_alpha_err))
    return out


def _joint_piece(skips, gammas, blocks):
    return _fit(skips, "joint fit", stats.alphas_joint, list(gammas), blocks=list(blocks))


def _two_constraints_piece(skips, s, ks, rows, order, neighbours, blocks):
    return _two_constraints(s, ks, rows, order, neighbours, blocks, skips)


_PIECE_RANK = {_joint_piece: 0, _two_constraints_piece: 0, _scaling_piece: 1, _pairs_piece: 2}


def _deviatoric(g, shear, normal_diff, pooled_blocks, skips):
    """The deviatoric statistics of the group's clusters pooled at fixed Gamma_m (None when they lack data)."""
    keep = g > 0  # the components are taken relative to Gamma_m (only compressive clusters)
    bins = int(np.clip(np.count_nonzero(keep) // 50, 1, DEVIATORIC_BINS))
    return _fit(skips, "deviatoric", stats.deviatoric_stats, g[keep], shear[keep], normal_diff[keep],
                blocks=pooled_blocks[keep], bins=bins)


def _in_gauge(alpha, cov, ok, ref):
    """alpha_p - alpha_ref with its error sqrt(C_pp + C_rr - 2 C_pr) (alpha_A is known up to one constant),
    as lists with None where ``ok`` is False or the reference is not in the fit."""
    if not ok[ref]:
        return [None] * alpha.size, [None] * alpha.size
    var = np.diag(cov) + cov[ref, ref] - 2.0 * cov[:, ref]
    value = np.where(ok, alpha - alpha[ref], np.nan)
    err = np.where(ok, np.sqrt(np.clip(var, 0.0, None)), np.nan)
    return value.tolist(), err.tolist()


def _two_constraints(s: GammaSamples, ks, rows, order, neighbours, blocks, skips) -> dict:
    """(delta-alpha, delta-alpha_A) of the pairs, alpha_A from them and jointly, and the model test (JSON-ready)."""
    P = rows.size
    gammas = [s.gamma_of(k) for k in ks]
    areas = [s.area_of(k) for k in ks]
    pairs, est = [], []
    for p, q in _pairs(order, neighbours):
        d = _fit(skips, "pair (two constraints)", stats.delta_alphas_tilt, gammas[p], gammas[q], areas[p], areas[q],
                 blocks_p=blocks[p], blocks_q=blocks[q])
        if d is not None:
            pairs.append((p, q))
            est.append(d)
    out = {"pairs": [[int(rows[p]), int(rows[q])] for p, q in pairs],
           "delta_alpha": [e.delta_alpha for e in est], "delta_alpha_err": [e.delta_alpha_err for e in est],
           "delta_alpha_A": [e.delta_alpha_A for e in est], "delta_alpha_A_err": [e.delta_alpha_A_err for e in est]}
    # both alpha_A in the gauge of the packing of lowest Gamma_N / N' (the first of the joint fit)
    ref = int(order[0])
    alpha_a = {"rows": [int(r) for r in rows], "reference": int(rows[ref]), "pairs": [None] * P,
               "pairs_err": [None] * P, "joint": [None] * P, "joint_err": [None] * P}
    if pairs:
        al = _fit(skips, "alpha_A from pairs", stats.alphas_from_pairs, P, np.array(pairs, np.int64),
                  [e.delta_alpha_A for e in est], [e.delta_alpha_A_err for e in est])
        if al is not None:
            alpha_a["pairs"], alpha_a["pairs_err"] = _in_gauge(al.alpha, al.cov, np.asarray(al.connected, bool), ref)
    spread = np.unique(np.linspace(0, P - 1, JOINT_MAX_AREA).round().astype(int))
    joint = order if P <= JOINT_MAX_AREA else order[spread]
    test = _fit(skips, "model test", stats.constraint_test, [gammas[i] for i in joint], [areas[i] for i in joint],
                blocks=[blocks[i] for i in joint], level=MODEL_TEST_LEVEL)
    model = None
    if test is not None:
        ok = np.zeros(P, bool)
        ok[joint] = np.asarray(test.fit.connected, bool)
        values = np.zeros(P)
        values[joint] = test.fit.alpha_A
        cov = np.zeros((P, P))
        n_j = joint.size
        cov[np.ix_(joint, joint)] = np.nan_to_num(test.fit.cov[n_j:, n_j:])
        alpha_a["joint"], alpha_a["joint_err"] = _in_gauge(values, cov, ok, ref)
        model = {"statistic": test.statistic, "dof": test.dof, "p_value": test.p_value, "lr": test.lr,
                 "aic_diff": test.aic_diff, "bic_diff": test.bic_diff, "preferred": test.preferred,
                 "level": test.level, "n_packings": int(np.count_nonzero(ok)), "n_used": test.n_used}
    return {"pairs_area": out, "alpha_A": alpha_a, "model_test": model}


class _Embedded:
    """Alphas of a subset of a group's packings, seen as alphas of the whole group (NaN outside)."""

    def __init__(self, al, idx, P):
        self.alpha = np.full(P, np.nan)
        self.alpha[idx] = al.alpha
        self.err = np.full(P, np.nan)
        self.err[idx] = al.err
        self.cov = np.full((P, P), np.nan)
        self.cov[np.ix_(idx, idx)] = al.cov
        self.connected = np.zeros(P, bool)
        self.connected[idx] = np.asarray(al.connected, bool)


def _gauged(al, anchor, name, skips) -> dict:
    """alpha in the gauge where its weighted mean equals that of the scaling-form anchor ``a N' / Gamma_N``."""
    ok = np.asarray(al.connected, bool) & np.isfinite(al.alpha) & np.isfinite(anchor)
    if not ok.any():
        skips.add(name, "no packing with a finite alpha and anchor")
        return {}
    w = 1.0 / np.where(al.err[ok] > 0, al.err[ok], np.inf) ** 2
    w = w if np.isfinite(w).all() and w.sum() > 0 else np.ones(ok.sum())
    shift = np.sum(w * (anchor[ok] - al.alpha[ok])) / w.sum()
    return {name: np.where(ok, al.alpha + shift, np.nan), f"{name}_err": np.where(ok, al.err, np.nan)}


def _equation_of_state(al, nn, gn, anchor, suffix, skips) -> dict:
    ok = np.asarray(al.connected, bool) & np.isfinite(al.alpha)
    idx = np.flatnonzero(ok)
    fit = _fit(skips, f"alpha(Gamma_N){suffix}", stats.fit_alpha_gamma, al.alpha[idx], al.cov[np.ix_(idx, idx)],
               nn[idx], gn[idx], anchor=anchor[idx])
    if fit is None:
        return {}
    return {f"b{suffix}": fit.b, f"b{suffix}_err": fit.b_err, f"C{suffix}": fit.C, f"C{suffix}_err": fit.C_err}


def analyze(source, m=DEFAULT_M, *, method: str = "grow", boundary: str = "half", workers: int = 1,
            executor=None, progress: bool = False, neighbours: int = NEIGHBOURS, rng: int = 0,
            constraints: str = "gamma") -> Analysis:
    """Run the stress-ensemble test over an ensemble (see the module text for what is fitted).

    Parameters
    ----------
    source : Ensemble, path-like, or sequence of path-like
        An :class:`~granograph.Ensemble`, or folders for :func:`~granograph.open_ensemble`.
    m : int or sequence of int
        Cluster sizes (default 8, 24, 128).
    method, boundary : str
        Cluster sampling and boundary rule (:meth:`Ensemble.samples`).
    workers : int
        Processes for reading and sampling the packings.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Read and sample them there instead (``workers`` must stay 1), e.g. a
        dask cluster's ``client.get_executor()``; the results are the same.
        Nothing is kept between calls: a killed run is started again from the
        packing files (its output files are each replaced atomically).
    progress : bool
        Progress bars on stderr.
    neighbours : int
        Each packing is paired with its next ``neighbours`` packings in
        Gamma_N / N' (>= 1).
    rng : int
        Seed of the disjoint partitions.
    constraints : {"gamma", "gamma,area"}
        ``"gamma,area"`` adds the two-constraint fits (Gamma_m and the tile
        area A_m) and the model test to every group.

    Returns
    -------
    Analysis

    Examples
    --------
    >>> import tempfile, granograph as gg
    >>> d = tempfile.mkdtemp()
    >>> _ = gg.make_ensemble("fixed-phi", 3, d, seed=1, n=128, phi=0.92)
    >>> res = gg.analyze(d, m=[8])
    >>> g = res.groups[0]
    >>> g.n_packings, g.m, 2 < g.a < 20
    (3, 8, True)
    """
    if isinstance(neighbours, bool) or not isinstance(neighbours, (int, np.integer)) or neighbours < 1:
        raise ValidationError(f"neighbours must be an integer >= 1, got {neighbours!r}")
    ms = sampling_args(m, method, boundary)
    constraints = constraints_arg(constraints)
    with engine(workers, executor) as ex:  # one local pool (when there is one) reads and samples
        if isinstance(source, Ensemble):
            ens = source
            per_m = ens.samples(ms, method=method, boundary=boundary, executor=ex, progress=progress, rng=rng)
        else:
            # one pass over the files: each is read and its network made once
            dirs = (source,) if isinstance(source, (str, os.PathLike)) else tuple(source)
            ens, per_m = open_and_sample(*dirs, m=ms, method=method, boundary=boundary, rng=rng, executor=ex,
                                         progress=progress)
        t = ens.table
        reasons = (ens.skip_reason(k) for k in range(len(ens)))
        skipped = {k: why for k, why in enumerate(reasons) if why is not None}
        samples = dict(zip(ms, per_m))
        for s in per_m:
            for r, why in s.skipped.items():
                skipped.setdefault(int(r), why)
        groups = {}
        for k in range(len(ens)):
            if k not in skipped:
                groups.setdefault(group_key(t, k), []).append(k)
        # the fits are independent and deterministic: they run on the same engine, in pieces (on one
        # worker they are ~half of the command; one task per (group, m) left most workers idle)
        plans = [_GroupPlan(key, np.array(groups[key], np.int64), samples[mm], t, neighbours, constraints)
                 for key in sorted(groups, key=lambda kk: tuple(str(v) for v in kk)) for mm in ms]
        pieces = [(plan_k, j, piece) for plan_k, plan in enumerate(plans) for j, piece in enumerate(plan.pieces)]
        # the longest first (joint fits, then scaling fits, then pair fits), so that the last to finish are short
        pieces.sort(key=lambda x: _PIECE_RANK[x[2][0]])
        done = map_items(_run_piece, [piece for _, _, piece in pieces], executor=ex,
                         progress=progress and len(pieces) > 1, unit="fit", desc="fits", chunk=1)
        by_plan = [[None] * len(plan.pieces) for plan in plans]
        for (plan_k, j, _), out in zip(pieces, done):
            by_plan[plan_k][j] = out
        results = [plan.assemble(outs) for plan, outs in zip(plans, by_plan)]
    return Analysis(ensemble=ens, samples=samples, groups=tuple(results), skipped=skipped, method=method,
                    boundary=boundary, constraints=constraints)


def constraints_arg(constraints) -> str:
    """``constraints`` ("gamma", "gamma,area" or "area,gamma"; spaces allowed) as one of :data:`stats.CONSTRAINTS`.

    Raises
    ------
    ValidationError
        Anything else (the message lists the choices).
    """
    names = [c.strip() for c in constraints.split(",")] if isinstance(constraints, str) else None
    if names is None or len(set(names)) != len(names) or set(names) not in ({"gamma"}, {"gamma", "area"}):
        raise ValidationError(f"constraints must be one of {stats.CONSTRAINTS}, got {constraints!r}")
    return "gamma" if names == ["gamma"] else "gamma,area"


def _pm(value, err, fmt="{:.4g}"):
    if value is None:
        return "-"
    return fmt.format(value) + ("" if err is None else " ± " + fmt.format(err))


def format_table(result: dict) -> str:
    """The text table of ``analyze`` from its JSON object."""
    head = ["group", "m", "packings", "phi", "<z>", "a", "gof", "b", "C"]
    # with --constraints gamma,area: the model test of each group (Wald, block-robust)
    tested = any("model_test" in g for g in result["groups"])
    if tested:
        head.append("constraints (p)")
    rows = []
    for g in result["groups"]:
        phi = g["phi"]
        phi = f"{phi[0]:.4g}-{phi[1]:.4g}" if isinstance(phi, list) else _pm(phi, None)
        rows.append([g["group"], str(g["m"]), str(g["n_packings"]), phi, _pm(g["z"], None),
                     _pm(g["a"], g["a_err"]), _pm(g["gof"], None, "{:.3g}"), _pm(g.get("b"), g.get("b_err")),
                     _pm(g.get("C"), g.get("C_err"))])
        if tested:
            test = g.get("model_test")
            rows[-1].append("-" if not test else f"{test['preferred']} ({test['p_value']:.2g})")
    width = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, width)).rstrip() for r in [head] + rows]
    p = result["packings"]
    reasons = ", ".join(f"{k}: {v}" for k, v in p["reasons"].items())
    lines.append(f"packings: {p['used']} used, {p['skipped']} skipped" + (f" ({reasons})" if reasons else ""))
    lines.append(X_NOTE + "; a: P_m(x) ~ x^(m a) exp(-a x); b, C: alpha = C + b N'/Gamma_N")
    if tested:
        lines.append("constraints: the model the test prefers (gamma: one, gamma,area: two) and its p-value "
                     "(Wald, block-robust; two preferred below the level)")
    return "\n".join(lines)
