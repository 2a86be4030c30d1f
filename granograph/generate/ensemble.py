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
redoes missing or corrupt ones. The packings may be made in this process, in
a local process pool, or on any ``concurrent.futures.Executor`` (a dask
cluster among them) with the same files.
"""
from __future__ import annotations

import inspect
import json
import os
import sys
from contextlib import closing

import numpy as np

from ..errors import ConvergenceError, FormatError, GranographError, ValidationError
from ..packing import Packing
from .._parallel import check_engine, imap_items
from .._checks import positive_number
from .settings import FireParams
from .fixed_fraction import fixed_phi
from .jamming import jam
from .frictional import frictional_fixed_phi, frictional_jam

__all__ = ["make_ensemble", "member_seed", "member_path", "member_target", "target_range", "PROTOCOLS",
           "RANGE_PARAMS"]

#: Protocol names of the CLI and of :func:`make_ensemble`, mapped to the library function.
PROTOCOLS = {"fixed-phi": fixed_phi, "jam": jam, "frictional-fixed-phi": frictional_fixed_phi,
             "frictional-jam": frictional_jam}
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
    lo, hi = positive_number(f"{name} range lo", lo), positive_number(f"{name} range hi", hi)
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
    errors (this member only). The packing depends on ``(protocol, params,
    seed, index)`` only: nothing of the worker (its identity, what it ran
    before, the task order) reaches it.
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


#: Folder inside an ensemble's out_dir where corrupt member files are moved before they are made again.
CORRUPT_DIR = ".corrupt"


def _check_member(path, record) -> str | None:
    """Whether ``path`` holds the member ``record`` describes: ``"done"``, ``None`` (no file) or ``"corrupt"``.

    Corrupt: the file does not load as a packing (truncated, garbage), or it
    is a member of this ensemble that claims another index, or whose seed or
    size is not its record's. A readable member of another ensemble (other
    protocol, seed or parameters) is refused: it is someone's data, not debris.
    """
    if not os.path.lexists(path):
        return None
    try:
        pk = Packing.load(path)
    except FormatError:
        return "corrupt"
    meta = pk.metadata_dict()
    have = _as_protocol_now(meta.get("ensemble"), record, meta)
    if have == record:
        want_n = record["params"].get("n")
        ok = meta.get("seed") == member_seed(record["seed"], record["index"]) and (want_n is None or pk.n == want_n)
        return "done" if ok else "corrupt"
    if isinstance(have, dict) and {**have, "index": record["index"]} == record:
        return "corrupt"  # one of ours in the wrong file
    raise ValidationError(
        f"{path} holds a packing of another ensemble (its record {have!r}, wanted {record!r}); "
        "use another out_dir or the same parameters")


#: Keywords a protocol no longer has, with the value that is what the protocol does now: a file recorded with
#: that value is still a member. (jam's ``early_stop`` was removed; False, its default, is what jam does.)
RETIRED_KEYWORDS = {"jam": {"early_stop": False}}
#: Keywords that only decide whether a request fails, never which packing comes out, with the metadata key
#: that says how much of the budget a packing used: a member made under another value is still one when it
#: used no more than the value asked for now (jam's restarts are drawn in one order from the seed).
FAILURE_BUDGETS = {"jam": {"max_restarts": "search_restarts"}}


def _as_protocol_now(have, record, meta=None):
    """A stored record as the protocol's keywords are now: those it gained since the file was made at their
    defaults, and those it lost (:data:`RETIRED_KEYWORDS`) dropped where they hold what it does now.

    A file made before a protocol had a keyword (e.g. ``jam``'s ``window``) ran as that keyword's
    default does; when the wanted record asks for exactly the default, the file is still a member. A file
    made with a keyword since removed is a member when its value is the behaviour that was kept. A failure
    budget (:data:`FAILURE_BUDGETS`) recorded with another value, or not at all, takes the value asked for
    when the packing's metadata ``meta`` show it used no more of it.
    """
    if not (isinstance(have, dict) and isinstance(have.get("params"), dict) and have.get("protocol") in PROTOCOLS):
        return have
    params = dict(have["params"])
    for key, kept in RETIRED_KEYWORDS.get(have["protocol"], {}).items():
        if key in params and key not in record["params"] and params[key] == kept:
            del params[key]
    for key, used in FAILURE_BUDGETS.get(have["protocol"], {}).items():
        want = record["params"].get(key)
        spent = (meta or {}).get(used, 0)
        if isinstance(want, int) and isinstance(spent, int) and spent <= want:
            params[key] = want
    missing = set(record["params"]) - set(params)
    if missing:
        defaults = _json_params(_with_defaults(have["protocol"], {}))
        for key in missing:
            if key in defaults and defaults[key] == record["params"][key]:
                params[key] = defaults[key]
    return {**have, "params": params} if params != have["params"] else have


def _move_aside(path) -> str:
    """Move a corrupt member to ``out_dir/.corrupt/`` (replacing an older one of that name); returns where."""
    folder = os.path.join(os.path.dirname(path), CORRUPT_DIR)
    os.makedirs(folder, exist_ok=True)
    target = os.path.join(folder, os.path.basename(path))
    os.replace(path, target)
    return target


def make_ensemble(protocol: str, count: int, out_dir, seed: int, *, workers: int = 1, executor=None,
                  progress: bool = False, prefix: str = "packing", **params) -> list[str]:
    """Make (or finish) an ensemble of ``count`` packings, one ``.npz`` file each.

    Parameters
    ----------
    protocol : {"fixed-phi", "jam", "frictional-fixed-phi", "frictional-jam"}
        :func:`granograph.fixed_phi`, :func:`granograph.jam`, :func:`granograph.frictional_fixed_phi` or
        :func:`granograph.frictional_jam` (whose ``target_pressure`` may be a range too).
    count : int
        Number of packings, > 0.
    out_dir : path
        Folder of the files (created if missing); packing ``k`` goes to
        :func:`member_path` ``(out_dir, k, count, prefix)``.
    seed : int
        Ensemble seed, >= 0; packing ``k`` uses :func:`member_seed` ``(seed, k)``.
    workers : int
        Processes: this one and ``workers - 1`` spawned ones
        (``concurrent.futures.ProcessPoolExecutor``, spawn start method),
        this one making packings while the others start; 1 runs in this
        process alone. The files do not depend on it. A
        script that uses ``workers > 1`` needs the usual
        ``if __name__ == "__main__":`` guard of the spawn start method.
        A worker that dies (killed, out of memory) costs only the packing
        it was making: the pool is rebuilt and the unfinished ones are made
        again (up to 3 times per call).
    executor : concurrent.futures.Executor or distributed.Client, optional
        Make the packings there instead (``workers`` must then stay 1): a
        pool of your own, or a dask.distributed cluster
        (``client.get_executor()``, or the client itself; dask reschedules
        the packing of a dead worker by itself). Each task makes one
        packing and writes its file, so ``out_dir`` must be on a filesystem
        that every worker sees. The files are the same whatever the
        engine. See the "Running on a cluster" page of the docs.
    progress : bool
        Show done/total and the rate on stderr (tqdm if installed), and a
        line for corrupt files found and for a rebuilt pool.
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

    Notes
    -----
    Resuming: every file already in ``out_dir`` is loaded and checked
    first. It is kept when it is the member it claims to be (its
    ``metadata["ensemble"]`` record equals the one this call would write, and
    its seed and N are that member's). A file that does not load (truncated,
    garbage), or a member of this ensemble in another member's file, is
    corrupt: it is moved to ``out_dir/.corrupt/`` and made again (counted on
    stderr with ``progress``). A readable packing of another ensemble is an
    error, never overwritten. Files are written atomically (a ``.tmp-*``
    file beside them, then a rename), so a killed writer leaves at most a
    ``.tmp-*`` file, which nothing reads and which may be deleted.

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
        Workers kept dying, or an executor passed in broke or lost a task
        (the finished files are kept; run again to resume).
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
    for name, value, low in (("count", count, 1), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValidationError(f"{name} must be an integer >= {low}, got {value!r}")
    workers, executor = check_engine(workers, executor)
    if "rng" in params:
        raise ValidationError("make_ensemble derives every packing's rng from seed; do not pass rng")
    if not isinstance(prefix, str) or not prefix or os.sep in prefix:
        raise ValidationError(f"prefix must be a non-empty file name prefix, got {prefix!r}")
    count, seed = int(count), int(seed)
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
    state = [_check_member(paths[k], records[k]) for k in range(count)]
    missing = [k for k in range(count) if state[k] != "done"]
    corrupt = [k for k in missing if state[k] == "corrupt"]
    for k in corrupt:
        _move_aside(paths[k])
    if corrupt and progress:
        names = ", ".join(os.path.basename(paths[k]) for k in corrupt[:5]) + (", ..." if len(corrupt) > 5 else "")
        print(f"{out_dir}: {len(corrupt)} corrupt file(s) moved to {os.path.join(out_dir, CORRUPT_DIR)} and "
              f"made again: {names}", file=sys.stderr, flush=True)
    # the workers get absolute paths: a dask worker's working directory need not be ours
    tasks = [(protocol, members[k], seed, k, os.path.abspath(paths[k]), records[k]) for k in missing]
    failed = {}
    results = imap_items(_make_one, tasks, workers=workers, executor=executor, progress=progress, unit="packing",
                         desc=f"{len(corrupt)} corrupt redone" if corrupt else "", chunk=1, total=count,
                         initial=count - len(missing))
    with closing(results):  # a ValidationError below stops the workers at once
        for _, (k, kind, msg) in results:
            if kind == "invalid":
                raise ValidationError(msg)
            if kind == "failed":
                failed[k] = msg
    if failed:
        lines = "; ".join(f"{k}: {msg}" for k, msg in sorted(failed.items())[:5])
        more = "" if len(failed) <= 5 else f"; ... ({len(failed)} in all)"
        raise ConvergenceError(f"{len(failed)} of {count} packings failed (run again to retry them): {lines}{more}")
    return paths
