"""Speed of m-grain clusters and their Gamma_m: granograph against the script a physicist would write.

Run: ``python benchmarks/bench_clusters.py [--repeats R] [--seed S] [--m 24 128] [--naive-repeats K]``.

Makes one N = 4096 packing at phi = 0.9 with :func:`granograph.fixed_phi`
(soft-sphere, FIRE), computes its contact network, void graph and height
field (not timed), and then times, after one warm-up call (numba compilation,
caches), wall clock, median and min of the repeats:

- ``sample_clusters(voids, m)`` (a cluster grown from every non-rattler seed)
  and ``cluster_gamma(heights, clusters)`` (Gamma_m by the boundary sums, the
  default half rule), each and together;
- the naive script: ``net.graph()`` (networkx), growth from every seed with
  ``heapq`` by unwrapped distance to the seed (the same rule: equal distances
  in the order queued), and Gamma_m as the sum of the members' grain virials
  ``trace(sigma_i)`` (the bulk sum, which for the half rule equals the
  boundary sum). Both must give the same clusters and the same Gamma_m to
  round-off; the table says how far apart they are;
- ``cluster_tile_areas(heights, clusters)`` (the force-tile area A_m of every
  cluster by its boundary contacts), checked against the sum of the member
  tiles (``method="tiles"``).

Goals (issue): sample + gamma <= 30 ms at m = 24 and <= 60 ms at m = 128;
>= 100x faster than the naive script at m = 24; tile areas of every cluster
<= 20 ms at m = 24. The machine is shared: the script prints the load average,
and the CPU time of the process beside the wall clock. Prints markdown tables.
"""
from __future__ import annotations

import argparse
import heapq
import os
import statistics
import time

import numpy as np

import granograph as gg


def timed(fn, repeats: int):
    """Wall-clock and process CPU seconds of ``repeats`` calls of ``fn`` after one warm-up call."""
    fn()
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return wall, cpu


def naive_gamma(net: gg.ContactNetwork, m: int):
    """The script a physicist would write: networkx, heapq and grain virials. Returns (members, Gamma_m)."""
    graph = net.graph()
    pk = net.packing
    L = pk.box.lengths
    virial = np.trace(gg.grain_stresses(net), axis1=1, axis2=2)
    pos = {g: np.array(d["position"]) for g, d in graph.nodes(data=True)}
    members, gammas = [], []
    for seed in sorted(graph.nodes):
        x0 = pos[seed]
        heap = [(0.0, 0, seed, (0, 0))]
        queued = {(seed, (0, 0))}
        joined, order, count = set(), [], 1
        while heap and len(order) < m:
            _, _, g, t = heapq.heappop(heap)
            if g in joined:
                continue
            joined.add(g)
            order.append(g)
            for o, edge in graph[g].items():
                s = edge["shift"] if g < o else (-edge["shift"][0], -edge["shift"][1])
                to = (t[0] + s[0], t[1] + s[1])
                if o in joined or (o, to) in queued:
                    continue
                queued.add((o, to))
                d = pos[o] + np.array(to) * L - x0
                heapq.heappush(heap, (float(d @ d), count, o, to))
                count += 1
        members.append(order)
        gammas.append(sum(virial[g] for g in order))
    return members, np.array(gammas)


def _ms(ts) -> str:
    return f"{1e3 * statistics.median(ts):.1f} / {1e3 * min(ts):.1f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--m", type=int, nargs="+", default=[24, 128], help="cluster sizes")
    ap.add_argument("--naive-repeats", type=int, default=1, help="timed runs of the naive script per m")
    args = ap.parse_args(argv)

    t = time.perf_counter()
    pk = gg.fixed_phi(4096, 0.9, rng=args.seed)
    t_gen = time.perf_counter() - t
    net = gg.contacts(pk)
    voids = gg.void_graph(net)
    heights = gg.height_field(voids)
    print(f"packing: fixed_phi(4096, 0.9, rng={args.seed}) in {t_gen:.1f} s; N' = {net.n_nonrattlers}, "
          f"contacts = {net.n_contacts}, voids = {voids.n_voids}; load average {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores")
    print()
    rows, tile_rows = [], []
    for m in args.m:
        both_w, both_c = timed(lambda: gg.cluster_gamma(heights, gg.sample_clusters(voids, m)), args.repeats)
        sample_w, _ = timed(lambda: gg.sample_clusters(voids, m), args.repeats)
        cs = gg.sample_clusters(voids, m)
        gamma_w, _ = timed(lambda: gg.cluster_gamma(heights, cs), args.repeats)
        gamma = gg.cluster_gamma(heights, cs)
        naive = []
        for _ in range(args.naive_repeats):
            t = time.perf_counter()
            members, g_naive = naive_gamma(net, m)
            naive.append(time.perf_counter() - t)
        same = sum(sorted(a) == sorted(b.grains.tolist()) for a, b in zip(members, cs))
        err = float(np.abs(gamma - g_naive).max() / np.abs(g_naive).max())
        tiles_w, tiles_c = timed(lambda: gg.cluster_tile_areas(heights, cs), args.repeats)
        area = gg.cluster_tile_areas(heights, cs)
        area_err = float(np.abs(area - gg.cluster_tile_areas(heights, cs, "tiles")).max() / np.abs(area).max())
        tile_rows.append((m, tiles_w, tiles_c, area_err))
        rows.append((m, sample_w, gamma_w, both_w, both_c, naive, same, len(cs), err))

    print(f"Times in ms, median / min of {args.repeats} calls after a warm-up (wall clock unless said); "
          f"naive: {args.naive_repeats} run(s), s:")
    print()
    print("| m | sample_clusters | cluster_gamma | sample + gamma | sample + gamma (CPU) | naive script (s) "
          "| speed-up (median) | same clusters | max rel. Gamma_m difference |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for m, sw, gw, bw, bc, nv, same, k, err in rows:
        print(f"| {m} | {_ms(sw)} | {_ms(gw)} | {_ms(bw)} | {_ms(bc)} | {statistics.median(nv):.2f} | "
              f"{statistics.median(nv) / statistics.median(bw):.0f}x | {same} / {k} | {err:.1e} |")
    print()
    print("| goal | measured (median wall / CPU) | target |")
    print("|---|---:|---:|")
    for m, _, _, bw, bc, nv, *_ in rows:
        target = {24: "<= 30 ms", 128: "<= 60 ms"}.get(m)
        if target:
            print(f"| sample + gamma, m = {m} | {1e3 * statistics.median(bw):.1f} / "
                  f"{1e3 * statistics.median(bc):.1f} ms | {target} |")
        if m == 24:
            print(f"| speed-up over the naive script, m = 24 | {statistics.median(nv) / statistics.median(bw):.0f}x "
                  "| >= 100x |")
    for m, tw, tc, _ in tile_rows:
        if m == 24:
            print(f"| cluster_tile_areas, m = 24 | {1e3 * statistics.median(tw):.1f} / "
                  f"{1e3 * statistics.median(tc):.1f} ms | <= 20 ms |")
    print()
    print("| m | cluster_tile_areas (ms, median / min) | cluster_tile_areas (CPU) "
          "| max rel. difference boundary vs tiles |")
    print("|---:|---:|---:|---:|")
    for m, tw, tc, aerr in tile_rows:
        print(f"| {m} | {_ms(tw)} | {_ms(tc)} | {aerr:.1e} |")


if __name__ == "__main__":
    main()
