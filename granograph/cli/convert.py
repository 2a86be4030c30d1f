"""``granograph convert IN [--contacts FILE] OUT`` (and the input flags of ``_input``)."""
from __future__ import annotations

from ..io import WRITERS
from ..io.lammps_data import ATOM_STYLES
from ._input import add_input_arguments, read_input


def register(sub):
    p = sub.add_parser("convert", help="convert a packing between file formats")
    p.add_argument("input", help="input file")
    p.add_argument("output", help="output file; format from --to or the extension")
    add_input_arguments(p)
    g = p.add_argument_group("output")
    g.add_argument("--to", dest="to_format", metavar="NAME",
                   help=f"output format: {', '.join(WRITERS)} (default: from the extension)")
    g.add_argument("--out-atom-style", choices=ATOM_STYLES, help="LAMMPS data output style (default sphere)")
    g.add_argument("--density", type=float, help="LAMMPS data output (sphere): density column (default 1)")
    g.add_argument("--contacts-out", metavar="FILE",
                   help="CSV output of a network: the contacts table (default OUT with .contacts.csv)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import io

    obj = read_input(args, args.input)
    io.write(obj, args.output, format=args.to_format, atom_style=args.out_atom_style, density=args.density,
             contacts_path=args.contacts_out)
    return 0
