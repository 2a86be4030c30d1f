"""Where the steps go: relative residual against FIRE step, and the jamming protocol's budget.

    python benchmarks/bench_convergence.py            # N = 1024 and 4096 (several minutes)
    python benchmarks/bench_convergence.py --quick    # N = 1024 only (about a minute)
    python benchmarks/bench_convergence.py --png docs/convergence.png
    python benchmarks/bench_convergence.py --early-stop   # jam(..., early_stop=True)

Two parts, one table each, and one figure:

1. **Residual against step.** For ``fixed_phi(N, 0.95)`` and for trial
   minimizations of ``jam(N, target_gamma=G)`` (G = 1e-4 and 1e-5), the
   relative residual ``max_i |F_i| / <|f|>`` and Gamma_N after k FIRE steps of
   one and the same run. The FIRE kernel is deterministic, so the state after
   k steps is the result of the same call with ``max_steps = k``: each curve
   is a set of such runs at log-spaced k (no per-step hook in the kernel is
   needed, nothing in the minimizer is changed; the cost is a few times that
   of the run). The Newton polish, where the minimizer has one, is off for
   these curves (they are FIRE's). The jam curves are the costliest search
   trial and the trial that landed in the window, each from the start the
   protocol gave it.
2. **The jamming protocol's budget**: every minimization of one ``jam`` call
   (its ``metadata["trials"]``: phi, start, status, force evaluations,
   Gamma_N reached, side of the window, whether the side bound ended it
   early), and the totals split into search and final, with the force
   evaluation equivalents of the minimizer's cost model (Newton's linear
   algebra included) and the wall time. Where the minimizer has a Newton polish
   (``minimize_run(..., polish=)``), the same call runs with and without it.

Counts (steps, force evaluations) do not depend on the machine; the wall
times do (the machine is shared: compare rows of one run only).
"""
from __future__ import annotations

import argparse
import functools
import inspect
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import granograph as gg  # noqa: E402
from granograph.generate import minimize as _minimize  # noqa: E402
from granograph.generate import protocols as _protocols  # noqa: E402

HAS_POLISH = "polish" in inspect.signature(_minimize.minimize_run).parameters


class Recorder:
    """Wraps the protocol's ``minimize_run``: keeps each call's arguments (the start of every trial)."""

    def __init__(self, polish=True):
        self.calls = []
        self.polish = polish
        self._orig = _protocols.minimize_run

    def __enter__(self):
        def wrapped(packing, *args, **kwargs):
            if HAS_POLISH:
                kwargs.setdefault("polish", self.polish)
            run = self._orig(packing, *args, **kwargs)
            self.calls.append((packing, args, kwargs, run.force_evaluations, run.status))
            return run

        _protocols.minimize_run = wrapped
        return self

    def __exit__(self, *exc):
        _protocols.minimize_run = self._orig


def trace(packing, args, total_steps, ratio=1.35):
    """``[(k, residual, gamma)]`` after k FIRE steps of the minimization ``minimize_run(packing, *args)``."""
    potential, tol, atol, _max_steps, stall, skin, e_stop, fire = args[:8]
    run_fn = _minimize.minimize_run
    if HAS_POLISH:
        run_fn = functools.partial(run_fn, polish=False)
    last = int(max(total_steps, 10) * 1.05) + 10
    ks = sorted({int(round(k)) for k in np.geomspace(5, last, 200)})
    pts, k_prev = [], 0
    for k in ks:
        if pts and k < k_prev * ratio and k != ks[-1]:
            continue
        run = run_fn(packing, potential, tol, atol, k, stall, skin, e_stop, fire)
        net = run.network
        pts.append((run.steps, float(net.residual), float(net.gamma)))
        k_prev = k
        if run.status != "max_steps":
            break
    return pts


def jam_budget(n, g, seed, polish=True, early_stop=False):
    with Recorder(polish) as rec:
        t0 = time.perf_counter()
        pk = gg.jam(n, target_gamma=g, rng=seed, early_stop=early_stop)
        wall = time.perf_counter() - t0
    return pk, wall, rec.calls


def table(rows, head):
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(head)]
    line = lambda cells: "| " + " | ".join(str(c).rjust(w) for c, w in zip(cells, widths)) + " |"  # noqa: E731
    print(line(head))
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print(line(r))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 1024 only")
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--early-stop", action="store_true", help="jam with early_stop=True")
    ap.add_argument("--png", default="convergence.png", help="figure of the curves (default convergence.png)")
    args = ap.parse_args()
    sizes = [1024] if args.quick else [1024, 4096]
    targets = [1e-4, 1e-5]
    print(f"granograph {gg.__version__}; seed {args.seed}; polish in the minimizer: {HAS_POLISH}; "
          f"jam early_stop={args.early_stop}")
    curves = {}
    budget_rows, trial_rows, drift_rows = [], [], []
    for n in sizes:
        # ---- fixed phi 0.95
        start = _protocols._initial(n, 0.95, args.seed, 1.4, 0.5, 1.0)[0]
        fargs = _minimize.check_settings(start.box, start.radii, "soft-sphere", 1e-12, None, 1_000_000, 50_000, 0.3)
        potential, tol, atol, max_steps, stall, skin = fargs
        fire_args = (potential, tol, atol, max_steps, stall, skin, 1e-30 * n, gg.FireParams())
        run_fn = functools.partial(_minimize.minimize_run, polish=False) if HAS_POLISH else _minimize.minimize_run
        full = run_fn(start, *fire_args)
        curves[f"fixed phi 0.95, N = {n}"] = trace(start, fire_args, full.steps)
        for g in targets:
            for polish in ([True, False] if HAS_POLISH else [True]):
                pk, wall, calls = jam_budget(n, g, args.seed, polish, args.early_stop)
                m = pk.metadata
                trials = m["trials"]
                search = sum(t["force_evaluations"] for t in trials if t["kind"] == "search")
                final = sum(t["force_evaluations"] for t in trials if t["kind"] == "final")
                label = f"N = {n}, G_N = {g:g}" + (", polish" if polish and HAS_POLISH else ", FIRE only")
                # Newton's linear algebra at the minimizer's cost model, where it records one
                equiv = m.get("force_evaluation_equivalents", m["force_evaluations"])
                budget_rows.append((label, len(trials), sum(t["early"] for t in trials), m["force_evaluations"],
                                    f"{equiv:.0f}", search, final, f"{wall:.2f}", f"{m['gamma']:.4g}",
                                    f"{m['residual']:.2g}"))
                for i, t in enumerate(trials):
                    trial_rows.append((label, i, t["kind"], f"{t['phi']:.10f}", t["start"], t["status"],
                                       t["restarts"], "yes" if t["early"] else "", t["force_evaluations"],
                                       f"{t['gamma']:.4g}", t["side"]))
                if polish or not HAS_POLISH:
                    continue
                # FIRE-only run: trace its costliest search trial and the one that landed in the window, each
                # as one uninterrupted minimization to search_tol from the start the protocol gave it (a trial
                # is the run of calls at one phi: its stages and restarts)
                search_tol = m["protocol_params"]["search_tol"]
                groups = []
                for c in calls[:-1] if calls[-1][1][1] == m["tol"] else calls:
                    if groups and c[0].phi == groups[-1][0][0].phi and c[1][1] != m["tol"]:
                        groups[-1].append(c)
                    elif c[1][1] != m["tol"]:
                        groups.append([c])
                cost = [sum(c[3] for c in grp) for grp in groups]
                costly = groups[int(np.argmax(cost))]
                window = groups[-1]
                for name, grp in (("costliest trial", costly), ("window trial", window)):
                    first = grp[0]
                    targs = (first[1][0], search_tol) + tuple(first[1][2:])
                    pts = trace(first[0], targs, sum(c[3] for c in grp))
                    curves[f"jam N = {n}, G_N = {g:g}: {name}"] = pts
                    g_end = pts[-1][2]
                    # how far Gamma_N still moves after a trial reached residual r (the early-stop question)
                    for r_max in (1e-2, 1e-3):
                        after = [p for p in pts if p[1] <= r_max]
                        if after:
                            k, r, gm = after[0]
                            drift = abs(gm - g_end) / g_end
                            drift_rows.append((f"N = {n}, G_N = {g:g}, {name}", f"{r_max:g}", k, pts[-1][0],
                                               f"{drift:.3g}", f"{drift / r:.3g}"))
    print("\n## The jamming protocol's budget (force evaluations, wall time in s)\n")
    table(budget_rows, ["case", "minimizations", "early", "evaluations", "equivalents", "search", "final", "wall",
                        "Gamma_N", "residual"])
    print("\n## Every minimization of those calls\n")
    table(trial_rows, ["case", "#", "kind", "phi", "start", "status", "restarts", "early", "evaluations", "Gamma_N",
                       "side"])
    print("\n## Residual against step: steps to reach a relative residual\n")
    rows = []
    for name, pts in curves.items():
        cells = [name]
        for r_goal in (1e-1, 1e-2, 1e-3, 1e-6, 1e-9, 1e-12):
            hit = next((p[0] for p in pts if p[1] <= r_goal), None)
            cells.append("-" if hit is None else hit)
        cells += [pts[-1][0], f"{pts[-1][1]:.2g}"]
        rows.append(cells)
    table(rows, ["curve", "1e-1", "1e-2", "1e-3", "1e-6", "1e-9", "1e-12", "last step", "last residual"])
    if drift_rows:
        print("\n## How far Gamma_N moves after a trial first reaches residual r\n")
        table(drift_rows, ["trial", "r", "at step", "of", "|G - G_end| / G_end", "that / r"])
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    for name, pts in curves.items():
        k = [max(p[0], 1) for p in pts]
        r = [p[1] if np.isfinite(p[1]) else np.nan for p in pts]
        ax.loglog(k, r, marker=".", ms=3, lw=1, label=name)
    ax.set_xlabel("FIRE step")
    ax.set_ylabel("relative residual max|F_i| / <|f|>")
    ax.set_title(f"FIRE residual against step (seed {args.seed}, soft-sphere)", fontsize=10)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    fig.savefig(args.png)
    print(f"\nfigure: {args.png}")


if __name__ == "__main__":
    main()
