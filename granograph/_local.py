"""The local map engine: chunks of items run in this process, on granograph's own process pool, or on any
:class:`concurrent.futures.Executor` through its ``submit``.

:func:`imap` is the engine; :func:`granograph._parallel.imap_items` picks it (or another engine) and is what
the pipeline calls. Items travel in chunks (:func:`chunk_bounds`, :func:`guided_chunks`); each chunk runs
through :func:`run_chunk`, and results come back tagged with their item's index, so that the caller puts
them in item order: nothing depends on the executor, the number of workers or the order in which tasks
finish.

The local pool (:class:`LocalPool`) is started for one map, or, inside
:func:`granograph._parallel.engine`, once for several maps in a row. Of its
``workers`` processes one is the calling process: it spawns ``workers - 1``
and runs chunks itself whenever it has no result to collect, so the time the
spawned processes take to start (importing granograph and loading its
compiled kernels) is spent working here (docs/cluster.md has the
measurements).

Faults. When a process of the local pool dies (killed, out of memory) every
task in flight fails with ``BrokenProcessPool``; the pool is rebuilt and the
chunks not yet finished are submitted again, up to :data:`MAX_RESTARTS`
times per map. An executor passed by the caller that breaks is not rebuilt
here (it is not ours): the map stops with a
:class:`~granograph.GranographError`. An error a task raised is re-raised,
after the caller's ``explain`` hook has had the chance to say what it means.

This module knows nothing of any particular executor beyond the
:class:`concurrent.futures.Executor` interface.
"""
from __future__ import annotations

import os
import uuid
from collections import deque
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, CancelledError, Executor, ProcessPoolExecutor, wait
from multiprocessing import get_context

from ._checks import integer
from ._pool import reuse_buffers
from .errors import GranographError

__all__ = ["MAX_RESTARTS", "UNKNOWN_WIDTH", "LocalPool", "check_workers", "chunk_bounds", "guided_chunks", "imap", "run_chunk"]

#: Times the local process pool is rebuilt after a worker died, in one call, before the run stops.
MAX_RESTARTS = 3
#: Workers assumed, for the chunk size only, of an executor that does not say how many it has (at least the
#: CPU count): too many costs a little time a task, too few leaves workers idle at the end.
UNKNOWN_WIDTH = 64

_GUARD_HINT = ("killed, out of memory, or a script without the `if __name__ == \"__main__\":` guard that the "
               "spawn start method needs")


def check_workers(workers, name: str = "workers") -> int:
    """``workers`` as an int >= 1, or a ValidationError naming it."""
    return integer(name, workers, 1)


def run_chunk(fn, chunk, token=None):
    """``[fn(*item) for item in chunk]``, inside one :func:`granograph.reuse_buffers` block.

    ``token`` is not used: it makes every submission a distinct call (see :func:`imap`). One block per
    chunk: at large N consecutive items reuse each other's freed memory; results keep their own.
    """
    with reuse_buffers():
        return [fn(*item) for item in chunk]


def guided_chunks(n_items: int, width: int) -> list[tuple[int, int]]:
    """``(start, stop)`` of the chunks of ``n_items`` items for ``width`` workers: large first, small last.

    About 8 chunks a worker of at most 64 items while much work remains,
    then each chunk at most 1/(2 ``width``) of what is left, down to one
    item ("guided" scheduling): the tasks are queued in this order, so the
    last ones to finish are short and the workers run out of work at nearly
    the same time. Results never depend on the chunks.

    Examples
    --------
    >>> [b - a for a, b in guided_chunks(20, 2)]
    [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
    >>> [b - a for a, b in guided_chunks(200, 2)][-12:]
    [12, 11, 9, 6, 5, 4, 3, 2, 1, 1, 1, 1]
    """
    size_max = max(1, min(64, n_items // (8 * width)))
    out, start = [], 0
    while start < n_items:
        remaining = n_items - start
        size = max(1, min(size_max, -(-remaining // (2 * width))))
        out.append((start, start + size))
        start += size
    return out


def chunk_bounds(n_items: int, chunk: int | None, width: int) -> list[tuple[int, int]]:
    """``(start, stop)`` of the chunks: ``chunk`` items each when given, else :func:`guided_chunks` for ``width``."""
    if chunk is None:
        return guided_chunks(n_items, width)
    return [(a, min(a + chunk, n_items)) for a in range(0, n_items, chunk)]


class LocalPool(Executor):
    """granograph's own process pool (spawn), started on the first task and rebuilt after a dead worker.

    Of ``workers`` processes it spawns ``workers - 1`` (:attr:`spawned`):
    the maps of this module run chunks in the calling process as well,
    whenever it has no result to collect. A ``ProcessPoolExecutor`` whose
    worker dies is broken for good; this wrapper drops it on
    :meth:`restart` and starts a fresh one on the next :meth:`submit`.
    :func:`granograph._parallel.engine` lends one to several maps in a row
    (an analysis reads and samples with the same processes), so the spawn
    start-up is paid once.
    """

    def __init__(self, workers: int):
        self.workers = check_workers(workers)
        self.spawned = max(1, self.workers - 1)
        self._pool = None

    def submit(self, fn, /, *args, **kwargs):
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.spawned, mp_context=get_context("spawn"))
        return self._pool.submit(fn, *args, **kwargs)

    def restart(self):
        """Drop the (broken) pool: the next task starts a fresh one."""
        self.shutdown(wait=False, cancel_futures=True)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False):
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)
            self._pool = None


def imap(fn, items: list, bar, *, workers: int = 1, executor=None, chunk: int | None = None, explain=None):
    """``(i, fn(*items[i]))`` for every item, in the order they finish: here, on a :class:`LocalPool`, or on ``executor``.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to the workers).
    items : list of tuple
        The arguments of each call.
    bar : granograph._progress.Progress
        Counts the items done; closed when the map ends.
    workers : int
        With no ``executor``: processes of a local pool made for this map (1: this process alone).
    executor : concurrent.futures.Executor, optional
        A :class:`LocalPool` (ours: rebuilt after a dead worker, and this process takes chunks too) or any
        other executor, driven through ``submit`` alone. Every submission carries a fresh ``token``
        argument, so that an executor that hands back the stored result of an equal earlier call
        instead of running it still runs each task (the tasks have effects, such as files).
    chunk : int, optional
        Items per task (default :func:`guided_chunks`).
    explain : callable, optional
        ``explain(exc)`` for an exception a task's future raised: an exception that says better what it
        means (raised from ``exc``), or None to re-raise ``exc`` as it is.

    Raises
    ------
    GranographError
        Workers of the local pool died more than :data:`MAX_RESTARTS` times, or an executor passed in
        broke or cancelled a task.
    """
    ours = executor is None or isinstance(executor, LocalPool)
    if (executor is None and workers == 1) or (ours and len(items) <= 1):
        return _serial(fn, items, bar)  # one item is not worth starting processes for
    pool = LocalPool(workers) if executor is None else executor
    width = pool.workers if isinstance(pool, LocalPool) else max(UNKNOWN_WIDTH, os.cpu_count() or 1)
    bounds = chunk_bounds(len(items), chunk, width)
    return _on_executor(fn, items, bounds, pool, executor is None, bar, explain)


def _serial(fn, items, bar):
    try:
        with reuse_buffers():
            for i, item in enumerate(items):
                yield i, fn(*item)
                bar.update()
    finally:
        bar.close()


def _on_executor(fn, items, bounds, pool, temporary, bar, explain):
    """The chunks on ``pool`` (shut down at the end when ``temporary``), rebuilt after a death when it is ours."""
    pending = {k: (a, items[a:b]) for k, (a, b) in enumerate(bounds)}
    # ours to rebuild when a worker dies; and it spawns one process fewer than it counts: this process
    # takes chunks too, so its spawned workers' start-up is not time lost
    own = isinstance(pool, LocalPool)
    restarts = 0
    try:
        while pending:
            todo = deque(sorted(pending))  # chunks to hand out, in order: the largest first
            futures = {}
            # on our pool two chunks a spawned worker are queued at a time, the rest stay here for this process
            feed = 2 * pool.spawned if own else len(todo)
            broken = False
            try:
                while (todo or futures) and not broken:
                    while todo and len(futures) < feed:
                        k = todo.popleft()
                        futures[pool.submit(run_chunk, fn, pending[k][1], uuid.uuid4().hex)] = k
                    done = {f for f in futures if f.done()}
                    if not done and own and todo:
                        # nothing to collect: this process runs the smallest chunk left
                        start, part = pending.pop(todo.pop())
                        for j, r in enumerate(run_chunk(fn, part)):
                            yield start + j, r
                        bar.update(len(part))
                        continue
                    if not done:
                        done = wait(set(futures), return_when=FIRST_COMPLETED)[0]
                    for fut in done:
                        k = futures.pop(fut)
                        results = _result(fut, own, explain)
                        if results is None:  # the local pool broke: keep what finished, rebuild below
                            broken = True
                            continue
                        start, part = pending.pop(k)
                        for j, r in enumerate(results):
                            yield start + j, r
                        bar.update(len(part))
                if broken:
                    # tasks that finished before the pool broke keep their results
                    for fut, k in futures.items():
                        if fut.done() and not fut.cancelled() and fut.exception() is None:
                            start, part = pending.pop(k)
                            for j, r in enumerate(fut.result()):
                                yield start + j, r
                            bar.update(len(part))
            except BaseException:  # an error, Ctrl-C, or the caller closed the generator: stop the tasks
                for fut in futures:
                    fut.cancel()
                if temporary:
                    pool.shutdown(wait=False, cancel_futures=True)
                raise
            if broken:
                pool.restart()
                if pending:
                    restarts += 1
                    if restarts > MAX_RESTARTS:
                        raise GranographError(
                            f"worker processes died {restarts} time{'s' if restarts > 1 else ''} ({_GUARD_HINT}); "
                            "the finished work is kept, run again to resume")
                    bar.note(f"a worker process died; restarting the pool for {len(pending)} unfinished task(s) "
                             f"(restart {restarts} of {MAX_RESTARTS})")
        if temporary:
            pool.shutdown(wait=True)
    finally:
        bar.close()


def _result(fut, own, explain):
    """The result of a finished chunk, None when the local pool broke, or a clear error."""
    try:
        return fut.result()
    except BrokenExecutor:
        if own:
            return None
        raise GranographError(f"a worker process of the executor died ({_GUARD_HINT}); the executor cannot "
                              "run more tasks: finished work is kept, run again to resume") from None
    except Exception as exc:
        better = explain(exc) if explain is not None else None
        if better is not None:
            raise better from exc
        if isinstance(exc, CancelledError):
            raise GranographError("the executor cancelled a task (was it shut down, or its cluster stopped?); "
                                  "finished work is kept, run again to resume") from None
        raise
