"""Engine flags shared by ``generate --count``, ``analyze`` and ``reproduce``: ``--workers``, ``--scheduler``,
``--dask-local``; one place that maps them to the library's ``workers=`` / ``executor=``."""
from __future__ import annotations

import os
from contextlib import contextmanager

from .._dask import DASK_TIMEOUT, DASK_TIMEOUT_ENV


def add_engine_arguments(p, workers_default: int) -> None:
    """Add the engine flags to parser (or group) ``p``; ``--workers`` defaults to ``workers_default``."""
    p.add_argument("--workers", type=int, metavar="W", help=f"local worker processes, this one included (default {workers_default})")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the tasks on a running dask.distributed cluster, e.g. tcp://10.0.0.5:8786 "
                        f"(needs granograph[dask]; waits ${DASK_TIMEOUT_ENV} s for it, default {DASK_TIMEOUT:g})")
    p.add_argument("--dask-local", type=int, metavar="N",
                   help="start a dask LocalCluster of N worker processes (1 thread each) for this run "
                        "(needs granograph[dask])")


def engine_flags(args) -> list[str]:
    """The engine flags given on the command line, as written."""
    given = [("--workers", args.workers), ("--scheduler", args.scheduler), ("--dask-local", args.dask_local)]
    return [flag for flag, value in given if value is not None]


@contextmanager
def engine(args, workers_default: int):
    """``{"workers": W, "executor": E}`` for the library call; a dask cluster opened here is closed at the end.

    Raises
    ------
    ValidationError
        More than one engine flag.
    GranographError
        dask missing or its scheduler unreachable (from :func:`granograph._dask.dask_client`).
    """
    from ..errors import ValidationError
    from .._dask import dask_client

    given = engine_flags(args)
    if len(given) > 1:
        raise ValidationError(f"give one of --workers, --scheduler and --dask-local, not {' and '.join(given)}")
    if args.scheduler is None and args.dask_local is None:
        yield {"workers": workers_default if args.workers is None else args.workers, "executor": None}
        return
    with dask_client(scheduler=args.scheduler, local=args.dask_local) as client:
        yield {"workers": 1, "executor": client}


def worker_paths(args, paths) -> list:
    """``paths`` as the workers must see them: absolute with ``--scheduler`` (a remote worker's working
    directory is not ours), as given otherwise (local workers share it)."""
    return [os.path.abspath(p) for p in paths] if args.scheduler is not None else list(paths)
