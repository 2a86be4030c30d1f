"""``granograph reproduce [--scale quick|paper] [-o DIR] [--workers W | --scheduler ADDRESS | --dask-local N]``:
one call of :func:`granograph.study.reproduce`."""
from __future__ import annotations

import sys


def register(sub):
    from ..study import SCALES
    from ._engine import add_engine_arguments

    p = sub.add_parser("reproduce", help="the stress-ensemble study in one command: ensembles, analysis, figures, "
                                         "report.md beside the published numbers")
    p.add_argument("--scale", choices=tuple(SCALES), default="quick",
                   help="quick (default: N = 512) or paper (N = 1024 and 4096); the run prints its expected time "
                        "first, and a rerun resumes")
    p.add_argument("-o", "--output", default="reproduce-out", metavar="DIR",
                   help="output folder (default reproduce-out); rerun to resume")
    add_engine_arguments(p, workers_default=2)
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run, figures=True)


def run(args) -> int:
    from ..study import reproduce
    from ._engine import engine, worker_paths

    with engine(args, workers_default=2) as how:
        res = reproduce(args.scale, worker_paths(args, [args.output])[0], progress=not args.quiet, **how)
    for row in res["comparison"]:
        err = row["error"]
        ours = f"{row['granograph']:.4g}" + (f" ± {err:.2g}" if err is not None else "")
        print(f"{row['quantity']:<45} study {row['study']:<7g} granograph {ours}")
    print(f"report: {args.output}/report.md", file=sys.stderr if args.quiet else sys.stdout)
    return 0
