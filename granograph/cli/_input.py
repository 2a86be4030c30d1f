"""Input flags shared by ``info``, ``convert``, ``analyze`` and ``plot``: one place that maps them to
:func:`granograph.io.read` (one packing) and to the trajectory readers (every frame of a run)."""
from __future__ import annotations

from ..io.lammps_data import ATOM_STYLES


#: The input flags: (flag, argparse keywords); ``dest`` is the flag's name with ``_`` for ``-``.
_FLAGS = (
    ("--contacts", dict(metavar="FILE", help="the forces that go with the input: LAMMPS dump local, CSV contacts, "
                                              "PeGS adjacency list")),
    ("--format", dict(metavar="NAME", help="input format: npz, lammps-dump, lammps-data, csv, gsd, pegs "
                                            "(default: detected)")),
    ("--frame", dict(type=int, metavar="K", help="frame of a multi-frame file (Python index; default -1, the last)")),
    ("--timestep", dict(type=int, metavar="T", help="LAMMPS dump: take the frame at this timestep")),
    ("--type-radius", dict(metavar="MAP", help="LAMMPS: radius per atom type when the file has none, "
                                                "e.g. 1:0.357142857142857,2:0.5")),
    ("--potential", dict(metavar="NAME", help="pair potential of the data (soft-sphere, linear-spring): sets forces "
                                               "and energy")),
    ("--columns", dict(metavar="MAP", help="LAMMPS dump local: column roles, e.g. i=c_pa[1],j=c_pa[2],fx=c_pl[4],"
                                            "fy=c_pl[5]")),
    ("--atom-style", dict(choices=ATOM_STYLES, help="LAMMPS data: atom style of the input")),
    ("--open", dict(dest="periodic", action="store_const", const=False,
                    help="LAMMPS data: the box is open, not periodic")),
    ("--box", dict(metavar="'LX LY [periodic|open] [X0 Y0]'", help="CSV: the box, when the file has none")),
    ("--scale", dict(type=float, metavar="L", help="PeGS: length per pixel (default 1)")),
    ("--mu", dict(type=float, metavar="MU", help="friction coefficient of the contact forces (LAMMPS dump local, "
                                                  "PeGS): mobilised contacts count once in the frictional jammed check")),
    ("--rtol", dict(type=float, metavar="R", help="PeGS: largest relative disagreement of the two rows of one "
                                                   "contact (default 1e-6)")),
)
#: The input flags that apply to a trajectory (every frame of a run).
TRAJECTORY_FLAGS = ("--contacts", "--format", "--type-radius", "--potential", "--columns", "--mu", "--scale",
                    "--rtol")


def add_input_arguments(p, only=None) -> None:
    """Add the input file's flags (contacts, format, and the readers' options) to parser ``p`` (``only`` those named)."""
    g = p.add_argument_group("input")
    for flag, kw in _FLAGS:
        if only is None or flag in only:
            g.add_argument(flag, **kw)


def add_frame_arguments(p, with_damage: bool = True) -> None:
    """Add the flags that select the frames of a trajectory (``--frames``, ``--timesteps``, ``--on-damage``)."""
    g = p.add_argument_group("frames of a trajectory (a LAMMPS dump with its dump local, a GSD file, a PeGS table)")
    g.add_argument("--frames", metavar="START:STOP:STEP",
                   help="frames by index, a Python slice: 100::10, :50 (indices from the end are not allowed)")
    g.add_argument("--timesteps", metavar="LO:HI", help="frames by timestep, an inclusive range: 1000:5000, 2000:")
    if with_damage:
        g.add_argument("--on-damage", choices=("skip", "stop"), default="skip",
                       help="a damaged frame (a run killed mid-write): skip it with a warning (default) or stop")


#: Reader options a trajectory takes, by flag name (the format decides which apply).
_TRAJECTORY_FLAGS = ("type_radius", "potential", "columns", "mu", "scale", "rtol")


def trajectory_options(args, path) -> dict:
    """The reader options of the flags that apply to the trajectory ``path`` (by its format).

    Raises
    ------
    ValidationError
        A flag given that the format does not take (named).
    """
    from .. import io
    from ..errors import ValidationError

    fmt = io.trajectory_format(path, args.format)
    given = {name: getattr(args, name, None) for name in _TRAJECTORY_FLAGS}
    given = {k: v for k, v in given.items() if v is not None}
    extra = sorted(set(given) - set(io.TRAJECTORY_FORMATS[fmt]))
    if extra:
        raise ValidationError(f"--{extra[0].replace('_', '-')} does not apply to a {fmt} trajectory")
    for flag in ("frame", "timestep"):
        if getattr(args, flag, None) is not None:
            raise ValidationError(f"--{flag} picks one frame: with --frames / --timesteps select the frames there")
    return {"format": fmt, **given}


def read_input(args, path):
    """Read ``path`` with the flags of :func:`add_input_arguments`."""
    from .. import io

    options = {name: getattr(args, name) for name in
               ("frame", "timestep", "type_radius", "potential", "columns", "atom_style", "periodic", "box",
                "scale", "rtol", "mu")}
    return io.read(path, contacts=args.contacts, format=args.format, **options)
