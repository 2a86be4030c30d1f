"""The dask.distributed adapter: maps on a ``distributed.Client``, the cluster of ``--scheduler`` /
``--dask-local``, and what dask's errors mean.

Only dask's public API is used: ``Client.submit``, ``Client.gather``,
``Client.cancel``, ``Client.nthreads``, ``distributed.as_completed``,
``distributed.LocalCluster``, the exceptions ``distributed`` exports and
``dask.config``. ``distributed`` is imported only when a cluster is made
here; :func:`is_client` looks for an already imported one, so a run that
never touches dask never imports it.

What :func:`granograph._parallel.imap_items` accepts as ``executor``:

- a ``distributed.Client``: mapped on the client itself (:func:`imap`),
  every task submitted with ``pure=False``;
- any :class:`concurrent.futures.Executor`, ``client.get_executor(...)``
  among them: driven through its ``submit`` by the local engine
  (:mod:`granograph._local`), its options (``workers=``, ``resources=``...)
  as its owner gave them; :func:`explain` still turns dask's errors into
  clear ones.
"""
from __future__ import annotations

import logging
import os
import sys
from contextlib import contextmanager

from . import _local
from ._checks import integer, positive_number
from .errors import GranographError, ValidationError

__all__ = ["DASK_TIMEOUT", "DASK_TIMEOUT_ENV", "DASK_LOCAL_CONFIG", "DASK_MALLOC_VARIABLE", "is_client", "width",
           "imap", "explain", "dask_timeout", "check_scheduler_address", "dask_client"]

#: Environment variable: seconds to wait for a dask scheduler (default :data:`DASK_TIMEOUT`).
DASK_TIMEOUT_ENV = "GRANOGRAPH_DASK_TIMEOUT"
#: Seconds to wait for a dask scheduler when :data:`DASK_TIMEOUT_ENV` is not set.
DASK_TIMEOUT = 10.0
#: The variable dask's nannies set in a worker's environment that :func:`dask_client` leaves out.
DASK_MALLOC_VARIABLE = "MALLOC_TRIM_THRESHOLD_"
#: dask settings of the ``LocalCluster`` that :func:`dask_client` makes (its scheduler, nannies, workers and
#: client): the periodic callbacks of every process run less often, so that an idle cluster takes little CPU
#: from the workers' tasks on a small machine (docs/cluster.md has the measurements). They feed diagnostics
#: (event-loop ticks, the statistical profiler of the dashboard, the system monitor) and the memory monitor,
#: which then pauses or restarts a worker over its limit within a second instead of 0.1 s.
DASK_LOCAL_CONFIG = {
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.worker.profile.enabled": False,
}


def is_client(obj) -> bool:
    """Whether ``obj`` is a ``distributed.Client`` (without importing distributed: none exists before)."""
    distributed = sys.modules.get("distributed")
    return distributed is not None and isinstance(obj, distributed.Client)


def width(client) -> int:
    """Threads of the cluster's workers (for the chunk size only; never changes a result)."""
    try:
        n = sum(client.nthreads().values())
    except Exception:  # a scheduler that cannot say: the chunk size falls back, nothing else changes
        n = 0
    return max(1, n or os.cpu_count() or 1)


def imap(client, fn, items: list, bar, *, chunk: int | None = None):
    """``(i, fn(*items[i]))`` for every item, in the order they finish, on ``client``'s cluster.

    The chunks (:func:`granograph._local.chunk_bounds` for the cluster's
    :func:`width`) are submitted in order with ``pure=False`` (dask runs them
    first come, first served: the largest first; and every task runs, even
    one equal to a task still held, since the tasks have effects such as
    files). The results of the chunks that finished since the last look are
    fetched in one request (``as_completed(...).batches()``), which costs the
    client's process, where a ``LocalCluster``'s scheduler runs too, less CPU
    than the executor interface's one fetch and one extra future a task
    (docs/cluster.md). A fetched chunk is dropped, so that the workers release
    it. dask reschedules the tasks of a dead worker itself; a task that killed
    its workers too often, or that was cancelled, stops the map with a
    :class:`GranographError`; closing the generator cancels the chunks still
    running.
    """
    from distributed import as_completed

    bounds = _local.chunk_bounds(len(items), chunk, width(client))
    pending = {}  # key: (future, first item)
    for a, b in bounds:
        fut = client.submit(_local.run_chunk, fn, items[a:b], pure=False)
        pending[fut.key] = (fut, a)
    try:
        # this client's loop: as_completed would take the default client's, another one's or none
        done = as_completed([fut for fut, _ in pending.values()], loop=client.loop)
        for batch in done.batches():
            try:
                results = client.gather(batch)
            except Exception as exc:
                better = explain(exc, cancelled=True)
                if better is not None:
                    raise better from exc
                raise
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


def explain(exc: BaseException, *, cancelled: bool = False):
    """A :class:`GranographError` that says what dask's ``exc`` means, or None when it is not one of dask's.

    ``distributed.KilledWorker``: the task's workers died ``allowed-failures`` times. With ``cancelled``
    (the exception came from a client of ours), a cancelled task: the client was closed or the scheduler
    stopped.
    """
    distributed = sys.modules.get("distributed")
    if distributed is None:  # not imported: the error cannot be dask's
        return None
    if isinstance(exc, distributed.KilledWorker):
        return GranographError(f"a task killed every dask worker it ran on ({exc}); out of memory? "
                               "finished work is kept, run again to resume")
    if cancelled and isinstance(exc, distributed.CancelledError):
        return GranographError("the executor cancelled a task (was the dask client closed or the scheduler "
                               "stopped?); finished work is kept, run again to resume")
    return None


def dask_timeout(timeout=None) -> float:
    """Seconds to wait for a dask scheduler: ``timeout``, else ``$GRANOGRAPH_DASK_TIMEOUT``, else 10."""
    name = "timeout"
    if timeout is None:
        timeout = os.environ.get(DASK_TIMEOUT_ENV)
        if timeout is None:
            return DASK_TIMEOUT
        name = DASK_TIMEOUT_ENV
    try:
        return positive_number(name, timeout)
    except ValidationError:  # the same rule, in words that name the unit
        raise ValidationError(f"{name} must be a positive number of seconds, got {timeout!r}") from None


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


@contextmanager
def _local_cluster_config():
    """dask's configuration for a ``LocalCluster`` made here: :data:`DASK_LOCAL_CONFIG`, no ``MALLOC_TRIM_THRESHOLD_``.

    dask sets that variable (65536) so that long-lived workers give freed
    memory back to the system; setting it also switches off glibc's
    adaptive mmap threshold, so every array above 128 KiB is mapped and
    unmapped afresh. The chain makes and frees many such arrays per packing,
    and the workers spend measurably longer (docs/cluster.md). Our workers
    live for one command, so they keep glibc's defaults. A nanny hands its
    configuration, as it stands when the nanny is made, to its worker
    process; only the clusters made by :func:`dask_client` are affected.
    """
    import dask

    key = "distributed.nanny.pre-spawn-environ"
    environ = dict(dask.config.get(key, {}) or {})
    environ.pop(DASK_MALLOC_VARIABLE, None)
    with dask.config.set({key: environ, **DASK_LOCAL_CONFIG}):
        yield


@contextmanager
def dask_client(scheduler: str | None = None, local: int | None = None, timeout: float | None = None):
    """A ``distributed.Client`` of a dask.distributed cluster, for one run (pass it as ``executor=``).

    ``scheduler``: the address of a running scheduler; ``local``: start a
    ``LocalCluster`` of that many worker processes (one thread each), shut
    down when the block ends. ``timeout``: seconds to wait for the scheduler
    (default :func:`dask_timeout`). The client is closed when the block ends.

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
    local = None if local is None else integer("dask-local", local, 1)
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
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
