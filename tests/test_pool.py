"""The buffer pool: large kernel arrays reuse freed buffers, never live ones."""
import threading

import numpy as np
import pytest

import granograph as gg
from granograph import _pool


@pytest.fixture
def small_pool(monkeypatch):
    """Pool every array of 1 KiB and more (the chain on a few hundred grains then runs through it)."""
    monkeypatch.setattr(_pool, "MIN_BYTES", 1024)
    old = gg.set_buffer_pool_limit(64 << 20)
    yield
    gg.set_buffer_pool_limit(old)


def _address(a):
    return a.__array_interface__["data"][0]


def test_a_buffer_is_reused_only_when_nothing_references_it(small_pool):
    a = _pool.empty((1000, 2), np.int64)
    assert not np.shares_memory(_pool.empty((1000, 2), np.int64), a)  # a itself holds its buffer
    keep = a[10:20]                       # a slice of it is still alive
    addr = _address(a)
    del a
    b = _pool.empty((1000, 2), np.int64)
    assert not np.shares_memory(b, keep)  # the slice keeps the whole buffer taken
    del keep
    c = _pool.empty(2000, np.int64)       # same size class: the freed buffer comes back
    assert _address(c) == addr
    assert gg.buffer_pool_info()["reused"] >= 1
    del b, c


def test_frozen_results_do_not_block_reuse_and_get_a_writeable_buffer(small_pool):
    a = _pool.zeros(5000)
    a.base.setflags(write=False)          # what the value types do to their arrays
    del a
    b = _pool.empty(5000)
    b[:] = 1.0                            # writeable again
    z = _pool.zeros(5000)
    assert not z.any() and not np.shares_memory(b, z)


def test_limit_bounds_what_is_kept_and_zero_switches_it_off(small_pool):
    gg.set_buffer_pool_limit(1 << 20)
    arrays = [_pool.empty(100_000) for _ in range(4)]   # 800 kB each: only one fits under 1 MiB
    info = gg.buffer_pool_info()
    assert info["held"] <= 1 << 20 and info["in_use"] <= info["held"]
    del arrays
    gg.set_buffer_pool_limit(0)
    assert gg.buffer_pool_info()["held"] == 0
    plain = _pool.empty(100_000)
    assert plain.base is None             # off: plain numpy arrays
    with pytest.raises(gg.ValidationError, match="limit"):
        gg.set_buffer_pool_limit(-1)


def test_threads_never_share_a_live_buffer(small_pool):
    live = []
    lock = threading.Lock()

    def work():
        for _ in range(50):
            a = _pool.empty(3000, np.int64)
            a[:] = threading.get_ident()
            with lock:
                live.append(a)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(np.all(a == a[0]) for a in live)        # nobody wrote into another thread's array
    bases = {_address(a) for a in live}
    assert len(bases) == len(live)


def _chain(pk):
    net = gg.contacts(pk)
    v = gg.void_graph(net)
    h = gg.height_field(v)
    return net, v, h, gg.grain_stresses(h), gg.grain_cells(v)


def _arrays(results):
    net, v, h, s, cells = results
    return {"forces": net.forces, "edges": net.edges, "rattlers": net.rattlers, "void_of": v.void_of,
            "corner_images": v.corner_images, "rotation": v.rotation, "centers": v.centers, "heights": h.heights,
            "stress": s, "areas": cells.areas}


def test_kept_results_survive_later_chains_and_match_the_unpooled_chain(small_pool):
    pk = gg.fixed_phi(256, 0.9, rng=3)
    first = _chain(pk)
    snapshot = {k: a.copy() for k, a in _arrays(first).items()}
    other = gg.fixed_phi(256, 0.95, rng=4)
    for _ in range(3):                    # churn the pool with another packing's arrays
        _chain(other)
        _chain(pk)
    for k, a in _arrays(first).items():
        np.testing.assert_array_equal(a, snapshot[k], err_msg=k)
    assert gg.buffer_pool_info()["reused"] > 0
    gg.set_buffer_pool_limit(0)
    plain = _arrays(_chain(pk))
    for k, a in plain.items():
        np.testing.assert_array_equal(a, snapshot[k], err_msg=k)
