"""Drive LAMMPS ``min_style fire`` on a granograph initial state (the benchmark's peer).

The input is modelled on ``shared/peers/fire.in``: units lj, 2D, periodic,
masses 1, the ``linear-spring`` contact (V = delta^2 / 2) tabulated with
``pair_style table spline`` on an r^2 grid (LAMMPS 2021 has no harmonic/cut),
``neighbor 0.3 bin``, FIRE 2.0 settings (``integrator eulerimplicit tmax 4
tmin 0.02 delaystep 20 dtgrow 1.1 dtshrink 0.5 alpha0 0.25 alphashrink 0.99
halfstepback yes initialdelay yes dmax 0.1``, dt 0.1), ``norm max`` so that the
force tolerance is the largest per-grain force, as granograph's.

``pair="harmonic/cut"`` uses LAMMPS's analytic ``pair_style harmonic/cut``
instead (E = k (r_c - r)^2 with k = 1/2 and r_c = R_i + R_j, the same
``linear-spring`` potential; LAMMPS 2022 and later), and ``binary`` names
the executable (default ``lmp``; e.g. the 22 Jul 2025 build of the ``lammps``
wheel, which ships its own ``lmp``).
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np

INPUT = """\
units           lj
dimension       2
boundary        p p p
atom_style      sphere
atom_modify     map array
read_data       in.data
set             type 1 mass 1.0
set             type 2 mass 1.0
{pair}
neighbor        0.3 bin
neigh_modify    delay 0 every 1 check yes
fix             2d all enforce2d
thermo_style    custom step pe fmax
thermo_modify   norm no format float %.17g
thermo          {thermo}
timestep        0.1
min_style       fire
min_modify      norm max integrator eulerimplicit tmax 4.0 tmin 0.02 delaystep 20 dtgrow 1.1 dtshrink 0.5 &
                alpha0 0.25 alphashrink 0.99 vdfmax 2000 halfstepback yes initialdelay yes dmax 0.1
minimize        0.0 {ftol:.17g} {maxiter} {maxiter}
print           "FINAL fmax $(fmax:%.17g) pe $(pe:%.17g)"
write_dump      all custom final.dump id x y modify sort id format float %.17g
"""


TABLE_PAIR = """pair_style      table spline {ntab}
pair_coeff      1 1 harmonic.table SS
pair_coeff      1 2 harmonic.table SL
pair_coeff      2 2 harmonic.table LL"""

HARMONIC_PAIR = """pair_style      harmonic/cut
pair_coeff      1 1 0.5 {ss:.17g}
pair_coeff      1 2 0.5 {sl:.17g}
pair_coeff      2 2 0.5 {ll:.17g}"""


def available(binary: str = "lmp") -> bool:
    """Whether the LAMMPS executable ``binary`` is on the PATH (or is an existing file)."""
    return shutil.which(binary) is not None


def version(binary: str = "lmp") -> str:
    """The LAMMPS version line of ``binary`` (e.g. ``22 Jul 2025 - Update 4``)."""
    out = subprocess.run([binary, "-h"], capture_output=True, text=True).stdout
    m = re.search(r"Simulator - (.+?)\s*$", out, re.M)
    return m.group(1).strip() if m else "unknown"


def _table(path, d_small, d_large, n=65536, rlo=1e-4):
    pairs = (("SS", d_small), ("SL", 0.5 * (d_small + d_large)), ("LL", d_large))
    with open(path, "w") as fh:
        fh.write("# E = 0.5*(d-r)^2, F = d-r for r < d\n\n")
        for key, d in pairs:
            rsq = np.linspace(rlo * rlo, d * d, n)
            r = np.sqrt(rsq)
            r[-1] = d
            delta = d - r
            delta[-1] = 0.0
            fh.write(f"{key}\nN {n} RSQ {rlo:.17g} {d:.17g} FPRIME -1.0 -1.0\n\n")
            lines = [f"{i + 1} {r[i]:.17g} {0.5 * delta[i] * delta[i]:.17g} {delta[i]:.17g}\n" for i in range(n)]
            fh.writelines(lines)
            fh.write("\n")


def _data(path, positions, radii, species, lx, ly):
    n = len(radii)
    with open(path, "w") as fh:
        fh.write(f"granograph benchmark initial state\n\n{n} atoms\n2 atom types\n\n")
        fh.write(f"0.0 {lx:.17g} xlo xhi\n0.0 {ly:.17g} ylo yhi\n-0.5 0.5 zlo zhi\n\nAtoms # sphere\n\n")
        for i in range(n):
            fh.write(f"{i + 1} {int(species[i]) + 1} {2 * radii[i]:.17g} 1.0 "
                     f"{positions[i, 0]:.17g} {positions[i, 1]:.17g} 0.0\n")


def minimize(workdir, positions, radii, species, lx, ly, ftol, maxiter=2_000_000, ntab=65536, *,
             pair="table", binary="lmp"):
    """Run LAMMPS FIRE on one rank until max_i |F_i| <= ftol (absolute).

    Returns
    -------
    dict with ``steps`` (FIRE iterations), ``force_evaluations``, ``loop_time``
    (seconds, LAMMPS's own "Loop time", set-up excluded), ``wall`` (seconds,
    the whole process), ``fmax`` (final largest per-grain force) and
    ``stop`` (LAMMPS's stopping criterion) and ``positions`` (final, (N, 2)).
    """
    import time

    os.makedirs(workdir, exist_ok=True)
    d = sorted(set(np.round(2 * np.asarray(radii), 15).tolist()))
    if pair == "table":
        table = os.path.join(workdir, "harmonic.table")
        if not os.path.exists(table):
            _table(table, d[0], d[-1], ntab)
        pair_lines = TABLE_PAIR.format(ntab=ntab)
    elif pair == "harmonic/cut":
        pair_lines = HARMONIC_PAIR.format(ss=d[0], sl=0.5 * (d[0] + d[-1]), ll=d[-1])
    else:
        raise ValueError(f"pair must be 'table' or 'harmonic/cut', got {pair!r}")
    _data(os.path.join(workdir, "in.data"), positions, radii, species, lx, ly)
    with open(os.path.join(workdir, "in.fire"), "w") as fh:
        fh.write(INPUT.format(pair=pair_lines, ftol=ftol, maxiter=maxiter, thermo=maxiter))
    env = dict(os.environ, OMP_NUM_THREADS="1")
    t0 = time.perf_counter()
    subprocess.run([binary, "-in", "in.fire", "-log", "log.lammps", "-screen", "none"], cwd=workdir, env=env,
                   check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    log = open(os.path.join(workdir, "log.lammps")).read()
    loop = re.search(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps", log)
    evals = re.search(r"Force evaluations\s*=\s*(\d+)", log)
    iters = re.search(r"Iterations, force evaluations\s*=\s*(\d+)\s+(\d+)", log)
    stop = re.search(r"Stopping criterion\s*=\s*(.+)", log)
    final = re.search(r"FINAL fmax ([0-9.eE+-]+)", log)
    return {
        "steps": int(iters.group(1)) if iters else int(loop.group(2)),
        "force_evaluations": int(iters.group(2)) if iters else (int(evals.group(1)) if evals else None),
        "loop_time": float(loop.group(1)),
        "wall": wall,
        "fmax": float(final.group(1)),
        "stop": stop.group(1).strip() if stop else "",
        "positions": np.loadtxt(os.path.join(workdir, "final.dump"), skiprows=9)[:, 1:3],
    }
