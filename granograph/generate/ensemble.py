"""Many packings of one protocol, one file each, resumable: :func:`make_ensemble`.

Packing ``k`` of an ensemble with seed ``s`` is made from the integer seed
:func:`member_seed` ``(s, k)`` (a :class:`numpy.random.SeedSequence` of
``[s, k]``), so the files do not depend on the number of workers or on the
order in which they finish, and each packing can be made again alone with
``fixed_phi(..., rng=pk.metadata["seed"])``.

An ensemble of :func:`jam` may span a range of targets: with
``target_gamma=(lo, hi)`` (or ``target_pressure``) packing ``k`` of ``K`` is
jammed at the log-spaced target :func:`member_target` ``(lo, hi, k, K)``.

Every file is written atomically (:meth:`Packing.save`: temporary file, then
rename), so a killed run loses only the packings in flight; running the same
call again skips the files that load and carry the same ensemble record, and
redoes missing or unreadable ones.
"""
from __future__ import annotations

import inspect
import json
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context

import numpy as np

from ..errors import ConvergenceError, FormatError, GranographError, ValidationError
from ..packing import Packing
from .._progress import Progress
from .minimize import FireParams
from .protocols import _positive_number, fixed_phi, jam

__all__ = ["make_ensemble", "member_seed", "member_path", "member_target", "target_range", "PROTOCOLS",
           "RANGE_PARAMS"]

#: Protocol names of the CLI and of :func:`make_ensemble`, mapped to the library function.
PROTOCOLS = {"fixed-phi": fixed_phi, "jam": jam}
#: Protocol parameters that :func:`make_ensemble` takes as a ``(lo, hi)`` range of log-spaced member targets.
RANGE_PARAMS = ("target_gamma", "target_pressure")


def member_seed(seed: int, index: int) -> int:
    """The integer seed of packing ``index`` of an ensemble with seed ``seed``.

    Two 32-bit words of ``numpy.random.SeedSequence([seed, index])`` joined
    into one non-negative 64-bit integer.

    Examples
    --------
    >>> member_seed(1, 0) == member_seed(1, 0) != member_seed(1, 1)
    True
    """
    words = np.random.SeedSequence([int(seed), int(index)]).generate_state(2, np.uint32)
    return int(words[0]) | (int(words[1]) << 32)


def target_range(value, name: str = "target") -> tuple[float, float]:
    """``value`` as a range ``(lo, hi)`` of floats with ``0 < lo <= hi``, both finite.

    Raises
    ------
    ValidationError
        Naming ``name``: not two numbers, not finite, ``lo <= 0`` or ``lo > hi``.

    Examples
    --------
    >>> target_range([1e-5, 1e-2], "target_gamma")
    (1e-05, 0.01)
    """
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ValidationError(f"{name} range must be two numbers (lo, hi), got {value!r}") from None
    lo, hi = _positive_number(f"{name} range lo", lo), _positive_number(f"{name} range hi", hi)
    if lo > hi:
        raise ValidationError(f"{name} range needs lo <= hi, got lo = {lo!r} > hi = {hi!r}")
    return lo, hi


def member_target(lo: float, hi: float, index: int, count: int) -> float:
    """Target of packing ``index`` of ``count`` in a range: log-spaced from ``lo`` to ``hi``.

    ``target_k = lo (hi / lo)^(k / (K - 1))``, and ``lo`` when ``K = 1``.

    Examples
    --------
    >>> [round(member_target(1e-4, 1e-2, k, 3), 12) for k in range(3)]
    [0.0001, 0.001, 0.01]
    """
    lo, hi, index, count = float(lo), float(hi), int(index), int(count)
    if count == 1:
        return lo
    return lo * (hi / lo) ** (index / (count - 1))


def _ranged(params: dict):
    """``(name, lo, hi)`` of the one parameter of :data:`RANGE_PARAMS` given as a range, or None."""
    found = [name for name in RANGE_PARAMS
             if isinstance(params.get(name), (list, tuple, np.ndarray))]
    if len(found) > 1:
        raise ValidationError(f"only one of {', '.join(found)} can be a range")
    if not found:
        return None
    name = found[0]
    return (name, *target_range(params[name], name))


def member_path(out_dir, index: int, count: int, prefix: str = "packing") -> str:
    """File of packing ``index``: ``out_dir/prefix-00042.npz`` (at least 5 digits)."""
    width = max(5, len(str(max(int(count) - 1, 0))))
    return os.path.join(os.fspath(out_dir), f"{prefix}-{index:0{width}d}.npz")


def _json_params(params: dict) -> dict:
    def default(o):
        if isinstance(o, FireParams):
            return o.to_dict()
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        raise ValidationError(f"ensemble parameter {o!r} ({type(o).__name__}) cannot be recorded; "
                              "pass numbers, strings or FireParams")
    return json.loads(json.dumps(params, default=default, allow_nan=True))


def _with_defaults(protocol, params) -> dict:
    """``params`` with the protocol's defaults filled in (so equal ensembles have equal records)."""
    sig = inspect.signature(PROTOCOLS[protocol])
    try:
        bound = sig.bind_partial(**params)
    except TypeError as exc:
        raise ValidationError(f"bad parameters for protocol {protocol!r}: {exc}") from None
    bound.apply_defaults()
    out = dict(bound.arguments)
    out.pop("rng", None)
    return out


def _make_one(protocol, params, seed, index, path, record):
    """Make and save one member (runs in a worker). Returns ``(index, kind, message)``.

    ``kind`` is None on success, ``"invalid"`` for a ValidationError (the same
    for every member: the parent stops), ``"failed"`` for other granograph
    errors (this member only).
    """
    try:
        pk = PROTOCOLS[protocol](rng=member_seed(seed, index), **params)
        pk = pk.replace(metadata={"ensemble": record})
        pk.save(path)
    except ValidationError as exc:
        return index, "invalid", str(exc)
    except GranographError as exc:
        return index, "failed", str(exc)
    return index, None, ""


def _finished(path, record) -> bool:
    """Whether ``path`` holds a member with this record (unreadable files are redone)."""
    if not os.path.exists(path):
        return False
    try:
        pk = Packing.load(path)
    except FormatError:
        return False
    have = pk.metadata_dict().get("ensemble")
    if have != record:
        raise ValidationError(
            f"{path} holds a packing of another ensemble (its record {have!r}, wanted {record!r}); "
            "use another out_dir or the same parameters")
    return True


def make_ensemble(protocol: str, count: int, out_dir, seed: int, *, workers: int = 1, progress: bool = False,
                  prefix: str = "packing", **params) -> list[str]:
    """Make (or finish) an ensemble of ``count`` packings, one ``.npz`` file each.

    Parameters
    ----------
    protocol : {"fixed-phi", "jam"}
        :func:`granograph.fixed_phi` or :func:`granograph.jam`.
    count : int
        Number of packings, > 0.
    out_dir : path
        Folder of the files (created if missing); packing ``k`` goes to
        :func:`member_path` ``(out_dir, k, count, prefix)``.
    seed : int
        Ensemble seed, >= 0; packing ``k`` uses :func:`member_seed` ``(seed, k)``.
    workers : int
        Processes (``concurrent.futures.ProcessPoolExecutor``, spawn start
        method); 1 runs in this process. The files do not depend on it. A
        script that uses ``workers > 1`` needs the usual
        ``if __name__ == "__main__":`` guard of the spawn start method.
    progress : bool
        Show done/total and the rate on stderr (tqdm if installed).
    prefix : str
        File name prefix.
    **params
        Keyword arguments of the protocol function (``n``, ``phi`` or
        ``target_gamma`` ..., ``potential``, ``tol`` ...), the same for every
        packing, except that ``target_gamma`` or ``target_pressure`` of
        ``"jam"`` may be a range ``(lo, hi)``, ``0 < lo <= hi``: packing ``k``
        is then jammed at :func:`member_target` ``(lo, hi, k, count)``,
        ``lo (hi / lo)^(k / (count - 1))``. Recorded with the protocol's
        defaults filled in (a range as the list ``[lo, hi]``), together with
        ``protocol``, ``seed`` and the index, in each file's
        ``metadata["ensemble"]``, plus, for a range, the member's own target
        as ``"target": {"name": "target_gamma", "value": target_k}`` (the
        packing's ``protocol_params`` hold the same number, as :func:`jam`
        records it). A rerun resumes only files with the same record
        (whether the call came from the library or the CLI).

    Returns
    -------
    list of str
        The ``count`` file paths, in index order.

    Raises
    ------
    ValidationError
        Bad parameters (before or while making the first packings), or a file
        in ``out_dir`` that belongs to another ensemble.
    GranographError
        A worker process died (the finished files are kept).
    ConvergenceError
        When some packings failed (the others are saved; the message lists
        the failed indices and why; running again retries just those).

    Examples
    --------
    >>> import tempfile, granograph as gg
    >>> d = tempfile.mkdtemp()
    >>> paths = gg.make_ensemble("fixed-phi", 2, d, seed=7, n=64, phi=0.9)
    >>> [gg.load(p).metadata["ensemble"]["index"] for p in paths]
    [0, 1]

    Two packings spanning Gamma_N from 1e-3 to 1e-2:

    >>> paths = gg.make_ensemble("jam", 2, tempfile.mkdtemp(), seed=1, n=64, target_gamma=(1e-3, 1e-2))
    >>> [gg.load(p).metadata["ensemble"]["target"]["value"] for p in paths]
    [0.001, 0.01]
    """
    if protocol not in PROTOCOLS:
        raise ValidationError(f"unknown protocol {protocol!r}; choose one of {sorted(PROTOCOLS)}")
    for name, value, low in (("count", count, 1), ("seed", seed, 0), ("workers", workers, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValidationError(f"{name} must be an integer >= {low}, got {value!r}")
    if "rng" in params:
        raise ValidationError("make_ensemble derives every packing's rng from seed; do not pass rng")
    if not isinstance(prefix, str) or not prefix or os.sep in prefix:
        raise ValidationError(f"prefix must be a non-empty file name prefix, got {prefix!r}")
    count, seed, workers = int(count), int(seed), int(workers)
    recorded = _json_params(_with_defaults(protocol, params))
    ranged = _ranged(params)
    out_dir = os.fspath(out_dir)
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as exc:
        raise ValidationError(f"cannot create out_dir {out_dir!r}: {exc.strerror or exc}") from None
    paths = [member_path(out_dir, k, count, prefix) for k in range(count)]
    records = [{"protocol": protocol, "seed": seed, "index": k, "params": recorded} for k in range(count)]
    members = [params] * count
    if ranged is not None:
        name, lo, hi = ranged
        targets = [member_target(lo, hi, k, count) for k in range(count)]
        members = [dict(params, **{name: t}) for t in targets]
        for rec, t in zip(records, targets):
            rec["target"] = {"name": name, "value": t}
    missing = [k for k in range(count) if not _finished(paths[k], records[k])]
    bar = Progress(count, count - len(missing), progress, unit="packing")
    failed = {}
    try:
        if workers == 1 or len(missing) <= 1:
            for k in missing:
                _collect(_make_one(protocol, members[k], seed, k, paths[k], records[k]), bar, failed)
        else:
            _run_pool(protocol, members, seed, missing, paths, records, workers, bar, failed)
    finally:
        bar.close()
    if failed:
        lines = "; ".join(f"{k}: {msg}" for k, msg in sorted(failed.items())[:5])
        more = "" if len(failed) <= 5 else f"; ... ({len(failed)} in all)"
        raise ConvergenceError(f"{len(failed)} of {count} packings failed (run again to retry them): {lines}{more}")
    return paths


def _collect(result, bar, failed):
    """Account for one :func:`_make_one` result (a ValidationError stops the ensemble)."""
    k, kind, msg = result
    if kind == "invalid":
        raise ValidationError(msg)
    if kind == "failed":
        failed[k] = msg
    else:
        bar.update()


def _run_pool(protocol, members, seed, missing, paths, records, workers, bar, failed):
    ex = ProcessPoolExecutor(max_workers=min(workers, len(missing)), mp_context=get_context("spawn"))
    try:
        pending = {ex.submit(_make_one, protocol, members[k], seed, k, paths[k], records[k]) for k in missing}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    raise GranographError(
                        "a worker process of the ensemble died (killed, out of memory, or a script without "
                        "the `if __name__ == \"__main__\":` guard that the spawn start method needs); "
                        "finished packings are saved, run again to resume") from None
                _collect(result, bar, failed)
    except BaseException:
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)
