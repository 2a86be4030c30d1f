"""``granograph analyze DIR [DIR ...] --m 8 24 128 [--json] [-o OUT] [--workers W] [--method grow|disjoint]
[--boundary half|full|drop] [--constraints gamma|gamma,area] [--group-by RULE] [--scheduler ADDRESS |
--dask-local N]``: one call of :func:`granograph.analyze`. One trajectory file instead of folders (``analyze
run.dump --contacts run.local --frames 100::10``) is every selected frame of the run."""
from __future__ import annotations

import json
import sys

from ..analysis import DEFAULT_M
from ..analysis.groups import GROUP_BY
from ..clusters import BOUNDARY_RULES
from ..ensemble import SAMPLE_METHODS
from ..stats import CONSTRAINTS
from ._engine import add_engine_arguments, engine, worker_paths
from ._input import TRAJECTORY_FLAGS, add_frame_arguments, add_input_arguments, trajectory_options


def register(sub):
    p = sub.add_parser("analyze", help="stress-ensemble statistics of packing folders or of a trajectory: "
                                       "a(<z>), alpha(Gamma_N)")
    p.add_argument("dirs", nargs="+", metavar="DIR",
                   help="folders of packing files (or single files), or one trajectory file (a LAMMPS dump, GSD "
                        "file or PeGS table: every frame)")
    p.add_argument("--m", type=int, nargs="+", default=list(DEFAULT_M), metavar="M",
                   help="cluster sizes (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="also write results.json and CSV tables (packings, alphas, pairs, histograms, deviatoric) "
                        "into OUT")
    add_engine_arguments(p, workers_default=1)
    p.add_argument("--method", choices=SAMPLE_METHODS, default="grow",
                   help="clusters from every seed (grow, default) or a disjoint partition")
    p.add_argument("--boundary", choices=BOUNDARY_RULES, default="half",
                   help="how contacts crossing a cluster boundary count in Gamma_m (default half)")
    p.add_argument("--constraints", choices=CONSTRAINTS, default="gamma",
                   help="gamma (default), or gamma,area: add the two-constraint fits (Gamma_m and the force-tile "
                        "area) and the model test of one constraint against two")
    p.add_argument("--group-by", metavar="RULE",
                   help=f"which packings are fitted together: {', '.join(GROUP_BY)} (K bins of Gamma_N/N' or phi); "
                        "default protocol, for a trajectory run (all its frames) unless its frames carry a protocol")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_input_arguments(p, only=TRAJECTORY_FLAGS)
    add_frame_arguments(p, with_damage=False)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..analysis import analyze, format_table
    from ..analysis.run import trajectory_source
    from ..errors import ValidationError

    paths = worker_paths(args, args.dirs)
    run_file = trajectory_source(paths)
    extra = {}
    if run_file is not None:
        options = trajectory_options(args, run_file)
        extra = dict(contacts=args.contacts, frames=args.frames, timesteps=args.timesteps,
                     read_options=options)
    elif any(getattr(args, f.lstrip("-").replace("-", "_")) is not None for f in TRAJECTORY_FLAGS) or \
            args.frames is not None or args.timesteps is not None:
        raise ValidationError("--contacts, --format, --frames, --timesteps and the reader flags apply to one "
                              "trajectory file, not to folders")
    with engine(args, workers_default=1) as how:
        res = analyze(paths, args.m, method=args.method, boundary=args.boundary, progress=not args.quiet,
                      constraints=args.constraints, group_by=args.group_by, **extra, **how)
    out = res.to_dict()
    if args.output:
        res.write(args.output)
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        print(format_table(out))
    if args.output and not args.quiet:
        print(f"tables in {args.output}", file=sys.stderr)
    return 0
