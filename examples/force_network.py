"""Draw a packing's force chains, its grain cells and its force tiling.

Run:  python examples/force_network.py [--n 256] [--phi 0.90] [--seed 1] [--out DIR]

Left: grains (rattlers light grey) with each contact drawn as a line whose
width is proportional to its force. Middle: the grain cells (contact points and
void centres in turn), which tile the periodic box exactly. Right: the force
tiling (Maxwell–Cremona reciprocal figure): each grain's tile is the polygon of
the heights of its voids, so each tile edge is one contact force. Draws
DIR/force_network.png.
"""
from __future__ import annotations

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import granograph as gg  # noqa: E402
from granograph import plot  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--phi", type=float, default=0.90)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="out", help="folder of the figure (created)")
    args = ap.parse_args(argv)

    packing = gg.fixed_phi(args.n, args.phi, rng=args.seed)
    net = gg.contacts(packing)
    voids = gg.void_graph(net)
    heights = gg.height_field(voids)
    cells = gg.grain_cells(voids)
    print(f"N = {packing.n}, phi = {packing.phi:.4f}, z = {net.z:.3f}, Gamma_N = {net.gamma:.5g}")
    # the grain cells tile the periodic box exactly: their areas add up to Lx Ly
    print(f"grain cells: sum of areas / box area - 1 = {cells.area_error:.1e}")
    assert abs(cells.area_error) < 1e-12
    # the force tiles are the reciprocal figure: their areas add up to det(Sigma) / (Lx Ly)
    tiles, want = heights.tile_areas.sum(), np.linalg.det(gg.total_stress(net)) / packing.box.area
    print(f"force tiles: sum of areas = {tiles:.10g}, det(Sigma) / (Lx Ly) = {want:.10g}")
    assert np.isclose(tiles, want, rtol=1e-9)

    fig, axes = plt.subplots(1, 3, figsize=(17, 5.6), layout="constrained")
    title = rf"force chains: $N$ = {packing.n}, $\phi$ = {packing.phi:.3f}, $z$ = {net.z:.2f}"
    plot.force_chains(net, axes[0]).set_title(title)
    plot.grain_cells(cells, axes[1]).set_title(f"grain cells (sum of areas / box area - 1 = {cells.area_error:.1e})")
    plot.force_tiling(heights, axes[2]).set_title("force tiling (tile of grain $i$: heights of its voids)")
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "force_network.png")
    fig.savefig(path, dpi=130)
    print("wrote", path)


if __name__ == "__main__":
    main()
