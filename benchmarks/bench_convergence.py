"""Where the steps go: relative residual against FIRE step, and the jamming protocol's budget.

    python benchmarks/bench_convergence.py            # N = 1024 and 4096 (several minutes)
    python benchmarks/bench_convergence.py --quick    # N = 1024 only (about a minute)
    python benchmarks/bench_convergence.py --png docs/convergence.png

Two parts, one table each, and one figure:

1. **Residual against step.** For ``fixed_phi(N, 0.95)`` and for trial
   minimizations of ``jam(N, target_gamma=G)`` (G = 1e-4 and 1e-5), the
   relative residual ``max_i |F_i| / <|f|>`` and Gamma_N after k FIRE steps of
   one and the same run. The FIRE kernel is deterministic, so the state after
   k steps is the result of the same call with ``max_steps = k``: each curve
   is a set of such runs at log-spaced k (no per-step hook in the kernel is
   needed, nothing in the minimizer is changed; the cost is a few times that
   of the run). The Newton polish is off for these curves (they are FIRE's). The jam curves are the costliest search
   trial and the trial that landed in the window, each from the start the
   protocol gave it.
2. **The jamming protocol's budget**: every minimization of one ``jam`` call
   (its ``metadata["trials"]``: phi, start, status, force evaluations,
   Gamma_N reached, side of the window), and the totals split into search
   and final, with the force evaluation equivalents of the minimizer's cost
   model (Newton's linear algebra included) and the wall time, once as
   ``jam`` runs and once with every minimization FIRE alone
   (``MinimizerSettings.polish = False``).

Counts (steps, force evaluations) do not depend on the machine; the wall
times do (the machine is shared: compare rows of one run only).
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import granograph as gg  # noqa: E402
from granograph.generate import jamming as _jamming  # noqa: E402
from granograph.generate import minimize as _minimize  # noqa: E402
from granograph.generate.initial import initial  # noqa: E402
from granograph.generate.settings import minimizer_settings  # noqa: E402


class Recorder:
    """Wraps the jam search's ``minimize_run``: keeps each call's start, settings and energy stop; with
    ``polish=False`` every minimization runs FIRE alone."""

    def __init__(self, polish=True):
        self.calls = []
        self.polish = polish
        self._orig = _jamming.minimize_run

    def __enter__(self):
        def wrapped(packing, settings, **kwargs):
            if not self.polish:
                settings = settings.replace(polish=False)
            run = self._orig(packing, settings, **kwargs)
            self.calls.append((packing, settings, kwargs, run.force_evaluations, run.status))
            return run

        _jamming.minimize_run = wrapped
        return self

    def __exit__(self, *exc):
        _jamming.minimize_run = self._orig


def trace(packing, settings, energy_stop, total_steps, ratio=1.35):
    """``[(k, residual, gamma)]`` after k FIRE steps of the minimization ``minimize_run(packing, settings)``
    (FIRE alone)."""
    last = int(max(total_steps, 10) * 1.05) + 10
    ks = sorted({int(round(k)) for k in np.geomspace(5, last, 200)})
    pts, k_prev = [], 0
    for k in ks:
        if pts and k < k_prev * ratio and k != ks[-1]:
            continue
        run = _minimize.minimize_run(packing, settings.replace(max_steps=k, polish=False), energy_stop=energy_stop)
        net = run.network
        pts.append((run.steps, float(net.residual), float(net.gamma)))
        k_prev = k
        if run.status != "max_steps":
            break
    return pts


def jam_budget(n, g, seed, polish=True):
    with Recorder(polish) as rec:
        t0 = time.perf_counter()
        pk = gg.jam(n, target_gamma=g, rng=seed)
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
    ap.add_argument("--png", default="convergence.png", help="figure of the curves (default convergence.png)")
    args = ap.parse_args()
    sizes = [1024] if args.quick else [1024, 4096]
    targets = [1e-4, 1e-5]
    print(f"granograph {gg.__version__}; seed {args.seed}")
    curves = {}
    budget_rows, trial_rows, drift_rows = [], [], []
    for n in sizes:
        # ---- fixed phi 0.95
        start = initial(n, 0.95, args.seed, 1.4, 0.5, 1.0)[0]
        fire_only = minimizer_settings(start.box, start.radii, "soft-sphere", polish=False)
        full = _minimize.minimize_run(start, fire_only, energy_stop=1e-30 * n)
        curves[f"fixed phi 0.95, N = {n}"] = trace(start, fire_only, 1e-30 * n, full.steps)
        for g in targets:
            for polish in (True, False):
                pk, wall, calls = jam_budget(n, g, args.seed, polish)
                m = pk.metadata
                trials = m["trials"]
                search = sum(t["force_evaluations"] for t in trials if t["kind"] == "search")
                final = sum(t["force_evaluations"] for t in trials if t["kind"] == "final")
                label = f"N = {n}, G_N = {g:g}" + (", polish" if polish else ", FIRE only")
                # Newton's linear algebra at the minimizer's cost model, where it records one
                equiv = m.get("force_evaluation_equivalents", m["force_evaluations"])
                budget_rows.append((label, len(trials), m["force_evaluations"],
                                    f"{equiv:.0f}", search, final, f"{wall:.2f}", f"{m['gamma']:.4g}",
                                    f"{m['residual']:.2g}"))
                for i, t in enumerate(trials):
                    trial_rows.append((label, i, t["kind"], f"{t['phi']:.10f}", t["start"], t["status"],
                                       t["restarts"], t["force_evaluations"],
                                       f"{t['gamma']:.4g}", t["side"]))
                if polish:
                    continue
                # FIRE-only run: trace its costliest search trial and the one that landed in the window, each
                # as one uninterrupted minimization to search_tol from the start the protocol gave it (a trial
                # is the run of calls at one phi: its stages and restarts)
                search_tol = m["protocol_params"]["search_tol"]
                groups = []
                for c in calls[:-1] if calls[-1][1].tol == m["tol"] else calls:
                    if groups and c[0].phi == groups[-1][0][0].phi and c[1].tol != m["tol"]:
                        groups[-1].append(c)
                    elif c[1].tol != m["tol"]:
                        groups.append([c])
                cost = [sum(c[3] for c in grp) for grp in groups]
                costly = groups[int(np.argmax(cost))]
                window = groups[-1]
                for name, grp in (("costliest trial", costly), ("window trial", window)):
                    first = grp[0]
                    pts = trace(first[0], first[1].replace(tol=search_tol), first[2]["energy_stop"],
                                sum(c[3] for c in grp))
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
    table(budget_rows, ["case", "minimizations", "evaluations", "equivalents", "search", "final", "wall",
                        "Gamma_N", "residual"])
    print("\n## Every minimization of those calls\n")
    table(trial_rows, ["case", "#", "kind", "phi", "start", "status", "restarts", "evaluations", "Gamma_N",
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
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0), dpi=100)
    ax = fig.subplots()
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
