"""``granograph generate {fixed-phi,jam} ...`` (filled in by the generator work)."""
from __future__ import annotations


def register(sub):
    p = sub.add_parser("generate", help="generate packings")
    gsub = p.add_subparsers(dest="protocol", metavar="PROTOCOL")
    gsub.required = True
