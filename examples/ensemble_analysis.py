"""A small stress-ensemble analysis: make an ensemble, gg.analyze it, write the tables, draw the collapse.

Run:  python examples/ensemble_analysis.py [--n 256] [--count 8] [--out DIR]

Makes COUNT packings of N grains with the jamming protocol, member k jammed at
Gamma_N = 1e-3 (4)^(k/(COUNT-1)), so the group spans a range of Gamma_N. For
m = 8 and 16 grains per cluster it fits the scaling form P_m(x) = C x^{m a} e^{-a x}
of x = N' Gamma_m / Gamma_N, delta-alpha of neighbouring packings and the
equation of state alpha = C + b N' / Gamma_N. Writes the CSV tables and
results.json, and DIR/ensemble_collapse.png.
"""
import argparse
import os
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import granograph as gg  # noqa: E402
from granograph import stats  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--n", type=int, default=256)
ap.add_argument("--count", type=int, default=8)
ap.add_argument("--out", default="out", help="folder of the tables and the figure (created)")
args = ap.parse_args()

# 1. The ensemble: one .npz per packing in a temporary folder (a rerun of make_ensemble resumes, so a
#    real study would keep the folder), each jammed by compressing and re-minimizing to its target Gamma_N.
with tempfile.TemporaryDirectory() as folder:
    paths = gg.make_ensemble("jam", args.count, folder, seed=1, n=args.n, target_gamma=(1e-3, 4e-3))
    res = gg.analyze(folder, m=[8, 16])
    gamma_n = {p: gg.contacts(gg.load(p)).gamma for p in paths}  # recomputed from the files, for a check

# 2. The group table: per cluster size m, the pooled a (error from spatial blocks), the mean contact
#    number, and the equation of state alpha = C + b N'/Gamma_N (the scaling form predicts b = a, C = 0).
print(f"{'group':24s} {'m':>3s} {'P':>3s} {'<z>':>6s} {'a':>7s} {'a_err':>6s} {'b':>7s} {'b_err':>6s} "
      f"{'C':>9s} {'C_err':>8s}")
for g in res.groups:
    print(f"{g.label:24s} {g.m:3d} {g.n_packings:3d} {g.z:6.3f} {g.a:7.3f} {g.a_err:6.3f} {g.b:7.3f} {g.b_err:6.3f} "
          f"{g.C:9.4g} {g.C_err:8.3g}")
    print(f"{'':24s} delta-alpha of {len(g.pairs)} pairs; skipped fits: {g.skipped or 'none'}")
print("packings not analysed:", res.skipped or "none")
for path in res.write(args.out):
    print("wrote", path)

fig, axes = plt.subplots(1, len(res.groups), figsize=(6.5 * len(res.groups), 4.8), layout="constrained")
for ax, g in zip(np.atleast_1d(axes), res.groups):
    s = res.samples[g.m]
    ks = [int(np.flatnonzero(s.packings == r)[0]) for r in g.rows]
    # the ensemble's Gamma_N is the one granograph gets from the packing file directly
    assert np.allclose([gamma_n[res.ensemble.files[r]] for r in g.rows], s.gamma_n[ks], rtol=1e-12)
    xs = [s.x_of(k) for k in ks]
    # the maximum-likelihood a does not depend on how the errors are blocked: refit without blocks
    fit = stats.fit_gamma_law(np.concatenate(xs), g.m)
    assert np.isclose(fit.a, g.a, rtol=1e-9), (fit.a, g.a)
    fit = stats.GammaLawFit(g.a, g.a_err, g.m, fit.n, g.gof, fit.loglik)  # with the block error of analyze
    gg.plot.scaling_collapse(xs, fit, ax, bins=20, values=s.gamma_n[ks], value_label=r"$\Gamma_N$")
    ax.set_title(rf"{g.label}: {g.n_packings} packings, $m$ = {g.m}")
path = os.path.join(args.out, "ensemble_collapse.png")
fig.savefig(path, dpi=110)
print("wrote", path)
