"""Speed of ``granograph analyze`` over an ensemble of 1000 packings of N = 1024 with ``--m 8 24 128``.

Run: ``python benchmarks/bench_analyze.py [--dir DIR] [--count 1000] [--n 1024] [--workers 2] [--repeats 3]``.

Makes (once; the folder is reused and resumed) ``count`` fixed-phi packings
at phi = 0.9 with ``granograph generate fixed-phi --count``, then runs the
command ``granograph analyze DIR --m 8 24 128 --workers W -o OUT --quiet`` in
a fresh process ``repeats`` times (numba kernels come from the cache, as for a
user's second run), and prints the wall time of each run, their median, and
the split of one run into its stages measured in this process: reading the
files (the table), the clusters and their Gamma_m (``Ensemble.samples``), and
the fits.

Goal (issue): at most 60 s on 2 cores, with a progress bar. The machine is
shared: the load average is printed with the table.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import granograph as gg
from granograph.analysis import analyze

#: The ``granograph`` command in a fresh process of this interpreter.
CLI = [sys.executable, "-c", "import sys; from granograph.cli import main; sys.exit(main(sys.argv[1:]))"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dir", default=os.path.join(tempfile.gettempdir(), "granograph-bench-analyze"))
    ap.add_argument("--count", type=int, default=1000)
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--m", type=int, nargs="+", default=[8, 24, 128])
    args = ap.parse_args()
    ens_dir = os.path.join(args.dir, f"fixed-phi-N{args.n}-K{args.count}")
    t = time.perf_counter()
    subprocess.run([*CLI, "generate", "fixed-phi", "--n", str(args.n), "--phi",
                    "0.9", "--seed", "7", "--count", str(args.count), "--out-dir", ens_dir, "--workers",
                    str(args.workers), "--quiet"], check=True)
    print(f"ensemble: {ens_dir} ({args.count} packings, N = {args.n}; made or checked in "
          f"{time.perf_counter() - t:.0f} s)")
    out = os.path.join(args.dir, "analysis")
    cmd = [*CLI, "analyze", ens_dir, "--m", *map(str, args.m), "--workers",
           str(args.workers), "-o", out, "--quiet"]
    runs = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        runs.append(time.perf_counter() - t)

    # the stages, in this process (same calls as analyze makes)
    t0 = time.perf_counter()
    ens = gg.open_ensemble(ens_dir, workers=args.workers)
    t1 = time.perf_counter()
    ens.samples(args.m, workers=args.workers)
    t2 = time.perf_counter()
    analyze(ens, args.m, workers=args.workers)
    t3 = time.perf_counter()
    load = os.getloadavg()[0]
    print(f"\n`granograph analyze` over {args.count} packings of N = {args.n}, --m {' '.join(map(str, args.m))}, "
          f"--workers {args.workers} (load average {load:.2f}, {os.cpu_count()} cores)\n")
    print("| measure | seconds |")
    print("|---|---:|")
    for k, r in enumerate(runs):
        print(f"| command, run {k + 1} | {r:.1f} |")
    print(f"| command, median of {len(runs)} | **{statistics.median(runs):.1f}** |")
    print(f"| stage: read {args.count} files (table) | {t1 - t0:.1f} |")
    print(f"| stage: clusters + Gamma_m, all m | {t2 - t1:.1f} |")
    print(f"| analyze() in-process (reads, samples and fits again) | {t3 - t2:.1f} |")
    print("\ngoal: <= 60 s on 2 cores")


if __name__ == "__main__":
    main()
