"""Graph queries with networkx on the contact graph and on the dual void graph.

Run:  python examples/graph_queries.py [--n 512] [--phi 0.88] [--seed 4] [--out DIR]

net.graph() is a networkx.Graph of the non-rattlers (edge attributes: force,
normal_force, contact_point, shift); voids.graph() is the dual MultiGraph, one
node per void (attribute n_sides) and one edge per contact. Prints the degree
distribution, a force-weighted shortest path, the largest force chain above the
mean force, void sizes and the cycle count of the torus; draws
DIR/graph_queries.png.
"""
import argparse
import os
from collections import Counter

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402
import numpy as np  # noqa: E402

import granograph as gg  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--n", type=int, default=512)
ap.add_argument("--phi", type=float, default=0.88)
ap.add_argument("--seed", type=int, default=4)
ap.add_argument("--out", default="out", help="folder of the figure (created)")
args = ap.parse_args()

net = gg.contacts(gg.fixed_phi(args.n, args.phi, rng=args.seed))
voids = gg.void_graph(net)
G = net.graph()

# 1. Degree = contact number: its distribution, and its mean is z = 2 N_c / N'.
deg = Counter(d for _, d in G.degree())
print("contact number z_i: count  " + "  ".join(f"{k}: {deg[k]}" for k in sorted(deg)))
assert np.isclose(2 * G.number_of_edges() / G.number_of_nodes(), net.z)

# 2. Force-weighted shortest path: a contact is "short" when it carries a large force (length <f> / f_n),
#    so the path between two grains follows the strong contacts. Compared with the fewest-hops path.
for u, v, d in G.edges(data=True):
    d["length"] = net.mean_force / d["normal_force"]
L, pos = net.packing.box.lengths, net.packing.wrapped()
nodes = np.array(G)
# two grains far apart along the diagonal of the box (0.4 of it: the path need not cross the boundary)
src, dst = (int(nodes[np.argmin(np.hypot(*(pos[nodes] - c * L).T))]) for c in (0.3, 0.7))
strong = nx.shortest_path(G, src, dst, weight="length")
hops = nx.shortest_path(G, src, dst)
for what, path in (("force-weighted", strong), ("fewest-hops", hops)):
    f_n = [G.edges[a, b]["normal_force"] for a, b in zip(path, path[1:])]
    print(f"grain {src} -> {dst}, {what} path: {len(f_n)} contacts, mean f_n/<f> = {np.mean(f_n) / net.mean_force:.2f}")
# each path is optimal for its own measure
assert len(hops) <= len(strong) and nx.path_weight(G, strong, "length") <= nx.path_weight(G, hops, "length")

# 3. Force chains: the contacts above the mean force and their largest connected component.
chains = G.edge_subgraph((u, v) for u, v, f in G.edges(data="normal_force") if f > net.mean_force)
parts = sorted(nx.connected_components(chains), key=len, reverse=True)
largest = chains.subgraph(parts[0])
print(f"contacts above <f>: {chains.number_of_edges()} of {G.number_of_edges()} in {len(parts)} components; "
      f"the largest spans {largest.number_of_nodes()} grains ({largest.number_of_nodes() / G.number_of_nodes():.0%})")

# 4. Voids from the dual MultiGraph: a void with k sides is bounded by k contacts, so its degree in the dual
#    is k (a self-loop, from a bridge contact, counts twice), and every contact has two sides.
D = voids.graph()
sides = Counter(k for _, k in D.nodes(data="n_sides"))
print("void sides: count  " + "  ".join(f"{k}: {sides[k]}" for k in sorted(sides)))
assert all(D.degree(mu) == k for mu, k in D.nodes(data="n_sides"))
assert sum(k * c for k, c in sides.items()) == 2 * D.number_of_edges() == 2 * net.n_contacts

# 5. Cycles and faces: the cycle space of a connected graph has E - V + 1 independent cycles. On the
#    torus (V - E + F = 0) that is F + 1: the F face boundaries with one relation, plus 2 winding cycles.
basis = nx.cycle_basis(G)
triangles = sum(nx.triangles(G).values()) // 3
print(f"cycle basis: {len(basis)} cycles = F + 1 = {voids.n_voids} + 1; triangles in G: {triangles}, "
      f"of which 3-sided voids: {sides[3]}")
assert len(basis) == G.number_of_edges() - G.number_of_nodes() + 1 == voids.n_voids + 1
assert sides[3] <= triangles

fig, ax = plt.subplots(figsize=(7.5, 7), layout="constrained")
gg.plot.force_chains(net, ax, color="0.6")
for path, colour, label in ((sorted(largest.edges), gg.plot.OKABE_ITO[1], r"largest chain above $\langle f\rangle$"),
                            (list(zip(strong, strong[1:])), gg.plot.OKABE_ITO[0], "force-weighted path")):
    for k, (a, b) in enumerate(path):
        c = G.edges[a, b]["contact"]  # draw from a's wrapped centre along the branch vector
        p, q = pos[a], pos[a] + net.branches[c] * (1 if net.edges[c, 0] == a else -1)
        ax.plot(*np.c_[p, q], color=colour, lw=2.2, label=label if k == 0 else None)
ax.legend(loc="upper right")
ax.set_title(rf"$N$ = {net.n_grains}, $\phi$ = {args.phi}: contacts above $\langle f\rangle$ and a force-weighted path")
os.makedirs(args.out, exist_ok=True)
path = os.path.join(args.out, "graph_queries.png")
fig.savefig(path, dpi=110)
print("wrote", path)
