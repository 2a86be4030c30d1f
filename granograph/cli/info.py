"""``granograph info FILE [--contacts FILE] [--format NAME] [--json]`` (and the input flags of ``_input``)."""
from __future__ import annotations

import json

from ._input import add_input_arguments, read_input


def register(sub):
    p = sub.add_parser("info", help="summarise a packing file")
    p.add_argument("file", help="a packing file (any supported format)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    add_input_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..summary import summarize

    info = summarize(read_input(args, args.file))
    if args.json:
        print(json.dumps(info, allow_nan=False))
    else:
        width = max(len(k) for k in info)
        for k, v in info.items():
            print(f"{k:<{width}}  {v}")
    return 0
