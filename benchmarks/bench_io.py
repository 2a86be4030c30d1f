"""Speed of the readers and writers of :mod:`granograph.io`.

Run: ``python benchmarks/bench_io.py [--repeats R] [--tiles K ...]``.

Starts from the LAMMPS reference state ``tests/data/lammps/N1024_phi0.95_s1`` (N = 1024) and tiles
it K x K times (default K = 1, 4, 8: N = 1024, 16384, 65536; the periodic packing repeated, so the
contact forces stay a balanced set). For each size it writes every format once into a temporary
folder and times, after a warm-up (median of repeats, wall clock):

- ``write`` / ``read`` of every packing format (npz, LAMMPS dump, LAMMPS data, CSV, GSD);
- ``read`` of a network: LAMMPS dump + dump local (columns found by value, the usual anonymous
  ``c_pl[k]`` header), and CSV grains + contacts tables.

Prints a markdown table with the time per grain as well.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import warnings
from pathlib import Path

import granograph as gg
from granograph import io

sys.path.insert(0, str(Path(__file__).parent))
from bench_graphs import median_time, tiled  # noqa: E402

REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "data" / "lammps" / "N1024_phi0.95_s1"


def dump_local_text(net: gg.ContactNetwork, timestep) -> str:
    """A LAMMPS dump local file of ``net`` as ``compute pair/local dist eng force fx fy`` writes it."""
    L = net.packing.box
    r, d, f = net.distances, net.overlaps, net.forces
    head = (f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ENTRIES\n{len(r)}\nITEM: BOX BOUNDS pp pp pp\n"
            f"{L.origin[0]!r} {L.origin[0] + L.lx!r}\n{L.origin[1]!r} {L.origin[1] + L.ly!r}\n-0.5 0.5\n"
            "ITEM: ENTRIES index c_pa[1] c_pa[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4] c_pl[5]\n")
    rows = [f"{c + 1} {i + 1} {j + 1} {rc!r} {0.5 * dc * dc!r} {dc!r} {-fx!r} {-fy!r}"
            for c, ((i, j), rc, dc, (fx, fy)) in enumerate(zip(net.edges.tolist(), r.tolist(), d.tolist(),
                                                                 f.tolist()))]
    return head + "\n".join(rows) + "\n"


def bench(pk: gg.Packing, repeats: int, folder: str) -> list[tuple[str, float]]:
    out = []
    pk = pk.replace(metadata={"source": {"timestep": 0}})
    for ext in (".npz", ".dump", ".data", ".csv", ".gsd"):
        p = os.path.join(folder, "p" + ext)
        out.append((f"write {ext[1:]}", median_time(lambda: io.write(pk, p), repeats)))
        out.append((f"read {ext[1:]}", median_time(lambda: io.read(p), repeats)))
    net = gg.contacts(pk, "linear-spring")
    local = os.path.join(folder, "contacts.dump")
    with open(local, "w") as fh:
        fh.write(dump_local_text(net, 0))
    dump = os.path.join(folder, "p.dump")
    out.append(("read dump + dump local", median_time(lambda: io.read(dump, contacts=local,
                                                                      potential="linear-spring"), repeats)))
    grains = os.path.join(folder, "n.csv")
    io.write(net, grains)
    cpath = io.contacts_path_for(grains)
    out.append(("write csv network", median_time(lambda: io.write(net, grains), repeats)))
    out.append(("read csv network", median_time(lambda: io.read(grains, contacts=cpath), repeats)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tiles", type=int, nargs="+", default=[1, 4, 8])
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore", gg.PrecisionWarning)
    base = io.read(REFERENCE / "N1024_phi0.95_s1.dump", potential="linear-spring")
    rows = {}
    sizes = []
    with tempfile.TemporaryDirectory() as folder:
        for k in args.tiles:
            pk = base if k == 1 else tiled(base, k)
            sizes.append(pk.n)
            for name, t in bench(pk, args.repeats, folder):
                rows.setdefault(name, {})[pk.n] = t
    print("| operation | " + " | ".join(f"N = {n} (ms)" for n in sizes) + " | us per grain (largest N) |")
    print("|---|" + "---|" * len(sizes) + "---|")
    for name, by_n in rows.items():
        cells = " | ".join(f"{1e3 * by_n[n]:.1f}" for n in sizes)
        print(f"| {name} | {cells} | {1e6 * by_n[sizes[-1]] / sizes[-1]:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
