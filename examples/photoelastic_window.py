"""A photoelastic (PeGS) data set read with gg.io.read_pegs, and the stress of a window cluster.

Run:  python examples/photoelastic_window.py [--out DIR]

The data set is SYNTHETIC: the repository ships no PeGS output, so this script
writes one in PeGS 2's layout (particle table x, y, r, edge in pixels; adjacency
list frame, id1, id2, tangential, normal, beta, every contact from both sides,
wall rows with id2 = -1). It is cut from a simulated jammed packing: the grains
in a central square are the "experiment", and the contacts with grains outside
it become boundary loads, as a frame would exert them. Its forces are therefore
exactly balanced (real PeGS fits are off by a few per cent, which would show as
a closure error). Writes the tables and DIR/photoelastic_window.png into DIR.
"""
import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import shapely  # noqa: E402

import granograph as gg  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--out", default="out", help="folder of the figure (created)")
args = ap.parse_args()
PX = 50.0  # pixels per large-grain diameter d

# 1. The synthetic experiment: grains of a periodic packing whose centres lie in a central square.
sim = gg.contacts(gg.fixed_phi(400, 0.88, rng=2))
L = sim.packing.box.lx
x = sim.packing.wrapped()
inside = np.all((x > 0.2 * L) & (x < 0.8 * L), axis=1)  # far from the box edges: no contact wraps
act = np.flatnonzero(sim.active)
i, j = sim.edges[act].T
n, f = sim.normals[act], sim.forces[act]
# each contact seen from both grains a: (a, b, e = unit vector from a towards b, force ON a)
a, b, e, on_a = np.r_[i, j], np.r_[j, i], np.r_[n, -n], np.r_[-f, f]
t = np.stack([-e[:, 1], e[:, 0]], axis=1)  # e turned by +90 degrees
ids = np.cumsum(inside)  # PeGS ids 1..N' in row order
keep = inside[a]
rows = np.c_[np.ones(keep.sum()), ids[a[keep]], np.where(inside[b[keep]], ids[b[keep]], -1),
             np.einsum("ki,ki->k", on_a[keep], t[keep]),      # tangential component of the force on a
             -np.einsum("ki,ki->k", on_a[keep], e[keep]),     # normal component, > 0 compressive
             np.arctan2(e[keep, 1], e[keep, 0])]              # contact angle beta
os.makedirs(args.out, exist_ok=True)  # the synthetic tables go there too, to look at
centers, adjacency = (os.path.join(args.out, f"synthetic_{k}.txt") for k in ("centers", "Adjacency"))
np.savetxt(centers, np.c_[x[inside] * PX, sim.packing.radii[inside] * PX, np.zeros(inside.sum())],
           delimiter=",", fmt="%.17g")
np.savetxt(adjacency, rows, delimiter=",", fmt=["%d", "%d", "%d", "%.17g", "%.17g", "%.17g"])

# 2. Read it as any PeGS output: scale = length per pixel (here d per pixel), an open box, frictional
#    grains (rattler threshold 2), the wall rows become external loads at their contact points.
net = gg.io.read_pegs(centers, contacts=adjacency, scale=1 / PX)
print(f"PeGS: {net.n_grains} grains, {net.n_contacts} contacts, {net.external_grains.size} boundary loads, "
      f"rattlers {net.n_rattlers}, residual {net.residual:.1e}")
voids = gg.void_graph(net)
heights = gg.height_field(voids)
print(f"open packing: Euler V - E + F = {voids.euler} (2 in the plane), closure error {heights.closure_error:.1e}")
assert voids.euler == 2
# In equilibrium the total stress sum_i sigma_i (loads included) of an open packing is its boundary virial,
# -sum_k q_k (x) F_k over the loads F_k on the grains at points q_k.
total, wall = gg.total_stress(net), -np.einsum("ka,kb->ab", net.external_points, net.external_forces)
assert np.allclose(total, wall, rtol=0, atol=1e-10 * np.abs(wall).max())
print(f"Sigma = sum_i sigma_i = {total.ravel().round(5)}, boundary virial = {wall.ravel().round(5)}")

# 3. A window cluster: the non-rattlers whose centres lie in a shapely box, as one would pick a region of a
#    photograph; its stress by the boundary sum over its boundary voids vs the bulk sum of its grain stresses.
box = net.packing.box  # open: the bounding box of the disks
window = shapely.box(*(box.origin + 0.3 * box.lengths), *(box.origin + 0.7 * box.lengths))
cluster = gg.Cluster.from_window(net, window)
s_bnd, s_bulk = cluster.stress(heights, "boundary"), cluster.stress(heights, "bulk")
area = cluster.area(voids)
print(f"window: m = {cluster.m} grains, cell area A = {area:.3f} d^2, boundary voids "
      f"{len(cluster.boundary_voids(heights)[0])}")
print(f"Sigma_A boundary sum = {s_bnd.ravel().round(6)}\nSigma_A bulk sum     = {s_bulk.ravel().round(6)}")
print(f"mean stress sigma_A = Sigma_A / A: pressure tr/2 = {np.trace(s_bnd) / (2 * area):.5g}, "
      f"Gamma_A = {cluster.gamma(heights):.5g}, kappa_A = det Sigma_A = {np.linalg.det(s_bnd):.5g}")
assert np.allclose(s_bnd, s_bulk, rtol=0, atol=1e-9 * np.abs(s_bulk).max())

fig, (left, right) = plt.subplots(1, 2, figsize=(15, 6.5), layout="constrained")
gg.plot.force_chains(net, left)
q, F = net.external_points, net.external_forces  # the boundary loads on the grains, arrows 1 d per largest
left.quiver(q[:, 0], q[:, 1], F[:, 0], F[:, 1], color=gg.plot.OKABE_ITO[1], angles="xy", scale_units="xy",
            scale=np.hypot(*F.T).max(), width=0.004, label="boundary loads")
left.plot(*window.exterior.xy, color=gg.plot.OKABE_ITO[2], lw=2, label="window")
left.legend(loc="upper right")
left.set_title(rf"synthetic PeGS data: {net.n_grains} disks, {net.external_grains.size} boundary loads")
gg.plot.height_map(heights, cluster, right, pad=0.5)
right.set_title(rf"window cluster, $\Sigma_A$ by boundary sum: $\Gamma_A$ = {np.trace(s_bnd):.4g}")
path = os.path.join(args.out, "photoelastic_window.png")
fig.savefig(path, dpi=110)
print("wrote", path)
