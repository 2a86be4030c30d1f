"""``granograph convert IN [--contacts FILE] OUT``."""
from __future__ import annotations


def register(sub):
    p = sub.add_parser("convert", help="convert a packing between file formats")
    p.add_argument("input", help="input file")
    p.add_argument("output", help="output file; format from --to or the extension")
    p.add_argument("--contacts", help="a contacts/forces file to go with the input")
    p.add_argument("--format", help="input format (default: detected)")
    p.add_argument("--to", dest="to_format", help="output format (default: from the extension)")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import io

    obj = io.read(args.input, contacts=args.contacts, format=args.format)
    io.write(obj, args.output, format=args.to_format)
    return 0
