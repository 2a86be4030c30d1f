"""The local map engine (granograph._local) and the map that picks an engine (granograph._parallel), without dask.

The engine knows nothing of dask: it imports none of it and names none of its types, and a whole run on
this process or the local pool leaves dask unimported. (The dask adapter's own tests, which need the
``dask`` extra, are in test_distributed.py.)
"""
import inspect
import subprocess
import sys
import textwrap
from concurrent.futures import ThreadPoolExecutor

import pytest

import granograph as gg
from granograph import _local, _parallel
from granograph._progress import Progress


def test_the_local_engine_knows_nothing_of_dask():
    source = inspect.getsource(_local).lower()
    assert "dask" not in source and "distributed" not in source


#: A run on each local engine, in a fresh process: then the names of the dask modules it imported.
LOCAL_RUN = textwrap.dedent("""
    import sys
    from concurrent.futures import ThreadPoolExecutor
    import granograph._local, granograph._parallel as p

    if __name__ == "__main__":
        items = [(k, 7) for k in range(9)]
        want = [divmod(*it) for it in items]
        assert p.map_items(divmod, items) == want
        assert p.map_items(divmod, items, workers=2) == want
        with ThreadPoolExecutor(2) as ex:
            assert p.map_items(divmod, items, executor=ex) == want
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("dask", "distributed")))
""")


def test_a_local_run_imports_no_dask():
    run = subprocess.run([sys.executable, "-c", LOCAL_RUN], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.split("\n")[-2] == "[]"


class Memo(ThreadPoolExecutor):
    """An executor that hands back the stored result of an equal earlier call instead of running it."""

    def __init__(self):
        super().__init__(2)
        self.held = {}

    def submit(self, fn, /, *args, **kwargs):
        key = repr((fn, args, sorted(kwargs.items())))
        if key not in self.held:
            self.held[key] = super().submit(fn, *args, **kwargs)
        return self.held[key]


def test_every_task_runs_on_an_executor_that_memoizes_equal_calls():
    import os

    with Memo() as ex:
        first = _parallel.map_items(os.urandom, [(8,)] * 3, executor=ex, chunk=1)
        again = _parallel.map_items(os.urandom, [(8,)] * 3, executor=ex, chunk=1)
    assert len(set(first + again)) == 6


@pytest.mark.parametrize("chunk", [None, 1, 3])
def test_any_executor_maps_in_item_order(chunk):
    items = [(k, 3) for k in range(17)]
    with ThreadPoolExecutor(3) as ex:
        assert _parallel.map_items(divmod, items, executor=ex, chunk=chunk) == [divmod(*it) for it in items]


def test_explain_turns_a_task_error_into_a_clearer_one():
    def explain(exc):
        return gg.GranographError(f"explained: {exc}") if isinstance(exc, KeyError) else None

    bar = Progress(2, 0, False)
    with ThreadPoolExecutor(1) as ex:
        with pytest.raises(gg.GranographError, match="explained: 'k'"):
            list(_local.imap({}.__getitem__, [("k",), ("j",)], bar, executor=ex, explain=explain))
        with pytest.raises(ZeroDivisionError):  # not explained: as it was raised
            list(_local.imap(divmod, [(1, 0), (2, 1)], bar, executor=ex, explain=explain))


@pytest.mark.parametrize("workers, message", [(0, "workers must be an integer >= 1, got 0"),
                                              (True, "workers must be an integer >= 1, got True"),
                                              (1.5, "workers must be an integer >= 1, got 1.5")])
def test_bad_workers_are_refused(workers, message):
    with pytest.raises(gg.ValidationError, match=message):
        _parallel.map_items(divmod, [(1, 1)], workers=workers)


def test_an_executor_must_be_one():
    with pytest.raises(gg.ValidationError, match="executor must be a concurrent.futures.Executor or a "
                                                  "distributed.Client, got str"):
        _parallel.map_items(divmod, [(1, 1)], executor="tcp://h:1")
