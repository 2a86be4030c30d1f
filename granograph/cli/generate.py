"""``granograph generate {fixed-phi,jam,frictional} ...``: one packing (``-o FILE``) or an ensemble (``--count K --out-dir DIR``).

Each form is one library call: :func:`granograph.fixed_phi`,
:func:`granograph.jam`, :func:`granograph.frictional_fixed_phi` /
:func:`granograph.frictional_jam` (``frictional --phi`` / ``--target-pressure``)
or :func:`granograph.make_ensemble`. An ensemble of
``jam`` may span targets: ``--target-gamma LO:HI --count K`` jams packing k at
``LO (HI/LO)^(k/(K-1))``. An ensemble runs on ``--workers W`` local
processes, on a running dask cluster (``--scheduler ADDRESS``) or on a dask
``LocalCluster`` started for the run (``--dask-local N``), with the same files.
"""
from __future__ import annotations

import sys

from ..generate.settings import MAX_RESTARTS, NUMBERINGS
from ..potentials import DEFAULT_POTENTIAL, POTENTIALS
from ._engine import add_engine_arguments, engine, engine_flags


def _output(p):
    """--n, --seed and the output group (one file or an ensemble, its engine, --numbering)."""
    p.add_argument("--n", type=int, required=True, help="number of grains")
    p.add_argument("--seed", type=int, help="random seed (one packing: default fresh entropy, recorded in the file; "
                                            "an ensemble needs it)")
    out = p.add_argument_group("output (one of)")
    out.add_argument("-o", "--output", metavar="FILE", help="write one packing to FILE (.npz)")
    out.add_argument("--count", type=int, metavar="K", help="make an ensemble of K packings (needs --out-dir)")
    out.add_argument("--out-dir", metavar="DIR", help="ensemble folder: DIR/packing-00000.npz ...; rerun to resume")
    add_engine_arguments(out, workers_default=1)
    out.add_argument("--quiet", action="store_true", help="no progress bar or summary line")
    out.add_argument("--numbering", default=NUMBERINGS[0], choices=NUMBERINGS,
                     help="grain order of the result: along a Hilbert curve (default; faster graph chain at "
                          "large N) or as drawn (small grains first, like the LAMMPS peer scripts)")


def _common(p):
    _output(p)
    g = p.add_argument_group("system")
    g.add_argument("--potential", default=DEFAULT_POTENTIAL, choices=tuple(POTENTIALS),
                   help=f"pair potential (default {DEFAULT_POTENTIAL})")
    g.add_argument("--size-ratio", type=float, default=1.4, help="large over small diameter (default 1.4)")
    g.add_argument("--fraction-small", type=float, default=0.5, help="number fraction of small grains (default 0.5)")
    g.add_argument("--aspect", type=float, default=1.0, help="box aspect ratio lx/ly (default 1)")
    m = p.add_argument_group("minimizer")
    m.add_argument("--tol", type=float, default=1e-12,
                   help="relative force residual max|F_i| / mean contact force (default 1e-12)")
    m.add_argument("--atol", type=float, help="absolute force floor (default: round-off level, 8 eps max(L) k)")
    m.add_argument("--max-steps", type=int, default=1_000_000, help="FIRE step limit per minimization (default 1e6)")
    m.add_argument("--stall-steps", type=int, default=50_000,
                   help="stop when max|F| has not improved for this many steps (default 5e4)")
    m.add_argument("--skin", type=float, default=0.3, help="Verlet skin (default 0.3)")


def register(sub):
    p = sub.add_parser("generate", help="generate packings (fixed phi, or jammed at a target Gamma_N / pressure)")
    gsub = p.add_subparsers(dest="protocol", metavar="PROTOCOL", parser_class=type(p))
    gsub.required = True
    f = gsub.add_parser("fixed-phi", help="random start at packing fraction phi, then FIRE minimization")
    f.add_argument("--phi", type=float, required=True, help="packing fraction")
    _common(f)
    f.set_defaults(func=run)
    j = gsub.add_parser("jam", help="compress/decompress and re-minimize until jammed at a target")
    t = j.add_mutually_exclusive_group(required=True)
    t.add_argument("--target-gamma", metavar="G|LO:HI",
                   help="target internal virial Gamma_N; with --count, LO:HI spans the ensemble log-spaced")
    t.add_argument("--target-pressure", metavar="P|LO:HI",
                   help="target pressure Gamma_N / (2 lx ly); with --count, LO:HI spans the ensemble log-spaced")
    j.add_argument("--window", type=float, default=0.1, help="relative half-width of the target window (default 0.1)")
    j.add_argument("--phi-start", type=float, default=0.86, help="packing fraction of the random start (default 0.86)")
    j.add_argument("--max-iterations", type=int, default=60,
                   help="re-minimizations one configuration may use before jam restarts from a fresh one (default 60)")
    j.add_argument("--max-restarts", type=int, default=MAX_RESTARTS,
                   help="fresh configurations jam may restart from when one cannot reach the window "
                        f"(default {MAX_RESTARTS})")
    _common(j)
    j.set_defaults(func=run)
    _register_frictional(gsub)


def _register_frictional(gsub):
    fr = gsub.add_parser("frictional", help="static frictional packing (damped granular dynamics) at a packing "
                                            "fraction or a target pressure")
    t = fr.add_mutually_exclusive_group(required=True)
    t.add_argument("--phi", type=float, help="packing fraction (frictional_fixed_phi)")
    t.add_argument("--target-pressure", metavar="P|LO:HI",
                   help="target pressure (frictional_jam); with --count, LO:HI spans the ensemble log-spaced")
    fr.add_argument("--mu", type=float, required=True, help="friction coefficient")
    _output(fr)
    g = fr.add_argument_group("system")
    g.add_argument("--size-ratio", type=float, default=1.4, help="large over small diameter (default 1.4)")
    g.add_argument("--fraction-small", type=float, default=0.5, help="number fraction of small grains (default 0.5)")
    g.add_argument("--aspect", type=float, default=1.0, help="box aspect ratio lx/ly (default 1)")
    law = fr.add_argument_group("contact law (LAMMPS pair_style granular hooke / linear_history; kn = 1)")
    law.add_argument("--kt", type=float, default=0.5, help="tangential stiffness (default 0.5)")
    law.add_argument("--eta-n", type=float, default=0.5, help="normal damping per effective mass (default 0.5)")
    law.add_argument("--x-gamma-t", type=float, default=1.0, help="tangential over normal damping (default 1)")
    d = fr.add_argument_group("protocol")
    d.add_argument("--dt", type=float, default=0.05, help="time step (default 0.05)")
    d.add_argument("--phi-start", type=float, default=0.80, help="packing fraction of the random start (default 0.80)")
    d.add_argument("--frictionless-steps", type=int, default=20_000,
                   help="steps of damped frictionless dynamics from the random start, before friction is on "
                        "(LAMMPS's stage A; default 20000)")
    d.add_argument("--compress-steps", type=int, default=200_000,
                   help="steps of the constant-rate compression (default 200000)")
    d.add_argument("--tail-stages", type=int, default=20, help="stages of the decelerating tail (default 20)")
    d.add_argument("--tol", type=float, default=1e-11,
                   help="relative static residual of forces and torques / radius (default 1e-11)")
    d.add_argument("--max-relax-steps", type=int, default=4_000_000,
                   help="step limit of the relaxation at fixed box (default 4e6)")
    d.add_argument("--atol", type=float, default=None,
                   help="absolute floor of the static residuals (default: the float64 floor 8 eps max(L) kn, "
                        "which decides near jamming)")
    d.add_argument("--window", type=float, default=0.1,
                   help="relative half-width of the pressure window (--target-pressure; default 0.1)")
    d.add_argument("--max-iterations", type=int, default=30,
                   help="relaxed states the pressure search may make (--target-pressure; default 30)")
    fr.set_defaults(func=run_frictional)


def _frictional_params(args):
    """``(protocol, params)`` of ``granograph generate frictional``."""
    from ..errors import ValidationError

    params = {"n": args.n, "mu": args.mu, "size_ratio": args.size_ratio, "fraction_small": args.fraction_small,
              "aspect": args.aspect, "kt": args.kt, "eta_n": args.eta_n, "x_gamma_t": args.x_gamma_t,
              "dt": args.dt, "phi_start": args.phi_start, "frictionless_steps": args.frictionless_steps,
              "compress_steps": args.compress_steps,
              "tail_stages": args.tail_stages, "tol": args.tol, "max_relax_steps": args.max_relax_steps,
              "numbering": args.numbering, **({} if args.atol is None else {"atol": args.atol})}
    if args.phi is not None:
        if args.window != 0.1 or args.max_iterations != 30:
            raise ValidationError("--window and --max-iterations go with --target-pressure")
        return "frictional-fixed-phi", {**params, "phi": args.phi}
    return "frictional-jam", {**params, "target_pressure": _target(args.target_pressure, "--target-pressure"),
                              "window": args.window, "max_iterations": args.max_iterations}


def run_frictional(args) -> int:
    """``granograph generate frictional``: :func:`granograph.frictional_fixed_phi` or
    :func:`granograph.frictional_jam`, one packing or an ensemble."""
    from ..generate import frictional_fixed_phi, frictional_jam

    protocol, params = _frictional_params(args)
    if args.count is not None:
        return _ensemble(args, protocol, params)
    _one_packing_checks(args, params)
    make = frictional_fixed_phi if protocol == "frictional-fixed-phi" else frictional_jam
    pk = _saved(make(rng=args.seed, **params), args.output)
    if not args.quiet:
        m = pk.metadata
        print(f"{args.output}: n={pk.n} phi={pk.phi:.6g} mu={m['mu']:g} status={m['status']} "
              f"steps={m['steps']} pressure={m['pressure']:.6g} z={m['z']:.4g} n_mobilised={m['n_mobilised']} "
              f"jammed={m['jammed']} residual={m['residual']:.3g} torque_residual={m['torque_residual']:.3g} "
              f"seed={m['seed']}")
    return 0


def _one_packing_checks(args, params) -> None:
    """ValidationError for flags that do not go with one packing (``-o FILE``)."""
    from ..errors import ValidationError

    if args.output is None:
        raise ValidationError("give -o FILE for one packing, or --count K --out-dir DIR for an ensemble")
    if args.out_dir is not None or engine_flags(args):
        raise ValidationError(f"{', '.join((['--out-dir'] if args.out_dir else []) + engine_flags(args))} "
                              "go with --count")
    ranged = [k for k in ("target_gamma", "target_pressure") if isinstance(params.get(k), tuple)]
    if ranged:
        option = "--" + ranged[0].replace("_", "-")
        raise ValidationError(f"a {option} range LO:HI makes an ensemble: give --count K --out-dir DIR, "
                              "not -o FILE")


def _saved(pk, path):
    try:
        pk.save(path)
    except OSError as exc:  # name the file asked for, not the temporary one
        raise OSError(exc.errno, exc.strerror, path) from None
    return pk


def _ensemble(args, protocol: str, params: dict) -> int:
    """``--count K --out-dir DIR``: :func:`granograph.make_ensemble` on the engine of the flags."""
    from ..errors import ValidationError
    from ..generate import make_ensemble

    if args.output is not None:
        raise ValidationError("-o is for one packing; an ensemble (--count) writes into --out-dir")
    if args.out_dir is None:
        raise ValidationError("--count needs --out-dir DIR")
    if args.seed is None:
        raise ValidationError("--count needs --seed (packing k's seed derives from it, so a rerun can resume)")
    with engine(args, workers_default=1) as how:
        paths = make_ensemble(protocol, args.count, args.out_dir, args.seed, progress=not args.quiet, **how, **params)
    if not args.quiet:
        print(f"{len(paths)} packings in {args.out_dir}", file=sys.stderr)
    return 0


def _target(text, option):
    """``--target-gamma`` / ``--target-pressure`` text: None, a float, or a ``(lo, hi)`` range ``LO:HI``."""
    from ..errors import ValidationError
    from ..generate.ensemble import target_range

    if text is None:
        return None
    try:
        numbers = [float(part) for part in text.split(":")]
    except ValueError:
        numbers = []
    if len(numbers) not in (1, 2):
        raise ValidationError(f"{option} must be a number or a range LO:HI of two numbers, got {text!r}")
    return numbers[0] if len(numbers) == 1 else target_range(numbers, option)


def _params(args) -> dict:
    params = {"n": args.n, "potential": args.potential, "size_ratio": args.size_ratio,
              "fraction_small": args.fraction_small, "aspect": args.aspect, "tol": args.tol, "atol": args.atol,
              "max_steps": args.max_steps, "stall_steps": args.stall_steps, "skin": args.skin,
              "numbering": args.numbering}
    if args.protocol == "fixed-phi":
        params["phi"] = args.phi
    else:
        params.update(target_gamma=_target(args.target_gamma, "--target-gamma"),
                      target_pressure=_target(args.target_pressure, "--target-pressure"), window=args.window,
                      phi_start=args.phi_start, max_iterations=args.max_iterations,
                      max_restarts=args.max_restarts)
    return params


def run(args) -> int:
    from ..generate import fixed_phi, jam

    params = _params(args)
    if args.count is not None:
        return _ensemble(args, args.protocol, params)
    _one_packing_checks(args, params)
    make = fixed_phi if args.protocol == "fixed-phi" else jam
    pk = _saved(make(rng=args.seed, **params), args.output)
    if not args.quiet:
        m = pk.metadata
        print(f"{args.output}: n={pk.n} phi={pk.phi:.6g} status={m['status']} steps={m['steps']} "
              f"gamma={m['gamma']:.6g} residual={m['residual']:.3g} seed={m['seed']}")
    return 0
