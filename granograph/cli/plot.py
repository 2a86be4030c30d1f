"""``granograph plot KIND DIR -o FILE``: one figure of :func:`granograph.study.draw` from a folder,
written by :func:`granograph.study.save_figure` (no pyplot figure; the file replaced atomically)."""
from __future__ import annotations


def register(sub):
    from ..study import FIGURES

    p = sub.add_parser("plot", help="draw one of the study's figures from an ensemble, analyze -o or reproduce folder")
    p.add_argument("kind", choices=FIGURES, metavar="KIND", help="one of: " + ", ".join(FIGURES))
    p.add_argument("dir", metavar="DIR", help="a folder of packings, an `analyze -o` folder, or a reproduce folder")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="the figure file (.png, .pdf, .svg)")
    p.add_argument("--workers", type=int, default=1, metavar="W", help="worker processes (default 1)")
    p.set_defaults(func=run, figures=True)


def run(args) -> int:
    from ..study import load_analysis, save_figure

    save_figure(args.kind, load_analysis(args.dir, workers=args.workers), args.output)
    return 0
