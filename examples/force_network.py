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

import granograph as gg  # noqa: E402
from granograph import plot  # noqa: E402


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

    fig, axes = plt.subplots(1, 3, figsize=(16, 5.6))
    plot.force_chains(net, axes[0]).set_title(f"force chains: N={packing.n}, phi={packing.phi:.3f}, z={net.z:.2f}")
    plot.grain_cells(cells, axes[1]).set_title(f"grain cells (sum of areas / box area - 1 = {cells.area_error:.1e})")
    plot.force_tiling(heights, axes[2]).set_title("force tiling (tile of grain i = heights of its voids)")
    fig.tight_layout()
    fig.savefig(args.output, dpi=130)
    print("wrote", args.output)


if __name__ == "__main__":
    main()
