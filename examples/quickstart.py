"""The whole chain on one packing, with the identities it satisfies printed.

Run:  python examples/quickstart.py
"""
import numpy as np

import granograph as gg

packing = gg.fixed_phi(512, 0.92, rng=3)
net = gg.contacts(packing)
voids = gg.void_graph(net)
heights = gg.height_field(voids)
cells = gg.grain_cells(voids)

print(f"N = {packing.n}, phi = {packing.phi:.4f}, rattlers = {net.n_rattlers}, z = {net.z:.3f}, jammed = {net.jammed}")
print(f"Gamma_N = {net.gamma:.6g}, P = {net.pressure:.6g}, relative residual = {net.residual:.2e}")
n_e = voids.n_contacts
print(f"Euler: V - E + F = {voids.n_vertices} - {n_e} + {voids.n_voids} = {voids.n_vertices - n_e + voids.n_voids}")
print(f"closure error of the heights: {heights.closure_error:.2e}")

s_forces = gg.grain_stresses(net)
s_heights = gg.grain_stresses(heights)
print(f"max |sigma_i(heights) - sigma_i(forces)| = {np.abs(s_heights - s_forces).max():.2e}")
print(f"sum of grain virials - Gamma_N = {np.trace(s_forces, axis1=1, axis2=2).sum() - net.gamma:.2e}")
print(f"cells tile the box: sum of areas / box area - 1 = {cells.areas.sum() / packing.box.area - 1:.2e}")
print(f"jump vectors measured:\n{heights.jumps}\npredicted from Sigma:\n{gg.expected_jumps(net.stress, packing.box)}")

clusters = gg.sample_clusters(net, m=16, rng=np.random.default_rng(0))
bulk = np.array([c.stress(heights, method="bulk") for c in clusters[:50]])
boundary = np.array([c.stress(heights, method="boundary") for c in clusters[:50]])
print(f"clusters: bulk sum vs boundary sum, max difference {np.abs(bulk - boundary).max():.2e}")
gamma_m = gg.cluster_gamma(heights, clusters)
print(f"Gamma_m for m = 16: mean {gamma_m.mean():.4g}, std {gamma_m.std():.4g} over {gamma_m.size} clusters")
