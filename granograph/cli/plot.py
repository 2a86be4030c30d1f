"""``granograph plot KIND DIR -o FILE``: one figure of :func:`granograph.study.draw` from a folder, and
``granograph plot RUN --kind trajectory [-o FILE] [--x phi|timestep]``: z, Gamma_N and pressure along a
trajectory (:func:`granograph.plot.trajectory_overview`); written without a pyplot figure, atomically."""
from __future__ import annotations

import os

TRAJECTORY = "trajectory"


def register(sub):
    from ..study import FIGURES

    p = sub.add_parser("plot", help="draw one of the study's figures from an ensemble, analyze -o or reproduce "
                                    "folder, or a run at a glance (--kind trajectory)")
    p.add_argument("target", nargs="+", metavar="KIND DIR | FILE",
                   help="a figure kind (" + ", ".join(FIGURES) + ") and a folder of packings, an `analyze -o` "
                        "folder or a reproduce folder; or with --kind, the folder (or trajectory file) alone")
    p.add_argument("--kind", choices=FIGURES + (TRAJECTORY,), metavar="KIND",
                   help=f"the figure: {', '.join(FIGURES + (TRAJECTORY,))} ({TRAJECTORY}: a trajectory file)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="the figure file (.png, .pdf, .svg); with --kind trajectory default NAME.trajectory.png "
                        "in the current folder")
    p.add_argument("--x", choices=("phi", "timestep"), default="phi",
                   help="trajectory: the horizontal axis (default phi)")
    p.add_argument("--workers", type=int, default=1, metavar="W", help="worker processes (default 1)")
    from ._input import TRAJECTORY_FLAGS, add_frame_arguments, add_input_arguments

    add_input_arguments(p, only=TRAJECTORY_FLAGS)
    add_frame_arguments(p, with_damage=False)
    p.set_defaults(func=run, figures=True)


def run(args) -> int:
    from ..errors import ValidationError
    from ..study import FIGURES, load_analysis, save_figure

    if args.kind is None:
        if len(args.target) != 2 or args.target[0] not in FIGURES:
            raise ValidationError(f"give KIND DIR (KIND one of {', '.join(FIGURES)}) or --kind KIND with one path")
        kind, path = args.target
    else:
        if len(args.target) != 1:
            raise ValidationError("with --kind give one folder or file")
        kind, path = args.kind, args.target[0]
    if kind == TRAJECTORY:
        return _trajectory(args, path)
    if args.output is None:
        raise ValidationError("-o FILE is needed: where the figure goes")
    save_figure(kind, load_analysis(path, workers=args.workers), args.output)
    return 0


def _trajectory(args, path) -> int:
    from ..ensemble import open_trajectory
    from ..plot import trajectory_overview
    from ..study import save_drawn
    from ._input import trajectory_options

    traj = open_trajectory(path, args.contacts, args.frames, timesteps=args.timesteps, workers=args.workers,
                           **trajectory_options(args, path))
    out = args.output or f"{os.path.basename(path)}.{TRAJECTORY}.png"
    save_drawn(lambda fig: trajectory_overview(traj, fig.subplots(2, 2).ravel().tolist(), x=args.x), out,
               figsize=(8.0, 6.4))
    return 0
