"""Speed and memory of the packing generator, against LAMMPS ``min_style fire``.

    python benchmarks/bench_generate.py            # 3 seeds x best of 3 runs, N = 1024 and 4096
    python benchmarks/bench_generate.py --quick    # 1 seed, 1 run, 300-step memory run
    python benchmarks/bench_generate.py --memory-steps 0   # the N = 262144 run to convergence (minutes)

Prints one table. Every row is a median over the seeds; both programs run on
one core (numba single-threaded, LAMMPS one MPI rank, OMP_NUM_THREADS=1), one
after the other, on the same initial positions
(``numpy.random.default_rng(seed).uniform(0, L, (N, 2))``, the peer
convention) with the ``linear-spring`` potential (the one the LAMMPS table
encodes). Tolerance: granograph stops at relative residual
``max_i |F_i| / <|f|> <= 1e-12`` (``atol = 0``); LAMMPS gets the same
criterion in absolute form, ``ftol = 1e-12 <|f|>`` with ``<|f|>`` the mean
contact force of granograph's minimum, and the relative residual of its
final state is recomputed with :func:`granograph.contacts`.

Clocks (like with like): LAMMPS reports "Loop time", the minimizer loop
(force evaluations, neighbour rebuilds, FIRE updates) without its set-up
(reading the data file, the first neighbour list); granograph's clock is the
compiled FIRE loop, every call of the ``fire_minimize`` kernel inside
:func:`granograph.relax` (which includes its first neighbour list and force
evaluation), without the Python around it (validation, the spatial sort,
the final :func:`granograph.contacts` of the result). The whole
``relax()`` call is reported in its own row. ``relax`` runs with
``polish=False`` here (FIRE against FIRE; the kernel clock would not see the
Newton polish): ``benchmarks/bench_polish.py`` times the polished ``relax``.

Rows:
- time per minimizer step at N = 1024 and 4096, phi = 0.95 (loop time over
  the FIRE steps);
- time to converge to relative residual 1e-12 at N = 4096 (loop time), and
  granograph's whole ``relax()`` call;
- force evaluations per jammed packing, N = 1024, target Gamma_N = 1e-4;
- peak resident memory of ``fixed_phi(262144, 0.95)`` in a fresh process
  (3000 FIRE steps by default: the arrays, the neighbour list and the
  compiled code are all in place after the first step, so the peak does not
  grow with the step count; ``--memory-steps 0`` runs it to convergence);
- wall time of a second ``granograph generate`` process (kernels cached).
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import granograph as gg  # noqa: E402
from granograph.generate import minimize as _minimize  # noqa: E402
from granograph.generate.protocols import bidisperse  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _lammps  # noqa: E402

MEMORY_SCRIPT = """
import resource, sys, time
import granograph as gg
t = time.perf_counter()
pk = gg.fixed_phi(int(sys.argv[1]), 0.95, rng=1, max_steps=int(sys.argv[2]), strict=False)
dt = time.perf_counter() - t
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, pk.metadata["steps"], pk.metadata["status"], dt)
"""


class KernelClock:
    """Seconds spent inside the compiled FIRE loop (``fire_minimize``) while the context is open."""

    def __init__(self):
        self.seconds = 0.0
        self._kernel = _minimize.fire_minimize

    def _timed(self, *args):
        t0 = time.perf_counter()
        out = self._kernel(*args)
        self.seconds += time.perf_counter() - t0
        return out

    def __enter__(self):
        _minimize.fire_minimize = self._timed
        return self

    def __exit__(self, *exc):
        _minimize.fire_minimize = self._kernel


def initial(n, phi, seed):
    """The peer convention's initial state (first the small grains, then the large)."""
    radii, species = bidisperse(n)
    L = float(np.sqrt(np.sum(np.pi * radii**2) / phi))
    pos = np.random.default_rng(seed).uniform(0.0, L, size=(n, 2))
    return gg.Packing(pos, radii, gg.Box(L, L), species, {"potential": "linear-spring"})


def minimize_both(n, seed, workdir, use_lammps, repeats):
    """One seed: both minimizers on the same start, interleaved; times are the best of ``repeats`` runs
    (the cores are shared with other jobs, so the best run is the least disturbed one)."""
    start = initial(n, 0.95, seed)
    times, walls, runs = [], [], []
    ftol = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        with KernelClock() as clock:
            # FIRE against FIRE: the kernel clock does not see the Newton polish's linear algebra
            # (benchmarks/bench_polish.py times the polished relax as a whole)
            pk = gg.relax(start, "linear-spring", tol=1e-12, atol=0.0, polish=False)
        walls.append(time.perf_counter() - t0)
        times.append(clock.seconds)
        if ftol is None:
            net = gg.contacts(pk)
            ftol = 1e-12 * net.mean_force
        if use_lammps:
            runs.append(_lammps.minimize(os.path.join(workdir, f"N{n}_s{seed}"), start.positions, start.radii,
                                         start.species, start.box.lx, start.box.ly, ftol=ftol))
    row = {"gg_time": min(times), "gg_wall": min(walls), "gg_steps": pk.metadata["steps"], "gg_residual": net.residual}
    if use_lammps:
        run = min(runs, key=lambda r: r["loop_time"])
        final = start.replace(positions=run["positions"])
        row.update(lmp_time=run["loop_time"], lmp_steps=run["steps"], lmp_stop=run["stop"],
                   lmp_residual=gg.contacts(final, "linear-spring").residual)
    return row


def median(rows, key):
    vals = [r[key] for r in rows if key in r]
    return statistics.median(vals) if vals else float("nan")


def memory(n, max_steps):
    r = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT, str(n), str(max_steps)], capture_output=True,
                       text=True, check=True)
    kb, steps, status, dt = r.stdout.split()
    return int(kb) / 1024.0, int(steps), status, float(dt)


def startup(tmp):
    cmd = [sys.executable, "-m", "granograph", "generate", "fixed-phi", "--n", "64", "--phi", "0.9", "--seed", "1",
           "-o", os.path.join(tmp, "s.npz"), "--quiet"]
    times = []
    for _ in range(2):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        times.append(time.perf_counter() - t0)
    return times


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="one seed, one run each, and a 300-step memory run")
    ap.add_argument("--no-lammps", action="store_true", help="granograph only")
    ap.add_argument("--repeats", type=int, help="runs per seed and program, best time kept (default 3; --quick 1)")
    ap.add_argument("--memory-steps", type=int, default=3000,
                    help="FIRE steps of the N = 262144 memory run (default 3000; 0: to convergence, ~30000 steps)")
    a = ap.parse_args()
    seeds = [1] if a.quick else [1, 2, 3]
    a.repeats = a.repeats or (1 if a.quick else 3)
    use_lammps = not a.no_lammps and _lammps.available()
    gg.fixed_phi(64, 0.9, rng=0, potential="linear-spring")  # compile (or load cached kernels) first
    with tempfile.TemporaryDirectory() as tmp:
        res = {n: [minimize_both(n, s, tmp, use_lammps, a.repeats) for s in seeds] for n in (1024, 4096)}
        jams = []
        for s in seeds:
            t0 = time.perf_counter()
            pk = gg.jam(1024, target_gamma=1e-4, rng=s)
            jams.append((pk.metadata["force_evaluations"], time.perf_counter() - t0, pk.metadata["iterations"]))
        mem_steps = 300 if a.quick else (a.memory_steps or 10_000_000)
        mem = memory(262144, mem_steps)
        boot = startup(tmp)

    def us(rows, who):
        return 1e6 * median([{"v": r[f"{who}_time"] / r[f"{who}_steps"]} for r in rows], "v")

    print(f"granograph {gg.__version__} vs {'LAMMPS 29Sep2021 (lmp, 1 rank)' if use_lammps else 'no LAMMPS'}; "
          f"seeds {seeds}; medians of the best of {a.repeats} interleaved runs; phi = 0.95, linear-spring, "
          "tol = 1e-12 relative; times are loop times (see the docstring)")
    print()
    W = 58
    print(f"| {'measure':<{W}} | {'granograph':>12} | {'LAMMPS':>12} | {'speed-up':>8} | {'goal':>8} |")
    print(f"|{'-' * (W + 2)}|{'-' * 14}|{'-' * 14}|{'-' * 10}|{'-' * 10}|")

    def line(name, g, l, goal, fmt="{:.1f}", ratio=True):
        sp = f"{l / g:.2f}x" if (ratio and l == l and g) else ""
        ls = fmt.format(l) if l == l else "-"
        print(f"| {name:<{W}} | {fmt.format(g):>12} | {ls:>12} | {sp:>8} | {goal:>8} |")

    def note(name, g, goal=""):
        print(f"| {name:<{W}} | {g:>12} | {'':>12} | {'':>8} | {goal:>8} |")

    nan = float("nan")
    for n in (1024, 4096):
        rows = res[n]
        line(f"time per FIRE step, N = {n} (us)", us(rows, "gg"), us(rows, "lmp") if use_lammps else nan, ">= 3x")
    for n in (1024, 4096):
        rows = res[n]
        line(f"FIRE steps to residual 1e-12, N = {n}", median(rows, "gg_steps"),
             median(rows, "lmp_steps") if use_lammps else nan, "", "{:.0f}", ratio=False)
    rows = res[4096]
    line("time to converge to residual 1e-12, N = 4096 (s)", median(rows, "gg_time"),
         median(rows, "lmp_time") if use_lammps else nan, ">= 5x", "{:.3f}")
    note("  the whole relax() call, N = 4096 (s)", f"{median(rows, 'gg_wall'):.3f}")
    for n in (1024, 4096):
        rows = res[n]
        line(f"final relative residual, N = {n}", median(rows, "gg_residual"),
             median(rows, "lmp_residual") if use_lammps else nan, "", "{:.2e}", ratio=False)
    note("force evaluations per jammed packing, N = 1024, G_N = 1e-4", f"{statistics.median(j[0] for j in jams):.0f}",
         "< 3e5")
    note("  time per jammed packing (s)", f"{statistics.median(j[1] for j in jams):.2f}")
    note("  minimizations per jammed packing", f"{statistics.median(j[2] for j in jams):.0f}")
    mb, steps, status, dt = mem
    note(f"peak memory, fixed_phi N = 262144 phi = 0.95 ({steps} steps, {status})", f"{mb:.0f} MB", "< 1 GB")
    note("  its wall time (s)", f"{dt:.1f}")
    note("wall time of a 2nd `granograph generate` process, N = 64 (s)", f"{boot[1]:.2f}", "< 2 s")
    note("  the 1st one in this benchmark (s)", f"{boot[0]:.2f}")
    if use_lammps:
        stops = sorted({r["lmp_stop"] for rows in res.values() for r in rows})
        print(f"\nLAMMPS stopping criteria: {', '.join(stops)}")


if __name__ == "__main__":
    main()
