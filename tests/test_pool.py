"""Buffer reuse only inside ``gg.reuse_buffers()``: freed memory only, nothing kept after the block."""
import ast
import gc
import threading
from pathlib import Path

import numpy as np
import pytest

import granograph as gg
from granograph import _pool


@pytest.fixture
def small_arrays(monkeypatch):
    """Pool arrays from 1 kB so that small test arrays go through the scope."""
    monkeypatch.setattr(_pool, "MIN_BYTES", 1024)


def _address(a):
    return a.__array_interface__["data"][0]


def _in_fresh_thread(fn):
    """``fn()`` run in a new thread, which has no scope (scopes are per thread, and the suite may run in one)."""
    out = []
    t = threading.Thread(target=lambda: out.append(fn()))
    t.start()
    t.join()
    assert out, "the function raised in its thread"
    return out[0]


def test_outside_a_scope_arrays_are_plain_numpy(small_arrays):
    def check():
        a = _pool.empty((1000, 2), np.int64)
        assert a.base is None and a.flags.writeable
        z = _pool.zeros(5000)
        assert z.base is None and not z.any()
        assert gg.buffer_pool_info() == {"limit": 0, "held": 0, "buffers": 0, "in_use": 0, "reused": 0,
                                         "allocated": 0}
        return True

    assert _in_fresh_thread(check)


def test_freed_memory_is_reused_and_live_memory_never_is(small_arrays):
    with gg.reuse_buffers():
        a = _pool.empty((1000, 2), np.int64)
        a[:] = 7
        b = _pool.empty((1000, 2), np.int64)        # a is alive: fresh memory
        assert not np.shares_memory(a, b)
        b[:] = -1
        assert (a == 7).all()
        view = a[10:20]                                # a view keeps the buffer in use
        addr = _address(a)
        del a
        c = _pool.empty(2000, np.int64)
        assert _address(c) != addr
        c[:] = 3
        assert (view == 7).all()
        del view
        d = _pool.empty(2000, np.int64)                # same size class: the freed buffer comes back
        assert _address(d) == addr
        info = gg.buffer_pool_info()
        assert info["reused"] == 1 and info["allocated"] == 3 and info["in_use"] >= 3 * 16000


def test_frozen_results_are_released_and_zeros_are_cleared(small_arrays):
    with gg.reuse_buffers():
        a = _pool.empty(5000)
        a[:] = 1.0
        a.setflags(write=False)                        # as value types freeze their arrays
        addr = _address(a)
        del a
        z = _pool.zeros(5000)
        assert _address(z) == addr and z.flags.writeable and not z.any()


def test_nothing_is_held_after_the_scope_and_later_frees_are_dropped(small_arrays):
    with gg.reuse_buffers():
        kept = _pool.empty(100_000)
        kept[:] = 2.0
        gone = _pool.empty(100_000)
        del gone
        assert gg.buffer_pool_info()["held"] > 0
        scope = _pool._current()
    assert scope.held == 0 and not scope.free
    del kept                                           # freed after the block: not kept anywhere
    assert scope.held == 0 and not scope.free and scope.lent == 0
    assert _pool._current() is not scope


def test_limit_bounds_what_is_kept_and_nested_scopes_are_separate(small_arrays):
    with gg.reuse_buffers(limit=1 << 20):
        arrays = [_pool.empty(100_000) for _ in range(4)]   # 800 kB each: only one fits under 1 MiB
        del arrays
        info = gg.buffer_pool_info()
        assert info["held"] <= 1 << 20 and info["buffers"] == 1
        with gg.reuse_buffers(limit=0):
            inner = _pool.empty(100_000)
            assert inner.base is None                  # limit 0 keeps nothing: plain numpy
            assert gg.buffer_pool_info()["limit"] == 0
        assert gg.buffer_pool_info()["buffers"] == 1
    with pytest.raises(gg.ValidationError, match="limit"):
        with gg.reuse_buffers(limit=-1):
            pass
    with pytest.raises(gg.ValidationError, match="limit"):
        with gg.reuse_buffers(limit=1.5):
            pass


def test_threads_use_their_own_scopes_and_never_share_a_live_buffer(small_arrays):
    live = []
    lock = threading.Lock()
    inside = []

    def work():
        with gg.reuse_buffers():
            inside.append(_pool._current())
            for k in range(50):
                a = _pool.empty(3000, np.int64)
                a[:] = threading.get_ident()
                if k % 2:
                    with lock:
                        live.append(a)
                del a                                  # the other half is freed and reused

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len({id(s) for s in inside}) == 4
    assert all(_pool._current() is not s for s in inside)   # the threads' scopes are not this thread's
    assert all(np.all(a == a[0]) for a in live)        # nobody wrote into another live array
    assert len({_address(a) for a in live}) == len(live)


def test_a_result_freed_in_another_thread_goes_back_to_its_own_scope(small_arrays):
    with gg.reuse_buffers():
        a = _pool.empty(10_000)
        addr = _address(a)
        box = [a]
        del a
        t = threading.Thread(target=box.clear)
        t.start()
        t.join()
        assert _address(_pool.empty(10_000)) == addr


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


def test_kept_results_survive_later_chains_and_match_the_chain_outside_a_scope(small_arrays):
    pk = gg.fixed_phi(256, 0.9, rng=3)
    other = gg.fixed_phi(256, 0.95, rng=4)
    plain = _in_fresh_thread(lambda: {k: a.copy() for k, a in _arrays(_chain(pk)).items()})
    with gg.reuse_buffers():
        first = _chain(pk)
        for k, a in _arrays(first).items():
            np.testing.assert_array_equal(a, plain[k], err_msg=k)
        for _ in range(3):                    # churn the scope with another packing's arrays, dropped each time
            _chain(other)
            _chain(pk)
        assert gg.buffer_pool_info()["reused"] > 0
        for k, a in _arrays(first).items():   # the kept results were never overwritten
            np.testing.assert_array_equal(a, plain[k], err_msg=k)
        again = _arrays(_chain(pk))           # a result built from reused memory is the same
        for k, a in again.items():
            np.testing.assert_array_equal(a, plain[k], err_msg=k)
    for k, a in _arrays(first).items():       # and stays so after the block
        np.testing.assert_array_equal(a, plain[k], err_msg=k)


def test_kernels_import_nothing_from_granograph():
    root = Path(gg.__file__).parent / "_kernels"
    for path in root.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert node.level <= 1 and not (node.module or "").startswith("granograph"), (path.name, node.module)
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith("granograph") for a in node.names), path.name


def test_graph_views_leave_the_garbage_collector_alone(monkeypatch):
    def refuse():
        raise AssertionError("a library call switched the garbage collector off")

    monkeypatch.setattr(gc, "disable", refuse)
    net = gg.contacts(gg.fixed_phi(64, 0.9, rng=1))
    v = gg.void_graph(net)
    assert net.graph().number_of_edges() == int(net.active.sum())
    assert v.graph(gg.height_field(v)).number_of_nodes() == v.n_voids
