"""``granograph convert IN [--contacts FILE] OUT`` (and the input flags of ``_input``); with ``--out-dir DIR``
(and ``--frames`` / ``--timesteps``), every selected frame of a trajectory to a file of its own."""
from __future__ import annotations

import dataclasses
import os
import sys
import warnings

from ..io import WRITERS
from ..io.lammps_data import ATOM_STYLES
from ._input import add_frame_arguments, add_input_arguments, read_input, trajectory_options


def register(sub):
    p = sub.add_parser("convert", help="convert a packing between file formats, or split a trajectory (--out-dir)")
    p.add_argument("input", help="input file")
    p.add_argument("output", nargs="?", help="output file; format from --to or the extension (not with --out-dir)")
    add_input_arguments(p)
    add_frame_arguments(p)
    g = p.add_argument_group("output")
    g.add_argument("--to", dest="to_format", metavar="NAME",
                   help=f"output format: {', '.join(WRITERS)} (default: from the extension; with --out-dir csv "
                        "when there are contact forces, else npz)")
    g.add_argument("--out-dir", metavar="DIR",
                   help="write every selected frame of a trajectory into DIR, one file a frame "
                        "(NAME_FRAME.EXT, FRAME the index in the input, six digits), with its provenance")
    g.add_argument("--out-atom-style", choices=ATOM_STYLES, help="LAMMPS data output style (default sphere)")
    g.add_argument("--density", type=float, help="LAMMPS data output (sphere): density column (default 1)")
    g.add_argument("--contacts-out", metavar="FILE",
                   help="CSV output of a network: the contacts table (default OUT with .contacts.csv)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import io
    from ..errors import ValidationError

    if args.out_dir is not None:
        if args.output is not None or args.contacts_out is not None:
            raise ValidationError("--out-dir names the output files itself: give no OUT and no --contacts-out")
        return _split(args)
    if args.output is None:
        raise ValidationError("give an output file OUT, or --out-dir DIR to split a trajectory")
    if args.frames is not None or args.timesteps is not None:
        raise ValidationError("--frames / --timesteps select the frames written with --out-dir DIR")
    obj = read_input(args, args.input)
    io.write(obj, args.output, format=args.to_format, atom_style=args.out_atom_style, density=args.density,
             contacts_path=args.contacts_out)
    return 0


def _with_provenance(frame, path, contacts):
    """The frame's packing (or network) with ``metadata["trajectory"]``: the source file, frame and timestep."""
    pk = frame.packing
    meta = pk.metadata_dict()
    meta["trajectory"] = {"file": os.path.abspath(path), "contacts": None if contacts is None else
                          os.path.abspath(contacts), "frame": frame.index, "timestep": frame.timestep}
    pk = pk.replace(metadata=meta)
    if frame.network is None:
        return pk
    return dataclasses.replace(frame.network, packing=pk)


def _split(args) -> int:
    from .. import io

    options = trajectory_options(args, args.input)
    fmt = args.to_format or ("csv" if args.contacts is not None else "npz")
    ext = WRITERS[io.canonical(fmt)][0] if io.canonical(fmt) in WRITERS else fmt
    os.makedirs(args.out_dir, exist_ok=True)
    stem = os.path.splitext(os.path.basename(args.input))[0]
    written = 0
    # each file is written atomically: a killed run leaves whole files, and a rerun writes them again
    for frame in io.iter_frames(args.input, args.contacts, frames=args.frames, timesteps=args.timesteps,
                                on_damage=args.on_damage, **options):
        out = os.path.join(args.out_dir, f"{stem}_{frame.index:06d}{ext}")
        obj = _with_provenance(frame, args.input, args.contacts)
        with warnings.catch_warnings():  # the forces-left-out warning once, not once a frame
            if written:
                warnings.simplefilter("ignore", UserWarning)
            io.write(obj, out, format=fmt, atom_style=args.out_atom_style, density=args.density)
        written += 1
    print(f"{written} frame(s) written to {args.out_dir}", file=sys.stderr)
    return 0
