"""Reuse of large array buffers across calls, only inside an explicit scope.

At N ~ 1e5 - 1e6 grains one pass of the graph chain allocates a few hundred
MB of arrays and drops most of them when its results are dropped. The C
allocator hands such memory back to the system, so the next call takes every
page afresh (page faults, pages zeroed by the kernel). Inside
``with granograph.reuse_buffers():`` the memory of a large array (at least
``MIN_BYTES``) goes back to the scope when the last array using it is gone,
and a later allocation of the same size class in that scope takes it again.

How the scope knows a buffer is free: every pooled array is made from a
``_Lease`` object (through ``__array_interface__``), which every view, slice,
reshape or frozen copy-less value made from it keeps alive. The lease's
finalizer runs only when nothing references it any more, and only then is
its memory offered back to the scope that lent it. No reference count is
read; a result the caller keeps holds its lease, so its memory is never
handed out again while it lives.

Scopes are per thread (``threading.local``): each thread that opens one
reuses only its own buffers; a lease that dies in another thread gives its
memory back to its own scope under that scope's lock. When a scope ends it
drops every free buffer it holds, and memory of arrays still alive is freed
normally when they go. Outside a scope :func:`empty` and :func:`zeros` are
plain ``numpy.empty`` and ``numpy.zeros``.

The kernels in :mod:`granograph._kernels` take their allocator as an
argument (``buf``, numpy by default); the modules calling them pass this
module, whose ``empty`` and ``zeros`` have numpy's signature.
"""
from __future__ import annotations

import math
import threading
from contextlib import contextmanager

import numpy as np

from .errors import ValidationError

__all__ = ["empty", "zeros", "reuse_buffers", "buffer_pool_info", "MIN_BYTES", "DEFAULT_LIMIT"]

#: Arrays smaller than this (bytes) are never pooled.
MIN_BYTES = 1 << 20
#: Default limit of the free memory a scope keeps (bytes).
DEFAULT_LIMIT = 1 << 30

_local = threading.local()


def _size_class(nbytes: int) -> int:
    """``nbytes`` rounded up to the next of 8 steps per power of two (at most 12.5 % more)."""
    step = 1 << max(0, nbytes.bit_length() - 4)
    return -(-nbytes // step) * step


class _Scope:
    """Free buffers of one ``reuse_buffers`` block, by size class, and counts of what it lent."""

    def __init__(self, limit: int):
        self.limit = limit
        self.free: dict[int, list] = {}
        self.held = 0
        self.lent = 0
        self.reused = 0
        self.allocated = 0
        self.open = True
        # re-entrant: a lease finalized by a garbage collection that an allocation in
        # this thread triggers while the lock is held gives its memory back here
        self.lock = threading.RLock()

    def take(self, size: int) -> np.ndarray:
        with self.lock:
            bufs = self.free.get(size)
            mem = bufs.pop() if bufs else None
            if mem is not None:
                self.held -= size
                self.reused += 1
            else:
                self.allocated += 1
            self.lent += size
        return np.empty(size, np.uint8) if mem is None else mem

    def give_back(self, mem: np.ndarray) -> None:
        size = mem.shape[0]
        with self.lock:
            self.lent -= size
            if self.open and self.held + size <= self.limit:
                self.free.setdefault(size, []).append(mem)
                self.held += size

    def close(self) -> None:
        with self.lock:
            self.open = False
            self.free.clear()
            self.held = 0


class _Lease:
    """Owner of one pooled buffer while arrays use it; its finalizer returns the buffer to its scope."""

    __slots__ = ("mem", "scope", "interface")

    def __init__(self, mem, scope, shape, dtype):
        self.mem = mem
        self.scope = scope
        self.interface = {"shape": shape, "typestr": dtype.str, "version": 3,
                          "data": (mem.__array_interface__["data"][0], False)}

    @property
    def __array_interface__(self):
        return self.interface

    def __del__(self):
        self.scope.give_back(self.mem)


def _current():
    stack = getattr(_local, "scopes", None)
    return stack[-1] if stack else None


def _pooled(shape, dtype):
    """An uninitialised C-order array on a lent buffer, or None where no scope serves it."""
    scope = _current()
    if scope is None:
        return None
    dtype = np.dtype(dtype)
    shape = tuple(map(int, shape)) if isinstance(shape, (tuple, list)) else (int(shape),)
    nbytes = math.prod(shape) * dtype.itemsize
    if nbytes < MIN_BYTES or scope.limit <= 0:
        return None
    return np.asarray(_Lease(scope.take(_size_class(nbytes)), scope, shape, dtype))


def empty(shape, dtype=np.float64) -> np.ndarray:
    """Like ``numpy.empty`` (C order); inside :func:`reuse_buffers`, large arrays may reuse freed memory."""
    out = _pooled(shape, dtype)
    return np.empty(shape, dtype) if out is None else out


def zeros(shape, dtype=np.float64) -> np.ndarray:
    """Like ``numpy.zeros``; inside :func:`reuse_buffers`, large arrays may reuse freed memory (cleared)."""
    out = _pooled(shape, dtype)
    if out is None:
        return np.zeros(shape, dtype)
    out.fill(0)
    return out


def _limit_value(limit) -> int:
    try:
        v = int(limit)
    except (TypeError, ValueError):
        raise ValidationError(f"limit must be a number of bytes >= 0, got {limit!r}") from None
    if isinstance(limit, bool) or v != limit or v < 0:
        raise ValidationError(f"limit must be a whole number of bytes >= 0, got {limit!r}")
    return v


@contextmanager
def reuse_buffers(limit: int = DEFAULT_LIMIT):
    """Reuse the memory of large arrays across calls inside this block, in this thread.

    Every array of at least 1 MiB that the chain's kernels allocate in the
    block is made from a buffer the block lends; when the last array using a
    buffer is gone (a dropped result, scratch space at the end of a call),
    the buffer goes back to the block, which hands it out again to a later
    allocation of the same size class (sizes rounded up by at most 12.5 %).
    Results that are kept keep their buffers: nothing they hold is ever
    overwritten. At most ``limit`` bytes of free buffers are kept; when the
    block ends all of them are released. Blocks are per thread: other threads
    are unaffected, and may open their own.

    Worth it at N ~ 1e5 grains and more, in a loop over packings, where
    plain calls pay for fresh pages (what they cost, measured with
    ``benchmarks/bench_graphs.py``: docs/graphs.md, "Speed"); at the
    science sizes (N <= 1e4) almost no array reaches 1 MiB.

    Parameters
    ----------
    limit : int
        Most bytes of free buffers kept between calls; 0 keeps none.

    Yields
    ------
    None

    Raises
    ------
    ValidationError
        ``limit`` not a whole number >= 0.

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.fixed_phi(n=64, phi=0.9, rng=1)
    >>> with gg.reuse_buffers(limit=256 << 20):
    ...     sig = [gg.grain_stresses(gg.height_field(gg.void_graph(gg.contacts(pk)))) for _ in range(2)]
    >>> bool((sig[0] == sig[1]).all())
    True
    """
    scope = _Scope(_limit_value(limit))
    stack = getattr(_local, "scopes", None)
    if stack is None:
        stack = _local.scopes = []
    stack.append(scope)
    try:
        yield
    finally:
        stack.remove(scope)
        scope.close()


def buffer_pool_info() -> dict:
    """What this thread's innermost :func:`reuse_buffers` block holds; all zeros outside a block.

    Keys: ``limit`` (bytes), ``held`` (bytes of free buffers kept),
    ``buffers`` (their number), ``in_use`` (bytes lent to arrays still
    alive), ``reused`` and ``allocated`` (counts of large allocations served
    from a free buffer and from new memory).

    Examples
    --------
    >>> import granograph as gg
    >>> gg.buffer_pool_info()["held"]
    0
    >>> with gg.reuse_buffers(limit=1 << 20):
    ...     gg.buffer_pool_info()["limit"]
    1048576
    """
    scope = _current()
    if scope is None:
        return {"limit": 0, "held": 0, "buffers": 0, "in_use": 0, "reused": 0, "allocated": 0}
    with scope.lock:
        return {"limit": scope.limit, "held": scope.held, "buffers": sum(len(b) for b in scope.free.values()),
                "in_use": scope.lent, "reused": scope.reused, "allocated": scope.allocated}
