"""``granograph fne PACKING --samples K -o DIR [--seed S] [--thin T] [--burn-in B] [--gamma G] [--method M] [--json]``.

One call of :func:`granograph.fne.sample_force_network_ensemble`; each
sample is written as a CSV pair ``STEM_fneKKKK.csv`` + ``STEM_fneKKKK.contacts.csv``
(the contacts table carries the sampled forces, so ``granograph analyze DIR``
reads them, not the overlaps) and the chain's diagnostics as
``STEM_fne.json`` beside them.
"""
from __future__ import annotations

import json
import os
import sys

from ..errors import ValidationError
from ._input import add_input_arguments, read_input

#: Sweeps between the samples written (the library's default of 1 is for diagnostics on long chains).
CLI_THIN = 100


def register(sub):
    from ..fne import FNE_METHODS

    p = sub.add_parser("fne", help="force network ensemble: force sets drawn uniformly on a packing's contacts")
    p.add_argument("packing", metavar="PACKING", help="a packing file (any supported format; --contacts for forces)")
    p.add_argument("--samples", type=int, required=True, metavar="K", help="force sets to write")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the samples (created)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the chain (default 0)")
    p.add_argument("--thin", type=int, default=CLI_THIN, metavar="T",
                   help="sweeps (d steps each, d the polytope's dimension) between samples (default %(default)s)")
    p.add_argument("--burn-in", type=int, default=None, metavar="B", help="sweeps before the first sample "
                   "(default 200)")
    p.add_argument("--gamma", type=float, default=None, metavar="G",
                   help="the virial Gamma_N of the force sets (default: the packing's own)")
    p.add_argument("--method", choices=FNE_METHODS, default="coordinate",
                   help="coordinate hit-and-run (default) or isotropic hit-and-run")
    p.add_argument("--json", action="store_true", help="print the diagnostics as one JSON object on stdout")
    add_input_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from .._atomic import atomic_open
    from ..contacts import ContactNetwork, contacts
    from ..fne import sample_force_network_ensemble
    from ..io import write_csv

    stem = os.path.splitext(os.path.basename(args.packing))[0]
    if os.path.isdir(args.output):
        # samples of an earlier run would be analysed with these ones
        old = sorted(n for n in os.listdir(args.output) if n.startswith(f"{stem}_fne"))
        if old:
            raise ValidationError(f"{args.output} already holds force sets of {stem} ({old[0]}, ...): remove them "
                                  "or choose another folder")
    obj = read_input(args, args.packing)
    net = obj if isinstance(obj, ContactNetwork) else contacts(obj)
    res = sample_force_network_ensemble(net, args.samples, gamma=args.gamma, rng=args.seed, thin=args.thin,
                                        burn_in=args.burn_in, method=args.method)
    os.makedirs(args.output, exist_ok=True)
    for k in range(len(res)):
        write_csv(res.network(k), os.path.join(args.output, f"{stem}_fne{k:04d}.csv"))
    diag = {"packing": os.path.abspath(args.packing), **res.diagnostics()}
    path = os.path.join(args.output, f"{stem}_fne.json")
    with atomic_open(path, "w") as fh:
        json.dump(diag, fh, indent=1, allow_nan=False)
    if args.json:
        print(json.dumps(diag, allow_nan=False))
    else:
        ess = "n/a" if diag["min_ess"] is None else f"{diag['min_ess']:.3g}"
        print(f"{len(res)} force sets in {args.output} (dimension {diag['dimension']}, min ESS {ess}, "
              f"{1e6 * diag['seconds_per_step']:.3g} us per step); diagnostics in {path}", file=sys.stderr)
    return 0
