"""Our numbers beside the reference study's: ``results.json`` and ``report.md`` of :func:`~granograph.study.reproduce`.

:data:`STUDY` holds the reference numbers; the comparison table, the check of
delta-alpha across cluster sizes (:func:`delta_alpha_across_m`), the report's
text, and the two files, each written atomically.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

from .._atomic import atomic_open
from ..analysis import Analysis, format_table
from .groups import _groups

__all__ = ["STUDY", "delta_alpha_across_m"]

#: The reference study's numbers (Wu & Teitel 2015, bidisperse soft disks; DESIGN §7).
STUDY = {"a_jamming": 2.0, "a_phi095": 5.75, "z_phi095": 5.207, "b": 2.0}


def _compare(analysis: Analysis) -> list:
    """Rows (quantity, study, ours, err, sigmas, where) of the report's table."""
    rows = []

    def add(what, study, value, err, where):
        sig = abs(value - study) / err if err and math.isfinite(err) and err > 0 else math.nan
        rows.append({"quantity": what, "study": study, "granograph": value, "error": err, "sigmas": sig,
                     "where": where})

    for g in _groups(analysis, "jam"):
        if math.isfinite(g.a):
            add(f"a near jamming (m = {g.m})", STUDY["a_jamming"], g.a, g.a_err, g.label)
        if g.spans_gamma and math.isfinite(g.b):
            add(f"b in alpha = C + b N'/Gamma_N (m = {g.m})", STUDY["b"], g.b, g.b_err, g.label)
    near = [g for g in analysis.groups if g.key[0] != "jam" and abs(g.phi - 0.95) < 5e-4]
    for g in near:
        if math.isfinite(g.a):
            add(f"a at phi = 0.95 (m = {g.m})", STUDY["a_phi095"], g.a, g.a_err, g.label)
    seen = set()
    for g in near:
        if g.label in seen:
            continue
        seen.add(g.label)
        z = analysis.ensemble.table["z"][g.rows]
        err = float(np.std(z, ddof=1) / np.sqrt(z.size)) if z.size > 1 else math.nan
        add("<z> at phi = 0.95", STUDY["z_phi095"], float(np.mean(z)), err, g.label)
    return rows


def delta_alpha_across_m(analysis: Analysis) -> list:
    """For each group and pair of cluster sizes: how well delta-alpha of common pairs agrees.

    Returns dicts with ``m1``, ``m2``, ``n_pairs``, ``chi2_dof`` (mean of
    ``(d1 - d2)^2 / (e1^2 + e2^2)``; about 1 or less when delta-alpha does
    not depend on m: the errors of one pair at two m are positively
    correlated, so the sum of variances overstates the variance of the
    difference) and ``within_2sigma`` (the fraction of pairs that agree
    within two such errors).
    """
    out = []
    by_label = {}
    for g in analysis.groups:
        by_label.setdefault(g.label, []).append(g)
    for label, gs in by_label.items():
        gs = sorted(gs, key=lambda g: g.m)
        for i in range(len(gs)):
            for j in range(i + 1, len(gs)):
                a, b = gs[i], gs[j]
                da = {(int(p), int(q)): (d, e) for (p, q), d, e in zip(a.pairs, a.delta_alpha, a.delta_alpha_err)}
                z = []
                for (p, q), d, e in zip(b.pairs, b.delta_alpha, b.delta_alpha_err):
                    for key, sign in (((int(p), int(q)), 1), ((int(q), int(p)), -1)):
                        if key in da:
                            d2, e2 = da[key]
                            z.append((sign * d2 - d) / math.hypot(e, e2))
                z = np.array(z)
                out.append({"group": label, "m1": a.m, "m2": b.m, "n_pairs": int(z.size),
                            "chi2_dof": float(np.mean(z ** 2)) if z.size else None,
                            "within_2sigma": float(np.mean(np.abs(z) < 2)) if z.size else None})
    return out


def _fmt(v, digits=4):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}g}"


#: Where the near-jamming a and b are examined variation by variation (issue 26).
NEAR_JAMMING_SECTION = "docs/physics.md, \"Near jamming: why a and b come out below 2\""


def _near_jamming_note(comparison) -> list:
    """The paragraph beside the study's a = 2 and b = 2 near jamming (none when the table has no such row)."""
    if not any(r["quantity"].startswith(("a near jamming", "b in alpha")) for r in comparison):
        return []
    return ["", "Near jamming the study's a = 2 and b = 2 are not what granograph finds with its defaults "
            "(soft-sphere, the jam search, clusters grown from every seed, the half rule, x = N' Gamma_m / Gamma_N, "
            "maximum likelihood): a and b come out 10-20 % lower and fall with m. Issue 26 measured them under "
            "one change at a time (pair potential; compression, decompression, slower-quench and damped-MD "
            "protocols; "
            "disjoint, disk and graph-distance clusters, rattlers counted; the boundary rule; N against N' in x; "
            "least squares on log P, the moment relation, the central width; the Gamma_N range; N = 1024 and "
            "4096), with errors from resampling packings. None gives a = b = 2 independent of m. Compression "
            "from below comes closest (N = 1024: a = 2.01 and b = 2.04 at m = 8, but a = 1.89 at m = 24, "
            "2 sigma above its control), then the linear-spring potential (N = 1024: a = 1.89, 1.79, 2.00 and b = 1.97, 1.84, 2.24 at "
            "m = 8, 24, 128, a above the soft-sphere value by 0.07 ± 0.03 at m = 8 with the same seeds and "
            "targets; at N = 4096 a = 1.85, 1.72, 1.50, so its rise at m = 128 at N = 1024 is finite size); "
            "boundary rules other than the half rule, or N in place of N', move a far from 2. The "
            "fall with m is what the ensemble hypothesis predicts for grain virials that are positively "
            f"correlated across contacts: a(m) = a_inf + c m^(-1/2), with a_inf further below 2. See {NEAR_JAMMING_SECTION}."]


def _report(scale_name, analysis, comparison, across_m, figures, params, seconds) -> str:
    lines = [f"# granograph reproduce — the stress-ensemble study ({scale_name} scale)", "",
             f"Run time {seconds:.0f} s. Packings: bidisperse 50:50 disks (diameters 1 and 1/1.4), soft-sphere "
             "potential, periodic square box. Near jamming: the jamming protocol at log-spaced target Gamma_N; "
             "compressed: fixed phi, FIRE-minimized. Gamma_m of clusters grown from every non-rattler seed "
             "(half rule for boundary contacts); errors from spatial blocks and packings (cluster-robust), "
             "never from the naive count of overlapping clusters.", "",
             "## Our numbers beside the study's", "",
             "| quantity | study | granograph | error | |diff| / error | group |", "|---|---:|---:|---:|---:|---|"]
    for r in comparison:
        lines.append(f"| {r['quantity']} | {r['study']:g} | {_fmt(r['granograph'])} | {_fmt(r['error'], 2)} | "
                     f"{_fmt(r['sigmas'], 2)} | {r['where']} |")
    lines += _near_jamming_note(comparison)
    lines += _report_tail(across_m, analysis, figures, params)
    return "\n".join(lines)


def _report_tail(across_m, analysis, figures, params) -> list:
    """The lines every report ends with: delta-alpha across m, all groups, the figures, the parameters."""
    lines = ["", "delta-alpha of the same pair at two cluster sizes (independent of m if the ensemble holds):", "",
             "| group | m1 | m2 | pairs | mean z^2 | within 2 sigma |", "|---|---:|---:|---:|---:|---:|"]
    for r in across_m:
        lines.append(f"| {r['group']} | {r['m1']} | {r['m2']} | {r['n_pairs']} | {_fmt(r['chi2_dof'], 3)} | "
                     f"{_fmt(r['within_2sigma'], 3)} |")
    lines += ["", "## All groups", "", "```", format_table(analysis.to_dict()), "```", "", "## Figures", ""]
    for kind, paths in figures.items():
        if isinstance(paths, str):
            lines.append(f"- {kind}: {paths}")
        else:
            lines += [f"### {kind}", "", f"![{kind}](figures/{kind}.png)", ""]
    lines += ["## Parameters and versions", "", "```", json.dumps(params, indent=1), "```", ""]
    return lines


def _write_results(out_dir, result: dict, report: str) -> None:
    """``out_dir/results.json`` (strict JSON) and ``out_dir/report.md``, each replaced atomically.

    A write that fails or is killed half way leaves the file of an earlier
    run as it was, never a truncated one that a reader would take for a result.
    """
    with atomic_open(os.path.join(out_dir, "results.json"), "w") as fh:
        json.dump(_finite(result), fh, indent=1, allow_nan=False)
    with atomic_open(os.path.join(out_dir, "report.md"), "w") as fh:
        fh.write(report)


def _finite(obj):
    """``obj`` with NaN and infinities as None and numpy scalars as Python numbers (strict JSON)."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
