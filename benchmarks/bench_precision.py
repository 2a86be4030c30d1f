"""Speed of double-double positions: the graph chain and the pair forces, against float64.

Run: ``python benchmarks/bench_precision.py [--n N] [--repeats R] [--rounds K] [--quick]``.

Makes one packing at phi = 0.9 with :func:`granograph.generate.fixed_phi`
(N = 4096 by default; ``--quick``: N = 1024 and fewer repeats) and its
double-double twin: the same high parts with low parts of a third of an ulp
(random signs), so every pair takes the double-double path. Times, after
warm-up, in interleaved rounds (so both precisions see the same load from
other jobs), the median and the minimum of:

- ``chain``: ``contacts`` -> ``void_graph`` -> ``height_field`` ->
  ``grain_stresses(heights)`` -> ``grain_cells``;
- ``contacts`` alone;
- one force evaluation over the Verlet list of the packing's overlapping
  pairs (``list_forces`` without and with ``pos_lo``, the minimizer's kernel).

Goal (issue 11): chain(double-double) / chain(float64) <= 1.2. Prints a
markdown table.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import granograph as gg
from granograph._kernels.forces import list_forces
from granograph.contacts import find_pairs
from granograph.generate import fixed_phi


def chain(pk: gg.Packing) -> None:
    """The full chain on ``pk``."""
    v = gg.void_graph(gg.contacts(pk))
    h = gg.height_field(v)
    gg.grain_stresses(h)
    gg.grain_cells(v)


def twin(pk: gg.Packing, seed: int = 0) -> gg.Packing:
    """``pk`` with random low-order parts of a third of an ulp: a double-double packing of the same grains."""
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-1.0, 1.0, pk.positions.shape) * np.spacing(np.abs(pk.positions)) / 3.0
    return pk.replace(positions_lo=lo)


def force_call(pk: gg.Packing, dd: bool):
    """One force evaluation over the pairs within a 0.3 skin, as the minimizer makes it."""
    edges, shifts = find_pairs(pk, 0.3)
    first, second = np.ascontiguousarray(edges[:, 0]), np.ascontiguousarray(edges[:, 1])
    offx = np.ascontiguousarray(shifts[:, 0] * pk.box.lx)
    offy = np.ascontiguousarray(shifts[:, 1] * pk.box.ly)
    sigma = pk.radii[first] + pk.radii[second]
    out = np.empty((pk.n, 2))
    pos = np.ascontiguousarray(pk.positions)
    if dd:
        lo = np.ascontiguousarray(pk.positions_lo)
        return lambda: list_forces(pos, (first, second, offx, offy, sigma), 0, out, lo)
    return lambda: list_forces(pos, (first, second, offx, offy, sigma), 0, out)


def timed(fn, repeats: int) -> list:
    fn()  # warm-up: compilation, caches, allocator
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4096)
    ap.add_argument("--repeats", type=int, default=15, help="timed calls per block")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds of blocks")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="N = 1024, 3 rounds of 5 calls (a check that it runs)")
    a = ap.parse_args(argv)
    if a.quick:
        a.n, a.repeats, a.rounds = 1024, 5, 3
    t = time.perf_counter()
    flat = fixed_phi(a.n, 0.9, rng=a.seed)
    print(f"packing: N = {a.n}, phi = 0.9, fixed_phi in {time.perf_counter() - t:.1f} s")
    dd = twin(flat)
    n64, ndd = gg.contacts(flat), gg.contacts(dd)
    assert np.array_equal(n64.edges, ndd.edges), "the twin must have the same contacts"
    cases = {
        "chain": (lambda: chain(flat), lambda: chain(dd)),
        "contacts": (lambda: gg.contacts(flat), lambda: gg.contacts(dd)),
        "force evaluation": (force_call(flat, False), force_call(dd, True)),
    }
    times = {k: ([], []) for k in cases}
    with gg.reuse_buffers():
        for _ in range(a.rounds):
            for name, (f64, fdd) in cases.items():
                times[name][0].extend(timed(f64, a.repeats))
                times[name][1].extend(timed(fdd, a.repeats))
    print(f"\n{a.rounds} rounds x {a.repeats} calls, wall clock, inside reuse_buffers\n")
    print("| stage | float64 median (ms) | double-double median (ms) | ratio of medians | ratio of minima |")
    print("|---|---|---|---|---|")
    for name, (t64, tdd) in times.items():
        m64, mdd = statistics.median(t64), statistics.median(tdd)
        print(f"| {name} | {1e3 * m64:.3f} | {1e3 * mdd:.3f} | {mdd / m64:.2f} | {min(tdd) / min(t64):.2f} |")
    print("\ngoal: chain ratio <= 1.2")


if __name__ == "__main__":
    main()
