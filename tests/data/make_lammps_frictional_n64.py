"""Write ``lammps_frictional_n64.json``: the whole protocol of ``shared/peers/frictional_packing.in`` run by
LAMMPS 22 Jul 2025 (the PyPI wheel) on granograph's seeded starts of 64 disks, shortened (nA = 2000,
nB = 4000, nK = 6, phi 0.80 -> 0.84, ftol 1e-11), for ``tests/test_granular_lammps.py``: the pressure, z and
contacts of each static packing, read as ``benchmarks/bench_frictional.py`` reads them.

    python tests/data/make_lammps_frictional_n64.py --lmp /tmp/lammps-pypi-venv/bin/lmp
"""
import argparse
import json
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "benchmarks"))

import bench_frictional  # noqa: E402
from granograph.generate.initial import initial  # noqa: E402

PROTOCOL = {"n": 64, "phi": 0.84, "frictionless_steps": 2000, "compress_steps": 4000, "tail_stages": 6, "tol": 1e-11}
RUNS = [(0.1, 1), (0.5, 1), (0.5, 2), (0.5, 3), (1.0, 1), (1.0, 2), (1.0, 3)]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--lmp", required=True)
    p.add_argument("--mpi-dir", default="/tmp/mpich-abi")
    a = p.parse_args()
    args = argparse.Namespace(lmp=a.lmp, mpi_dir=a.mpi_dir, **PROTOCOL)
    runs = []
    with tempfile.TemporaryDirectory() as work:
        for mu, seed in RUNS:
            start, _, _ = initial(PROTOCOL["n"], 0.80, seed, 1.4, 0.5, 1.0)
            r = bench_frictional.run_lammps(args, start, seed, mu, work)
            runs.append({"mu": mu, "seed": seed, "pressure": r["pressure"], "z": r["z"], "phi": r["phi"],
                         "steps": r["steps"]})
    with open(os.path.join(HERE, "lammps_frictional_n64.json"), "w") as fh:
        json.dump({"lammps": "22 Jul 2025 (PyPI wheel)", "protocol": PROTOCOL, "runs": runs}, fh, indent=1)
        fh.write("\n")


if __name__ == "__main__":
    main()
