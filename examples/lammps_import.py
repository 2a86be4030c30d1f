"""Import a LAMMPS run (per-atom dump + dump local contacts) and check it against LAMMPS's own pressure.

Run:  python examples/lammps_import.py [--run DIR] [--out DIR]

DIR (default tests/data/lammps/N1024_phi0.95_s1) holds a LAMMPS FIRE minimization
of the model system with the linear-spring potential: TAG.dump (id type x y radius),
TAG_contacts.dump (dump local: patom1 patom2 dist eng force fx fy) and TAG.log,
whose FINAL line prints LAMMPS's virial pressure at 17 digits. Draws the force
chains into DIR/lammps_force_chains.png.
"""
import argparse
import os
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import granograph as gg  # noqa: E402

HERE = Path(__file__).resolve().parent
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--run", type=Path, default=HERE.parent / "tests" / "data" / "lammps" / "N1024_phi0.95_s1")
ap.add_argument("--out", default="out", help="folder of the figure (created)")
args = ap.parse_args()
tag = args.run.name
dump, local, log = args.run / f"{tag}.dump", args.run / f"{tag}_contacts.dump", args.run / f"{tag}.log"

# 1. Read the dump with its contacts: the forces come from LAMMPS (fx, fy = force on patom1 due to patom2),
#    turned into granograph's f_ij = the force grain i exerts on grain j, contacts sorted with i < j.
net = gg.io.read(dump, contacts=local)
src = net.metadata["source"]
cols = src["columns"]
print(f"read {tag}: {net.n_grains} grains, {net.n_contacts} contacts, {src['program']} timestep {src['timestep']}, "
      f"forces from columns {cols['fx']}, {cols['fy']}")

# 2. LAMMPS's own answer: the virial pressure c_pvir on the log's FINAL line.
final = re.search(r"^FINAL .*?\bpvir (\S+)", log.read_text(), re.M)
pvir = float(final.group(1))
# In 2D the virial pressure is P = Gamma_N / (2 A), Gamma_N = sum over contacts of r_ij |f_ij|.
p_gg = net.gamma / (2 * net.packing.box.area)
rel = abs(p_gg - pvir) / pvir
print(f"pressure: granograph Gamma_N / 2A = {p_gg:.17g}, LAMMPS pvir = {pvir:.17g}, relative difference {rel:.1e}")
assert rel < 1e-10 and np.isclose(net.pressure, p_gg, rtol=1e-14)

# 3. The same forces recomputed by granograph from the positions alone with LAMMPS's potential.
same = gg.contacts(gg.io.read(dump, potential="linear-spring"))
assert np.array_equal(same.edges, net.edges)
print(f"forces recomputed from positions (linear-spring): max |f - f_LAMMPS| = "
      f"{np.abs(same.forces - net.forces).max():.1e} (mean |f| = {net.mean_force:.3g})")

# 4. The graph summary: rattlers, z, jammed check, Euler characteristic of the torus, height closure,
#    and the largest mismatch of the grain stresses from heights and from forces.
info = gg.summarize(net)
meaning = {"n_rattlers": "grains with < 3 contacts, removed iteratively", "z": "mean contact number of the rest",
           "jammed": "at least isostatic", "gamma": "Gamma_N, the total internal virial",
           "residual": "max net force on a grain / mean contact force", "euler": "V - E + F (0 on the torus)",
           "closure_error": "height mismatch around closed loops / mean force",
           "stress_identity_error": "cluster stress, boundary vs bulk sum (relative)",
           "jump_error": "jump vectors vs those fixed by Sigma (relative)"}
for key, what in meaning.items():
    print(f"  {key:22s} {info[key]!s:24s} {what}")
assert info["euler"] == 0 and info["stress_identity_error"] < 1e-9

fig, ax = plt.subplots(figsize=(7.5, 7), layout="constrained")
gg.plot.force_chains(net, ax)
ax.set_title(rf"{tag}: LAMMPS contacts, line width $\propto |f_n|$, $z$ = {net.z:.3f}")
os.makedirs(args.out, exist_ok=True)
path = os.path.join(args.out, "lammps_force_chains.png")
fig.savefig(path, dpi=110)
print("wrote", path)
