"""What precision="auto" costs against float64 and double-double, near the float64 floor (issue 22).

    python benchmarks/bench_relax_precision.py                  # the full table (2 N, 4 phi, 5 atol, 2 potentials)
    python benchmarks/bench_relax_precision.py --quick          # N = 1024, phi 0.84 and 0.95, 3 atol, linear-spring
    python benchmarks/bench_relax_precision.py --n 4096 --phi 0.95 --atol 1e-13 --potential linear-spring --repeat 3

Each row: the seeded uniform start of ``../shared/peers/system.py`` (``default_rng(seed).uniform(0, L, (N,
2))``, small grains first) at (N, phi), relaxed with ``gg.relax(start, potential, tol=0.0, atol=atol,
precision=p, strict=False)`` for p = "auto", "float64", "double-double", one after the other within a round
(``--repeat R`` rounds, NUMBA_NUM_THREADS=1). Printed: the median wall time of the whole ``relax`` call, its
Newton solves, final status, largest net force ``fmax`` and, for auto, the precision of the result; the last
column is the median over the rounds of auto's time over float64's of the same round, where float64 reached
the tolerance (status ``converged``), else why not (``f64: precision-floor`` ...). The 2x goal of the issue
applies where float64 reaches the tolerance.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import granograph as gg  # noqa: E402

NS = (1024, 4096)
PHIS = (0.84, 0.9, 0.95, 1.0)
ATOLS = (1e-11, 1e-12, 1e-13, 1e-14, 1e-16)
POTENTIALS = ("soft-sphere", "linear-spring")
PRECISIONS = ("auto", "float64", "double-double")


def peer_start(n, phi, seed=1):
    """The peer convention's initial state (first the small grains, then the large)."""
    radii = np.where(np.arange(n) < n // 2, 0.5 / 1.4, 0.5)
    species = (np.arange(n) >= n // 2).astype(np.int64)
    side = float(np.sqrt(np.sum(np.pi * radii**2) / phi))
    pos = np.random.default_rng(seed).uniform(0.0, side, size=(n, 2))
    return gg.Packing(pos, radii, gg.Box(side, side), species)


def one(start, potential, atol, precision):
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", gg.PrecisionWarning)
        pk = gg.relax(start, potential, tol=0.0, atol=atol, precision=precision, strict=False)
    m = pk.metadata
    return {"time": time.perf_counter() - t0, "solves": m["newton_solves"], "status": m["status"],
            "fmax": m["fmax"], "precision": m["precision"]}


def row(n, phi, potential, atol, repeat, seed):
    start = peer_start(n, phi, seed)
    rounds = [{p: one(start, potential, atol, p) for p in PRECISIONS} for _ in range(repeat)]
    out = {}
    for p in PRECISIONS:
        runs = [r[p] for r in rounds]
        out[p] = dict(runs[-1], time=statistics.median(r["time"] for r in runs))
    f64 = out["float64"]
    if f64["status"] == "converged":
        out["ratio"] = f"{statistics.median(r['auto']['time'] / r['float64']['time'] for r in rounds):.2f}"
    else:
        out["ratio"] = f"f64: {f64['status']}"
    return out


SHORT = {"converged": "conv", "precision-floor": "floor", "unjammed-zero-energy": "unjam", "stalled": "stall",
         "max_steps": "maxst"}


def fmt(r, with_precision=False):
    s = f"{r['time']:6.2f} s {r['solves']:4d} {SHORT.get(r['status'], r['status']):>5} {r['fmax']:8.1e}"
    if with_precision:
        s += " dd " if r["precision"] == "double-double" else " f64"
    return s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="*", default=None, help="grain counts (default 1024 4096)")
    ap.add_argument("--phi", type=float, nargs="*", default=None, help="packing fractions (default 0.84 0.9 0.95 1.0)")
    ap.add_argument("--atol", type=float, nargs="*", default=None, help="absolute tolerances (default 1e-11 .. 1e-16)")
    ap.add_argument("--potential", nargs="*", default=None, choices=POTENTIALS, help="potentials (default both)")
    ap.add_argument("--repeat", type=int, default=1, help="rounds of each row (default 1)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--quick", action="store_true",
                    help="N = 1024, phi 0.84 and 0.95, atol 1e-12, 1e-13, 1e-16, linear-spring")
    args = ap.parse_args(argv)
    ns, phis, atols, pots = NS, PHIS, ATOLS, POTENTIALS
    if args.quick:
        ns, phis, atols, pots = (1024,), (0.84, 0.95), (1e-12, 1e-13, 1e-16), ("linear-spring",)
    ns = args.n or ns
    phis = args.phi or phis
    atols = args.atol or atols
    pots = args.potential or pots

    one(peer_start(64, 0.9), "linear-spring", 1e-16, "auto")   # compile the kernels outside the clock
    head = "time, Newton solves, status, fmax"
    print(f"relax(start, potential, tol=0, atol=atol, precision=...), seed {args.seed}, {args.repeat} round(s); "
          f"each cell: {head}")
    print("| N | phi | potential | atol | auto | float64 | double-double | auto / float64 time |")
    print("|---|---|---|---|---|---|---|---|")
    worst = 0.0
    for n in ns:
        for pot in pots:
            for phi in phis:
                for atol in atols:
                    r = row(n, phi, pot, atol, args.repeat, args.seed)
                    if not r["ratio"].startswith("f64"):
                        worst = max(worst, float(r["ratio"]))
                    print(f"| {n} | {phi:.2f} | {pot} | {atol:.0e} | {fmt(r['auto'], True)} | {fmt(r['float64'])} | "
                          f"{fmt(r['double-double'])} | {r['ratio']} |", flush=True)
    print(f"largest auto / float64 time where float64 reaches atol: {worst:.2f}")


if __name__ == "__main__":
    main()
