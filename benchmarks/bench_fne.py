"""Speed of the force network ensemble sampler: effective independent force sets per minute.

Run: ``python benchmarks/bench_fne.py [--quick] [--budget SECONDS] [--n 256 1024] [--seed S]``.

Makes one packing per N at phi = 0.95 (:func:`granograph.fixed_phi`, soft-sphere,
FIRE; not timed), sets up its FNE polytope (:func:`granograph.fne.force_polytope`,
the dense SVD; timed once) and runs, for each chain method (``coordinate``,
``hit-and-run``), one chain of about ``--budget`` seconds of wall clock
(after a 200-sweep burn-in, not counted in the rate; a sample kept every sweep;
the number of samples is chosen from a short pilot). For each it reports the cost per chain step, the
integrated autocorrelation time (Sokal's window) of the slowest of the
diagnostics' observables (largest force, four contact forces, Gamma_m of four
m = 8 clusters, two null-space projections) in sweeps, and the effective
independent samples of the whole force set per minute: the ESS of the slowest
observable over the chain's wall time. ``reliable`` says
whether the chain ran at least 50 tau (Sokal's rule); below it tau, and so the
rate, is a lower bound at best, to be read as an order of magnitude.

``--quick`` (budget 4 s per chain, 10 burn-in sweeps) only shows the script
works; the numbers for the record come from the default budget (120 s per
chain; with the burn-in and the SVDs about 12 minutes in all for N = 256 and
1024 on a quiet machine, the isotropic hit-and-run burn-in at N = 1024 being
the longest part). The machine is shared: the script prints the
load average. Prints a markdown table.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

import granograph as gg
from granograph.fne import FNE_METHODS, force_polytope, sample_force_network_ensemble


def chain(p, method: str, budget: float, seed: int, burn_in: int):
    """One chain of about ``budget`` seconds (after burn-in) and its FNESamples."""
    sample_force_network_ensemble(p, 1, rng=seed, burn_in=0, method=method)  # compile, warm caches
    pilot = sample_force_network_ensemble(p, 5, rng=seed, burn_in=0, method=method)
    per_sweep = pilot.seconds / 5
    k = max(50, int(budget / per_sweep))
    return sample_force_network_ensemble(p, k, rng=seed, burn_in=burn_in, method=method)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 s per chain: shows the script works")
    ap.add_argument("--budget", type=float, default=120.0, help="seconds of chain per (N, method) (default 120)")
    ap.add_argument("--n", type=int, nargs="+", default=[256, 1024])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--burn-in", type=int, default=200, help="sweeps before the timed chain (default 200; "
                    "--quick: 10)")
    args = ap.parse_args()
    budget = 4.0 if args.quick else args.budget
    burn_in = 10 if args.quick else args.burn_in
    print(f"load average {os.getloadavg()[0]:.2f}; budget {budget:g} s per chain; phi = 0.95, seed {args.seed}")
    print()
    print("| N | Nc | d | SVD (s) | method | us/step | sweeps | tau_max (sweeps) | slowest | "
          "ESS/min (whole force set) | reliable |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.n:
        net = gg.contacts(gg.fixed_phi(n, 0.95, rng=args.seed))
        t = time.perf_counter()
        p = force_polytope(net)
        setup = time.perf_counter() - t
        for method in FNE_METHODS:
            s = chain(p, method, budget, args.seed, burn_in)
            sweeps = s.steps / p.dimension
            worst = int(np.nanargmax(s.tau))
            tau_sweeps = s.tau[worst] * s.thin
            per_min = 60.0 * s.min_ess / s.seconds
            reliable = len(s) >= 50 * s.tau[worst]
            print(f"| {n} | {p.n_contacts} | {p.dimension} | {setup:.2f} | {method} | {1e6 * s.seconds_per_step:.2f} "
                  f"| {sweeps:.0f} | {tau_sweeps:.0f} | {s.observables[worst]} | {per_min:.3g} | "
                  f"{'yes' if reliable else 'no'} |", flush=True)


if __name__ == "__main__":
    main()
