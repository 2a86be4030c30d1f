"""Speed and memory of streaming a LAMMPS run (dump custom + dump local) frame by frame.

    python benchmarks/bench_trajectory.py            # N = 16384, 200 frames, 3 rounds (several minutes)
    python benchmarks/bench_trajectory.py --quick    # N = 2048, 40 frames, 1 round (a smoke run)
    python benchmarks/bench_trajectory.py --n 4096 --frames 100 --repeat 5 --work-dir /tmp/traj

The run is written once by granograph's own writers into ``--work-dir``
(default ``bench-out/trajectory/``, git-ignored) and reused by later calls
with the same ``--n`` and ``--frames`` (a manifest records the sizes): one
packing ``fixed_phi(N, 0.9, rng=1)`` (float64 positions), and frame k is
that packing with seeded displacements (normal, sigma 1e-3 diameters,
``default_rng(1000 + k)``) and its own contacts, appended with
``write_lammps_dump(..., append=True)`` and
``write_lammps_local(gg.contacts(...), ..., append=True)`` at timestep
1000 k. Frame 0 is also written alone to a one-frame file pair.

Each measurement runs in a fresh Python process, so that its peak memory
is its own; a tiny two-frame run is read first in that process with both
readers (imports and compiled code loaded, not counted). Measurements:

1. ``stream``: every frame of the run through
   ``iter_lammps_frames(dump, local)`` (each frame dropped before the
   next): wall time, MB/s (both files' bytes, 1 MB = 1e6 bytes), frames/s;
2. ``one frame``: today's one-frame reader ``io.read(dump1, contacts=local1)``
   of the one-frame file pair: the time and memory of one frame;
3. the ratios: the stream's peak memory over the one frame's (goal: < 2),
   the stream's time per frame over the one-frame read;
4. ``index``: ``index_frames(dump, local)`` over the run (time, MB/s), then
   ``read_frame`` of 10 seeded random frames (time per frame).

Peak memory is given three ways: ``ru_maxrss`` (the whole process: the
interpreter, numpy and granograph included; the process is started through
a shell that forks, since one exec'd straight from the driver would start
with the driver's own high-water mark), the growth of the resident
set's high-water mark over the resident set just before the measurement
(Linux ``/proc/self/clear_refs`` resets the mark; "n/a" where it cannot),
and the ``tracemalloc`` peak of the Python and numpy allocations made by
the measurement. tracemalloc slows Python code, so it runs in its own
extra process per measurement and its times are not used. Times are
medians over ``--repeat`` rounds (each round runs every measurement once,
one after the other: the speed of these shared machines drifts), the files
in the page cache (just written or read by the round before).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import granograph as gg
from granograph import io

ROOT = Path(__file__).resolve().parents[1]
PHI = 0.9
SEED = 1
SIGMA = 1e-3       # per-frame displacement, in large-grain diameters
TIMESTEP = 1000    # frame k is at timestep TIMESTEP * k
READ_FRAMES = 10   # read_frame of this many random frames
KINDS = ("stream", "one", "index")


# ---------------------------------------------------------------------------------------------- the run on disk

def _paths(work: Path, n: int, frames: int) -> dict:
    stem = f"N{n}_F{frames}"
    return {"dump": work / f"run_{stem}.dump", "local": work / f"run_{stem}.local",
            "manifest": work / f"run_{stem}.json",
            "dump1": work / f"one_N{n}.dump", "local1": work / f"one_N{n}.local",
            "warm_dump": work / "warm.dump", "warm_local": work / "warm.local"}


def _frame(base: gg.Packing, k: int) -> gg.Packing:
    rng = np.random.default_rng(1000 + k)
    return base.replace(positions=base.positions + rng.normal(0.0, SIGMA, base.positions.shape))


def _sizes(paths: dict) -> dict:
    return {k: paths[k].stat().st_size for k in ("dump", "local", "dump1", "local1", "warm_dump", "warm_local")}


def _reusable(paths: dict, n: int, frames: int) -> bool:
    try:
        man = json.loads(paths["manifest"].read_text())
        return (man["n"], man["frames"], man["phi"], man["seed"], man["sigma"]) == (n, frames, PHI, SEED, SIGMA) \
            and man["sizes"] == _sizes(paths)
    except (OSError, ValueError, KeyError):
        return False


def make_run(work: Path, n: int, frames: int) -> tuple[dict, str]:
    """The run's files (written unless a matching run is there), and how they came about."""
    paths = _paths(work, n, frames)
    if _reusable(paths, n, frames):
        return paths, "reused"
    work.mkdir(parents=True, exist_ok=True)
    for k in ("dump", "local", "dump1", "local1", "warm_dump", "warm_local", "manifest"):
        paths[k].unlink(missing_ok=True)
    t0 = time.perf_counter()
    base = gg.fixed_phi(n, PHI, rng=SEED)
    base = base.replace(positions=base.positions)  # float64: a dump holds one double per coordinate
    t_gen = time.perf_counter() - t0
    t0 = time.perf_counter()
    for k in range(frames):
        pk = _frame(base, k)
        io.write_lammps_dump(pk, paths["dump"], timestep=TIMESTEP * k, append=True)
        io.write_lammps_local(gg.contacts(pk), paths["local"], timestep=TIMESTEP * k, append=True)
        if k == 0:
            io.write_lammps_dump(pk, paths["dump1"], timestep=0)
            io.write_lammps_local(gg.contacts(pk), paths["local1"], timestep=0)
    t_write = time.perf_counter() - t0
    small = gg.fixed_phi(64, PHI, rng=SEED)
    small = small.replace(positions=small.positions)
    for k in range(2):
        pk = _frame(small, k)
        io.write_lammps_dump(pk, paths["warm_dump"], timestep=k, append=True)
        io.write_lammps_local(gg.contacts(pk), paths["warm_local"], timestep=k, append=True)
    paths["manifest"].write_text(json.dumps({"n": n, "frames": frames, "phi": PHI, "seed": SEED, "sigma": SIGMA,
                                             "granograph": gg.__version__, "sizes": _sizes(paths)}, indent=1))
    return paths, f"written (fixed_phi {t_gen:.1f} s, {frames} frames written in {t_write:.1f} s)"


# ------------------------------------------------------------------------------------- one measurement (child)

def _rss_kb(field: str) -> int | None:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


def _reset_peak() -> bool:
    """Reset the resident set's high-water mark to the resident set now (Linux >= 4.0)."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def _stream(paths: dict) -> dict:
    count = 0
    for fr in io.iter_lammps_frames(paths["dump"], paths["local"]):
        count += fr.network is not None
    return {"frames": count}


def _one(paths: dict) -> dict:
    net = io.read(paths["dump1"], contacts=paths["local1"])
    return {"frames": 1, "contacts": len(net.edges)}


def _index(paths: dict) -> dict:
    t0 = time.perf_counter()
    locs = io.index_frames(paths["dump"], paths["local"])
    t_index = time.perf_counter() - t0
    pick = sorted(np.random.default_rng(0).choice(len(locs), min(READ_FRAMES, len(locs)), replace=False).tolist())
    t0 = time.perf_counter()
    for k in pick:
        fr = io.read_frame(locs[k])
        assert fr.index == k and fr.network is not None
    t_read = time.perf_counter() - t0
    return {"frames": len(locs), "index_s": t_index, "read_frame_s": t_read / len(pick), "read_count": len(pick)}


def child(kind: str, paths: dict, trace: bool) -> dict:
    """Run one measurement in this (fresh) process; its time and peak memory."""
    import tracemalloc

    warnings.simplefilter("ignore", gg.PrecisionWarning)
    for fr in io.iter_lammps_frames(paths["warm_dump"], paths["warm_local"]):  # load code, not counted
        pass
    io.read(paths["warm_dump"], contacts=paths["warm_local"], frame=0)
    locs = io.index_frames(paths["warm_dump"], paths["warm_local"])
    io.read_frame(locs[-1])
    del fr, locs
    work = {"stream": _stream, "one": _one, "index": _index}[kind]
    rss0 = _rss_kb("VmRSS")
    reset = _reset_peak()
    if trace:
        tracemalloc.start()
    t0 = time.perf_counter()
    out = work(paths)
    out["wall_s"] = time.perf_counter() - t0
    if trace:
        out["traced_peak_b"] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    hwm = _rss_kb("VmHWM")
    out["maxrss_kb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    out["rss_growth_kb"] = hwm - rss0 if reset and hwm is not None and rss0 is not None else None
    return out


def run_child(kind: str, args, trace: bool = False) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--child", kind, "--n", str(args.n), "--frames",
           str(args.frames), "--work-dir", str(args.work_dir)] + (["--trace"] if trace else [])
    # through a shell that forks: a process exec'd straight from this one starts with this one's
    # high-water mark as its ru_maxrss (Linux), so the child's would not be its own
    done = subprocess.run(["/bin/sh", "-c", '"$@"; exit $?', "sh", *cmd], capture_output=True, text=True,
                          check=False)
    if done.returncode:
        raise RuntimeError(f"measurement {kind} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------------------------------- the table

def _mb(b: float) -> float:
    return b / 1e6


def _machine() -> str:
    cpu = ""
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), "")
    except OSError:
        pass
    ncpu = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (f"nproc {ncpu}{f' ({cpu})' if cpu else ''}, Python {platform.python_version()}, "
            f"numpy {np.__version__}, granograph {gg.__version__}")


def _spread(xs) -> str:
    return f"{min(xs):.3g}-{max(xs):.3g}" if len(xs) > 1 else "-"


def report(args, paths: dict, how: str, rounds: dict, traced: dict) -> None:
    sizes = _sizes(paths)
    run_b = sizes["dump"] + sizes["local"]
    one_b = sizes["dump1"] + sizes["local1"]
    med = {k: {f: statistics.median(r[f] for r in rounds[k]) for f in ("wall_s", "maxrss_kb")} for k in KINDS}
    growth = {k: ([r["rss_growth_kb"] for r in rounds[k]] if rounds[k][0]["rss_growth_kb"] is not None else None)
              for k in KINDS}
    for k in KINDS:
        med[k]["rss_growth_kb"] = None if growth[k] is None else statistics.median(growth[k])
    s, o = med["stream"], med["one"]
    nfr = rounds["stream"][0]["frames"]
    ts = [r["wall_s"] for r in rounds["stream"]]
    to = [r["wall_s"] for r in rounds["one"]]
    ti = [r["index_s"] for r in rounds["index"]]
    trf = [r["read_frame_s"] for r in rounds["index"]]
    t_index, t_read = statistics.median(ti), statistics.median(trf)

    def mem(k, field):
        v = med[k][field] if field != "traced" else traced[k]["traced_peak_b"] / 1024
        return "n/a" if v is None else f"{v / 1024:.1f}"

    def ratio(field):
        a = med["stream"][field] if field != "traced" else traced["stream"]["traced_peak_b"]
        b = med["one"][field] if field != "traced" else traced["one"]["traced_peak_b"]
        return "n/a" if a is None or b is None or not b else f"{a / b:.2f}"

    print(f"N = {args.n}, {nfr} frames; run {_mb(run_b):.1f} MB (dump {_mb(sizes['dump']):.1f} + local "
          f"{_mb(sizes['local']):.1f}), one-frame pair {_mb(one_b):.2f} MB; files {how}; "
          f"{len(rounds['stream'])} round(s), medians")
    print(f"machine: {_machine()}")
    print()
    print("| measurement | wall (s) | spread (s) | MB/s | frames/s | peak ru_maxrss (MiB) | peak RSS growth (MiB) "
          "| tracemalloc peak (MiB) |")
    print("|---|---|---|---|---|---|---|---|")
    print(f"| (1) stream: iter_lammps_frames, {nfr} frames | {s['wall_s']:.2f} | {_spread(ts)} | "
          f"{_mb(run_b) / s['wall_s']:.1f} | {nfr / s['wall_s']:.2f} | {mem('stream', 'maxrss_kb')} | "
          f"{mem('stream', 'rss_growth_kb')} | {mem('stream', 'traced')} |")
    print(f"| (2) one frame: io.read(dump1, contacts=local1) | {o['wall_s']:.3f} | {_spread(to)} | "
          f"{_mb(one_b) / o['wall_s']:.1f} | {1 / o['wall_s']:.2f} | {mem('one', 'maxrss_kb')} | "
          f"{mem('one', 'rss_growth_kb')} | {mem('one', 'traced')} |")
    print(f"| (4) index_frames over the run | {t_index:.2f} | {_spread(ti)} | {_mb(run_b) / t_index:.1f} | "
          f"{nfr / t_index:.1f} | {mem('index', 'maxrss_kb')} | {mem('index', 'rss_growth_kb')} | "
          f"{mem('index', 'traced')} |")
    print(f"| (4) read_frame, {rounds['index'][0]['read_count']} random frames (per frame) | {t_read:.3f} | "
          f"{_spread(trf)} | {_mb(run_b / nfr) / t_read:.1f} | {1 / t_read:.2f} | (in the index row) | | |")
    print()
    print("| ratio (3) | value |")
    print("|---|---|")
    print(f"| stream peak / one-frame peak, ru_maxrss (whole process) | {ratio('maxrss_kb')} |")
    print(f"| stream peak / one-frame peak, RSS growth | {ratio('rss_growth_kb')} |")
    print(f"| stream peak / one-frame peak, tracemalloc | {ratio('traced')} |")
    print(f"| stream time per frame / one-frame read | {s['wall_s'] / nfr / o['wall_s']:.2f} |")
    print(f"| read_frame / one-frame read | {t_read / o['wall_s']:.2f} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=16384, help="grains per frame (default 16384)")
    ap.add_argument("--frames", type=int, default=200, help="frames in the run (default 200)")
    ap.add_argument("--repeat", type=int, default=3, help="rounds; times are medians (default 3)")
    ap.add_argument("--quick", action="store_true", help="N = 2048, 40 frames, 1 round (a smoke run)")
    ap.add_argument("--work-dir", type=Path, default=ROOT / "bench-out" / "trajectory",
                    help="where the run is written and reused (default bench-out/trajectory/)")
    ap.add_argument("--child", choices=KINDS, help=argparse.SUPPRESS)
    ap.add_argument("--trace", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.quick:
        args.n, args.frames, args.repeat = 2048, 40, 1
    args.work_dir = args.work_dir.resolve()
    if args.child:
        print(json.dumps(child(args.child, _paths(args.work_dir, args.n, args.frames), args.trace)))
        return 0
    if args.n < 2 or args.frames < 1 or args.repeat < 1:
        ap.error("--n must be >= 2, --frames and --repeat >= 1")
    warnings.simplefilter("ignore", gg.PrecisionWarning)
    paths, how = make_run(args.work_dir, args.n, args.frames)
    rounds = {k: [] for k in KINDS}
    for _ in range(args.repeat):
        for k in KINDS:
            rounds[k].append(run_child(k, args))
    traced = {k: run_child(k, args, trace=True) for k in KINDS}
    for k in KINDS:
        got = {r["frames"] for r in rounds[k] + [traced[k]]}
        if got != {1 if k == "one" else args.frames}:
            raise RuntimeError(f"measurement {k} saw {sorted(got)} frames")
    report(args, paths, how, rounds, traced)
    return 0


if __name__ == "__main__":
    sys.exit(main())
