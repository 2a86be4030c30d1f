"""Reliability battery of ``jam``: many seeds a (N, Gamma_N), every one must return a packing in the window.

    python benchmarks/bench_jam_reliability.py                  # the issue's battery (about 1.5 h on 2 cores)
    python benchmarks/bench_jam_reliability.py --quick          # 16 seeds a row, N <= 1024 (a few minutes)
    python benchmarks/bench_jam_reliability.py --rows 1024:1e-4:256 4096:1e-4:32 --workers 2
    python benchmarks/bench_jam_reliability.py --out bench-out/jam-reliability.jsonl   # resumable record

Row ``N:Gamma_N:count`` runs ``gg.jam(N, target_gamma=Gamma_N, rng=s)`` for
the first ``count`` seeds ``s = member_seed(base, k)`` of an ensemble with
seed ``base`` (``--base``, default 200 at N = 1024 and 53 at N = 4096: the
ensembles in which the issue found packings that gave up; 1 elsewhere), the
seeds ``granograph generate jam --seed base --count K`` uses. One line of
JSON a packing goes to ``--out`` as it finishes; a run that is stopped and
started again skips the seeds already there.

Prints one table a row: packings asked, returned, failures (with the
error), packings that needed a restart and the restarts in all (by
reason), and the median, 90th percentile and largest number of
minimizations and force-evaluation equivalents (``jam``'s own count,
Newton's linear algebra included) a packing, and the median wall time.
Exit status 1 when any packing failed.
"""
from __future__ import annotations

import argparse
import collections
import concurrent.futures as cf
import json
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

#: The issue's battery: (N, Gamma_N, seeds).
FULL = ["1024:1e-4:256", "1024:1e-5:256", "256:1e-3:256", "256:1e-4:256", "256:1e-5:256", "256:1e-6:256",
        "4096:1e-4:32"]
QUICK = ["1024:1e-4:16", "1024:1e-5:16", "256:1e-3:16", "256:1e-6:16"]
#: Ensemble seeds whose members gave up before the restart rule (issue 22).
BASES = {1024: 200, 4096: 53}


def _one(task):
    n, gamma, base, k = task
    import granograph as gg
    from granograph.generate.ensemble import member_seed
    seed = member_seed(base, k)
    t0 = time.perf_counter()
    rec = {"n": n, "gamma": gamma, "base": base, "k": k, "seed": seed}
    try:
        pk = gg.jam(n, target_gamma=gamma, rng=seed)
    except gg.GranographError as exc:
        rec.update(ok=False, error=f"{type(exc).__name__}: {exc}", wall=time.perf_counter() - t0)
        return rec
    m = pk.metadata
    rec.update(ok=True, wall=time.perf_counter() - t0, iterations=int(m["iterations"]),
               equivalents=float(m["force_evaluation_equivalents"]), restarts=int(m["search_restarts"]),
               reasons=[r["reason"] for r in m["restart_log"]], gamma_final=float(m["gamma"]),
               residual=float(m["residual"]) if "residual" in m else None)
    return rec


def _quantiles(values):
    if not values:
        return ("-", "-", "-")
    v = np.sort(np.asarray(values, float))
    return (float(np.median(v)), float(v[min(len(v) - 1, int(np.ceil(0.9 * len(v))) - 1)]), float(v[-1]))


def table(rows, records):
    lines = ["| N | Gamma_N | asked | returned | failures | restarted | restarts (by reason) | "
             "minimizations median / p90 / max | equivalents median / p90 / max | wall median (s) |",
             "|---:|---:|---:|---:|---:|---:|---|---|---|---:|"]
    failed = 0
    for n, gamma, count, base in rows:
        recs = [r for r in records if r["n"] == n and r["gamma"] == gamma and r["base"] == base and r["k"] < count]
        ok = [r for r in recs if r["ok"]]
        bad = [r for r in recs if not r["ok"]]
        failed += len(bad)
        reasons = collections.Counter(x for r in ok for x in r["reasons"])
        it = _quantiles([r["iterations"] for r in ok])
        eq = _quantiles([r["equivalents"] for r in ok])
        wall = float(np.median([r["wall"] for r in ok])) if ok else float("nan")
        by = ", ".join(f"{k} {v}" for k, v in sorted(reasons.items())) or "-"
        lines.append(f"| {n} | {gamma:g} | {count} | {len(ok)} | {len(bad)} | "
                     f"{sum(r['restarts'] > 0 for r in ok)} | {sum(reasons.values())} ({by}) | "
                     f"{it[0]:.0f} / {it[1]:.0f} / {it[2]:.0f} | "
                     f"{eq[0]:.3g} / {eq[1]:.3g} / {eq[2]:.3g} | {wall:.2f} |"
                     if ok else f"| {n} | {gamma:g} | {count} | 0 | {len(bad)} | - | - | - | - | - |")
        for r in bad:
            lines.append(f"|  | failed: seed {r['seed']} (member {r['k']} of ensemble {r['base']}) | "
                         f"{r['error'][:160]} |")
    return "\n".join(lines), failed


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", nargs="+", help="N:Gamma_N:count (default: the issue's battery)")
    ap.add_argument("--quick", action="store_true", help="16 seeds a row, N <= 1024")
    ap.add_argument("--base", type=int, help="ensemble seed of every row (default 200 at N = 1024, 53 at 4096, else 1)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=None, help="JSON lines record, resumed when it exists")
    args = ap.parse_args(argv)
    specs = args.rows or (QUICK if args.quick else FULL)
    rows = []
    for spec in specs:
        n, gamma, count = spec.split(":")
        n = int(n)
        rows.append((n, float(gamma), int(count), args.base if args.base is not None else BASES.get(n, 1)))
    records = []
    if args.out and os.path.exists(args.out):
        with open(args.out) as fh:
            records = [json.loads(line) for line in fh if line.strip()]
    have = {(r["n"], r["gamma"], r["base"], r["k"]) for r in records}
    tasks = [(n, gamma, base, k) for n, gamma, count, base in rows for k in range(count)
             if (n, gamma, base, k) not in have]
    # the largest first, so that the pool ends on short tasks
    tasks.sort(key=lambda t: -t[0])
    sink = open(args.out, "a") if args.out else None
    t0 = time.monotonic()
    done = 0
    try:
        with cf.ProcessPoolExecutor(max(1, args.workers)) as pool:
            for rec in pool.map(_one, tasks, chunksize=1):
                records.append(rec)
                done += 1
                if sink:
                    sink.write(json.dumps(rec) + "\n")
                    sink.flush()
                if not rec["ok"]:
                    print(f"FAILED N={rec['n']} Gamma_N={rec['gamma']:g} seed {rec['seed']}: {rec['error']}",
                          file=sys.stderr, flush=True)
                if done % 32 == 0 or done == len(tasks):
                    print(f"{done}/{len(tasks)} packings, {time.monotonic() - t0:.0f} s", file=sys.stderr,
                          flush=True)
    finally:
        if sink:
            sink.close()
    text, failed = table(rows, records)
    print(f"bench_jam_reliability: {' '.join(specs)}, {args.workers} worker(s), "
          f"{time.monotonic() - t0:.0f} s\n")
    print(text)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
