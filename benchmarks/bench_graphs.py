"""Speed of the graph chain: contacts, rattlers, faces, heights, grain stresses, cells.

Run: ``python benchmarks/bench_graphs.py [--repeats R] [--seed S]``.

Makes one N = 4096 packing at phi = 0.9 with :func:`granograph.generate.fixed_phi`
(soft-sphere, FIRE; grains numbered along a Hilbert curve, the default), then an
N = 262144 packing by tiling it 8 x 8 (exact: the periodic packing repeated,
still a force-balanced minimum), and times after warm-up (median of repeats,
wall clock):

- each stage on its own;
- ``chain``: ``contacts`` (rattlers included) -> ``void_graph`` -> ``height_field``
  -> ``grain_stresses(heights)`` -> ``grain_cells``, in three rounds of
  warm blocks per size (so both sizes see the same load from other jobs),
  median and min, with the minor page faults per call;
- the same inside ``with gg.reuse_buffers():`` (freed large buffers reused);
- the same for the packing numbered as drawn (``numbering="drawn"``: grains in
  random order, as imported data often are);
- the same in a child process whose C allocator keeps freed memory
  (``MALLOC_TOP_PAD_``, glibc): what the page faults cost;
- the networkx views ``ContactNetwork.graph()`` and ``VoidGraph.graph()``.

Goals (issue 3): chain(4096) <= 50 ms, chain(262144) / chain(4096) <= 80,
networkx views (4096) <= 0.5 s. Prints markdown tables.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import granograph as gg
from granograph.generate import fixed_phi


def tiled(pk: gg.Packing, k: int) -> gg.Packing:
    """The periodic packing ``pk`` repeated ``k x k`` times (a k^2 N packing of the same phi)."""
    L = pk.box.lengths
    x = pk.wrapped()
    shifts = np.array([(a, b) for b in range(k) for a in range(k)], dtype=np.float64) * L
    pos = (x[None, :, :] + shifts[:, None, :]).reshape(-1, 2)
    radii = np.tile(pk.radii, k * k)
    species = np.tile(pk.species, k * k)
    box = gg.Box(k * pk.box.lx, k * pk.box.ly, origin=pk.box.origin)
    return gg.Packing(pos, radii, box, species, {"potential": pk.potential, "protocol": f"tiled {k}x{k}"})


def median_time(fn, repeats: int) -> float:
    """Median over ``repeats`` calls of ``fn`` after one warm-up call (numba compilation, caches)."""
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def chain(pk: gg.Packing) -> None:
    """The full chain on ``pk``."""
    n = gg.contacts(pk)
    v = gg.void_graph(n)
    h = gg.height_field(v)
    gg.grain_stresses(h)
    gg.grain_cells(v)


def chain_blocks(packings, repeats, rounds: int = 3, scope: bool = False) -> list:
    """Chain times of several packings, in ``rounds`` rounds of blocks.

    In each round every packing gets one untimed warm-up call (caches and
    allocator back to its own size) and then ``repeats[k]`` timed calls, so
    all sizes see the same spells of load from other jobs while each block is
    measured warm. Returns per packing ``(times (s), minor page faults per
    timed call)``; the faults are first touches of memory the allocator had
    given back to the system. ``scope``: all of it inside one
    :func:`granograph.reuse_buffers` block.
    """
    if scope:
        with gg.reuse_buffers():
            return chain_blocks(packings, repeats, rounds)
    times = [[] for _ in packings]
    faults = [0] * len(packings)
    for _ in range(rounds):
        for k, pk in enumerate(packings):
            chain(pk)
            f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            for _ in range(repeats[k]):
                t = time.perf_counter()
                chain(pk)
                times[k].append(time.perf_counter() - t)
            faults[k] += resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0
    return [(ts, f / len(ts)) for ts, f in zip(times, faults)]


def stages(pk: gg.Packing, repeats: int) -> dict:
    net = gg.contacts(pk)
    voids = gg.void_graph(net)
    heights = gg.height_field(voids)

    out = {
        "chain": median_time(lambda: chain(pk), repeats),
        "contacts + rattlers": median_time(lambda: gg.contacts(pk), repeats),
        "void_graph (faces)": median_time(lambda: gg.void_graph(net), repeats),
        "height_field": median_time(lambda: gg.height_field(voids), repeats),
        "grain_stresses (heights)": median_time(lambda: gg.grain_stresses(heights), repeats),
        "grain_stresses (forces)": median_time(lambda: gg.grain_stresses(net), repeats),
        "grain_cells": median_time(lambda: gg.grain_cells(voids), repeats),
    }
    out["_info"] = (net.n_nonrattlers, net.n_contacts, voids.n_voids, heights.closure_error)
    return out


def sweep(tiles, seed, repeats):
    """Print the chain's median time and time per grain for the N = 4096 packing tiled k x k."""
    small = fixed_phi(n=4096, phi=0.9, rng=seed)
    print("| N | chain (ms) | ns per grain |")
    print("|---:|---:|---:|")
    for k in tiles:
        pk = tiled(small, k)
        t = median_time(lambda: chain(pk), repeats if pk.n <= 65536 else max(3, repeats // 2))
        print(f"| {pk.n} | {1e3 * t:.2f} | {1e9 * t / pk.n:.0f} |")


#: Extra heap glibc keeps on every growth and trim (bytes): freed arrays stay in the process.
TOP_PAD = 1 << 30


def blocks_in_child(path, tile, repeats, env_extra):
    """:func:`chain_blocks` of the packing in ``path`` and its ``tile x tile`` tiling, in a fresh process."""
    env = dict(os.environ, **env_extra)
    out = subprocess.run([sys.executable, __file__, "--blocks-of", path, "--tile", str(tile), "--repeats", str(repeats)],
                         env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _blocks_of(path, tile, repeats):
    small = gg.load(path)
    runs = chain_blocks([small, tiled(small, tile)], [repeats, max(3, repeats // 2)])
    print(json.dumps([[list(ts), f] for ts, f in runs]))


def _row(name, small_run, large_run):
    (ts, fs), (tl, fl) = small_run, large_run
    ms, ml = statistics.median(ts), statistics.median(tl)
    return (f"| {name} | {1e3 * ms:.2f} / {1e3 * min(ts):.2f} | {1e3 * ml:.1f} / {1e3 * min(tl):.1f} | "
            f"{ml / ms:.1f} / {min(tl) / min(ts):.1f} | {fs:.0f} / {fl:.0f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tile", type=int, default=8, help="tiling factor k of the large packing (k^2 * 4096 grains)")
    ap.add_argument("--sweep", type=int, nargs="*", metavar="K",
                    help="instead: the chain's time per grain for the 4096 packing tiled K x K (e.g. 1 2 4 6 8 11)")
    ap.add_argument("--blocks-of", metavar="FILE", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.blocks_of:
        return _blocks_of(args.blocks_of, args.tile, args.repeats)
    if args.sweep:
        return sweep(args.sweep, args.seed, args.repeats)

    t = time.perf_counter()
    small = fixed_phi(n=4096, phi=0.9, rng=args.seed)
    t_gen = time.perf_counter() - t
    drawn = fixed_phi(n=4096, phi=0.9, rng=args.seed, numbering="drawn")
    large = tiled(small, args.tile)
    rs = stages(small, args.repeats)
    rl = stages(large, max(3, args.repeats // 2))
    rep_l = max(3, args.repeats // 2)
    runs = chain_blocks([small, large, drawn, tiled(drawn, args.tile)], [args.repeats, rep_l, args.repeats, rep_l])
    scoped = chain_blocks([small, large], [args.repeats, rep_l], scope=True)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "small.npz")
        small.save(path)
        kept = blocks_in_child(path, args.tile, args.repeats, {"MALLOC_TOP_PAD_": str(TOP_PAD)})
    net = gg.contacts(small)
    voids = gg.void_graph(net)
    t_nx_c = median_time(net.graph, 3)
    t_nx_v = median_time(voids.graph, 3)

    ns, nl = small.n, large.n
    print(f"packing: fixed_phi(n=4096, phi=0.9, rng={args.seed}) in {t_gen:.2f} s; "
          f"large = {args.tile}x{args.tile} tiling, N = {nl}")
    for name, r in (("N=4096", rs), (f"N={nl}", rl)):
        nn, nc, nv, ce = r["_info"]
        print(f"{name}: N' = {nn}, contacts = {nc}, voids = {nv}, closure error = {ce:.2g}")
    print()
    print("Each stage on its own (median of repeats, the sizes one after the other):")
    print()
    print(f"| stage | N={ns} (ms) | N={nl} (ms) | ratio |")
    print("|---|---:|---:|---:|")
    for key in rs:
        if key.startswith("_"):
            continue
        print(f"| {key} | {1e3 * rs[key]:.2f} | {1e3 * rl[key]:.1f} | {rl[key] / rs[key]:.1f} |")
    print()
    print(f"The chain in 3 rounds of blocks ({args.repeats} / {rep_l} timed calls a block after a warm-up; "
          "median and min over the rounds; page faults per call):")
    print()
    print(f"| packing | N={ns} median / min (ms) | N={nl} median / min (ms) | ratio median / min | faults |")
    print("|---|---:|---:|---:|---:|")
    print(_row("as generated (Hilbert numbering)", runs[0], runs[1]))
    print(_row("numbered as drawn (random order)", runs[2], runs[3]))
    print(_row(f"as generated, child process with MALLOC_TOP_PAD_={TOP_PAD}", *kept))
    print(_row("as generated, inside gg.reuse_buffers()", *scoped))
    (ts, _), (tl, _) = runs[0], runs[1]
    (tsc, _), (tlc, _) = scoped
    print()
    print("| goal | measured | target |")
    print("|---|---:|---:|")
    print(f"| chain N=4096 (median) | {1e3 * statistics.median(ts):.1f} ms | <= 50 ms |")
    print(f"| chain ratio N={nl}/N=4096 (N ratio {nl // ns}), median / min | "
          f"{statistics.median(tl) / statistics.median(ts):.1f} / {min(tl) / min(ts):.1f} | <= 80 |")
    print(f"| the same inside gg.reuse_buffers(), median / min | "
          f"{statistics.median(tlc) / statistics.median(tsc):.1f} / {min(tlc) / min(tsc):.1f} | <= 80 |")
    print(f"| chain N={nl} per grain, median: plain / inside reuse_buffers | "
          f"{1e9 * statistics.median(tl) / nl:.0f} / {1e9 * statistics.median(tlc) / nl:.0f} ns | |")
    print(f"| networkx views N=4096 (graph() + voids.graph()) | {t_nx_c + t_nx_v:.3f} s "
          f"({t_nx_c:.3f} + {t_nx_v:.3f}) | <= 0.5 s |")


if __name__ == "__main__":
    main()
