"""The study in one call: :func:`reproduce` (``granograph reproduce``).

Generation of every ensemble of a :class:`~granograph.study.Scale` (resumable),
the expected run time first and what is left after each ensemble, the
analysis, the figures, ``results.json`` and ``report.md``.
"""
from __future__ import annotations

import os
import sys
import time

from .._parallel import check_engine, engine
from .._progress import format_seconds
from .._provenance import library_versions
from ..analysis import analyze
from ..errors import ConvergenceError, ValidationError
from .calibration import _calibration
from .cost import FIXED_PHI_EXPONENT, JAM_EXPONENT
from .figures import draw_all
from .report import STUDY, _compare, _report, _write_results, delta_alpha_across_m
from .scales import SCALES, Scale

__all__ = ["reproduce"]


def _todo(d: str, count: int) -> int:
    """Packings of an ensemble folder still to make (files missing; a corrupt file counts as made)."""
    from ..generate.ensemble import member_path

    return sum(not os.path.exists(member_path(d, k, count)) for k in range(count))


def _pick_scale(scale, scales: dict, kind: type):
    """``(scale record, its name)`` of a name of ``scales`` or a record of type ``kind`` (named "custom")."""
    if isinstance(scale, kind):
        return scale, "custom"
    if isinstance(scale, str) and scale in scales:
        return scales[scale], scale
    raise ValidationError(f"scale must be one of {', '.join(scales)} or a {kind.__name__}, got {scale!r}")


def _say(log, progress):
    """The step logger: ``log``, or a print to stderr when ``progress``, or nothing."""
    if log is not None:
        return log
    return (lambda text: print(text, file=sys.stderr, flush=True)) if progress else (lambda text: None)


def _make_logged(job, out_dir, seed, todo, executor, progress, say, failed) -> float:
    """Make (or finish) the ensemble of ``job = (name, protocol, count, n, params)`` in ``out_dir``, saying so;
    a :class:`ConvergenceError` is recorded in ``failed[name]`` (the other packings are saved, and the
    analysis skips what is missing). Returns the seconds it took."""
    from ..generate import make_ensemble

    name, protocol, count, n, params = job
    say(f"ensemble {name}: {count} packings" + (f" ({todo} to make)" if todo < count else ""))
    t0 = time.monotonic()
    try:
        make_ensemble(protocol, count, out_dir, seed=seed, n=n, executor=executor, progress=progress, **params)
    except ConvergenceError as exc:
        failed[name] = str(exc)
        say(f"  {exc}")
    return time.monotonic() - t0


def reproduce(scale: str = "quick", out_dir="reproduce-out", *, workers: int = 1, executor=None,
              progress: bool = True, log=None) -> dict:
    """Generate, analyse, plot and tabulate the stress-ensemble study; returns the ``results.json`` object.

    Parameters
    ----------
    scale : {"quick", "paper"} or Scale
        :data:`SCALES`: ``quick`` (N = 512, a few packings per ensemble:
        a check that the pipeline holds) or ``paper`` (N = 1024 and 4096,
        enough packings for tight fits), or a :class:`Scale` of your own
        (run times on 2 cores: docs/analysis.md). The expected run time is
        printed first, from :func:`calibrate` on this machine (recorded in
        ``out_dir/calibration.json`` and reused by a resumed run on the same
        machine) and :meth:`Scale.expected_seconds`, and what is left after
        each ensemble.
    out_dir : path-like
        Output folder (see the module text); reused to resume.
    workers : int
        Processes for generation and analysis.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Generate and analyse there instead (``workers`` must stay 1), e.g. a
        dask cluster's ``client.get_executor()``; the same files and numbers.
    progress : bool
        Progress bars and step lines on stderr.
    log : callable, optional
        Receives one line of text per step (default: print to stderr when
        ``progress``).

    Returns
    -------
    dict
        ``analysis`` (the analyze object), ``comparison`` (our numbers beside
        the study's), ``delta_alpha_across_m``, ``figures``, ``parameters``,
        ``versions``, ``seconds``, ``estimate`` (``expected_seconds``, the
        ``calibration`` and whether it was ``calibration_reused``, the cost
        exponents, ``packings_to_make``, ``left_after`` each ensemble, and the
        ``seconds`` it really took).
    """
    sc, scale = _pick_scale(scale, SCALES, Scale)
    workers, executor = check_engine(workers, executor)
    say = _say(log, progress)
    out_dir = os.fspath(out_dir)
    t0 = time.monotonic()
    cal, reused = _calibration(sc, out_dir)
    jobs = sc.jobs()
    dirs = [os.path.join(out_dir, "ensembles", name) for name, *_ in jobs]
    todo = {name: _todo(d, count) for (name, _, count, _, _), d in zip(jobs, dirs)}
    expected = sc.expected_seconds(workers, cal, todo)
    width = max(1, min(workers, os.cpu_count() or 1))
    tail = expected - sum(todo[name] * sc.packing_seconds(protocol, n, cal)
                          for name, protocol, _, n, _ in jobs) / width  # the analysis, fits and figures
    estimate = {"expected_seconds": expected, "workers": workers, "calibration": cal.to_dict(),
                "calibration_reused": reused, "jam_exponent": JAM_EXPONENT, "fixed_phi_exponent": FIXED_PHI_EXPONENT,
                "packings_to_make": sum(todo.values()), "left_after": {}}
    say(f"granograph reproduce --scale {scale}: expected run time about {expected / 60:.1f} min "
        f"with {workers} worker(s) (calibrated: {cal.describe()} on this machine, "
        f"{'recorded by an earlier run' if reused else f'measured in {cal.seconds:.1f} s'}; cost ~ "
        f"N^{JAM_EXPONENT:g} jammed, N^{FIXED_PHI_EXPONENT:g} fixed phi); output in {out_dir}")
    with engine(workers, executor) as ex:  # one local pool for every ensemble and the analysis
        failed = {}
        predicted_left = expected - tail
        predicted_done = spent = 0.0
        for (name, protocol, count, n, params), d in zip(jobs, dirs):
            spent += _make_logged((name, protocol, count, n, params), d, sc.seed, todo[name], ex, progress, say,
                                  failed)
            job = todo[name] * sc.packing_seconds(protocol, n, cal) / width
            predicted_done += job
            predicted_left -= job
            # the rest as predicted, corrected by how the ensembles so far compared with their prediction
            ratio = spent / predicted_done if predicted_done >= 5.0 else 1.0
            left = max(0.0, predicted_left) * ratio + tail
            estimate["left_after"][name] = left
            say(f"  {format_seconds(time.monotonic() - t0)} elapsed, about {format_seconds(left)} left")
        say(f"analysing {len(dirs)} ensembles, m = {', '.join(map(str, sc.m))}")
        analysis = analyze(dirs, sc.m, executor=ex, progress=progress)
    analysis.write(os.path.join(out_dir, "analysis"))
    say("drawing the figures")
    figures = draw_all(analysis, os.path.join(out_dir, "figures"), progress=progress)
    comparison = _compare(analysis)
    across_m = delta_alpha_across_m(analysis)
    seconds = time.monotonic() - t0
    estimate["seconds"] = seconds
    params = {"scale": scale, "n": list(sc.n), "jam_count": sc.jam_count, "gamma_range": list(sc.gamma_range),
              "phis": list(sc.phis), "phi_count": sc.phi_count, "m": list(sc.m), "seed": sc.seed,
              "workers": workers, "potential": "soft-sphere", "failed_ensembles": failed}
    result = {"analysis": analysis.to_dict(), "study": STUDY, "comparison": comparison,
              "delta_alpha_across_m": across_m,
              "figures": {k: (v if isinstance(v, str) else [os.path.relpath(p, out_dir) for p in v])
                          for k, v in figures.items()},
              "parameters": params, "versions": library_versions(), "seconds": seconds, "estimate": estimate}
    _write_results(out_dir, result, _report(scale, analysis, comparison, across_m, figures, params, seconds))
    say(f"done in {seconds:.0f} s: {os.path.join(out_dir, 'report.md')}")
    return result
