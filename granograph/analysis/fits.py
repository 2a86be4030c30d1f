"""The fits of one (group, m) of an analysis, in independent pieces, and the counting of skipped fits.

A :class:`_GroupPlan` splits the work of one group of packings at one
cluster size into pieces (scaling fits, pair tilts, the joint fit, the
two-constraint fits) that run on any engine in any order, and assembles
their results into a :class:`~granograph.GroupResult`. A fit that lacks data
(an :class:`~granograph.errors.InsufficientDataError`) is skipped and counted
by kind with its first reason (:class:`_Skips`), never fitted silently.
"""
from __future__ import annotations

import math
from collections import Counter

import numpy as np

from .. import stats
from ..ensemble import GammaSamples
from ..errors import InsufficientDataError
from .output import _sample_index
from .results import GroupResult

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


#: Pair fits per task of the fits stage: a task long beside what the engine spends on it (docs/cluster.md, "Speed").
PAIRS_PER_TASK = 100


class _Ragged:
    """A list of 1-D arrays kept as one array and its bounds (it travels as two arrays, not many).

    dask serializes every array of a task's arguments as a frame of its own:
    the per-packing lists of a group (hundreds of arrays) would cost the
    client time on every fit task, one array each next to nothing
    (docs/cluster.md, "Speed").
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

    def __init__(self, key, label: str, rows, s: GammaSamples, table, neighbours: int, constraints: str,
                 time: bool = False):
        """``time``: the rows are frames of one run, in order (their errors come from blocks of frames)."""
        self.key, self.label, self.rows, self.s, self.table = key, label, rows, s, table
        self.constraints = constraints
        ks = _sample_index(s, rows)
        self.ks = ks
        self.nn = s.n_nonrattlers[ks].astype(np.float64)
        self.gn = s.gamma_n[ks]
        P = rows.size
        xs = [s.x_of(k) for k in ks]
        self.x_mean = np.array([x.mean() for x in xs])
        # the spread of x in a frame sets a (a ~ <x> / var x): the cluster statistic whose correlation counts
        x_var = np.array([x.var() if x.size else np.nan for x in xs])
        blocks = [s.blocks_of(k) for k in ks]
        gammas = [s.gamma_of(k) for k in ks]
        at = np.concatenate([np.arange(s.offsets[k], s.offsets[k + 1]) for k in ks])
        self.time_skips = _Skips()
        self.time = _time_plan(self.gn / self.nn, x_var, self.time_skips) if time else None
        units = self.time["labels"] if self.time is not None and self.time["n_blocks"] >= 2 else None
        self.pieces = [(_scaling_piece, (s.m, _Ragged(xs), _Ragged(blocks), s.gamma[at], s.shear[at],
                                         s.normal_diff[at], units))]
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
        (scaling_skips, (a_p, a_p_err, pooled, deviatoric, pooled_frames)) = results.pop(0)
        skips.merge(scaling_skips)
        skips.merge(self.time_skips)
        a = pooled.a if pooled is not None else math.nan
        extra = {"constraints": self.constraints, "deviatoric_fit": deviatoric,
                 "trajectory": _time_summary(self.time, pooled_frames, self.rows, t)}
        phis = t["phi"][rows]
        res = dict(key=self.key, label=self.label, m=s.m, rows=np.asarray(rows, np.int64),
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
                    if self.time is not None and self.time["n_blocks"] >= 2 and "b" in res:
                        summary = extra["trajectory"]
                        summary["b_err_frames"] = res["b_err"]
                        summary["b_err_blocks"] = _b_jackknife(self.time["labels"], res, nn, gn, anchor)
                        if math.isfinite(summary["b_err_blocks"]):
                            res["b_err"] = summary["b_err_blocks"]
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


def _scaling_piece(skips, m, xs, blocks, gamma, shear, normal_diff, units=None):
    """Scaling fits of every packing and pooled, and the deviatoric statistics of a group.

    ``units``: per packing, the block of consecutive frames it belongs to
    (frames of one run); the pooled fits then resample those blocks whole,
    and the fit as if frames were independent is returned beside them (else None).
    """
    P = len(xs)
    a_p, a_p_err = np.full(P, np.nan), np.full(P, np.nan)
    for i in range(P):
        fit = _fit(skips, "scaling fit of a packing", stats.fit_gamma_law, xs[i], m, blocks=blocks[i])
        if fit is not None:
            a_p[i], a_p_err[i] = fit.a, fit.a_err
    # pooled over packings: (packing, block) labels, so packings and blocks are resampled independently
    width = int(max((b.max() for b in blocks), default=0)) + 1
    pooled_blocks = np.concatenate([i * width + b for i, b in enumerate(blocks)])
    if units is None:
        pooled = _fit(skips, "scaling fit", stats.fit_gamma_law, xs.flat, m, blocks=pooled_blocks)
        return a_p, a_p_err, pooled, _deviatoric(gamma, shear, normal_diff, pooled_blocks, skips), None
    # correlated frames: every sample of a block of consecutive frames is one resampling unit
    frame_blocks = np.repeat(np.asarray(units, np.int64), [x.size for x in xs])
    pooled = _fit(skips, "scaling fit", stats.fit_gamma_law, xs.flat, m, blocks=frame_blocks)
    as_independent = _fit(_Skips(), "scaling fit", stats.fit_gamma_law, xs.flat, m, blocks=pooled_blocks)
    return a_p, a_p_err, pooled, _deviatoric(gamma, shear, normal_diff, frame_blocks, skips), as_independent


def _time_plan(gamma_per_grain, x_var, skips) -> dict:
    """Autocorrelation times of Gamma_N / N' and of var x (the spread of the clusters' x in a frame) along the
    frames, and the blocks of frames.

    The block length follows the longer of the two times
    (:func:`granograph.stats.block_length`); a series too short or constant
    for an estimate counts as uncorrelated only when both are, with
    ``reliable`` False.
    """
    taus = {}
    for name, series in (("gamma", gamma_per_grain), ("x_var", x_var)):
        series = np.asarray(series, np.float64)
        ok = np.isfinite(series)
        taus[name] = _fit(skips, "autocorrelation time", stats.integrated_autocorrelation_time, series[ok]) \
            if ok.sum() == series.size else None
    found = [t for t in taus.values() if t is not None]
    longest = max(found, key=lambda t: t.tau, default=None)
    tau = 0.5 if longest is None else longest.tau
    P = int(np.asarray(x_var).size)
    length = stats.block_length(tau)
    labels = stats.time_blocks(P, length)
    return {"taus": taus, "tau": tau, "block_length": int(length), "labels": labels,
            "n_effective": float(P) if longest is None else float(longest.n_effective),
            "n_blocks": int(labels.max()) + 1 if labels.size else 0,
            "reliable": len(found) == len(taus) and all(t.reliable for t in found)}


def _time_summary(plan, pooled_frames, rows, table) -> dict:
    """The JSON-ready summary of a group's correlated frames (empty for an ensemble of independent packings)."""
    if plan is None:
        return {}
    out = {"n_frames": int(rows.size), "frames": [int(table["frame"][rows].min()), int(table["frame"][rows].max())],
           "timesteps": [int(table["timestep"][rows].min()), int(table["timestep"][rows].max())]}
    for name, t in plan["taus"].items():
        out[f"tau_{name}"] = None if t is None else t.tau
        out[f"tau_{name}_err"] = None if t is None else t.tau_err
    out.update(tau=plan["tau"], block_length=plan["block_length"], n_blocks=plan["n_blocks"],
               n_effective=plan["n_effective"], reliable=plan["reliable"],
               errors="blocks of frames" if plan["n_blocks"] >= 2 else "frames as independent (fewer than 2 blocks)",
               a_err_frames=None if pooled_frames is None else pooled_frames.a_err)
    return out


def _b_jackknife(labels, res, nn, gn, anchor) -> float:
    """Delete-one-block jackknife error of b over the blocks of consecutive frames (NaN with < 2 estimates)."""
    pairs, d, e = res["pairs"], res["delta_alpha"], res["delta_alpha_err"]
    n_blocks = int(labels.max()) + 1
    estimates = []
    for j in range(n_blocks):
        keep = np.flatnonzero(labels != j)
        where = np.full(labels.size, -1, np.int64)
        where[keep] = np.arange(keep.size)
        use = (where[pairs[:, 0]] >= 0) & (where[pairs[:, 1]] >= 0)
        if not use.any():
            continue
        trial = _Skips()  # the fits left out of a replicate are not the group's
        al = _fit(trial, "alphas from pairs", stats.alphas_from_pairs, keep.size, where[pairs[use]], d[use], e[use])
        if al is None:
            continue
        fit = _equation_of_state(al, nn[keep], gn[keep], anchor[keep], "", trial)
        if "b" in fit and math.isfinite(fit["b"]):
            estimates.append(fit["b"])
    if len(estimates) < 2:
        return math.nan
    b = np.asarray(estimates)
    k = b.size
    return float(math.sqrt((k - 1) / k * math.fsum((b - b.mean()) ** 2)))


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
