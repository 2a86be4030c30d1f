"""``granograph info FILE [--contacts FILE] [--format NAME] [--json]`` (and the input flags of ``_input``);
with ``--frames`` / ``--timesteps``, one row per frame of a trajectory (``--csv FILE`` writes them)."""
from __future__ import annotations

import csv
import json
import math

from ._input import add_frame_arguments, add_input_arguments, read_input, trajectory_options

#: Columns of ``info --frames``, from the trajectory table.
FRAME_COLUMNS = ("frame", "timestep", "phi", "z", "gamma", "pressure", "jammed", "residual", "n_nonrattlers",
                 "error")


def register(sub):
    p = sub.add_parser("info", help="summarise a packing file, or every frame of a trajectory (--frames)")
    p.add_argument("file", help="a packing file (any supported format), or a trajectory with --frames")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout (a list with --frames)")
    p.add_argument("--csv", metavar="FILE", help="with --frames / --timesteps: also write the rows as CSV")
    p.add_argument("--workers", type=int, default=1, metavar="W",
                   help="with --frames: processes that read the frames (default 1)")
    add_input_arguments(p)
    add_frame_arguments(p, with_damage=False)
    p.set_defaults(func=run)


def run(args) -> int:
    if args.frames is not None or args.timesteps is not None:
        return _frames(args)
    if args.csv is not None:
        from ..errors import ValidationError

        raise ValidationError("--csv writes the rows of --frames / --timesteps: select frames")
    from ..summary import summarize

    info = summarize(read_input(args, args.file))
    if args.json:
        print(json.dumps(info, allow_nan=False))
    else:
        width = max(len(k) for k in info)
        for k, v in info.items():
            print(f"{k:<{width}}  {v}")
    return 0


def _cell(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v.item() if hasattr(v, "item") else v


def _num(v, spec: str) -> str:
    """``v`` in ``spec``, or ``-`` right-aligned to its width when there is none (a frame without contacts)."""
    if v is None:
        return "-".rjust(int(spec.split(".")[0]))
    return format(v, spec)


def _frames(args) -> int:
    from .._atomic import atomic_open
    from ..ensemble import open_trajectory

    traj = open_trajectory(args.file, args.contacts, args.frames, timesteps=args.timesteps, workers=args.workers,
                           **trajectory_options(args, args.file))
    t = traj.table
    rows = [{c: _cell(t[c][k]) for c in FRAME_COLUMNS} for k in range(len(traj))]
    for r in rows:  # counts are integers (NaN for a damaged frame)
        r["n_nonrattlers"] = None if r["n_nonrattlers"] is None else int(r["n_nonrattlers"])
    if args.csv:
        with atomic_open(args.csv, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(FRAME_COLUMNS)
            w.writerows([["" if r[c] is None else r[c] for c in FRAME_COLUMNS] for r in rows])
    if args.json:
        print(json.dumps(rows, allow_nan=False))
        return 0
    print(f"{'frame':>6} {'timestep':>10} {'phi':>8} {'z':>7} {'Gamma_N':>11} {'pressure':>11} {'jammed':>6} "
          f"{'residual':>9}")
    for r in rows:
        if r["error"]:
            print(f"{r['frame']:>6} {r['timestep']:>10}  {r['error']}")
            continue
        print(f"{r['frame']:>6} {r['timestep']:>10} {_num(r['phi'], '8.5f')} {_num(r['z'], '7.4f')} "
              f"{_num(r['gamma'], '11.5g')} {_num(r['pressure'], '11.5g')} {str(bool(r['jammed'])):>6} "
              f"{_num(r['residual'], '9.2e')}")
    return 0
