"""Draw a packing's force chains, its grain cells and its force tiling.

Run:  python examples/force_network.py [--n 256] [--phi 0.90] [--seed 1] [-o force_network.png]

Left: grains (rattlers light grey) with each contact drawn as a line whose
width is proportional to its force. Middle: the grain cells (contact points and
void centres in turn), which tile the periodic box exactly. Right: the force
tiling (Maxwell–Cremona reciprocal figure): each grain's tile is the polygon of
the heights of its voids, so each tile edge is one contact force.
"""
from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection, PolyCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

import granograph as gg  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--phi", type=float, default=0.90)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("-o", "--output", default="force_network.png")
    args = ap.parse_args(argv)

    packing = gg.fixed_phi(args.n, args.phi, rng=args.seed)
    net = gg.contacts(packing)
    voids = gg.void_graph(net)
    heights = gg.height_field(voids)
    cells = gg.grain_cells(voids)
    print(gg.summarize(net))
    print(f"closure error {heights.closure_error:.2e}, cell area error {cells.area_error:.2e}")

    fig, axes = plt.subplots(1, 3, figsize=(16, 5.6))
    lx, ly = packing.box.lengths
    ax = axes[0]
    keep = ~net.rattlers
    x = packing.wrapped()  # positions folded into the box, for drawing
    circles = [Circle(c, r) for c, r in zip(x, packing.radii)]
    ax.add_collection(PatchCollection(circles, facecolor=np.where(keep[:, None], [0.85, 0.88, 0.95, 1], [0.95, 0.95, 0.95, 1]),
                                      edgecolor="0.6", linewidth=0.3))
    start = x[net.edges[:, 0]]
    seg = np.stack([start, start + net.branches], axis=1)
    f = net.normal_forces
    ax.add_collection(LineCollection(seg, linewidths=4.0 * f / f.max(), colors="firebrick"))
    ax.set_title(f"force chains: N={packing.n}, phi={packing.phi:.3f}, z={net.z:.2f}")

    ax = axes[1]
    polys = [cells.polygon(g) for g in np.flatnonzero(keep)]
    ax.add_collection(PolyCollection(polys, facecolor="none", edgecolor="navy", linewidth=0.4))
    ax.set_title(f"grain cells (sum of areas / box area - 1 = {cells.area_error:.1e})")
    for a in axes[:2]:
        a.plot([0, lx, lx, 0, 0], [0, 0, ly, ly, 0], "k--", lw=0.8)
        a.set_xlim(-1, lx + 1)
        a.set_ylim(-1, ly + 1)
        a.set_aspect("equal")

    ax = axes[2]
    ptr, xy = heights.tiles()
    tiles = [xy[ptr[g]:ptr[g + 1]] for g in np.flatnonzero(np.diff(ptr) > 0)]
    area = heights.tile_areas[np.diff(ptr) > 0]
    pc = PolyCollection(tiles, array=area, cmap="viridis", edgecolor="k", linewidth=0.2)
    ax.add_collection(pc)
    ax.autoscale()
    ax.set_aspect("equal")
    ax.set_title("force tiling (tile of grain i = heights of its voids)")
    fig.colorbar(pc, ax=ax, label="tile area (force$^2$)")
    fig.tight_layout()
    fig.savefig(args.output, dpi=130)
    print("wrote", args.output)


if __name__ == "__main__":
    main()
