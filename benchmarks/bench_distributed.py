"""Ensembles and analyses on 1 and 2 workers: the local process pool and a dask LocalCluster.

    python benchmarks/bench_distributed.py            # 20 packings of N = 1024, analyze over 200 (about 4 min)
    python benchmarks/bench_distributed.py --quick    # 8 packings of N = 512, analyze over 24 (about 1 min)

Prints one table. Every engine runs through the same code path
(``granograph._parallel.map_items``), on the same work:

- ``make_ensemble("fixed-phi", count, ..., n=N, phi=0.95)`` (each task makes
  one packing and writes its file);
- ``analyze(folder, m=[8, 24])`` over an ensemble of ``--analyze-count``
  packings of the same N and phi (reading, the per-packing chain and the
  cluster sampling in one pass, then the fits, all on the engine);
- trivial tasks (``divmod``, one per task) through ``map_items(..., chunk=1)``:
  the cost of one task on the engine, as wall time / tasks.

Engines: ``workers=1`` (this process) and ``workers=2`` (a spawned pool made
inside the call, its start-up included: what a user gets); the same pool
kept warm and passed as ``executor=`` (``ProcessPoolExecutor(1)`` and
``(2)``: the speed-up without the start-up); a dask ``LocalCluster`` of 1 and
2 worker processes, one thread each, warm (its start-up is reported on its
own row), made as ``--dask-local N`` makes it (``dask_client``) and passed as its client. All of
them are up at once, and each round of ``--repeat`` (default 5) times every
engine once, one after the other: the speed of these shared VMs drifts by
tens of per cent within minutes, and interleaving puts the 1- and 2-worker
runs of an engine under the same drift. Times are medians over the rounds
(the spread column: the fastest and slowest round; a first round, not
timed, loads every task's kernels on every engine); speed-up is the
1-worker median of the same engine over the 2-worker median. The files of
every engine are checked to be identical, array for array.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, wait
from multiprocessing import get_context

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import granograph as gg  # noqa: E402
from granograph._dask import dask_client  # noqa: E402
from granograph._parallel import map_items  # noqa: E402

PHI = 0.95
M = [8, 24]


def _warm(seconds: float = 0.0):
    """Load granograph's compiled kernels in a worker (generation and the analysis chain)."""
    pk = gg.fixed_phi(64, 0.9, rng=0)
    net = gg.contacts(pk)
    voids = gg.void_graph(net)
    gg.cluster_stresses(gg.height_field(voids), gg.sample_clusters(voids, 8))
    time.sleep(seconds)  # holds this process, so that the other tasks of the warm-up go to the others
    return os.getpid()


def _warm_pool(ex, workers):
    wait([ex.submit(_warm, 1.0) for _ in range(workers)])


def _arrays(paths):
    out = []
    for p in paths:
        pk = gg.load(p)
        lo = b"" if pk.positions_lo is None else pk.positions_lo.tobytes()
        out.append(pk.positions.tobytes() + lo + pk.radii.tobytes() + pk.species.tobytes())
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="8 packings of N = 512, analyze over 24 packings")
    ap.add_argument("--n", type=int, help="grains per packing (default 1024, quick 512)")
    ap.add_argument("--count", type=int, help="packings generated per timing (default 20, quick 8)")
    ap.add_argument("--analyze-count", type=int, help="packings analysed (default 200, quick 24)")
    ap.add_argument("--tasks", type=int, default=200, help="trivial tasks for the per-task cost (default 200)")
    ap.add_argument("--repeat", type=int, default=5, help="rounds, each timing every engine once (default 5)")
    args = ap.parse_args()
    n = args.n or (512 if args.quick else 1024)
    count = args.count or (8 if args.quick else 20)
    n_analyze = args.analyze_count or (24 if args.quick else 200)
    root = tempfile.mkdtemp(prefix="bench-distributed-")
    times = {}  # (task, engine, workers, items) -> seconds of each round
    files = {}
    run = [0]

    def timed(key, fn):
        t = time.perf_counter()
        fn()
        times.setdefault(key, []).append(time.perf_counter() - t)

    def generate(label, n_workers, **engine):
        run[0] += 1
        d = os.path.join(root, f"gen-{run[0]}")
        timed((f"generate N={n} phi={PHI}", label, n_workers, count),
              lambda: files.__setitem__((label, n_workers),
                                        gg.make_ensemble("fixed-phi", count, d, seed=1, n=n, phi=PHI, **engine)))

    data = os.path.join(root, "analyze")

    def analyze(label, n_workers, **engine):
        timed((f"analyze m={','.join(map(str, M))}", label, n_workers, n_analyze),
              lambda: gg.analyze(data, m=M, **engine))

    def trivial(label, n_workers, **engine):
        items = [(k, 7) for k in range(args.tasks)]
        timed(("trivial task (divmod)", label, n_workers, args.tasks),
              lambda: map_items(divmod, items, chunk=1, **engine))

    starts = []
    try:
        _warm()
        pools = {w: ProcessPoolExecutor(w, mp_context=get_context("spawn")) for w in (1, 2)}
        with contextlib.ExitStack() as stack:
            for ex in pools.values():
                stack.callback(ex.shutdown)
            for w, ex in pools.items():
                _warm_pool(ex, w)
            gg.make_ensemble("fixed-phi", n_analyze, data, seed=2, n=n, phi=PHI, executor=pools[2])
            clusters = {}
            for w in (1, 2):
                t = time.perf_counter()
                # the cluster `--dask-local N` makes (granograph's worker settings), warmed on every worker
                clusters[w] = stack.enter_context(dask_client(local=w))
                _warm_pool(clusters[w].get_executor(pure=False), w)
                starts.append(("LocalCluster start + warm-up", "dask", w, 0, time.perf_counter() - t))
            engines = [("this process", 1, {}), ("local pool, fresh", 2, {"workers": 2})]
            engines += [("local pool, warm", w, {"executor": ex}) for w, ex in pools.items()]
            engines += [("dask", w, {"executor": ex}) for w, ex in clusters.items()]
            for task in (generate, analyze, trivial):
                for r in range(args.repeat + 1):  # round 0 loads the task's kernels everywhere: not timed
                    for label, w, engine in engines:
                        if task is trivial and label in ("this process", "local pool, fresh"):
                            continue
                        task(label, w, **engine)
                    if r == 0:
                        for key in [key for key in times if key[0].startswith(task.__name__)]:
                            del times[key]
        ref = _arrays(files["this process", 1])
        same = all(_arrays(paths) == ref for paths in files.values())
    finally:
        shutil.rmtree(root, ignore_errors=True)

    rows = [(task, engine, w, items, statistics.median(ts), min(ts), max(ts))
            for (task, engine, w, items), ts in times.items()]
    rows += [(task, engine, w, items, s, s, s) for task, engine, w, items, s in starts]
    one = {(task, engine): s for task, engine, w, _, s, _, _ in rows if w == 1}
    head = ["task", "engine", "workers", "items", "median s", "spread s", "ms/item", "speed-up"]
    table = []
    for task, engine, w, items, s, lo, hi in rows:
        base = one.get((task, engine)) if w == 2 and items else None
        if base is None and engine == "local pool, fresh":
            base = one.get((task, "this process"))
        table.append([task, engine, str(w), str(items) if items else "-", f"{s:.3f}",
                      f"{lo:.3f}-{hi:.3f}" if items else "-", f"{1e3 * s / items:.2f}" if items else "-",
                      f"{base / s:.2f}x" if base else "-"])
    width = [max(len(r[i]) for r in table + [head]) for i in range(len(head))]
    print("  ".join(h.ljust(wd) for h, wd in zip(head, width)).rstrip())
    for r in table:
        print("  ".join(c.ljust(wd) for c, wd in zip(r, width)).rstrip())
    print(f"cpus: {os.cpu_count()}; rounds: {args.repeat}; files identical on every engine: {same}")
    print("speed-up: the 1-worker median of the same engine (for the fresh pool: this process) over the 2-worker "
          "median; targets: >= 1.8x, trivial dask task < 50 ms")


if __name__ == "__main__":
    main()
