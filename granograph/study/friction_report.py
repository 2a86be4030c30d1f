"""The frictional study's numbers and text: the jamming point of each friction coefficient
(:func:`jamming_points`), the ensemble-statistics rows beside the frictionless ones (:func:`friction_rows`),
and ``report.md`` of :func:`~granograph.study.reproduce_friction`.

The jamming point of one mu is extrapolated from its packings over the pressure range, with the scaling
of linear-spring packings near jamming (Silbert 2010 observes the same forms about the friction-dependent
point): ``phi = phi_J + c P`` and ``z = z_J + c P^(1/2)``, ``n_m / N' = n_J + c P^(1/2)`` for the
mobilised contacts per non-rattler. Errors are the least-squares standard errors over packings (each
packing is one independent sample). The generalized isostatic contact number (DESIGN §2; Shundyak, van
Hecke, van Saarloos 2007) at the extrapolated point is ``z_iso = 3 + n_J`` (periodic box, large N'), 4
for the frictionless reference.
"""
from __future__ import annotations

import math

import numpy as np

from ..analysis import Analysis
from ..errors import InsufficientDataError
from .report import STUDY, _fmt, _report_tail

__all__ = ["jamming_points", "friction_rows", "packing_states"]

#: What granograph finds near jamming without friction (issue 26; docs/physics.md, "Near jamming"):
#: soft-sphere, the jam search, N = 4096, m = 8 and 24.
FRICTIONLESS_NEAR_JAMMING = {"a": {8: (1.773, 0.011), 24: (1.647, 0.015)},
                             "b": {8: (1.860, 0.014), 24: (1.671, 0.014)}}


def packing_states(analysis: Analysis) -> list:
    """One dict per packing: ``row``, ``mu`` (the law's, 0 included), ``n``, ``pressure``, ``phi``, ``z``,
    ``n_nonrattlers``, ``n_mobilised``, ``status``, ``jammed``, ``usable``."""
    ens = analysis.ensemble
    t = ens.table
    usable = ens.usable
    out = []
    for k in range(len(ens)):
        meta = ens.metadata[k]
        mu = meta.get("mu")
        if mu is None:
            law = meta.get("contact_law") or {}
            mu = law.get("mu")
        n = int(t["n"][k]) if math.isfinite(t["n"][k]) else None
        out.append({"row": k, "mu": None if mu is None else float(mu), "n": n,
                    "pressure": float(t["pressure"][k]), "phi": float(t["phi"][k]), "z": float(t["z"][k]),
                    "n_nonrattlers": float(t["n_nonrattlers"][k]), "n_mobilised": meta.get("n_mobilised"),
                    "status": t["status"][k], "jammed": bool(t["jammed"][k]), "usable": bool(usable[k])})
    return out


def _line_fit(t, y):
    """``y = y0 + c t`` by least squares: ``(y0, y0_err, c, c_err)`` (errors from the residuals; NaN below 3 points)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    n = t.size
    if n < 3:
        return (math.nan,) * 4
    tm, ym = t.sum() / n, y.sum() / n
    sxx = float(((t - tm) ** 2).sum())
    if sxx <= 0.0:
        return (math.nan,) * 4
    c = float(((t - tm) * (y - ym)).sum()) / sxx
    y0 = ym - c * tm
    s2 = float(((y - y0 - c * t) ** 2).sum()) / (n - 2)
    return y0, math.sqrt(s2 * (1.0 / n + tm * tm / sxx)), c, math.sqrt(s2 / sxx)


def jamming_points(analysis: Analysis) -> list:
    """The extrapolated jamming point of every (mu, N) of the analysis (usable packings only).

    Returns dicts with ``mu``, ``n``, ``packings`` (all), ``used`` (usable), ``failed`` (status other than
    converged, or unjammed), ``pressure`` ``[min, max]``, ``phi_j`` and ``phi_j_err`` (``phi = phi_J + c P``),
    ``z_j``, ``z_j_err`` (``z = z_J + c P^(1/2)``), ``mobilised_j``, ``mobilised_j_err`` (mobilised contacts per
    non-rattler, the same form), ``z_iso`` (``3 + mobilised_j`` with friction, 4 without), ``z_lowest`` and
    ``phi_lowest`` (of the packing at the lowest pressure), ``rattlers`` (mean fraction), ``mobilised_fraction``
    (mobilised over all contacts, mean).
    """
    states = packing_states(analysis)
    keys = sorted({(s["mu"], s["n"]) for s in states if s["mu"] is not None and s["n"] is not None})
    out = []
    for mu, n in keys:
        mine = [s for s in states if s["mu"] == mu and s["n"] == n]
        ok = [s for s in mine if s["usable"]]
        rec = {"mu": mu, "n": n, "packings": len(mine), "used": len(ok), "failed": len(mine) - len(ok)}
        if not ok:
            out.append(rec)
            continue
        p = np.array([s["pressure"] for s in ok])
        phi = np.array([s["phi"] for s in ok])
        z = np.array([s["z"] for s in ok])
        nn = np.array([s["n_nonrattlers"] for s in ok])
        nm = np.array([float(s["n_mobilised"] or 0) for s in ok])
        contacts = z * nn / 2.0
        phi_j, phi_err, _, _ = _line_fit(p, phi)
        z_j, z_err, _, _ = _line_fit(np.sqrt(p), z)
        m_j, m_err, _, _ = _line_fit(np.sqrt(p), nm / nn)
        low = int(np.argmin(p))
        rec.update(pressure=[float(p.min()), float(p.max())], phi_j=phi_j, phi_j_err=phi_err, z_j=z_j,
                   z_j_err=z_err, mobilised_j=m_j if mu > 0 else 0.0, mobilised_j_err=m_err if mu > 0 else 0.0,
                   z_iso=(3.0 + max(m_j, 0.0)) if mu > 0 else 4.0, z_lowest=float(z[low]),
                   phi_lowest=float(phi[low]), rattlers=float(np.mean(1.0 - nn / n)),
                   mobilised_fraction=float(np.mean(nm / np.maximum(contacts, 1.0))) if mu > 0 else 0.0)
        out.append(rec)
    return out


def _mu_of_group(g, analysis) -> float | None:
    mus = {(analysis.ensemble.metadata[int(r)].get("mu")) for r in g.rows}
    return float(mus.pop()) if len(mus) == 1 and None not in mus else None


def friction_rows(analysis: Analysis) -> list:
    """One dict per near-jamming group and m: ``mu``, ``n``, ``m``, ``packings``, ``z``, ``a``, ``a_err``, ``gof``,
    ``b``, ``b_err``, ``C``, and the deviatoric statistics (``shear_mean``, ``shear_sd``: the mean and spread
    of the shear component of Sigma_m over the pooled clusters; ``shear_kurtosis`` and its error and
    ``gauss_p``, the p-value of the Gaussianity test of the shear at fixed Gamma_m; ``corr_magnitude``, the
    correlation of Gamma_m with the deviatoric magnitude); sorted by mu, N, m."""
    rows = []
    for g in analysis.groups:
        if g.key[0] != "frictional-jam":
            continue
        mu = _mu_of_group(g, analysis)
        dev = g.deviatoric_fit
        shear = getattr(dev, "shear", None)
        rows.append({"mu": mu, "n": g.key[2], "m": g.m, "group": g.label, "packings": g.n_packings, "z": g.z,
                     "a": g.a, "a_err": g.a_err, "gof": g.gof, "b": g.b if g.spans_gamma else math.nan,
                     "b_err": g.b_err if g.spans_gamma else math.nan, "C": g.C if g.spans_gamma else math.nan,
                     "shear_mean": getattr(shear, "mean", math.nan), "shear_sd": getattr(shear, "sd", math.nan),
                     "shear_kurtosis": getattr(shear, "kurtosis", math.nan),
                     "shear_kurtosis_err": getattr(shear, "kurtosis_err", math.nan),
                     "gauss_p": getattr(shear, "p_value", math.nan),
                     "corr_magnitude": getattr(dev, "corr_magnitude", math.nan)})
    rows.sort(key=lambda r: (-1.0 if r["mu"] is None else r["mu"], r["n"], r["m"]))
    if not rows:
        raise InsufficientDataError("the analysis has no frictional-jam group")
    return rows


def _pm(v, e, digits=4):
    if v is None or not math.isfinite(v):
        return "-"
    return f"{v:.{digits}g}" + (f" ± {e:.2g}" if e is not None and math.isfinite(e) else "")


def _verdicts(points, rows, across_m) -> list:
    """The answers of the report, each from the numbers of this run (one line per question)."""
    lines = []
    fr = [p for p in points if p.get("used")]
    ref = next((p for p in fr if p["mu"] == 0.0), None)
    fric = [p for p in fr if p["mu"] > 0]
    if fric and ref is not None:
        z_fall = all(p["z_j"] < ref["z_j"] for p in fric)
        phi_fall = all(p["phi_j"] < ref["phi_j"] for p in fric)
        lines.append(f"- **z_J(mu) and phi_J(mu).** Without friction the same law and protocol jam at "
                     f"z_J = {_pm(ref['z_j'], ref['z_j_err'])} and phi_J = {_pm(ref['phi_j'], ref['phi_j_err'])} "
                     "(compare the frictionless isostatic z = 4 and phi_J near 0.84 of bidisperse disks). "
                     + ("With friction both fall" if z_fall and phi_fall else "With friction they do not all fall")
                     + ": " + "; ".join(f"mu = {p['mu']:g}: z_J = {_pm(p['z_j'], p['z_j_err'])}, phi_J = "
                                        f"{_pm(p['phi_j'], p['phi_j_err'])}" for p in fric)
                     + (". This is the trend Silbert 2010 reports for 3D spheres (phi_J from random close towards "
                        "random loose packing, z_J from 2d = 6 towards d + 1 = 4 as mu grows), here in 2D from 4 "
                        "towards d + 1 = 3" if z_fall and phi_fall else
                        ". Silbert 2010 reports both falling with mu for 3D spheres")
                     + "; generalized isostaticity (Shundyak et al. 2007; Henkes et al. 2010) bounds z_J from "
                     "below by d + 1 + n_m/N' (the mobilised contacts counted as slipping).")
        gaps = [(p["mu"], p["z_j"] - p["z_iso"], math.hypot(p["z_j_err"], p.get("mobilised_j_err") or 0.0),
                 p["mobilised_fraction"]) for p in fric]
        few = all(frac < 0.05 for _, _, _, frac in gaps)
        lines.append("- **Generalized isostaticity.** z_J - z_iso (z_iso = 3 + n_m/N' at the extrapolated point): "
                     + "; ".join(f"{gap:.3g} ± {err:.2g} at mu = {mu:g} (mobilised fraction {frac:.3f})"
                                 for mu, gap, err, frac in gaps) + "."
                     + (" Few contacts are mobilised at any mu: the decelerating compression lets sliding "
                        "contacts stick (docs/generate.md), so the packings meet the generalized isostatic "
                        "line only where z_J itself comes down to d + 1 = 3 (large mu); at small mu they stay "
                        "above it, hyperstatic, with a z_J that a protocol leaving more contacts at the Coulomb "
                        "limit would lower (Silbert 2010 finds z_J and phi_J depend on the preparation "
                        "history)." if few else ""))
    with_b = [r for r in rows if math.isfinite(r["b"]) and r["mu"] is not None]
    if with_b:
        def ba(r):
            d = r["b"] - r["a"]
            e = math.hypot(r["b_err"], r["a_err"])
            return f"b - a = {d:+.2f} ± {e:.2g} (mu = {r['mu']:g}, m = {r['m']})"

        lines.append("- **Does b hold?** alpha = C + b N'/Gamma_N fits every mu; " + "; ".join(
            f"b = {_pm(r['b'], r['b_err'])} (mu = {r['mu']:g}, m = {r['m']})" for r in with_b)
                     + f". The study's b = {STUDY['b']:g} is a frictionless number (granograph's frictionless "
                     "soft-sphere packings near jamming give 1.86 and 1.67 at m = 8 and 24, docs/physics.md). "
                     "The ensemble itself asks for b = a (P_m(x) ~ x^(m a) exp(-a x) with x = N' Gamma_m / "
                     "Gamma_N is exp(-alpha Gamma_m) with alpha = a N'/Gamma_N): " + "; ".join(ba(r) for r in with_b)
                     + ".")
    if across_m:
        fric_m = [r for r in across_m if "frictional-jam" in r["group"] and r["chi2_dof"] is not None]
        if fric_m:
            good = [r for r in fric_m if r["chi2_dof"] <= 1.5]
            bad = [r for r in fric_m if r["chi2_dof"] > 1.5]

            def pair(r):
                return f"{r['group']} m = {r['m1']}/{r['m2']} ({r['chi2_dof']:.2g}, {100 * r['within_2sigma']:.0f} %)"

            lines.append("- **An angoricity with friction?** delta-alpha of the same pair of packings at two cluster "
                         "sizes is the same within its errors where one alpha per packing exists (mean z^2 about 1 "
                         "or below: the errors at two m are positively correlated, so 1 is conservative). "
                         + (f"Consistent (mean z^2 <= 1.5, within 2 sigma): {'; '.join(pair(r) for r in good)}. "
                            if good else "")
                         + (f"Not consistent: {'; '.join(pair(r) for r in bad)}." if bad else ""))
    return lines


def _friction_report(scale_name, points, rows, across_m, analysis, figures, params, seconds) -> str:
    lines = [f"# granograph reproduce --friction — the stress-ensemble study with friction ({scale_name} scale)", "",
             f"Run time {seconds:.0f} s. Packings: bidisperse 50:50 disks (diameters 1 and 1/1.4) in a periodic square "
             "box, made by `gg.frictional_jam` (LAMMPS `pair_style granular` hooke / mass_velocity / "
             "linear_history, kn = 1, kt = 0.5; docs/generate.md) at log-spaced target pressures; mu = 0 is the "
             "frictionless reference made with the same law and protocol (not the soft-sphere packings of "
             "`reproduce`). Sigma_m from the full contact forces; Gamma_m is its trace, to which the tangential forces "
             "of disks add nothing (their arm is normal to the contact), the deviatoric parts carry them; "
             "clusters grown from every non-rattler seed (frictional rattler rule: fewer than 2 contacts), the "
             "half rule, errors from packings and spatial blocks.", "",
             "## Jamming point of each friction coefficient", "",
             "Extrapolated to P -> 0 from the packings (phi = phi_J + c P; z and n_m/N' linear in P^(1/2)); "
             "z_iso = 3 + n_m/N' at that point (4 without friction).", "",
             "| mu | N | packings (used) | P range | phi_J | z_J | n_m/N' at J | z_iso | z - z_iso | mobilised fraction | rattlers |",
             "|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for p in points:
        if not p.get("used"):
            lines.append(f"| {p['mu']:g} | {p['n']} | {p['packings']} (0) | - | - | - | - | - | - | - | - |")
            continue
        lo, hi = p["pressure"]
        lines.append(f"| {p['mu']:g} | {p['n']} | {p['packings']} ({p['used']}) | {lo:.2g}..{hi:.2g} "
                     f"| {_pm(p['phi_j'], p['phi_j_err'])} | {_pm(p['z_j'], p['z_j_err'])} | "
                     f"{_pm(p['mobilised_j'], p['mobilised_j_err'], 3)} | {p['z_iso']:.3f} | "
                     f"{p['z_j'] - p['z_iso']:.3f} | {p['mobilised_fraction']:.3f} | {p['rattlers']:.3f} |")
    lines += ["", "## Stress-ensemble statistics beside the frictionless ones", "",
              "| mu | N | m | packings | <z> | a | b | shear sd | shear kurtosis | Gaussian p | corr(Gamma_m, tau) |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {_fmt(r['mu'])} | {r['n']} | {r['m']} | {r['packings']} | {_fmt(r['z'])} | "
                     f"{_pm(r['a'], r['a_err'])} | {_pm(r['b'], r['b_err'])} | {_fmt(r['shear_sd'], 3)} | "
                     f"{_pm(r['shear_kurtosis'], r['shear_kurtosis_err'], 3)} | {_fmt(r['gauss_p'], 2)} | "
                     f"{_fmt(r['corr_magnitude'], 3)} |")
    ref = FRICTIONLESS_NEAR_JAMMING
    lines += ["", f"The study (frictionless soft disks, Wu & Teitel 2015): a = {STUDY['a_jamming']:g}, b = {STUDY['b']:g} "
              "near jamming. granograph without friction (soft-sphere, N = 4096, docs/physics.md \"Near jamming\"): "
              + ", ".join(f"a = {v[0]} ± {v[1]} at m = {m}" for m, v in ref["a"].items()) + "; "
              + ", ".join(f"b = {v[0]} ± {v[1]} at m = {m}" for m, v in ref["b"].items()) + ".", "",
              "## What agrees and what does not", ""]
    lines += _verdicts(points, rows, across_m)
    lines += _report_tail(across_m, analysis, figures, params)
    return "\n".join(lines)
