"""The stress-ensemble study with friction in one call: :func:`reproduce_friction`
(``granograph reproduce --friction``).

Layout of the output folder::

    OUT/ensembles/fric-mu0.5-N1024/packing-00000.npz ...   frictional_jam, target pressure log-spaced
    OUT/analysis/{results.json, packings.csv, ...}          granograph.analyze over every ensemble
    OUT/figures/{friction_jamming, friction_alpha, friction_collapse, friction_a_m}.{png, pdf}
    OUT/results.json, OUT/report.md

Generation is resumable (a rerun makes only the packings still missing) and the same for any number of
workers. A packing whose search or relaxation did not converge is kept with its status (the generator runs
with ``strict=False``), counted in the report and left out of the fits.
"""
from __future__ import annotations

import os
import time

from .._parallel import check_engine, engine
from .._progress import format_seconds
from .._provenance import library_versions
from ..analysis import analyze
from .friction_figures import draw_friction_figures
from .friction_report import _friction_report, friction_rows, jamming_points
from .friction_scales import FRICTION_SCALES, FrictionScale
from .report import _write_results, delta_alpha_across_m
from .run import _make_logged, _pick_scale, _say, _todo

__all__ = ["reproduce_friction"]


def reproduce_friction(scale: str = "quick", out_dir="reproduce-friction-out", *, workers: int = 1, executor=None,
                       progress: bool = True, log=None) -> dict:
    """Generate, analyse, plot and report the stress-ensemble study with friction; returns ``results.json``.

    Ensembles of :func:`granograph.frictional_jam` at each friction coefficient of the scale (mu = 0, the
    frictionless reference with the same law and protocol, and 0.1, 0.5, 1.0) over target pressures near
    jamming, analysed together by :func:`granograph.analyze` (the frictional rattler and jamming rules,
    Sigma_m from the full contact forces, alpha(Gamma_N), a, the deviatoric statistics; one group per mu), the
    jamming point of each mu extrapolated to P -> 0, the figures and ``report.md`` (docs/friction.md).

    Parameters
    ----------
    scale : {"quick", "medium", "paper"} or FrictionScale
        :data:`FRICTION_SCALES`: ``quick`` (N = 256, 8 packings per mu: a few minutes), ``medium`` (N = 512,
        24 per mu), ``paper`` (N = 1024, 32 per mu), or a :class:`FrictionScale` of your own (run times:
        docs/friction.md).
    out_dir : path-like
        Output folder; reused to resume.
    workers : int
        Processes for generation and analysis.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Generate and analyse there instead (``workers`` must stay 1).
    progress : bool
        Progress bars and step lines on stderr.
    log : callable, optional
        Receives one line of text per step (default: print to stderr when ``progress``).

    Returns
    -------
    dict
        ``analysis`` (the analyze object), ``jamming`` (:func:`jamming_points`), ``statistics``
        (:func:`friction_rows`), ``delta_alpha_across_m``, ``figures``, ``parameters``, ``versions``,
        ``seconds``, ``generation`` (per ensemble: packings made now and seconds).
    """
    sc, scale = _pick_scale(scale, FRICTION_SCALES, FrictionScale)
    workers, executor = check_engine(workers, executor)
    say = _say(log, progress)
    out_dir = os.fspath(out_dir)
    t0 = time.monotonic()
    jobs = sc.jobs()
    dirs = [os.path.join(out_dir, "ensembles", name) for name, *_ in jobs]
    todo = {name: _todo(d, count) for (name, _, count, _, _), d in zip(jobs, dirs)}
    say(f"granograph reproduce --friction --scale {scale}: {sum(todo.values())} packings to make in "
        f"{len(jobs)} ensembles (mu = {', '.join(f'{mu:g}' for mu in sc.mus)}; N = "
        f"{', '.join(map(str, sc.n))}; target pressure {sc.pressure_range[0]:g}..{sc.pressure_range[1]:g}); "
        f"output in {out_dir}")
    generation = {}
    failed = {}
    with engine(workers, executor) as ex:
        made = 0.0  # packings made so far, weighted by N^1.5 (the cost of a frictional packing grows about so)
        spent = 0.0
        left_weight = sum(todo[name] * n ** 1.5 for name, _, _, n, _ in jobs)
        for job, d in zip(jobs, dirs):
            name, n = job[0], job[3]
            dt = _make_logged(job, d, sc.seed, todo[name], ex, progress, say, failed)
            generation[name] = {"made": todo[name], "seconds": dt}
            spent += dt
            made += todo[name] * n ** 1.5
            left_weight -= todo[name] * n ** 1.5
            if made > 0:
                say(f"  {format_seconds(time.monotonic() - t0)} elapsed, about "
                    f"{format_seconds(spent / made * left_weight)} of generation left")
        say(f"analysing {len(dirs)} ensembles, m = {', '.join(map(str, sc.m))}")
        analysis = analyze(dirs, sc.m, executor=ex, progress=progress)
    analysis.write(os.path.join(out_dir, "analysis"))
    say("drawing the figures")
    figures = draw_friction_figures(analysis, os.path.join(out_dir, "figures"))
    points = jamming_points(analysis)
    rows = friction_rows(analysis)
    across_m = delta_alpha_across_m(analysis)
    seconds = time.monotonic() - t0
    params = {"scale": scale, "n": list(sc.n), "mus": list(sc.mus), "count": sc.count,
              "pressure_range": list(sc.pressure_range), "m": list(sc.m), "seed": sc.seed,
              "compress_steps": sc.compress_steps, "tail_stages": sc.tail_stages,
              "frictionless_steps": sc.frictionless_steps, "workers": workers, "failed_ensembles": failed}
    result = {"analysis": analysis.to_dict(), "jamming": points, "statistics": rows,
              "delta_alpha_across_m": across_m,
              "figures": {k: (v if isinstance(v, str) else [os.path.relpath(p, out_dir) for p in v])
                          for k, v in figures.items()},
              "parameters": params, "versions": library_versions(), "seconds": seconds, "generation": generation}
    _write_results(out_dir, result, _friction_report(scale, points, rows, across_m, analysis, figures, params,
                                                     seconds))
    say(f"done in {seconds:.0f} s: {os.path.join(out_dir, 'report.md')}")
    return result
