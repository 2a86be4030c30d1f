"""``granograph plot KIND DIR -o FILE``: one figure of :func:`granograph.study.draw` from a folder."""
from __future__ import annotations


def register(sub):
    from ..study import FIGURES

    p = sub.add_parser("plot", help="draw one of the study's figures from an ensemble, analyze -o or reproduce folder")
    p.add_argument("kind", choices=FIGURES, metavar="KIND", help="one of: " + ", ".join(FIGURES))
    p.add_argument("dir", metavar="DIR", help="a folder of packings, an `analyze -o` folder, or a reproduce folder")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="the figure file (.png, .pdf, .svg)")
    p.add_argument("--workers", type=int, default=1, metavar="W", help="worker processes (default 1)")
    p.set_defaults(func=run)


def run(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..study import draw, load_analysis

    fig = draw(args.kind, load_analysis(args.dir, workers=args.workers))
    fig.savefig(args.output, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return 0
