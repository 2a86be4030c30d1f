"""Write ``lammps_granular_steps.json``: LAMMPS 22 Jul 2025 ``pair_style granular`` (hooke + damping
mass_velocity + tangential linear_history, ``fix nve/sphere disc``, ``fix viscous``, ``fix viscous/sphere``,
``fix deform ... remap x``) run from one state of 24 disks, for ``tests/test_granular_lammps.py``.

Needs the ``lammps`` Python module of the PyPI wheel (``shared/peers/README.md``); the tests read the file only.

    LD_LIBRARY_PATH=/tmp/mpich-abi PYTHONPATH=<folder with the wheel's lammps package> \
        python tests/data/make_lammps_granular_steps.py
"""
import ctypes
import json
import os

import numpy as np
from lammps import lammps

import granograph as gg
from granograph.generate.initial import initial

HERE = os.path.dirname(os.path.abspath(__file__))
LAW = {"kn": 1.0, "kt": 0.5, "eta_n": 0.5, "x_gamma_t": 1.0, "mu": 0.3}
CASES = [  # name, steps, drag, drag_rot, final box side over the first (None: fixed box)
    ("one step", 1, 0.0, 0.0, None),
    ("200 steps, drags", 200, 0.02, 0.005, None),
    ("200 steps of compression, drags", 200, 0.02, 0.005, 0.99),
]


def start():
    pk, _, _ = initial(24, 0.88, 5, 1.4, 0.5, 1.0)
    pk = gg.relax(pk, "linear-spring", tol=1e-6, polish=False, strict=False)
    rng = np.random.default_rng(7)
    side = float(pk.box.lx)
    return {"side": side, "radii": pk.radii.tolist(), "x": (np.asarray(pk.box.wrap(pk.positions)) % side).tolist(),
            "v": (0.02 * rng.standard_normal((24, 2))).tolist(), "omega": (0.05 * rng.standard_normal(24)).tolist(),
            "dt": 0.05, "density": 1.0}


def run(state, steps, drag, drag_rot, final):
    n, side = len(state["radii"]), state["side"]
    lmp = lammps(cmdargs=["-screen", "none", "-log", "none"])
    for c in ["units lj", "dimension 2", "boundary p p p", "atom_style sphere", "atom_modify map array",
              "comm_modify vel yes", "newton on", f"region box block 0 {side!r} 0 {side!r} -0.5 0.5",
              "create_box 1 box"]:
        lmp.command(c)
    for k, (x, y) in enumerate(state["x"]):
        lmp.command(f"create_atoms 1 single {x!r} {y!r} 0.0")
        lmp.command(f"set atom {k + 1} diameter {2 * state['radii'][k]!r}")
        lmp.command(f"set atom {k + 1} density/disc {state['density']!r}")
    lmp.command("pair_style granular")
    lmp.command(f"pair_coeff * * hooke {LAW['kn']!r} {LAW['eta_n']!r} tangential linear_history {LAW['kt']!r} "
                f"{LAW['x_gamma_t']!r} {LAW['mu']!r} damping mass_velocity")
    for c in ["neighbor 0.2 bin", "neigh_modify delay 0 every 1 check yes", "fix nve all nve/sphere disc",
              "fix e2d all enforce2d", f"timestep {state['dt']!r}"]:
        lmp.command(c)
    if drag:
        lmp.command(f"fix visc all viscous {drag!r}")
    if drag_rot:
        lmp.command(f"fix viscr all viscous/sphere {drag_rot!r}")
    for name, values in (("x", np.c_[state["x"], np.zeros(n)]), ("v", np.c_[state["v"], np.zeros(n)]),
                         ("omega", np.c_[np.zeros((n, 2)), state["omega"]])):
        flat = np.ascontiguousarray(values, float).ravel()
        lmp.scatter_atoms(name, 1, 3, (ctypes.c_double * flat.size)(*flat))
    if final is not None:
        lmp.command(f"fix def all deform 1 x final 0.0 {final * side!r} y final 0.0 {final * side!r} remap x")
    lmp.command(f"run {steps}")

    def gather(name, cols):
        return np.array(lmp.gather_atoms(name, 1, 3)).reshape(n, 3)[:, cols]
    box = lmp.extract_box()
    out = {"x": gather("x", [0, 1]).tolist(), "v": gather("v", [0, 1]).tolist(), "omega": gather("omega", 2).tolist(),
           "side": box[1][0] - box[0][0], "version": lmp.version()}
    lmp.close()
    return out


def main():
    state = start()
    cases = []
    for name, steps, drag, drag_rot, final in CASES:
        cases.append({"name": name, "steps": steps, "drag": drag, "drag_rot": drag_rot, "final_side": final,
                      "lammps": run(state, steps, drag, drag_rot, final)})
    with open(os.path.join(HERE, "lammps_granular_steps.json"), "w") as fh:
        json.dump({"law": LAW, "start": state, "cases": cases}, fh, indent=None)
        fh.write("\n")


if __name__ == "__main__":
    main()
