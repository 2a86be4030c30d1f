"""Tasks for tests/test_distributed.py: wrappers that end their worker process, and a pid reporter.

A module of its own with nothing but ``os`` imported, so that the spawned
workers that unpickle these functions start fast.
"""
import os


def crash_once(marker, log, fn, *args):
    """``fn(*args)``, except that the first call of all (across processes) ends its own process.

    ``marker`` is created by that first call; every call that runs ``fn`` to
    the end appends the first field of each of its results (the member index
    of a packing task) to ``log`` as one line.
    """
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        out = fn(*args)
        with open(log, "a") as fh:  # one short append per task: atomic on a local filesystem
            fh.write(" ".join(str(r[0]) for r in out) + "\n")
        return out
    os._exit(17)


def crash_always(fn, *args):
    """End the worker process at once, every time."""
    os._exit(17)


def pid_after(seconds):
    """This process's id, after a nap (so that the tasks of a map spread over the workers)."""
    import time

    time.sleep(seconds)
    return os.getpid()


def logged_chunk(log, fn, chunk, token=None):
    """``granograph._local.run_chunk`` that also appends the first field of each result to ``log``.

    Put in its place in the calling process, it records the chunks that this
    process runs itself as well as those it sends to the pool.
    """
    out = [fn(*item) for item in chunk]
    with open(log, "a") as fh:
        fh.write(" ".join(str(r[0]) for r in out) + "\n")
    return out
