"""The whole chain on a generated packing, with the identities it must satisfy.

Run:  python examples/generated_packing.py [--n 256] [--phi 0.90] [--m 16] [--seed 1] [--out DIR]

Makes a jammed bidisperse packing at fixed phi (FIRE to a force-balanced
minimum), then contact network -> void graph -> Ball-Blumenfeld heights ->
grain stresses -> m-grain clusters and their Gamma_m, kappa_m. Prints each
number with its meaning, asserts the exact identities, and draws the height map
of one cluster into DIR/generated_height_map.png.
"""
import argparse
import os

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import granograph as gg  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--n", type=int, default=256)
ap.add_argument("--phi", type=float, default=0.90)
ap.add_argument("--m", type=int, default=16, help="grains per cluster")
ap.add_argument("--seed", type=int, default=1)
ap.add_argument("--out", default="out", help="folder of the figure (created)")
args = ap.parse_args()

# 1. A packing: N disks (50:50, diameters 1 and 1/1.4) at packing fraction phi in a periodic box,
#    minimized until the largest net force is tiny compared with the mean contact force.
packing = gg.fixed_phi(args.n, args.phi, rng=args.seed)
net = gg.contacts(packing)  # rattlers (< 3 contacts) removed iteratively; f_ij = force i exerts on j
print(f"N = {packing.n}, phi = {packing.phi:.4f}, rattlers = {net.n_rattlers}, z = {net.z:.3f}, jammed = {net.jammed}")
print(f"Gamma_N = sum r_ij |f_ij| = {net.gamma:.6g}, pressure P = Gamma_N / 2A = {net.pressure:.6g}, "
      f"max net force / mean force = {net.residual:.1e}")

# 2. The void graph: faces of the contact graph embedded on the torus, so Euler's V - E + F = 0.
voids = gg.void_graph(net)
print(f"voids: {voids.n_voids}, Euler V - E + F = {voids.euler}")
assert voids.euler == 0

# 3. Heights: crossing contact c counterclockwise around grain i raises the height by f_ij. Force balance
#    makes the field single valued; the closure error measures what imbalance is left.
heights = gg.height_field(voids)
print(f"height closure error (relative to mean force) = {heights.closure_error:.1e}")
print(f"jump vectors H_x, H_y (the force across a line through the box):\n{heights.jumps}\n"
      f"expected from the total stress Sigma:\n{gg.expected_jumps(net.stress, packing.box)}")

# 4. Grain stresses two ways: sigma_i = sum_j d_ij (x) f_ij (forces) and sum_k (p_k - p_k+1) (x) h_k (heights).
s_forces, s_heights = gg.grain_stresses(net), gg.grain_stresses(heights)
scale = np.abs(s_forces).max()
print(f"max |sigma_i(heights) - sigma_i(forces)| / max |sigma_i| = {np.abs(s_heights - s_forces).max() / scale:.1e}")
assert np.allclose(s_heights, s_forces, rtol=0, atol=1e-9 * scale)
# the grain virials Gamma_i = tr sigma_i add up to Gamma_N
assert np.isclose(np.trace(s_forces, axis1=1, axis2=2).sum(), net.gamma, rtol=1e-12)

# 5. Clusters: one compact, contact-connected m-grain cluster grown from every non-rattler (a ClusterSet).
clusters = gg.sample_clusters(net, m=args.m, rng=args.seed)
bulk = gg.cluster_stresses(heights, clusters, method="bulk")  # sum of the members' sigma_i (forces)
gamma_m = gg.cluster_gamma(heights, clusters)  # tr Sigma_A by the boundary sum over boundary voids only
kappa_m = gg.cluster_kappa(heights, clusters)  # det Sigma_A, the second invariant
gap = np.abs(gamma_m - np.trace(bulk, axis1=1, axis2=2)).max() / np.abs(gamma_m).max()
print(f"{len(clusters)} clusters of m = {clusters.m}: Gamma_m boundary sum vs bulk sum, max relative gap {gap:.1e}")
assert gap < 1e-9
assert np.allclose(kappa_m, np.linalg.det(bulk), rtol=1e-8, atol=1e-9 * np.abs(kappa_m).max())
x = net.n_nonrattlers * gamma_m / net.gamma  # the scaling variable x = N' Gamma_m / Gamma_N of the ensemble
print(f"Gamma_m: mean {gamma_m.mean():.4g}, std {gamma_m.std():.4g}; x = N' Gamma_m / Gamma_N: mean {x.mean():.3f} "
      f"(about m = {args.m}); kappa_m: mean {kappa_m.mean():.4g}")

# 6. Figure: the cluster with the largest Gamma_m, its boundary voids, their heights and boundary vectors.
fig, ax = plt.subplots(figsize=(9, 6), layout="constrained")
k = int(np.argmax(gamma_m))
gg.plot.height_map(heights, clusters[k], ax)
ax.set_title(rf"the cluster of largest $\Gamma_m$: $m$ = {args.m}, $\Gamma_m$ = {gamma_m[k]:.3g} (boundary sum)")
os.makedirs(args.out, exist_ok=True)
path = os.path.join(args.out, "generated_height_map.png")
fig.savefig(path, dpi=120)
print("wrote", path)
