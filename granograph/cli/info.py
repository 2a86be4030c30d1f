"""``granograph info FILE [--contacts FILE] [--format NAME] [--json]``."""
from __future__ import annotations

import json


def register(sub):
    p = sub.add_parser("info", help="summarise a packing file")
    p.add_argument("file", help="a packing file (any supported format)")
    p.add_argument("--contacts", help="a contacts/forces file to go with FILE")
    p.add_argument("--format", help="input format (default: detected from the content)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import io
    from ..summary import summarize

    obj = io.read(args.file, contacts=args.contacts, format=args.format)
    info = summarize(obj)
    if args.json:
        print(json.dumps(info, allow_nan=False))
    else:
        width = max(len(k) for k in info)
        for k, v in info.items():
            print(f"{k:<{width}}  {v}")
    return 0
