"""A cache of large array buffers, reused by the kernels' outputs and scratch space.

At N ~ 1e5 - 1e6 grains one pass of the graph chain allocates a few hundred
MB of arrays and drops most of them when its results are dropped. The C
allocator hands such memory back to the system, so the next call takes every
page afresh (page faults, pages zeroed by the kernel): about a sixth of the
chain's time at N = 262144. The pool keeps the buffers instead and hands a
buffer out again only when nothing references it any more: every array the
pool gives out is a view of one of its buffers, and any array made from that
view (a slice, a reshape) references the same buffer, so a buffer whose
reference count is the pool's own is free. Arrays under ``MIN_BYTES`` come
from numpy directly.

:func:`granograph.set_buffer_pool_limit` bounds (or, with 0, switches off)
what the pool keeps; :func:`granograph.buffer_pool_info` says what it holds.
"""
from __future__ import annotations

import math
import sys
import threading

import numpy as np

__all__ = ["empty", "zeros", "scratch", "set_buffer_pool_limit", "buffer_pool_info", "MIN_BYTES"]

#: Arrays smaller than this (bytes) are not pooled.
MIN_BYTES = 1 << 20
#: Default limit of the memory the pool keeps (bytes).
DEFAULT_LIMIT = 1 << 30


def _count_of_a_free_buffer() -> int:
    """What ``sys.getrefcount(buffers[k])`` says of a buffer that only its list holds.

    Measured rather than assumed, since whether the call's own argument is
    counted is an interpreter detail; a buffer any array still uses counts more.
    """
    probe = [np.empty(1, np.uint8)]
    return sys.getrefcount(probe[0])


_FREE_COUNT = _count_of_a_free_buffer()


def _size_class(nbytes: int) -> int:
    """``nbytes`` rounded up to the next of 8 steps per power of two (at most 12.5 % more)."""
    step = 1 << max(0, nbytes.bit_length() - 4)
    return -(-nbytes // step) * step


class _Pool:
    def __init__(self, limit: int):
        self.limit = int(limit)
        self.buffers: dict[int, list] = {}
        self.held = 0
        self.reused = 0
        self.allocated = 0
        self.lock = threading.Lock()

    def _free_index(self, bufs) -> int:
        for k in range(len(bufs)):
            if sys.getrefcount(bufs[k]) == _FREE_COUNT:
                return k
        return -1

    def _evict(self, need: int) -> None:
        """Drop free buffers, largest first, until ``need`` more bytes fit under the limit."""
        for size in sorted(self.buffers, reverse=True):
            bufs = self.buffers[size]
            while self.held + need > self.limit:
                k = self._free_index(bufs)
                if k < 0:
                    break
                del bufs[k]
                self.held -= size
            if self.held + need <= self.limit:
                return

    def take(self, nbytes: int) -> np.ndarray:
        """A uint8 buffer of at least ``nbytes`` that nothing else references."""
        size = _size_class(nbytes)
        with self.lock:
            bufs = self.buffers.setdefault(size, [])
            k = self._free_index(bufs)
            if k >= 0:
                buf = bufs[k]
                buf.setflags(write=True)  # results made from it earlier were frozen, and are gone
                self.reused += 1
                return buf
            self.allocated += 1
            if self.held + size > self.limit:
                self._evict(size)
            buf = np.empty(size, np.uint8)
            if self.held + size <= self.limit:
                bufs.append(buf)
                self.held += size
            return buf


_POOL = _Pool(DEFAULT_LIMIT)


def _nbytes(shape, dtype) -> int:
    n = math.prod(shape) if isinstance(shape, (tuple, list)) else int(shape)
    return n * np.dtype(dtype).itemsize


def _pooled_view(shape, dtype):
    """An uninitialised C-order view of a pool buffer, or None for an array the pool does not serve."""
    nbytes = _nbytes(shape, dtype)
    if nbytes < MIN_BYTES or _POOL.limit <= 0:
        return None
    return _POOL.take(nbytes)[:nbytes].view(dtype).reshape(shape)


def empty(shape, dtype=np.float64) -> np.ndarray:
    """Like ``numpy.empty`` (C order); large arrays are views of a pooled buffer."""
    out = _pooled_view(shape, dtype)
    return np.empty(shape, dtype) if out is None else out


def zeros(shape, dtype=np.float64) -> np.ndarray:
    """Like ``numpy.zeros``; large arrays are views of a pooled buffer, cleared."""
    out = _pooled_view(shape, dtype)
    if out is None:
        return np.zeros(shape, dtype)
    out.fill(0)
    return out


def scratch(dtype, *sizes):
    """Views of one uninitialised ``dtype`` allocation, of the given lengths, in order.

    One allocation instead of several: one pool buffer (big enough for huge pages).
    """
    buf = empty(int(sum(sizes)), dtype)
    out = []
    a = 0
    for s in sizes:
        out.append(buf[a:a + s])
        a += s
    return out


def set_buffer_pool_limit(nbytes: int) -> int:
    """Set how much memory (bytes) the buffer pool may keep; 0 switches it off. Returns the old limit.

    Free buffers over the new limit are released at once; buffers still in
    use stay until their arrays are gone (and are then released on the next
    allocation that needs room).
    """
    nbytes = int(nbytes)
    if nbytes < 0:
        from .errors import ValidationError

        raise ValidationError(f"buffer pool limit must be >= 0 bytes, got {nbytes}")
    with _POOL.lock:
        old = _POOL.limit
        _POOL.limit = nbytes
        _POOL._evict(0)
    return old


def buffer_pool_info() -> dict:
    """What the pool holds: ``limit``, ``held`` (bytes in its buffers), ``buffers``,
    ``in_use`` (bytes referenced by live arrays), ``reused`` and ``allocated`` (counts of takes)."""
    with _POOL.lock:
        in_use = 0
        count = 0
        for size, bufs in _POOL.buffers.items():
            for k in range(len(bufs)):
                count += 1
                if sys.getrefcount(bufs[k]) > _FREE_COUNT:
                    in_use += size
        return {"limit": _POOL.limit, "held": _POOL.held, "buffers": count, "in_use": in_use,
                "reused": _POOL.reused, "allocated": _POOL.allocated}
