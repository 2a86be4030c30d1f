"""Parallel execution for the whole package, one code path for every engine: :func:`map_items`, :func:`imap_items`.

Work goes to a :class:`concurrent.futures.Executor`: by default a local
process pool (spawn start method) of ``workers`` processes, built here; or
any executor the caller passes: a pool of its own, or a dask.distributed
cluster's (``client.get_executor()``; a ``distributed.Client`` itself is
accepted and taken that way). Items travel in chunks; results come back in
item order and do not depend on the engine, the number of workers or the
order in which tasks finish. A dask executor is driven on its client itself
(:func:`_dask_map`: results fetched a batch at a time, which costs the
client's process, where a ``LocalCluster``'s scheduler runs too, less CPU
than the executor's face); any other executor through ``submit``.

The local pool (:class:`LocalPool`) is started for one map, or, inside
:func:`engine`, once for several maps in a row (reading and sampling the
packings of one analysis, the ensembles and the analysis of ``reproduce``).
Of its ``workers`` processes one is the calling process: it spawns
``workers - 1`` and runs chunks itself whenever it has no result to
collect, so the spawned processes' start-up (importing granograph and
loading its compiled kernels, ~1.5 s) is spent working here: a short map on
``workers = 2`` costs about what the serial one costs (measured: 20 packings
of N = 1024, 1.39 s against 1.24 s serially and 1.79 s with two spawned
workers), a long one gets both processes.

Faults. When a process of the local pool dies (killed, out of memory) every
task in flight fails with ``BrokenProcessPool``; the pool is rebuilt and the
chunks not yet finished are submitted again, up to :data:`MAX_RESTARTS`
times per map. dask reschedules the tasks of a dead worker on the others itself (up
to its ``distributed.scheduler.allowed-failures`` deaths per task, 3 by
default), so a dask run needs nothing from here. An executor passed by the
caller that breaks is not rebuilt here (it is not ours): the run stops with a
:class:`~granograph.GranographError`.

:func:`dask_executor` opens the executor of ``--scheduler`` / ``--dask-local``
for the command line.
"""
from __future__ import annotations

import logging
import os
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, CancelledError, Executor, ProcessPoolExecutor, wait
from collections import deque
from contextlib import contextmanager
from multiprocessing import get_context

import numpy as np

from .errors import GranographError, ValidationError
from ._pool import reuse_buffers
from ._progress import Progress

#: Times the local process pool is rebuilt after a worker died, in one call, before the run stops.
MAX_RESTARTS = 3
#: Environment variable: seconds to wait for a dask scheduler (default :data:`DASK_TIMEOUT`).
DASK_TIMEOUT_ENV = "GRANOGRAPH_DASK_TIMEOUT"
#: Seconds to wait for a dask scheduler when :data:`DASK_TIMEOUT_ENV` is not set.
DASK_TIMEOUT = 10.0

_GUARD_HINT = ("killed, out of memory, or a script without the `if __name__ == \"__main__\":` guard that the "
               "spawn start method needs")


def check_workers(workers, name: str = "workers") -> int:
    """``workers`` as an int >= 1, or a ValidationError naming it."""
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValidationError(f"{name} must be an integer >= 1, got {workers!r}")
    return int(workers)


def check_engine(workers, executor):
    """``(workers, executor)`` checked: the local pool of ``workers`` processes, or one executor.

    ``executor`` may be a :class:`concurrent.futures.Executor` or a
    ``distributed.Client`` (replaced by ``client.get_executor()``). Giving
    both an executor and ``workers`` other than 1 is refused: the executor
    decides how many tasks run at once.

    Raises
    ------
    ValidationError
        Naming ``workers`` and ``executor``.
    """
    workers = check_workers(workers)
    if executor is None:
        return workers, None
    if workers != 1:
        raise ValidationError(f"give workers or executor, not both (workers={workers}, executor="
                              f"{type(executor).__name__}): the executor decides how many tasks run at once")
    if not isinstance(executor, Executor) and callable(getattr(executor, "get_executor", None)):
        executor = executor.get_executor()  # a distributed.Client: its concurrent.futures face
    if not isinstance(executor, Executor):
        raise ValidationError("executor must be a concurrent.futures.Executor (for dask: client.get_executor()), "
                              f"got {type(executor).__name__}")
    return workers, _impure(executor)


def _impure(executor):
    """A dask ``ClientExecutor`` that submits with ``pure=False``; any other executor as it is.

    dask names a task submitted with the default ``pure=True`` by a hash of
    its function and arguments, and hands back the stored result of an equal
    task still held instead of running it: a packing file deleted and made
    again in the same session would not be written, and a repeated timing
    would time nothing. Our tasks have effects (files), so every submission
    must run. The executor's other options are kept.
    """
    client, options = _dask_client(executor)
    if client is None or options.get("pure") is False:
        return executor
    get_executor = getattr(client, "get_executor", None)
    return get_executor(**{**options, "pure": False}) if callable(get_executor) else executor


def _width(workers: int, executor) -> int:
    """How many tasks the engine runs at once (for the chunk size only; never changes a result)."""
    if executor is None:
        return workers
    n = getattr(executor, "_max_workers", None)  # ProcessPoolExecutor, ThreadPoolExecutor
    client = getattr(executor, "_client", None)  # distributed's ClientExecutor
    if n is None and client is not None:
        try:
            n = sum(client.nthreads().values())
        except Exception:  # a scheduler that cannot say: the chunk size falls back, nothing else changes
            n = None
    return max(1, int(n or os.cpu_count() or 1))


def _run_chunk(fn, chunk):
    # one buffer-reuse block per chunk: at large N consecutive packings reuse each other's freed memory
    with reuse_buffers():
        return [fn(*item) for item in chunk]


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
        Processes of the local pool: this one and ``workers - 1`` spawned ones (:class:`LocalPool`); 1
        runs in this process alone.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Run the chunks there instead (then ``workers`` must be 1).
    progress : bool
        A progress bar on stderr, counting ``unit``; ``desc`` labels it.
    chunk : int, optional
        Items per task (default: :func:`guided_chunks`, shrinking toward the end).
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
        Workers of the local pool died more than :data:`MAX_RESTARTS` times,
        or an executor passed in broke, lost a task, or cancelled it.
    """
    workers, executor = check_engine(workers, executor)
    items = list(items)
    bar = Progress(len(items) + initial if total is None else total, initial, progress, unit=unit, desc=desc)
    ours = executor is None or isinstance(executor, LocalPool)
    if (executor is None and workers == 1) or (ours and len(items) <= 1):
        return _serial(fn, items, bar)  # one item is not worth starting processes for
    if chunk is not None:
        starts = range(0, len(items), chunk)
        bounds = [(a, min(a + chunk, len(items))) for a in starts]
    else:
        bounds = guided_chunks(len(items), _width(workers, executor))
    client, options = _dask_client(executor)
    if client is not None and type(executor).__name__ == "ClientExecutor":  # not a subclass with its own submit
        return _dask_map(fn, items, bounds, client, options, bar)
    return _parallel(fn, items, bounds, workers, executor, bar)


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


def _serial(fn, items, bar):
    try:
        with reuse_buffers():
            for i, item in enumerate(items):
                yield i, fn(*item)
                bar.update()
    finally:
        bar.close()


def _parallel(fn, items, bounds, workers, executor, bar):
    pending = {k: (a, items[a:b]) for k, (a, b) in enumerate(bounds)}
    temporary = executor is None  # a pool for this call only
    pool = LocalPool(workers) if temporary else executor
    # ours to rebuild when a worker dies; and it spawns one process fewer than it counts: this process
    # takes chunks too, so its spawned workers' start-up (~1.5 s) is not time lost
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
                        futures[pool.submit(_run_chunk, fn, pending[k][1])] = k
                    done = {f for f in futures if f.done()}
                    if not done and own and todo:
                        # nothing to collect: this process runs the smallest chunk left
                        start, part = pending.pop(todo.pop())
                        for j, r in enumerate(_run_chunk(fn, part)):
                            yield start + j, r
                        bar.update(len(part))
                        continue
                    if not done:
                        done = wait(set(futures), return_when=FIRST_COMPLETED)[0]
                    for fut in done:
                        k = futures.pop(fut)
                        results = _result(fut, own)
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


class LocalPool(Executor):
    """granograph's own process pool (spawn), started on the first task and rebuilt after a dead worker.

    Of ``workers`` processes it spawns ``workers - 1`` (:attr:`spawned`):
    the maps of this module run chunks in the calling process as well,
    whenever it has no result to collect. A ``ProcessPoolExecutor`` whose
    worker dies is broken for good; this wrapper drops it on
    :meth:`restart` and starts a fresh one on the next :meth:`submit`.
    :func:`engine` lends one to several maps in a row (an analysis reads and
    samples with the same processes), so the spawn start-up is paid once.
    """

    def __init__(self, workers: int):
        self._max_workers = check_workers(workers)
        self.spawned = max(1, self._max_workers - 1)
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


@contextmanager
def engine(workers: int = 1, executor=None):
    """One engine for several maps: ``executor`` (checked), else a :class:`LocalPool` of ``workers``, else None.

    ``None`` (``workers == 1`` and no executor) runs the maps in this
    process. A pool made here is shut down when the block ends.
    """
    workers, executor = check_engine(workers, executor)
    if executor is not None or workers == 1:
        yield executor
        return
    pool = LocalPool(workers)
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _result(fut, own):
    """The result of a finished chunk, None when the local pool broke, or a clear error."""
    try:
        return fut.result()
    except BrokenExecutor:
        if own:
            return None
        raise GranographError(f"a worker process of the executor died ({_GUARD_HINT}); the executor cannot "
                              "run more tasks: finished work is kept, run again to resume") from None
    except Exception as exc:
        _raise_clearly(exc)


def _raise_clearly(exc):
    """Raise ``exc``, or the GranographError that says what it means when the engine lost or cancelled a task."""
    if isinstance(exc, CancelledError):
        raise GranographError("the executor cancelled a task (was the dask client closed or the scheduler "
                              "stopped?); finished work is kept, run again to resume") from None
    if type(exc).__name__ == "KilledWorker":  # distributed: the task's workers died allowed-failures times
        raise GranographError(f"a task killed every dask worker it ran on ({exc}); out of memory? "
                              "finished work is kept, run again to resume") from exc
    raise exc


def _dask_client(executor):
    """``(client, submit options)`` of an executor from ``distributed.Client.get_executor()``, else ``(None, None)``."""
    client = getattr(executor, "_client", None)
    options = getattr(executor, "_kwargs", None)
    if client is None or not isinstance(options, dict):
        return None, None
    return client, options


def _dask_map(fn, items, bounds, client, options, bar):
    """The chunks on a dask client itself, not through its concurrent.futures face: ``(i, result)`` as they finish.

    The chunks are submitted in order (dask runs them first come, first
    served: the largest first), and the results of the chunks that finished
    since the last look are fetched in one request
    (``as_completed(...).batches()``). The executor's face fetches each
    result on its own and wraps every future in a second one: in the
    client's process, where a ``LocalCluster``'s scheduler runs too, that
    cost 4.7 ms of CPU a task against 3.65 (200 trivial tasks on 2 workers;
    docs/cluster.md), CPU taken from the workers on a small machine. (One
    ``client.map`` for all chunks would save more, 2.6 ms, but it sends
    their arguments as one graph: the fits of ``analyze`` over 200 packings
    made 24 MiB, past dask's large-graph warning.) The executor's options
    (``pure=False``, ``workers``, ``resources``, ...) are kept. dask reschedules the tasks of a dead worker
    itself; a task that killed its workers too often, or that was cancelled,
    stops the map with a :class:`GranographError`; closing the generator
    cancels the chunks still running.
    """
    from distributed import as_completed

    pending = {}  # key: (future, first item); a fetched chunk is dropped, so that the workers release it
    for a, b in bounds:
        fut = client.submit(_run_chunk, fn, items[a:b], **options)
        pending[fut.key] = (fut, a)
    try:
        # this client's loop: as_completed would take the default client's, another one's or none
        done = as_completed([fut for fut, _ in pending.values()], loop=client.loop)
        for batch in done.batches():
            try:
                results = client.gather(batch)
            except Exception as exc:
                _raise_clearly(exc)
            for fut, part in zip(batch, results):
                start = pending.pop(fut.key)[1]
                for j, r in enumerate(part):
                    yield start + j, r
                bar.update(len(part))
    except BaseException:  # an error, Ctrl-C, or the caller closed the generator: stop the tasks
        client.cancel([fut for fut, _ in pending.values()])
        raise
    finally:
        bar.close()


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


def dask_timeout(timeout=None) -> float:
    """Seconds to wait for a dask scheduler: ``timeout``, else ``$GRANOGRAPH_DASK_TIMEOUT``, else 10."""
    name = "timeout"
    if timeout is None:
        text = os.environ.get(DASK_TIMEOUT_ENV)
        if text is None:
            return DASK_TIMEOUT
        name, timeout = DASK_TIMEOUT_ENV, text
    try:
        value = float(timeout)
    except (TypeError, ValueError):
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise ValidationError(f"{name} must be a positive number of seconds, got {timeout!r}")
    return value


def check_scheduler_address(address) -> str:
    """A dask scheduler address ``SCHEME://HOST:PORT`` (``HOST:PORT`` means tcp), or a ValidationError.

    Examples
    --------
    >>> check_scheduler_address("10.0.0.5:8786")
    'tcp://10.0.0.5:8786'
    """
    schemes = ("tcp", "tls", "ws", "wss", "ucx")
    text = address.strip() if isinstance(address, str) else ""
    if text and "://" not in text:
        text = "tcp://" + text
    scheme, _, location = text.partition("://")
    host, _, port = location.rpartition(":")
    if scheme not in schemes or not host.strip("[]") or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValidationError(f"scheduler address must be SCHEME://HOST:PORT with SCHEME one of {', '.join(schemes)} "
                              f"(or HOST:PORT for tcp), e.g. tcp://10.0.0.5:8786; got {address!r}")
    return text


#: The variable dask's nannies set in a worker's environment that :func:`dask_executor` leaves out.
DASK_MALLOC_VARIABLE = "MALLOC_TRIM_THRESHOLD_"

#: dask settings of the ``LocalCluster`` that :func:`dask_executor` makes (its scheduler, nannies, workers and
#: client): the periodic callbacks of every process run less often. Idle, a 2-worker cluster with dask's
#: defaults takes 0.145 CPU seconds a second (7 % of a 2-core machine, taken from the workers' tasks), 0.023
#: with these (docs/cluster.md). They feed diagnostics (event-loop ticks, the statistical profiler of the
#: dashboard, the system monitor) and the memory monitor, which then pauses or restarts a worker over its
#: limit within a second instead of 0.1 s.
DASK_LOCAL_CONFIG = {
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.worker.profile.enabled": False,
}


@contextmanager
def _local_cluster_config():
    """dask's configuration for a ``LocalCluster`` made here: :data:`DASK_LOCAL_CONFIG`, no ``MALLOC_TRIM_THRESHOLD_``.

    dask sets that variable (65536) so that long-lived workers give freed
    memory back to the system; setting it also switches off glibc's
    adaptive mmap threshold, so every array above 128 KiB is mapped and
    unmapped afresh. The chain makes and frees many such arrays per packing:
    measured, the workers spend ~10% more time (``analyze`` over 200
    packings of N = 1024, 1 worker, 5.21 s with it and 4.73 s without;
    docs/cluster.md). Our workers live for one command, so they keep glibc's
    defaults. A nanny hands its configuration, as it stands when the nanny
    is made, to its worker process; only the clusters made by
    :func:`dask_executor` are affected.
    """
    import dask

    key = "distributed.nanny.pre-spawn-environ"
    environ = dict(dask.config.get(key, {}) or {})
    environ.pop(DASK_MALLOC_VARIABLE, None)
    with dask.config.set({key: environ, **DASK_LOCAL_CONFIG}):
        yield


@contextmanager
def dask_executor(scheduler: str | None = None, local: int | None = None, timeout: float | None = None):
    """The concurrent.futures executor of a dask.distributed cluster, for one run.

    ``scheduler``: the address of a running scheduler; ``local``: start a
    ``LocalCluster`` of that many worker processes (one thread each), shut
    down when the block ends. ``timeout``: seconds to wait for the scheduler
    (default :func:`dask_timeout`).

    Raises
    ------
    GranographError
        dask.distributed is not installed, or the scheduler cannot be reached.
    ValidationError
        Not exactly one of ``scheduler`` and ``local``, a malformed address,
        a bad ``local`` count or timeout.
    """
    if (scheduler is None) == (local is None):
        raise ValidationError("give one of scheduler (an address) and local (a number of workers)")
    address = None if scheduler is None else check_scheduler_address(scheduler)
    local = None if local is None else check_workers(local, "dask-local")
    wait_s = dask_timeout(timeout)
    try:
        import distributed
    except ImportError:
        raise GranographError("dask.distributed is not installed: pip install 'granograph[dask]'") from None
    cluster = None
    try:
        if local is not None:
            with _local_cluster_config():
                cluster = distributed.LocalCluster(n_workers=local, threads_per_worker=1, processes=True,
                                                   dashboard_address=":0", silence_logs=logging.ERROR)
            address = cluster.scheduler_address
        try:
            client = distributed.Client(address, timeout=wait_s)
        except (OSError, TimeoutError) as exc:
            raise GranographError(f"cannot reach the dask scheduler at {address} within {wait_s:g} s "
                                  f"(set {DASK_TIMEOUT_ENV} to wait longer): {exc}") from None
        try:
            yield client.get_executor(pure=False)
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
