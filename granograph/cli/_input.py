"""Input flags shared by ``info`` and ``convert``: one place that maps them to :func:`granograph.io.read`."""
from __future__ import annotations

from ..io.lammps_data import ATOM_STYLES


def add_input_arguments(p) -> None:
    """Add the input file's flags (contacts, format, and the readers' options) to parser ``p``."""
    g = p.add_argument_group("input")
    g.add_argument("--contacts", metavar="FILE",
                   help="the forces that go with the input: LAMMPS dump local, CSV contacts, PeGS adjacency list")
    g.add_argument("--format", metavar="NAME",
                   help="input format: npz, lammps-dump, lammps-data, csv, gsd, pegs (default: detected)")
    g.add_argument("--frame", type=int, metavar="K",
                   help="frame of a multi-frame file (Python index; default -1, the last)")
    g.add_argument("--timestep", type=int, metavar="T", help="LAMMPS dump: take the frame at this timestep")
    g.add_argument("--type-radius", metavar="MAP",
                   help="LAMMPS: radius per atom type when the file has none, e.g. 1:0.357142857142857,2:0.5")
    g.add_argument("--potential", metavar="NAME",
                   help="pair potential of the data (soft-sphere, linear-spring): sets forces and energy")
    g.add_argument("--columns", metavar="MAP",
                   help="LAMMPS dump local: column roles, e.g. i=c_pa[1],j=c_pa[2],fx=c_pl[4],fy=c_pl[5]")
    g.add_argument("--atom-style", choices=ATOM_STYLES, help="LAMMPS data: atom style of the input")
    g.add_argument("--open", dest="periodic", action="store_const", const=False,
                   help="LAMMPS data: the box is open, not periodic")
    g.add_argument("--box", metavar="'LX LY [periodic|open] [X0 Y0]'", help="CSV: the box, when the file has none")
    g.add_argument("--scale", type=float, metavar="L", help="PeGS: length per pixel (default 1)")
    g.add_argument("--mu", type=float, metavar="MU",
                   help="friction coefficient of the contact forces (LAMMPS dump local, PeGS): mobilised contacts "
                        "count once in the frictional jammed check")
    g.add_argument("--rtol", type=float, metavar="R",
                   help="PeGS: largest relative disagreement of the two rows of one contact (default 1e-6)")


def read_input(args, path):
    """Read ``path`` with the flags of :func:`add_input_arguments`."""
    from .. import io

    options = {name: getattr(args, name) for name in
               ("frame", "timestep", "type_radius", "potential", "columns", "atom_style", "periodic", "box",
                "scale", "rtol", "mu")}
    return io.read(path, contacts=args.contacts, format=args.format, **options)
