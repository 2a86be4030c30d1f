"""``granograph analyze DIR [DIR ...] --m 8 24 128 [--json] [-o OUT] [--workers W] [--method grow|disjoint]
[--boundary half|full|drop] [--constraints gamma|gamma,area] [--scheduler ADDRESS | --dask-local N]``: one call of
:func:`granograph.analyze`."""
from __future__ import annotations

import json
import sys

from ..analysis import DEFAULT_M
from ..clusters import BOUNDARY_RULES
from ..ensemble import SAMPLE_METHODS
from ..stats import CONSTRAINTS
from ._engine import add_engine_arguments, engine, worker_paths


def register(sub):
    p = sub.add_parser("analyze", help="stress-ensemble statistics of packing folders: a(<z>), alpha(Gamma_N)")
    p.add_argument("dirs", nargs="+", metavar="DIR", help="folders of packing files (or single files)")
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
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..analysis import analyze, format_table

    with engine(args, workers_default=1) as how:
        res = analyze(worker_paths(args, args.dirs), args.m, method=args.method, boundary=args.boundary,
                      progress=not args.quiet, constraints=args.constraints, **how)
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
