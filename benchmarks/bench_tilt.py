"""Speed of the two-packing tilt (:mod:`granograph.stats._logistic`) against the general softmax fit.

Run: ``python benchmarks/bench_tilt.py [--n 1024 4096] [--blocks 32] [--number 200] [--repeats 5]``.

For each n, two gamma samples of n values (shape 17, scales 0.5 and 0.45: clusters of m = 8 at
a = 2 and 2.2) with ``blocks`` block labels each are fitted by ``tilt_fit`` (the logistic
regression ``delta_alpha_tilt`` and ``analyze`` use for a pair) and by ``softmax_fit`` (the
multinomial machinery of ``alphas_joint``, here with two packings). Prints the time per fit of
each (the best of ``repeats`` rounds of ``number`` calls, wall clock), their ratio, and the
largest difference of delta-alpha and of its error between the two (the same estimator: round-off).
The machine is shared: the load average is printed with the table.
"""
from __future__ import annotations

import argparse
import os
import timeit

import numpy as np

from granograph.stats._logistic import tilt_fit
from granograph.stats._softmax import softmax_fit


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1024, 4096])
    ap.add_argument("--blocks", type=int, default=32)
    ap.add_argument("--number", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    print("| n per packing | tilt_fit (ms) | softmax_fit (ms) | ratio | |d delta_alpha| | |d err| |")
    print("|---:|---:|---:|---:|---:|---:|")
    rng = np.random.default_rng(0)
    for n in args.n:
        gq, gp = rng.gamma(17, 0.5, n), rng.gamma(17, 0.45, n)
        lq = lp = np.arange(n) % args.blocks
        d, d_err, _ = tilt_fit(gq, gp, lq, lp)
        alpha, _, cov, _ = softmax_fit([gq, gp], [lq, lp])
        times = []
        for fit in (lambda: tilt_fit(gq, gp, lq, lp), lambda: softmax_fit([gq, gp], [lq, lp])):
            times.append(min(timeit.repeat(fit, number=args.number, repeat=args.repeats)) / args.number)
        print(f"| {n} | {times[0] * 1e3:.3f} | {times[1] * 1e3:.3f} | {times[1] / times[0]:.1f} "
              f"| {abs(d - alpha[1]):.1e} | {abs(d_err - np.sqrt(cov[1, 1])):.1e} |")


if __name__ == "__main__":
    main()
