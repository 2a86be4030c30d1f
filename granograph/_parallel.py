"""The one parallel map of the package, on whichever engine the caller chose: :func:`map_items`, :func:`imap_items`.

Every stage that maps (making an ensemble's packings, reading and sampling
them, the fits) calls these with the caller's ``workers=`` / ``executor=``,
and the results do not depend on the engine, the number of workers or the
order in which tasks finish. The engines:

- ``workers=1``, no executor: this process;
- ``workers=W``: granograph's local process pool (:mod:`granograph._local`);
- ``executor=`` a ``distributed.Client``: that client's cluster, through the
  dask adapter (:mod:`granograph._dask`, dask's public API only);
- ``executor=`` any :class:`concurrent.futures.Executor` (a pool of one's
  own, ``client.get_executor()``): the local engine drives it through
  ``submit``.

:func:`engine` lends one engine to several maps in a row (reading and
sampling the packings of one analysis; the ensembles and the analysis of
``reproduce``), so a local pool's start-up is paid once.
"""
from __future__ import annotations

from concurrent.futures import Executor
from contextlib import contextmanager

from . import _dask, _local
from ._progress import Progress
from .errors import ValidationError

__all__ = ["check_engine", "engine", "imap_items", "map_items"]


def check_engine(workers, executor):
    """``(workers, executor)`` checked: the local pool of ``workers`` processes, or one executor.

    ``executor`` may be a :class:`concurrent.futures.Executor` or a
    ``distributed.Client``; either is returned as it is. Giving both an
    executor and ``workers`` other than 1 is refused: the executor decides
    how many tasks run at once.

    Raises
    ------
    ValidationError
        Naming ``workers`` and ``executor``.
    """
    workers = _local.check_workers(workers)
    if executor is None:
        return workers, None
    if workers != 1:
        raise ValidationError(f"give workers or executor, not both (workers={workers}, executor="
                              f"{type(executor).__name__}): the executor decides how many tasks run at once")
    if not (isinstance(executor, Executor) or _dask.is_client(executor)):
        raise ValidationError("executor must be a concurrent.futures.Executor or a distributed.Client, "
                              f"got {type(executor).__name__}")
    return workers, executor


@contextmanager
def engine(workers: int = 1, executor=None):
    """One engine for several maps: ``executor`` (checked), else a :class:`~granograph._local.LocalPool` of
    ``workers``, else None.

    ``None`` (``workers == 1`` and no executor) runs the maps in this
    process. A pool made here is shut down when the block ends.
    """
    workers, executor = check_engine(workers, executor)
    if executor is not None or workers == 1:
        yield executor
        return
    pool = _local.LocalPool(workers)
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def imap_items(fn, items, *, workers: int = 1, executor=None, progress: bool = False, unit: str = "item",
               desc: str = "", chunk: int | None = None, total: int | None = None, initial: int = 0):
    """``(i, fn(*items[i]))`` for every item, in the order they finish, on the chosen engine.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to the workers). It should
        return errors as values: an exception it raises stops the map.
    items : iterable of tuple
        The arguments of each call.
    workers : int
        Processes of the local pool: this one and ``workers - 1`` spawned ones
        (:class:`~granograph._local.LocalPool`); 1 runs in this process alone.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Run the chunks there instead (then ``workers`` must be 1).
    progress : bool
        A progress bar on stderr, counting ``unit``; ``desc`` labels it.
    chunk : int, optional
        Items per task (default: :func:`~granograph._local.guided_chunks`, shrinking toward the end).
    total, initial : int
        For the bar of a resumed run: the whole count and the part already done
        (default ``len(items)`` and 0).

    Returns
    -------
    generator of (int, object)
        Close it (or let it finish) to stop the workers of the local pool.

    Raises
    ------
    GranographError
        Workers of the local pool died more than :data:`~granograph._local.MAX_RESTARTS` times,
        or an executor passed in broke, lost a task, or cancelled it.
    """
    workers, executor = check_engine(workers, executor)
    items = list(items)
    bar = Progress(len(items) + initial if total is None else total, initial, progress, unit=unit, desc=desc)
    if _dask.is_client(executor):
        return _dask.imap(executor, fn, items, bar, chunk=chunk)
    return _local.imap(fn, items, bar, workers=workers, executor=executor, chunk=chunk, explain=_dask.explain)


def map_items(fn, items, *, workers: int = 1, executor=None, progress: bool = False, unit: str = "item",
              desc: str = "", chunk: int | None = None) -> list:
    """``[fn(*item) for item in items]``, in order, on ``workers`` processes or on ``executor``.

    The one parallel map of the package (see :func:`imap_items` for the
    parameters and the fault rules). Each chunk (or the whole serial loop)
    runs inside :func:`granograph.reuse_buffers`, so that at large N an item
    reuses the memory the previous one freed; results keep their own.
    """
    items = list(items)
    out = [None] * len(items)
    for i, r in imap_items(fn, items, workers=workers, executor=executor, progress=progress, unit=unit, desc=desc,
                           chunk=chunk):
        out[i] = r
    return out
