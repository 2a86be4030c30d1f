"""The files and the text table of an analysis: ``results.json``, the CSV tables and :func:`format_table`.

:func:`write_files` is :meth:`Analysis.write <granograph.Analysis.write>`
(columns: docs/analysis.md); every file is replaced atomically. The
histograms are counted on :func:`group_bins`, the bins shared by a group.
"""
from __future__ import annotations

import csv
import json
import math
import os

import numpy as np

from .. import stats
from .._atomic import atomic_open

__all__ = ["write_files", "format_table", "group_bins"]

#: What x is, in every result file and JSON object.
X_NOTE = "x = N' Gamma_m / Gamma_N with N' the number of non-rattlers and Gamma_N their total virial"


def _sample_index(s, rows) -> np.ndarray:
    """The positions in GammaSamples ``s`` of the packings ``rows``."""
    where = {int(r): k for k, r in enumerate(s.packings)}
    return np.array([where[int(r)] for r in rows], np.int64)


def write_files(analysis, out_dir) -> list[str]:
    """Write the files of :meth:`Analysis.write <granograph.Analysis.write>` into ``out_dir``; returns the paths.

    Each file is written to a temporary file beside it and then renamed, so a writer that fails
    leaves the file as it was (``granograph._atomic.atomic_open``).
    """
    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    files = analysis.ensemble.files
    t = analysis.ensemble.table
    paths = []

    def table_file(name, header, rows):
        path = os.path.join(out_dir, name)
        with atomic_open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(rows)
        paths.append(path)

    group_of = {}
    for g in analysis.groups:
        for r in g.rows:
            group_of[int(r)] = g.label
    cols = list(t)
    table_file("packings.csv", cols + ["group", "skipped"],
               ([_cell(t[c][k]) for c in cols] + [group_of.get(k, ""), analysis.skipped.get(k, "")]
                for k in range(len(files))))
    table_file("alphas.csv", ["group", "m", "file", "n_nonrattlers", "gamma_n", "a", "a_err", "x_mean", "alpha",
                              "alpha_err", "alpha_joint", "alpha_joint_err", "closure_error"],
               ([g.label, g.m, files[r], int(g.n_nonrattlers[i]), _cell(g.gamma_n[i]), _cell(g.a_p[i]),
                 _cell(g.a_p_err[i]), _cell(g.x_mean[i]), _cell(g.alpha[i]), _cell(g.alpha_err[i]),
                 _cell(g.alpha_joint[i]), _cell(g.alpha_joint_err[i]), _cell(g.closure_error[i])]
                for g in analysis.groups for i, r in enumerate(g.rows)))
    table_file("pairs.csv", ["group", "m", "file_p", "file_q", "delta_alpha", "delta_alpha_err"],
               ([g.label, g.m, files[g.rows[p]], files[g.rows[q]], _cell(d), _cell(e)]
                for g in analysis.groups for (p, q), d, e in zip(g.pairs, g.delta_alpha, g.delta_alpha_err)))
    table_file("histograms.csv", ["group", "m", "file", "variable", "lo", "hi", "count"], _histogram_rows(analysis))
    table_file("deviatoric.csv", list(_DEVIATORIC_COLUMNS), _deviatoric_rows(analysis.groups))
    path = os.path.join(out_dir, "results.json")
    with atomic_open(path, "w") as fh:
        json.dump(analysis.to_dict(), fh, indent=1, allow_nan=False)
    paths.append(path)
    return paths


def _histogram_rows(analysis):
    files = analysis.ensemble.files
    for g in analysis.groups:
        s = analysis.samples[g.m]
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
    # frames of one run: the autocorrelation time, the blocks of frames and the effective number of frames
    run = any("trajectory" in g for g in result["groups"])
    if run:
        head += ["tau", "blocks", "n_eff"]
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
        if run:
            t = g.get("trajectory") or {}
            rows[-1] += ([_pm(t.get("tau"), None, "{:.3g}"), f"{t['n_blocks']} x {t['block_length']}",
                          _pm(t.get("n_effective"), None, "{:.3g}") + ("" if t.get("reliable") else "?")]
                         if t else ["-", "-", "-"])
    width = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, width)).rstrip() for r in [head] + rows]
    p = result["packings"]
    reasons = ", ".join(f"{k}: {v}" for k, v in p["reasons"].items())
    lines.append(f"packings: {p['used']} used, {p['skipped']} skipped" + (f" ({reasons})" if reasons else ""))
    lines.append(X_NOTE + "; a: P_m(x) ~ x^(m a) exp(-a x); b, C: alpha = C + b N'/Gamma_N")
    if run:
        lines.append("tau: autocorrelation time of the frames (in frames); blocks: consecutive frames the errors come "
                     "from (count x length); n_eff: effective frames (? when the run is short for its tau)")
    if tested:
        lines.append("constraints: the model the test prefers (gamma: one, gamma,area: two) and its p-value "
                     "(Wald, block-robust; two preferred below the level)")
    return "\n".join(lines)
