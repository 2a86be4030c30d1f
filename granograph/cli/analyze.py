"""``granograph analyze DIR [DIR ...] --m 8 24 128 [--json] [-o OUT] [--workers W] [--method grow|disjoint]
[--boundary half|full|drop]``: one call of :func:`granograph.analyze`."""
from __future__ import annotations

import json
import sys

from ..analysis import DEFAULT_M, X_NOTE
from ..clusters import BOUNDARY_RULES
from ..ensemble import SAMPLE_METHODS


def register(sub):
    p = sub.add_parser("analyze", help="stress-ensemble statistics of packing folders: a(<z>), alpha(Gamma_N)")
    p.add_argument("dirs", nargs="+", metavar="DIR", help="folders of packing files (or single files)")
    p.add_argument("--m", type=int, nargs="+", default=list(DEFAULT_M), metavar="M",
                   help="cluster sizes (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="also write results.json and CSV tables (packings, alphas, pairs, histograms) into OUT")
    p.add_argument("--workers", type=int, default=1, metavar="W", help="worker processes (default 1)")
    p.add_argument("--method", choices=SAMPLE_METHODS, default="grow",
                   help="clusters from every seed (grow, default) or a disjoint partition")
    p.add_argument("--boundary", choices=BOUNDARY_RULES, default="half",
                   help="how contacts crossing a cluster boundary count in Gamma_m (default half)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def _pm(value, err, fmt="{:.4g}"):
    if value is None:
        return "-"
    return fmt.format(value) + ("" if err is None else " ± " + fmt.format(err))


def format_table(result: dict) -> str:
    """The text table of ``analyze`` from its JSON object."""
    head = ["group", "m", "packings", "phi", "<z>", "a", "gof", "b", "C"]
    rows = []
    for g in result["groups"]:
        phi = g["phi"]
        phi = f"{phi[0]:.4g}-{phi[1]:.4g}" if isinstance(phi, list) else _pm(phi, None)
        rows.append([g["group"], str(g["m"]), str(g["n_packings"]), phi, _pm(g["z"], None),
                     _pm(g["a"], g["a_err"]), _pm(g["gof"], None, "{:.3g}"), _pm(g.get("b"), g.get("b_err")),
                     _pm(g.get("C"), g.get("C_err"))])
    width = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, width)).rstrip() for r in [head] + rows]
    p = result["packings"]
    reasons = ", ".join(f"{k}: {v}" for k, v in p["reasons"].items())
    lines.append(f"packings: {p['used']} used, {p['skipped']} skipped" + (f" ({reasons})" if reasons else ""))
    lines.append(X_NOTE + "; a: P_m(x) ~ x^(m a) exp(-a x); b, C: alpha = C + b N'/Gamma_N")
    return "\n".join(lines)


def run(args) -> int:
    from ..analysis import analyze

    res = analyze(args.dirs, args.m, method=args.method, boundary=args.boundary, workers=args.workers,
                  progress=not args.quiet)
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
