"""Ensembles and analyses on any executor: the local pool, a pool of one's own, dask.distributed; faults on each.

A worker death is made deterministic: :func:`crashing` wraps the tasks of a
dask run in :func:`crash_tasks.crash_once`, so that the first task to start, on
whatever worker, ends its process with ``os._exit`` (a marker file makes it the
first attempt only); every task that runs to the end appends its member index
to a log. A dask cluster goes two ways: a ``distributed.Client`` is mapped on
by the dask adapter (``_dask.imap``); ``client.get_executor()``, like any other
executor, is driven through its concurrent.futures ``submit`` by the local
engine (``_local.imap``). The fault tests run both.
"""
import functools
import json
import os
import socket
import sys
import threading
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np
import pytest

import crash_tasks
import granograph as gg
from crash_tasks import crash_always, crash_once, pid_after
from granograph import _dask, _local, _parallel
from granograph.cli import main
from granograph.generate.ensemble import CORRUPT_DIR, member_path

distributed = pytest.importorskip("distributed")

PARAMS = dict(n=64, phi=0.9)
COUNT = 6


WAYS = ("client", "client.get_executor()")


def engine_of(way, client):
    """``client`` itself (the dask adapter's map) or its executor (the local engine's, through ``submit``)."""
    return client if way == "client" else client.get_executor()


def crashing(way, client, monkeypatch, crash, *args):
    """The engine of ``client`` named by ``way``, every chunk of it run inside ``crash(*args, ...)``."""
    monkeypatch.setattr(_local, "run_chunk", functools.partial(crash, *args, _local.run_chunk))
    return engine_of(way, client)


def _logged(log):
    return sorted(int(k) for line in open(log) for k in line.split())


def _arrays(paths):
    """The arrays of each file, bit for bit, with its ensemble record, seed and FIRE step count.

    (Not the whole metadata: it may hold measured costs, such as timings, that differ from run to run.)
    """
    out = []
    for p in paths:
        pk = gg.load(p)
        m = pk.metadata_dict()
        lo = b"" if pk.positions_lo is None else pk.positions_lo.tobytes()  # double-double positions, when kept
        out.append((pk.positions.tobytes(), lo, pk.radii.tobytes(), pk.species.tobytes(), pk.box.lengths.tobytes(),
                    json.dumps(m["ensemble"], sort_keys=True), m["seed"], m["steps"]))
    return out


@pytest.fixture(scope="module")
def client():
    import cloudpickle

    # the workers need the crash wrapper; send it by value rather than rely on their sys.path
    cloudpickle.register_pickle_by_value(crash_tasks)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=40) as cluster, distributed.Client(cluster) as c:
        yield c
    cloudpickle.unregister_pickle_by_value(crash_tasks)


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    d = tmp_path_factory.mktemp("serial")
    return _arrays(gg.make_ensemble("fixed-phi", COUNT, d, seed=11, **PARAMS))


def test_every_engine_makes_the_serial_files(tmp_path, client, serial):
    assert _arrays(gg.make_ensemble("fixed-phi", COUNT, tmp_path / "pool", seed=11, workers=2, **PARAMS)) == serial
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as own:  # a pool of one's own
        got = gg.make_ensemble("fixed-phi", COUNT, tmp_path / "own", seed=11, executor=own, **PARAMS)
    assert _arrays(got) == serial
    got = gg.make_ensemble("fixed-phi", COUNT, tmp_path / "dask", seed=11, executor=client.get_executor(), **PARAMS)
    assert _arrays(got) == serial
    # the client itself is taken for its executor
    got = gg.make_ensemble("fixed-phi", COUNT, tmp_path / "client", seed=11, executor=client, **PARAMS)
    assert _arrays(got) == serial


@pytest.mark.parametrize("way", WAYS + ("client.get_executor(pure=False, retries=1)",))
@pytest.mark.parametrize("chunk", [None, 1, 4])
def test_a_client_and_its_executors_map_in_item_order(client, way, chunk):
    ex = client.get_executor(pure=False, retries=1) if "retries" in way else engine_of(way, client)
    items = [(k, 7) for k in range(23)]
    assert _parallel.map_items(divmod, items, executor=ex, chunk=chunk) == [divmod(*it) for it in items]
    seen = sorted(i for i, _ in _parallel.imap_items(divmod, items, executor=ex, chunk=chunk))
    assert seen == list(range(len(items)))  # every item once


class Watched(distributed.Client):
    """A client that fails when code of granograph reads one of its private attributes."""

    def __getattribute__(self, name):
        if name.startswith("_") and not name.startswith("__"):
            caller = sys._getframe(1).f_globals.get("__name__", "")
            if caller.split(".")[0] == "granograph":
                raise AssertionError(f"{caller} read the private attribute Client.{name}")
        return super().__getattribute__(name)


def test_the_dask_adapter_uses_the_public_client_only(client):
    watched = Watched(client.scheduler.address, set_as_default=False)
    try:
        items = [(k, 5) for k in range(12)]
        assert _parallel.map_items(divmod, items, executor=watched) == [divmod(*it) for it in items]
        with _parallel.engine(1, watched) as ex:
            assert ex is watched
            assert _parallel.map_items(divmod, items, executor=ex, chunk=5) == [divmod(*it) for it in items]
    finally:
        watched.close()


@pytest.mark.parametrize("way", WAYS)
def test_dask_worker_killed_mid_task_loses_only_that_task(tmp_path, client, serial, monkeypatch, way):
    before = set(client.run(os.getpid).values())
    ex = crashing(way, client, monkeypatch, crash_once, str(tmp_path / "marker"), str(tmp_path / "log"))
    got = gg.make_ensemble("fixed-phi", COUNT, tmp_path / "e", seed=11, executor=ex, **PARAMS)
    assert (tmp_path / "marker").exists()  # a task did kill its worker
    assert _arrays(got) == serial
    # the killed task ran again elsewhere; no finished one was made twice
    assert _logged(tmp_path / "log") == list(range(COUNT))
    client.wait_for_workers(2, timeout=60)
    assert set(client.run(os.getpid).values()) != before  # the nanny replaced the dead worker process


@pytest.mark.parametrize("way", WAYS)
def test_a_task_that_kills_its_dask_workers_stops_the_run(tmp_path, client, monkeypatch, way):
    # dask gives up on a task after allowed-failures worker deaths (3 by default; none here, to be quick)
    monkeypatch.setattr(client.cluster.scheduler, "allowed_failures", 0)
    ex = crashing(way, client, monkeypatch, crash_always)
    with pytest.raises(gg.GranographError, match="a task killed every dask worker it ran on"):
        gg.make_ensemble("fixed-phi", 1, tmp_path, seed=1, executor=ex, **PARAMS)
    client.wait_for_workers(2, timeout=60)


@pytest.mark.parametrize("way", WAYS)
def test_cancelled_dask_tasks_stop_the_run_with_a_clear_error(client, monkeypatch, way):
    # as when the client is closed or the scheduler stops under a run
    ex = engine_of(way, client)

    def cancel_all():
        client.cancel([distributed.Future(key, client) for key in list(client.futures)])

    timer = threading.Timer(1.0, cancel_all)
    timer.start()
    try:
        with pytest.raises(gg.GranographError, match="the executor cancelled a task"):
            _parallel.map_items(pid_after, [(3.0,)] * 4, executor=ex, chunk=1)
    finally:
        timer.join()


class CrashOncePool(ProcessPoolExecutor):
    """The local pool, its tasks wrapped in :func:`crash_tasks.crash_once` (files named by the test)."""

    files = ()

    def submit(self, fn, *args, **kwargs):
        return super().submit(crash_once, *self.files, fn, *args, **kwargs)


class CrashAlwaysPool(ProcessPoolExecutor):
    def submit(self, fn, *args, **kwargs):
        return super().submit(crash_always, fn, *args, **kwargs)


def test_local_pool_is_rebuilt_after_a_dead_worker(tmp_path, monkeypatch, capfd, serial):
    import functools

    monkeypatch.setattr(CrashOncePool, "files", (str(tmp_path / "marker"), str(tmp_path / "log")))
    monkeypatch.setattr(_local, "ProcessPoolExecutor", CrashOncePool)
    # the chunks this process runs itself are logged too (the pool's are, by crash_once)
    monkeypatch.setattr(_local, "run_chunk", functools.partial(crash_tasks.logged_chunk, str(tmp_path / "log")))
    got = gg.make_ensemble("fixed-phi", COUNT, tmp_path / "e", seed=11, workers=2, progress=True, **PARAMS)
    assert (tmp_path / "marker").exists()
    assert "a worker process died; restarting the pool" in capfd.readouterr().err
    assert _arrays(got) == serial
    assert set(_logged(tmp_path / "log")) == set(range(COUNT))  # every member came from a finished task


def test_local_pool_restarts_are_bounded(monkeypatch):
    monkeypatch.setattr(_local, "MAX_RESTARTS", 0)  # no rebuild allowed: the first death ends the run
    monkeypatch.setattr(_local, "ProcessPoolExecutor", CrashAlwaysPool)
    with pytest.raises(gg.GranographError, match="worker processes died 1 time "):
        _parallel.map_items(divmod, [(7, 2), (9, 4)], workers=2, chunk=2)  # one task: a pool of one process


def test_engine_lends_one_pool_to_several_maps():
    with _parallel.engine(2) as ex:
        first = _parallel.map_items(pid_after, [(0.1,)] * 4, executor=ex, chunk=1)
        second = _parallel.map_items(pid_after, [(0.1,)] * 4, executor=ex, chunk=1)
    # one spawned worker, the same for both maps, and this process, which takes chunks too
    spawned = (set(first) | set(second)) - {os.getpid()}
    assert len(spawned) == 1 and spawned <= set(first) and spawned <= set(second)
    assert os.getpid() in set(first) | set(second)
    assert ex._pool is None  # shut down with the block
    with _parallel.engine(1) as ex:
        assert ex is None  # one worker: this process


def test_a_broken_pool_of_ones_own_stops_the_run(tmp_path):
    with CrashAlwaysPool(1, mp_context=get_context("spawn")) as own:
        with pytest.raises(gg.GranographError, match="executor died"):
            gg.make_ensemble("fixed-phi", 2, tmp_path, seed=1, executor=own, **PARAMS)


def test_truncated_garbage_and_misplaced_files_are_redone(tmp_path, capfd, serial):
    paths = gg.make_ensemble("fixed-phi", COUNT, tmp_path, seed=11, **PARAMS)
    data = open(paths[1], "rb").read()
    with open(paths[1], "wb") as fh:
        fh.write(data[: len(data) // 3])
    with open(paths[2], "wb") as fh:
        fh.write(b"\x00garbage" * 100)
    os.replace(paths[4], paths[3])  # member 4's file where member 3 belongs
    kept = os.stat(paths[0]).st_mtime_ns
    got = gg.make_ensemble("fixed-phi", COUNT, tmp_path, seed=11, progress=True, **PARAMS)
    err = capfd.readouterr().err
    assert "3 corrupt file(s) moved to" in err and "packing-00003.npz" in err
    assert sorted(os.listdir(tmp_path / CORRUPT_DIR)) == ["packing-00001.npz", "packing-00002.npz",
                                                          "packing-00003.npz"]
    assert _arrays(got) == serial
    assert os.stat(paths[0]).st_mtime_ns == kept  # good files are not rewritten
    assert gg.open_ensemble(tmp_path).usable.all()  # the .corrupt folder is not read as packings


def test_analysis_on_dask_equals_serial(tmp_path, client):
    d = tmp_path / "e"
    gg.make_ensemble("fixed-phi", 4, d, seed=2, n=128, phi=0.92)
    ref = gg.analyze(d, m=[8, 16])
    for ex in (client, client.get_executor()):
        got = gg.analyze(d, m=[8, 16], executor=ex)
        assert json.dumps(got.to_dict()) == json.dumps(ref.to_dict())
        # the samples too, array for array
        for m in (8, 16):
            for name in ("gamma", "kappa", "blocks", "offsets", "packings", "gamma_n", "closure_error"):
                assert np.array_equal(getattr(got.samples[m], name), getattr(ref.samples[m], name)), name


def test_cli_on_dask_generate_and_analyze(tmp_path, capsys, monkeypatch, client, serial):
    args = ["generate", "fixed-phi", "--n", "64", "--phi", "0.9", "--seed", "11", "--count", str(COUNT)]
    assert main(args + ["--out-dir", str(tmp_path / "e"), "--scheduler", client.scheduler.address, "--quiet"]) == 0
    assert _arrays(member_path(tmp_path / "e", k, COUNT) for k in range(COUNT)) == serial
    capsys.readouterr()
    assert main(["analyze", str(tmp_path / "e"), "--m", "8", "--json", "--quiet"]) == 0
    want = capsys.readouterr().out
    assert main(["analyze", str(tmp_path / "e"), "--m", "8", "--json", "--quiet", "--dask-local", "2"]) == 0
    assert capsys.readouterr().out == want
    # relative folders reach remote workers as absolute paths (theirs is another working directory)
    monkeypatch.chdir(tmp_path)
    assert main(["analyze", "e", "--m", "8", "--json", "--quiet", "--scheduler", client.scheduler.address]) == 0
    assert capsys.readouterr().out == want


def test_cli_reproduce_hands_the_cluster_to_the_study(tmp_path, capsys, monkeypatch, client):
    seen = {}

    def fake(scale, out_dir, *, workers=1, executor=None, progress=True):
        seen.update(out_dir=out_dir, workers=workers, nthreads=sum(executor.nthreads().values()))
        return {"comparison": []}

    monkeypatch.setattr(gg.study, "reproduce", fake)
    monkeypatch.chdir(tmp_path)
    assert main(["reproduce", "-o", "out", "--scheduler", client.scheduler.address, "--quiet"]) == 0
    # a remote worker's working directory is not ours: the study gets an absolute folder
    assert seen == {"out_dir": str(tmp_path / "out"), "workers": 1, "nthreads": 2}
    assert main(["reproduce", "-o", str(tmp_path), "--scheduler", client.scheduler.address, "--workers", "2"]) == 2
    assert "give one of --workers, --scheduler and --dask-local" in capsys.readouterr().err


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("extra, env, code, message", [
    (["--scheduler", "tcp://127.0.0.1:{port}"], {"GRANOGRAPH_DASK_TIMEOUT": "1"}, 1,
     "cannot reach the dask scheduler at tcp://127.0.0.1:{port} within 1 s (set GRANOGRAPH_DASK_TIMEOUT"),
    (["--scheduler", "not an address"], {}, 2, "scheduler address must be SCHEME://HOST:PORT"),
    (["--scheduler", "tcp://host:99999"], {}, 2, "scheduler address must be SCHEME://HOST:PORT"),
    (["--scheduler", "127.0.0.1:{port}"], {"GRANOGRAPH_DASK_TIMEOUT": "soon"}, 2,
     "GRANOGRAPH_DASK_TIMEOUT must be a positive number of seconds"),
    (["--dask-local", "0"], {}, 2, "dask-local must be an integer >= 1"),
    (["--dask-local", "2", "--workers", "2"], {}, 2, "give one of --workers, --scheduler and --dask-local"),
])
def test_cli_engine_errors_are_one_line(tmp_path, capsys, monkeypatch, extra, env, code, message):
    port = _free_port()
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    extra = [a.format(port=port) for a in extra]
    assert main(["analyze", str(tmp_path), "--m", "8"] + extra) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("granograph: error: ")
    assert message.format(port=port) in err


def test_missing_extra_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now raises ImportError
    args = ["generate", "fixed-phi", "--n", "64", "--phi", "0.9", "--seed", "1", "--count", "2",
            "--out-dir", str(tmp_path), "--dask-local", "2"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err == "granograph: error: dask.distributed is not installed: pip install 'granograph[dask]'\n"
    assert main(["generate", "fixed-phi", "--n", "64", "--phi", "0.9", "-o", str(tmp_path / "x.npz"),
                 "--scheduler", "tcp://h:1"]) == 2
    assert "--scheduler go with --count" in capsys.readouterr().err


def test_workers_and_executor_together_are_refused(tmp_path):
    with ProcessPoolExecutor(1) as own:
        with pytest.raises(gg.ValidationError, match=r"workers or executor.*workers=2.*ProcessPoolExecutor"):
            gg.make_ensemble("fixed-phi", 2, tmp_path, seed=1, workers=2, executor=own, **PARAMS)
        with pytest.raises(gg.ValidationError, match="workers or executor"):
            gg.analyze(tmp_path, workers=2, executor=own)
        with pytest.raises(gg.ValidationError, match="workers or executor"):
            gg.study.reproduce("quick", tmp_path, workers=2, executor=own, progress=False)
    with pytest.raises(gg.ValidationError, match="executor must be a concurrent.futures.Executor"):
        gg.make_ensemble("fixed-phi", 2, tmp_path, seed=1, executor="tcp://h:1", **PARAMS)


def test_guided_chunks_cover_the_items_once_in_order():
    from hypothesis import given, strategies as st

    @given(st.integers(0, 5000), st.integers(1, 64))
    def check(n, width):
        bounds = _local.guided_chunks(n, width)
        assert [a for a, _ in bounds] == ([0] + [b for _, b in bounds[:-1]] if bounds else [])
        assert (bounds[-1][1] if bounds else 0) == n
        sizes = [b - a for a, b in bounds]
        assert all(1 <= s <= 64 for s in sizes)
        # shrinking toward the end: the last chunks are single items whenever there are many items
        if n >= 4 * width:
            assert sizes[-1] == 1 and sizes == sorted(sizes, reverse=True)

    check()


@pytest.mark.parametrize("way", WAYS)
def test_dask_tasks_always_run_even_when_equal_to_one_held(tmp_path, client, way):
    # dask's default (pure=True, also an executor's from client.get_executor()) names a task by its arguments
    # and hands back the result of an equal task still held, without running it: a packing file deleted and
    # made again would never be written
    ex = engine_of(way, client)
    paths = gg.make_ensemble("fixed-phi", 2, tmp_path, seed=3, executor=ex, **PARAMS)
    held = [client.submit(os.getpid)]  # keep the client busy holding something, as a session would
    os.remove(paths[1])
    again = gg.make_ensemble("fixed-phi", 2, tmp_path, seed=3, executor=ex, **PARAMS)
    assert os.path.exists(paths[1]) and _arrays(again) == _arrays(paths)
    del held
    assert _parallel.check_engine(1, ex)[1] is ex  # taken as it is
    # the same call, run twice, its first result held meanwhile
    first = client.submit(_local.run_chunk, os.urandom, [(8,)], pure=True)
    calls = [first.result(), _parallel.map_items(os.urandom, [(8,)], executor=ex),
             _parallel.map_items(os.urandom, [(8,)], executor=ex)]
    assert len({c[0] for c in calls}) == 3


def test_dask_local_cluster_keeps_glibc_malloc_defaults_and_quiet_callbacks():
    # in a fresh process, as `--dask-local` runs (a dask nanny writes its worker settings into the
    # environment of the process that starts it, so after the module's cluster this one carries them)
    import subprocess

    code = ("import os\n"
            "from granograph import _dask as p\n"
            "def worker(dask_worker):\n"
            "    calls = {k: c.callback_time for k, c in dask_worker.periodic_callbacks.items()}\n"
            "    return (os.environ.get(p.DASK_MALLOC_VARIABLE), os.environ.get('OMP_NUM_THREADS'),\n"
            "            calls.get('tick'), calls.get('memory_monitor'), calls.get('monitor'), 'profile' in calls)\n"
            "def scheduler(dask_scheduler):\n"
            "    return dask_scheduler.periodic_callbacks['tick'].callback_time\n"
            "if __name__ == '__main__':\n"
            "    with p.dask_client(local=1) as client:\n"
            "        env = client.run(worker)\n"
            "        tick = client.run_on_scheduler(scheduler)\n"
            "    print(repr(list(env.values())), tick)\n")
    env = {k: v for k, v in os.environ.items() if k != _dask.DASK_MALLOC_VARIABLE}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    # dask's other worker settings are kept; the event-loop ticks, the memory and system monitors run every
    # 1, 1 and 5 s (dask: 20 ms, 100 ms, 500 ms), the dashboard's profiler not at all
    assert out.stdout.strip().splitlines()[-1] == "[(None, '1', 1000, 1000, 5000, False)] 1000"


def test_dask_chunks_are_released_once_fetched(client):
    # a map must not keep every result on the workers until it ends (analyze over thousands of packings)
    import time

    def in_memory(dask_scheduler):
        return sum(ts.state == "memory" for ts in dask_scheduler.tasks.values())

    # tasks that finish one at a time: the results come a batch of one at a time
    items = [(0.05 * k,) for k in range(8)]
    results = _parallel.imap_items(pid_after, items, executor=client, chunk=1)
    got = [next(results) for _ in items]  # every result, the map not closed yet
    deadline = time.monotonic() + 10
    while client.run_on_scheduler(in_memory) > 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert client.run_on_scheduler(in_memory) <= 2  # the last batch at most, not all 8
    results.close()
    assert sorted(i for i, _ in got) == list(range(8))


def test_dask_client_that_is_not_the_default_one():
    # a client made with set_as_default=False (and no other in the process): granograph waits on that
    # client's own loop (distributed.as_completed would take the default client's, and fail without one)
    import subprocess

    code = ("import logging, distributed\n"
            "from granograph import _parallel as p\n"
            "if __name__ == '__main__':\n"
            "    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=':0',\n"
            "                                  silence_logs=logging.ERROR) as cluster:\n"
            "        client = distributed.Client(cluster.scheduler_address, set_as_default=False)\n"
            "        print(p.map_items(divmod, [(k, 7) for k in range(20)], executor=client, chunk=3))\n"
            "        print(p.map_items(divmod, [(k, 7) for k in range(20)], executor=client.get_executor(), chunk=3))\n"
            "        client.close()\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-2:] == [repr([divmod(k, 7) for k in range(20)])] * 2


def test_fits_in_pieces_of_any_size_give_the_same_analysis(tmp_path, monkeypatch):
    from granograph.analysis import fits

    d = tmp_path / "e"
    gg.make_ensemble("fixed-phi", 6, d, seed=4, n=128, phi=0.92)
    ref = json.dumps(gg.analyze(d, m=[8], constraints="gamma,area").to_dict())
    monkeypatch.setattr(fits, "PAIRS_PER_TASK", 1)
    assert json.dumps(gg.analyze(d, m=[8], constraints="gamma,area", workers=2).to_dict()) == ref
