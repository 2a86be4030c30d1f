"""The Newton polish and the double-double continuation of relax, against FIRE alone and LAMMPS.

    python benchmarks/bench_polish.py                      # 3 seeds (about 5 minutes on a quiet core)
    python benchmarks/bench_polish.py --quick              # 1 seed, no LAMMPS 2021 run (about 1 minute)
    python benchmarks/bench_polish.py --lmp2025 /path/to/lmp   # the lmp of the lammps 2025.7.22 wheel
    python benchmarks/bench_polish.py --jam-only --seeds 1,2,3,4,5,6,7,8   # the jam rows over 8 seeds
    python benchmarks/bench_polish.py --lmp2025 /path/to/lmp --repeat 5    # 5 rounds of the relax rows

Prints one table. Rows (medians over the seeds, one core, NUMBA_NUM_THREADS=1):

- N = 4096, phi = 0.95, linear-spring, the issue-2 start
  (``default_rng(seed).uniform(0, L, (N, 2))``) to relative residual 1e-12
  (``tol=1e-12, atol=0``), the whole ``relax()`` call, polished and FIRE
  alone; LAMMPS ``min_style fire`` on the same start to the same largest
  force (its "Loop time"): Debian's 29Sep2021 ``lmp`` (tabulated spring,
  ``pair="table"``) and, when given, the 22Jul2025 one (``harmonic/cut``).
  ``--repeat R`` rounds (default 3) of every seed, granograph and LAMMPS
  one after the other within a round, so that both run under the same
  drift of these shared VMs (their speed moves by tens of per cent within
  minutes): a time is the median over the seeds of each seed's median over
  the rounds, and the speed-up the median over the seeds of the per-round
  ratios (LAMMPS loop time over the polished relax of the same round).
- Jammed N = 1024 at target Gamma_N = 1e-4 and 1e-5: force evaluations and
  force-evaluation equivalents (Newton's linear algebra at its cost model,
  ``minimize.FACTOR_COST``...) summed over every minimization of ``jam``,
  wall time, and the final relative residual; polished (default,
  double-double where float64 runs out) against FIRE alone in float64
  (``polish=False``), and against the same protocol with every trial
  started from the affinely scaled state (no linear-response start, the
  protocol before it). ``jam`` takes no such arguments: the benchmark binds
  them on the protocol's ``minimize_run`` and ``_dilation_response``.
- The same jammed packing at Gamma_N = 1e-5 with the polish kept in float64
  (``precision="float64"``): the price of double-double is the ratio of the
  two polished times.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")


import granograph as gg  # noqa: E402
from granograph.generate import minimize as _minimize  # noqa: E402
from granograph.generate import jamming as _jamming  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _lammps  # noqa: E402
from bench_generate import initial  # noqa: E402


class Bound:
    """While open, every ``minimize_run`` of ``jam`` runs with these settings changed
    (:meth:`MinimizerSettings.replace`, e.g. ``polish=False``); ``response=False`` makes every trial start
    from the affinely scaled state (the protocol before the linear-response start)."""

    def __init__(self, response=True, **kwargs):
        self.kwargs = kwargs
        self.response = response
        self._orig = _minimize.minimize_run
        self._orig_response = _jamming._dilation_response

    def _run(self, packing, settings, **kwargs):
        return self._orig(packing, settings.replace(**self.kwargs), **kwargs)

    def __enter__(self):
        _jamming.minimize_run = self._run
        if not self.response:
            _jamming._dilation_response = lambda *args, **kwargs: (None, _jamming._cost())
        return self

    def __exit__(self, *exc):
        _jamming.minimize_run = self._orig
        _jamming._dilation_response = self._orig_response


def relax_row(seed, lmps, workdir):
    start = initial(4096, 0.95, seed)
    row = {}
    for name, polish in (("polish", True), ("fire", False)):
        t0 = time.perf_counter()
        pk = gg.relax(start, "linear-spring", tol=1e-12, atol=0.0, polish=polish)
        row[f"{name}_time"] = time.perf_counter() - t0
        row[f"{name}_evals"] = pk.metadata["force_evaluation_equivalents"]
        row[f"{name}_residual"] = pk.metadata["residual"]
        if polish:
            ftol = 1e-12 * gg.contacts(pk).mean_force
    for label, (binary, pair) in lmps.items():
        run = _lammps.minimize(os.path.join(workdir, f"{label}_s{seed}"), start.positions, start.radii,
                               start.species, start.box.lx, start.box.ly, ftol=ftol, pair=pair, binary=binary)
        row[f"{label}_time"] = run["loop_time"]
        row[f"{label}_residual"] = gg.contacts(start.replace(positions=run["positions"]), "linear-spring").residual
    return row


def jam_row(seed, target, **kwargs):
    with Bound(**kwargs):
        t0 = time.perf_counter()
        pk = gg.jam(1024, target_gamma=target, rng=seed)
        wall = time.perf_counter() - t0
    m = pk.metadata  # summed over every minimization and every linear-response start
    return {"evals": m["force_evaluations"], "equivalents": m["force_evaluation_equivalents"],
            "solves": m["newton_solves"], "time": wall, "residual": gg.contacts(pk).residual,
            "precision": pk.precision}


def med(rows, key):
    return statistics.median(r[key] for r in rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="one seed, LAMMPS 2025 only if given")
    ap.add_argument("--lmp2021", default="lmp", help="Debian's LAMMPS 29Sep2021 executable (default lmp)")
    ap.add_argument("--lmp2025", help="the lmp of the lammps 2025.7.22 wheel (harmonic/cut)")
    ap.add_argument("--seeds", help="comma-separated seeds (default 1,2,3; --quick: 1)")
    ap.add_argument("--jam-only", action="store_true", help="only the jam rows (no relax, no LAMMPS)")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of the relax rows (default 3)")
    a = ap.parse_args()
    seeds = [int(x) for x in a.seeds.split(",")] if a.seeds else ([1] if a.quick else [1, 2, 3])
    lmps = {}
    if not a.quick and _lammps.available(a.lmp2021):
        lmps["lmp2021"] = (a.lmp2021, "table")
    if a.lmp2025 and _lammps.available(a.lmp2025):
        lmps["lmp2025"] = (a.lmp2025, "harmonic/cut")
    gg.relax(initial(256, 0.95, 0), "linear-spring")  # compile (or load cached kernels) first
    gg.jam(64, target_gamma=1e-5, rng=0)
    relax_rows = []
    if not a.jam_only:
        with tempfile.TemporaryDirectory() as tmp:
            rounds = [[relax_row(s, lmps, os.path.join(tmp, f"round{r}")) for s in seeds] for r in range(a.repeat)]
        # one row a seed: each measure's median over the rounds, and the per-round speed-ups' median
        relax_rows = []
        for k in range(len(seeds)):
            runs = [rnd[k] for rnd in rounds]
            row = {key: statistics.median(run[key] for run in runs) for key in runs[0]}
            for label in lmps:
                row[f"{label}_speed_up"] = statistics.median(run[f"{label}_time"] / run["polish_time"] for run in runs)
            relax_rows.append(row)
    jams = {}
    for target in (1e-4, 1e-5):
        jams[target, "polish"] = [jam_row(s, target) for s in seeds]
        jams[target, "fire"] = [jam_row(s, target, polish=False) for s in seeds]
        jams[target, "affine"] = [jam_row(s, target, response=False) for s in seeds]
    jams[1e-5, "float64"] = [jam_row(s, 1e-5, precision="float64") for s in seeds]

    print(f"granograph {gg.__version__}; seeds {seeds}; medians; {a.repeat} rounds of the relax rows; one core; "
          f"POLISH_SWITCH = {_minimize.POLISH_SWITCH:g}")
    print()
    W = 62
    print(f"| {'measure':<{W}} | {'value':>12} | {'goal':>10} |")
    print(f"|{'-' * (W + 2)}|{'-' * 14}|{'-' * 12}|")

    def line(name, value, goal=""):
        print(f"| {name:<{W}} | {value:>12} | {goal:>10} |")

    if relax_rows:
        relax_lines(relax_rows, lmps, line)
    jam_lines(jams, line)


def relax_lines(relax_rows, lmps, line):
    line("relax N = 4096 phi = 0.95 to 1e-12, polished (s)", f"{med(relax_rows, 'polish_time'):.3f}")
    line("  FIRE alone (s)", f"{med(relax_rows, 'fire_time'):.3f}")
    line("  force-evaluation equivalents, polished", f"{med(relax_rows, 'polish_evals'):.0f}")
    line("  force evaluations, FIRE alone", f"{med(relax_rows, 'fire_evals'):.0f}")
    line("  final relative residual, polished / FIRE alone",
         f"{med(relax_rows, 'polish_residual'):.1e}/{med(relax_rows, 'fire_residual'):.1e}")
    for label, goal in (("lmp2025", ">= 4x"), ("lmp2021", ">= 5x")):
        if label in lmps:
            lt = med(relax_rows, f"{label}_time")
            line(f"  LAMMPS {label[3:]} loop time (s), speed-up of the polished relax",
                 f"{lt:.3f} {med(relax_rows, f'{label}_speed_up'):.2f}x", goal)


def jam_lines(jams, line):
    for target in (1e-4, 1e-5):
        p, f = jams[target, "polish"], jams[target, "fire"]
        line(f"jam N = 1024 G_N = {target:g}: force-eval. equivalents, polished", f"{med(p, 'equivalents'):.0f}",
             "<= 3e4" if target == 1e-4 else "")
        a = jams[target, "affine"]
        line("  the same, trials from the affine dilation only", f"{med(a, 'equivalents'):.0f}")
        line("  force evaluations (FIRE + Newton), polished", f"{med(p, 'evals'):.0f}")
        line("  Newton solves, polished", f"{med(p, 'solves'):.0f}")
        line("  force evaluations, FIRE alone (float64)", f"{med(f, 'evals'):.0f}")
        line("  wall time polished / FIRE alone (s)", f"{med(p, 'time'):.2f}/{med(f, 'time'):.2f}",
             "<= 1/3" if target == 1e-4 else "")
        line("  wall time, trials from the affine dilation only (s)", f"{med(a, 'time'):.2f}")
        line("  relative residual polished / FIRE alone", f"{med(p, 'residual'):.1e}/{med(f, 'residual'):.1e}")
        line("  precision of the polished packings", ",".join(sorted({r["precision"] for r in p})))
    d, q = jams[1e-5, "polish"], jams[1e-5, "float64"]
    line("jam N = 1024 G_N = 1e-5: time double-double / float64 polish", f"{med(d, 'time') / med(q, 'time'):.2f}x",
         "<= 1.3x")
    line("  relative residual double-double / float64 polish", f"{med(d, 'residual'):.1e}/{med(q, 'residual'):.1e}")


if __name__ == "__main__":
    main()
