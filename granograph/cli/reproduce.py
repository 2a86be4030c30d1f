"""``granograph reproduce [--friction] [--scale quick|paper] [-o DIR] [--workers W | --scheduler ADDRESS |
--dask-local N]``: one call of :func:`granograph.study.reproduce` (or, with ``--friction``, of
:func:`granograph.study.reproduce_friction`)."""
from __future__ import annotations

import sys


def register(sub):
    from ..study import FRICTION_SCALES, SCALES
    from ._engine import add_engine_arguments

    p = sub.add_parser("reproduce", help="the stress-ensemble study in one command: ensembles, analysis, figures, "
                                         "report.md beside the published numbers")
    p.add_argument("--scale", choices=tuple(dict.fromkeys((*SCALES, *FRICTION_SCALES))), default="quick",
                   help="quick (default: N = 512) or paper (N = 1024 and 4096); the run prints its expected time "
                        "first, and a rerun resumes. With --friction: quick (N = 256), medium (N = 512) or paper "
                        "(N = 1024)")
    p.add_argument("--friction", action="store_true",
                   help="the study with friction: frictional_jam ensembles at mu = 0, 0.1, 0.5, 1.0 near jamming "
                        "(quick: N = 256; paper: N = 1024), their jamming points, a, b and the deviatoric "
                        "statistics (docs/friction.md)")
    p.add_argument("-o", "--output", default=None, metavar="DIR",
                   help="output folder (default reproduce-out, with --friction reproduce-friction-out); rerun to "
                        "resume")
    add_engine_arguments(p, workers_default=2)
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run, figures=True)


def run(args) -> int:
    from ..study import SCALES, reproduce
    from ._engine import engine, worker_paths

    if args.output is None:
        args.output = "reproduce-friction-out" if args.friction else "reproduce-out"
    if args.friction:
        return _run_friction(args)
    if args.scale not in SCALES:
        from ..errors import ValidationError

        raise ValidationError(f"--scale {args.scale} is a scale of --friction only; choose one of {', '.join(SCALES)}")
    with engine(args, workers_default=2) as how:
        res = reproduce(args.scale, worker_paths(args, [args.output])[0], progress=not args.quiet, **how)
    for row in res["comparison"]:
        err = row["error"]
        ours = f"{row['granograph']:.4g}" + (f" ± {err:.2g}" if err is not None else "")
        print(f"{row['quantity']:<45} study {row['study']:<7g} granograph {ours}")
    print(f"report: {args.output}/report.md", file=sys.stderr if args.quiet else sys.stdout)
    return 0


def _run_friction(args) -> int:
    from ..study import reproduce_friction
    from ._engine import engine, worker_paths

    with engine(args, workers_default=2) as how:
        res = reproduce_friction(args.scale, worker_paths(args, [args.output])[0], progress=not args.quiet, **how)
    for p in res["jamming"]:
        if p.get("used"):
            print(f"mu = {p['mu']:<4g} N = {p['n']:<5d} phi_J {p['phi_j']:.4f} ± {p['phi_j_err']:.1g}  "
                  f"z_J {p['z_j']:.3f} ± {p['z_j_err']:.1g}  z_iso {p['z_iso']:.3f}  ({p['used']} packings)")
    for r in res["statistics"]:
        print(f"mu = {r['mu']:<4g} N = {r['n']:<5d} m = {r['m']:<4d} a {r['a']:.3g} ± {r['a_err']:.2g}  "
              f"b {r['b']:.3g} ± {r['b_err']:.2g}")
    print(f"report: {args.output}/report.md", file=sys.stderr if args.quiet else sys.stdout)
    return 0
