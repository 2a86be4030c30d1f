"""``granograph analyze`` over a run (one dump + dump local) against the same frames as separate files.

Run: ``python benchmarks/bench_trajectory_analyze.py [--n 1024] [--frames 40] [--m 8 24] [--workers 1]
[--repeats 5] [--work-dir bench-out/trajectory-analyze]``.

Makes (once; reused) ``frames`` fixed-phi packings of N grains at phi from 0.86 to 0.92, written by
granograph's writers as one run (``run.dump`` + ``run.local``, ``append=True``) and as the same frames
split into a folder by ``granograph convert run.dump --contacts run.local --out-dir`` (CSV packing +
contacts table a frame: what a user splitting a run by hand gets). Then, alternating the two in each
repeat so that the load of the shared machine falls on both alike, it times in a fresh process

- ``granograph analyze run.dump --contacts run.local --m ... --quiet``
- ``granograph analyze DIR --m ... --quiet``

(both with ``--group-by run``, one group of every frame, so that the fits are the same work) and prints
the median wall times, per frame, and their ratio (goal of issue 24: the run costs no more per frame
than the files). Both analyses find the same a (printed).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

import granograph as gg

CLI = [sys.executable, "-c", "import sys; from granograph.cli import main; sys.exit(main(sys.argv[1:]))"]


def _make(work, n, frames):
    dump, local = os.path.join(work, "run.dump"), os.path.join(work, "run.local")
    split = os.path.join(work, "split")
    done = os.path.join(work, "made.json")
    want = {"n": n, "frames": frames}
    if os.path.exists(done) and json.load(open(done)) == want:
        return dump, local, split
    os.makedirs(work, exist_ok=True)
    for path in (dump, local):
        if os.path.exists(path):
            os.remove(path)
    for k, phi in enumerate(np.linspace(0.86, 0.92, frames)):
        pk = gg.fixed_phi(n, float(phi), rng=k)
        gg.io.write_lammps_dump(pk, dump, timestep=1000 * k, append=k > 0)
        gg.io.write_lammps_local(gg.contacts(pk), local, timestep=1000 * k, append=k > 0)
    subprocess.run([*CLI, "convert", dump, "--contacts", local, "--out-dir", split], check=True,
                   stderr=subprocess.DEVNULL)
    json.dump(want, open(done, "w"))
    return dump, local, split


def _timed(cmd):
    t = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return time.perf_counter() - t, json.loads(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--m", type=int, nargs="+", default=[8, 24])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--work-dir", default=os.path.join("bench-out", "trajectory-analyze"))
    args = ap.parse_args()
    work = os.path.join(args.work_dir, f"N{args.n}_F{args.frames}")
    dump, local, split = _make(work, args.n, args.frames)
    # one group of every frame in both, so that the fits are the same work (and give the same a)
    common = ["--m", *map(str, args.m), "--workers", str(args.workers), "--group-by", "run", "--quiet", "--json"]
    run_cmd = [*CLI, "analyze", dump, "--contacts", local, *common]
    dir_cmd = [*CLI, "analyze", split, *common]
    _timed(run_cmd)  # compile / fill numba's cache once
    times = {"run": [], "files": []}
    results = {}
    for _ in range(args.repeats):
        for name, cmd in (("run", run_cmd), ("files", dir_cmd)):
            t, results[name] = _timed(cmd)
            times[name].append(t)
    a_run = [g["a"] for g in results["run"]["groups"]]
    a_files = [g["a"] for g in results["files"]["groups"]]
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"N = {args.n}, {args.frames} frames, m = {' '.join(map(str, args.m))}, workers {args.workers}, "
          f"{args.repeats} repeats; load average {os.getloadavg()[0]:.2f}; python {sys.version.split()[0]}, "
          f"numpy {np.__version__}, {os.cpu_count()} CPUs")
    print()
    print("| input | median wall (s) | per frame (ms) | runs (s) |")
    print("|---|---:|---:|---|")
    for name, label in (("run", "run.dump + run.local (one run)"), ("files", "the same frames as CSV files")):
        print(f"| {label} | {med[name]:.2f} | {1000 * med[name] / args.frames:.1f} | "
              f"{', '.join(f'{t:.2f}' for t in times[name])} |")
    print(f"| ratio run / files | {med['run'] / med['files']:.3f} | | |")
    print()
    print("a (run):   " + ", ".join(f"{a:.6g}" for a in a_run))
    print("a (files): " + ", ".join(f"{a:.6g}" for a in a_files))
    print("(both with --group-by run: one group of every frame; the run's errors come from blocks of frames, the "
          "files' from the packings, so only the errors may differ)")


if __name__ == "__main__":
    main()
