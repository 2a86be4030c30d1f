"""Real forces against the force network ensemble on the same contact networks: P_m(x) and a.

Run:  python examples/fne_compare.py [--n 256] [--count 3] [--samples 20] [--thin 100] [--out DIR]

Makes COUNT packings of N grains at phi = 0.95 (fixed phi, soft-sphere). On
each it draws SAMPLES force sets from the force network ensemble (every
balanced, repulsive force set of the packing's contact network with its
Gamma_N equally likely; THIN sweeps apart, about one autocorrelation time at
N = 256) and computes Gamma_m of the m-grain clusters grown from every grain,
for the real forces and for every FNE force set, m = 8 and 24. It fits the
scaling form P_m(x) = C x^{m a} e^{-a x} of x = N' Gamma_m / Gamma_N to the
pooled x of each (errors from spatial blocks for the real forces, from the
force sets for the FNE), prints a and alpha = N' a / Gamma_N of both, and draws
DIR/fne_compare.png (the P_m(x) of both with the fitted laws); the numbers go to
DIR/fne_compare.json.
"""
import argparse
import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import granograph as gg  # noqa: E402
from granograph import stats  # noqa: E402
from granograph.ensemble import block_side  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--n", type=int, default=256)
ap.add_argument("--count", type=int, default=3)
ap.add_argument("--samples", type=int, default=20, help="FNE force sets per packing")
ap.add_argument("--thin", type=int, default=100, help="sweeps between FNE force sets")
ap.add_argument("--out", default="out", help="folder of the figure and the numbers (created)")
args = ap.parse_args()
MS = (8, 24)


def cluster_x(net):
    """Per m: x = N' Gamma_m / Gamma_N of the m-grain cluster grown from every non-rattler, and the seeds' positions."""
    voids = gg.void_graph(net)
    heights = gg.height_field(voids)
    out = {}
    for m in MS:
        cs = gg.sample_clusters(voids, m)
        out[m] = (net.n_nonrattlers * gg.cluster_gamma(heights, cs) / net.gamma, net.packing.positions[cs.seeds])
    return out


# 1. Per packing: the real forces' x with spatial block labels, and the x of every FNE force set (labelled by
#    force set: FNE samples THIN sweeps apart are close to independent, the clusters of one set are not).
x = {(kind, m): [] for kind in ("real", "fne") for m in MS}
blocks = {key: [] for key in x}
alpha_scale, diagnostics = [], []
for k in range(args.count):
    net = gg.contacts(gg.fixed_phi(args.n, 0.95, rng=100 + k))
    box = net.packing.box
    alpha_scale.append(net.n_nonrattlers / net.gamma)
    for m, (xs, where) in cluster_x(net).items():
        side = block_side(m, net.n_nonrattlers, box.area)
        lab = stats.spatial_blocks(where, box.lengths, max(2, int(min(box.lx, box.ly) // side)), origin=box.origin)
        x["real", m].append(xs)
        blocks["real", m].append(lab + 1000 * k)
    fne = gg.sample_force_network_ensemble(net, args.samples, rng=k, thin=args.thin)
    diagnostics.append(fne.diagnostics())
    for s in range(len(fne)):
        sample = fne.network(s)
        # the sampled forces obey the constraints: balanced to round-off, with the real Gamma_N
        assert sample.residual < 1e-12 and abs(sample.gamma / net.gamma - 1) < 1e-12
        for m, (xs, _) in cluster_x(sample).items():
            x["fne", m].append(xs)
            blocks["fne", m].append(np.full(xs.size, 1000 * k + s))
    print(f"packing {k}: N' = {net.n_nonrattlers}, <z> = {net.z:.3f}, FNE dimension {fne.polytope.dimension}, "
          f"min ESS {fne.min_ess:.3g} of {len(fne)} force sets", flush=True)

# 2. The fits: a of the pooled x, and alpha = N' a / Gamma_N (mean over the packings of N'/Gamma_N).
fits = {key: stats.fit_gamma_law(np.concatenate(x[key]), key[1], blocks=np.concatenate(blocks[key])) for key in x}
scale = float(np.mean(alpha_scale))
print(f"\n{'m':>3s} {'forces':>6s} {'a':>8s} {'a_err':>7s} {'alpha':>9s} {'KS dist':>8s} {'clusters':>8s}")
for (kind, m), fit in fits.items():
    print(f"{m:3d} {kind:>6s} {fit.a:8.3f} {fit.a_err:7.3f} {fit.a * scale:9.3f} {fit.gof:8.4f} {fit.n:8d}")
    assert np.isfinite(fit.a) and fit.a > 0

# 3. The figure: P_m(x) of both on shared bins, with the fitted gamma laws.
os.makedirs(args.out, exist_ok=True)
fig, axes = plt.subplots(1, len(MS), figsize=(10, 4))
for ax, m in zip(axes, MS):
    both = np.concatenate(x["real", m] + x["fne", m])
    edges = np.linspace(both.min(), np.quantile(both, 0.999), 41)
    grid = np.linspace(edges[0], edges[-1], 300)
    for kind, colour in (("real", "C0"), ("fne", "C3")):
        fit = fits[kind, m]
        ax.hist(np.concatenate(x[kind, m]), bins=edges, density=True, histtype="step", color=colour,
                label=f"{'real forces' if kind == 'real' else 'FNE'}: a = {fit.a:.2f} ± {fit.a_err:.2f}")
        ax.plot(grid, fit.pdf(grid), color=colour, lw=1, ls="--")
    ax.set_xlabel(r"$x = N' \Gamma_m / \Gamma_N$")
    ax.set_ylabel(r"$P_m(x)$")
    ax.set_title(f"m = {m}: {args.count} packings, N = {args.n}, phi = 0.95")
    ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(os.path.join(args.out, "fne_compare.png"), dpi=120)
with open(os.path.join(args.out, "fne_compare.json"), "w") as fh:
    json.dump({"n": args.n, "count": args.count, "samples": args.samples, "thin": args.thin,
               "fits": [{"m": m, "forces": kind, "a": f.a, "a_err": f.a_err, "alpha": f.a * scale, "gof": f.gof,
                         "n": f.n} for (kind, m), f in fits.items()],
               "chains": diagnostics}, fh, indent=1)
print(f"\nwrote {os.path.join(args.out, 'fne_compare.png')} and fne_compare.json")
