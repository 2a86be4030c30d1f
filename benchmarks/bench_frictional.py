"""granograph's frictional generator against LAMMPS 22 Jul 2025 on the same starts, law and protocol (issue 25).

For every seed and mu: the seeded start of ``shared/peers/system.py`` at phi_start = 0.80 (granograph's
``initial``, the same numbers), written as an ``atom_style sphere`` data file; LAMMPS runs
``shared/peers/frictional_packing.in`` (``pair_style granular`` hooke + mass_velocity + linear_history,
frictionless stage A, compression with a decelerating tail, relaxation until fmax / <f_n> < ftol) and
granograph runs :func:`granograph.frictional_fixed_phi` with the same law, the same frictionless stage
(``--frictionless-steps``, LAMMPS's ``nA``), compression schedule and tolerance. Printed: time per step and
per packing of both, and z, phi, the fraction of mobilised contacts (``|f_t| >= mu f_n (1 - 1e-6)``, the same
rule for both, LAMMPS's tangential forces from its ``pair/local`` ``p1 p2``) and the pressure, as mean +-
standard deviation over the seeds.

    python benchmarks/bench_frictional.py --lmp /tmp/lammps-pypi-venv/bin/lmp --n 512 --seeds 1 2 3

LAMMPS needs the wheel's ``libmpi.so.12`` (``--mpi-dir``, default ``/tmp/mpich-abi``; see
``shared/peers/README.md``). One core each: ``OMP_NUM_THREADS=1``, numba single-threaded.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

import granograph as gg
from granograph.generate.initial import initial

HERE = os.path.dirname(os.path.abspath(__file__))
PEERS = os.path.join(HERE, "..", "..", "shared", "peers")
MOBILISED = 1e-6


def _mobilised_fraction(net, mu):
    act = net.active
    fn, ft = net.normal_forces[act], np.abs(net.tangential_forces[act])
    if fn.size == 0 or mu == 0:
        return 0.0
    return float(np.count_nonzero(ft >= mu * fn * (1 - MOBILISED))) / fn.size


def _stats(net, mu):
    return {"z": net.z, "phi": net.packing.phi, "mobilised": _mobilised_fraction(net, mu), "pressure": net.pressure,
            "jammed": net.jammed}


def run_lammps(args, start, seed, mu, work):
    data = os.path.join(work, f"s{seed}_mu{mu}.data")
    out = os.path.join(work, f"s{seed}_mu{mu}")
    gg.io.write_lammps_data(start, data)
    env = dict(os.environ, OMP_NUM_THREADS="1", LD_LIBRARY_PATH=args.mpi_dir)
    cmd = [args.lmp, "-in", os.path.join(PEERS, "frictional_packing.in"), "-var", "data", data, "-var", "out", out,
           "-var", "phi", repr(args.phi), "-var", "mu", repr(mu), "-var", "nB", str(args.compress_steps),
           "-var", "nK", str(args.tail_stages), "-var", "nA", str(args.frictionless_steps), "-var", "ftol",
           repr(args.tol), "-log", out + ".log", "-screen", "none"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, cwd=work)
    wall = time.perf_counter() - t0
    log = open(out + ".log").read()
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps", log)
    loop_time = sum(float(t) for t, _ in loops)
    steps = sum(int(s) for _, s in loops)
    pk = gg.io.read_lammps_dump(out + ".dump")
    rows = []
    with open(out + "_contacts.dump") as fh:
        lines = fh.read().splitlines()
    at = next(k for k, ln in enumerate(lines) if ln.startswith("ITEM: ENTRIES"))
    for ln in lines[at + 1:]:
        if ln.strip():
            rows.append([float(v) for v in ln.split()])
    rows = np.asarray(rows).reshape(-1, 11)
    ids = pk.metadata.get("ids")
    index = {int(a): k for k, a in enumerate(ids)} if ids is not None else None
    i = rows[:, 0].astype(np.int64) - 1 if index is None else np.array([index[int(a)] for a in rows[:, 0]])
    j = rows[:, 1].astype(np.int64) - 1 if index is None else np.array([index[int(a)] for a in rows[:, 1]])
    # columns: patom1 patom2 dist fx fy p1 p2 p4 force p10 p11; (fx, fy) is the normal and (p1, p2) the
    # tangential force on the first atom, so the force the first exerts on the second is minus their sum
    f = -(rows[:, 3:5] + rows[:, 5:7])
    net = gg.ContactNetwork.from_forces(pk, np.stack([i, j], 1), f, frictional=True, mu=mu)
    return {"wall": wall, "loop_time": loop_time, "steps": steps, **_stats(net, mu)}


def run_granograph(args, seed, mu):
    t0 = time.perf_counter()
    pk = gg.frictional_fixed_phi(args.n, args.phi, mu, rng=seed, numbering="drawn", compress_steps=args.compress_steps,
                                 tail_stages=args.tail_stages, tol=args.tol, frictionless_steps=args.frictionless_steps)
    wall = time.perf_counter() - t0
    net = gg.frictional_contacts(pk)
    return {"wall": wall, "steps": pk.metadata["steps"], "status": pk.metadata["status"], **_stats(net, mu)}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--lmp", required=True, help="the lmp of the lammps 2025.7.22 wheel")
    p.add_argument("--mpi-dir", default="/tmp/mpich-abi", help="folder with libmpi.so.12 (LD_LIBRARY_PATH)")
    p.add_argument("--n", type=int, default=512)
    p.add_argument("--phi", type=float, default=0.85)
    p.add_argument("--mus", type=float, nargs="+", default=[0.1, 0.5, 1.0])
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--compress-steps", type=int, default=200_000)
    p.add_argument("--tail-stages", type=int, default=20)
    p.add_argument("--frictionless-steps", type=int, default=20_000,
                   help="steps of the frictionless stage of both (LAMMPS nA, granograph frictionless_steps)")
    p.add_argument("--tol", type=float, default=1e-11)
    args = p.parse_args(argv)
    gg.frictional_fixed_phi(64, 0.84, 0.5, rng=1, compress_steps=200, tail_stages=2)  # compile outside the clock
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for mu in args.mus:
            for seed in args.seeds:
                start, _, _ = initial(args.n, 0.80, seed, 1.4, 0.5, 1.0)
                lmp = run_lammps(args, start, seed, mu, work)
                ggr = run_granograph(args, seed, mu)
                rows.append((mu, seed, lmp, ggr))
                print(f"mu {mu} seed {seed}: LAMMPS {lmp['loop_time']:.2f} s / {lmp['steps']} steps, P {lmp['pressure']:.4g}"
                      f", z {lmp['z']:.3f}; granograph {ggr['wall']:.2f} s / {ggr['steps']} steps, P "
                      f"{ggr['pressure']:.4g}, z {ggr['z']:.3f}, {ggr['status']}",
                      file=sys.stderr, flush=True)
    print(f"granograph {gg.__version__}; N = {args.n}, phi = {args.phi}, frictionless_steps = {args.frictionless_steps}, "
          f"compress_steps = {args.compress_steps}, tail_stages = {args.tail_stages}, tol = {args.tol:g}, "
          f"seeds {args.seeds}; one core each")
    print()
    print("| mu | code | us / step | s / packing | steps | z | phi | mobilised fraction | pressure | jammed |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for mu in args.mus:
        sel = [r for r in rows if r[0] == mu]
        for name, k in (("LAMMPS", 2), ("granograph", 3)):
            recs = [r[k] for r in sel]
            t = [rec["loop_time" if k == 2 else "wall"] for rec in recs]
            steps = [rec["steps"] for rec in recs]
            us = 1e6 * np.sum(t) / np.sum(steps)

            def ms(key, fmt):
                v = np.array([rec[key] for rec in recs], float)
                return f"{v.mean():{fmt}} +- {v.std(ddof=1) if v.size > 1 else 0:{fmt}}"
            print(f"| {mu} | {name} | {us:.1f} | {np.mean(t):.2f} | {int(np.mean(steps))} | {ms('z', '.3f')} | "
                  f"{ms('phi', '.4f')} | {ms('mobilised', '.3f')} | {ms('pressure', '.3g')} | "
                  f"{sum(rec['jammed'] for rec in recs)}/{len(recs)} |")


if __name__ == "__main__":
    main()
