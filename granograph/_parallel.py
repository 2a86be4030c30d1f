"""An order-keeping parallel map over files for the analysis layer (spawned worker processes)."""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context

import numpy as np

from .errors import GranographError, ValidationError
from ._pool import reuse_buffers
from ._progress import Progress


def check_workers(workers) -> int:
    """``workers`` as an int >= 1, or a ValidationError naming it."""
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValidationError(f"workers must be an integer >= 1, got {workers!r}")
    return int(workers)


def _run_chunk(fn, chunk):
    # one buffer-reuse block per chunk: at large N consecutive packings reuse each other's freed memory
    with reuse_buffers():
        return [fn(*item) for item in chunk]


def map_items(fn, items, *, workers: int = 1, progress: bool = False, unit: str = "item", desc: str = "",
              chunk: int | None = None):
    """``[fn(*item) for item in items]``, in order, on ``workers`` processes.

    ``fn`` must be a module-level function (it is pickled to spawned workers)
    and should return errors as values: an exception it raises stops the map.
    Work is sent in chunks (default: about 8 per worker) so that the cost of a
    task is paid per chunk, not per item. Each chunk (or the whole serial
    loop) runs inside :func:`granograph.reuse_buffers`, so that at large N an
    item reuses the memory the previous one freed; results keep their own.
    """
    check_workers(workers)
    items = list(items)
    bar = Progress(len(items), 0, progress, unit=unit, desc=desc)
    try:
        if workers == 1 or len(items) <= 1:
            out = []
            with reuse_buffers():
                for item in items:
                    out.append(fn(*item))
                    bar.update()
            return out
        size = chunk or max(1, min(64, len(items) // (8 * workers) or 1))
        chunks = [items[i:i + size] for i in range(0, len(items), size)]
        results = [None] * len(chunks)
        ex = ProcessPoolExecutor(max_workers=min(workers, len(chunks)), mp_context=get_context("spawn"))
        try:
            futures = {ex.submit(_run_chunk, fn, c): k for k, c in enumerate(chunks)}
            from concurrent.futures import as_completed

            for fut in as_completed(futures):
                k = futures[fut]
                try:
                    results[k] = fut.result()
                except BrokenProcessPool:
                    raise GranographError("a worker process died (killed, out of memory, or a script without the "
                                          "`if __name__ == \"__main__\":` guard that the spawn start method needs)"
                                          ) from None
                bar.update(len(chunks[k]))
        except BaseException:
            ex.shutdown(wait=False, cancel_futures=True)
            raise
        ex.shutdown(wait=True)
        return [r for part in results for r in part]
    finally:
        bar.close()
