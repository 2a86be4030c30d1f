"""Pinned results: a few packings, clusters and fitted numbers that a reshaping of the code must not change.

    python tests/pins.py --write     # record tests/data/pins.npz (only when a result is meant to change)
    python tests/pins.py --check     # bit-for-bit comparison with the record, one line a pin

``tests/test_pins.py`` compares with the record too, but where a result passes through BLAS (the Newton
polish and the linear-response starts call SuperLU, whose kernels OpenBLAS picks by CPU; see "The tie rule"
in docs/generate.md) only to 1e-9 relative, so that CI on another CPU passes; ``--check`` on one machine
before and after a change is the bit-for-bit proof. Every discrete outcome (contacts, cluster members,
trial counts, restart reasons) is compared exactly in both.
"""
from __future__ import annotations

import argparse
import hashlib
import pathlib
import sys
import tempfile

import numpy as np

import granograph as gg

RECORD = pathlib.Path(__file__).parent / "data" / "pins.npz"

#: Pins computed without BLAS (FIRE in numba, exact sequential sums): equal bit for bit on every CPU.
BLAS_FREE = {"fire_positions", "fire_lengths", "contacts_forces"}


def discrete(name: str, value: np.ndarray) -> bool:
    """Whether a pin is a discrete outcome (compared exactly everywhere)."""
    return value.dtype.kind in "iub" or name.endswith(("_count", "_pairs", "_members", "_reasons"))


def compute() -> dict[str, np.ndarray]:
    """Every pinned value by name (arrays; strings as unicode arrays)."""
    out: dict[str, np.ndarray] = {}
    # FIRE alone (no polish, no BLAS)
    n = 128
    radii = np.where(np.arange(n) < n // 2, 0.5 / 1.4, 0.5)
    side = float(np.sqrt(np.sum(np.pi * radii**2) / 0.9))
    start = gg.Packing(np.random.default_rng(11).uniform(0.0, side, (n, 2)), radii, gg.Box(side, side))
    pk = gg.relax(start, "soft-sphere", polish=False)
    out["fire_positions"] = pk.positions
    out["fire_lengths"] = pk.box.lengths
    net = gg.contacts(pk)
    out["contacts_pairs"] = np.asarray(net.edges)
    out["contacts_forces"] = np.asarray(net.forces)
    cs = gg.sample_clusters(net, 12, rng=3)
    out["cluster_members"] = np.asarray(cs.members)
    out["cluster_gamma"] = gg.cluster_gamma(gg.height_field(gg.void_graph(net)), cs)
    # the default relax: FIRE and the Newton polish
    pk = gg.fixed_phi(128, phi=0.9, rng=11)
    out["polished_positions"] = pk.positions
    # jam: the search, its trials and the polish
    pk = gg.jam(128, target_gamma=2e-3, rng=5)
    out["jam_positions"] = pk.positions
    out["jam_lengths"] = pk.box.lengths
    out["jam_trial_phi"] = np.array([t["phi"] for t in pk.metadata["trials"]])
    out["jam_trial_count"] = np.array([len(pk.metadata["trials"]), pk.metadata["iterations"]])
    # a jam that restarts (test_jam_restart: seed 16 with max_iterations 7)
    pk = gg.jam(64, target_gamma=1e-4, rng=16, max_iterations=7)
    out["restart_positions"] = pk.positions
    out["restart_reasons"] = np.array([r["reason"] for r in pk.metadata["restart_log"]] or [""])
    out["restart_trial_count"] = np.array([len(pk.metadata["trials"]), pk.metadata["search_restarts"]])
    # an ensemble and its analysis: the fitted numbers
    with tempfile.TemporaryDirectory() as d:
        gg.make_ensemble("jam", 4, d, seed=2, n=128, target_gamma=(1e-3, 4e-3))
        res = gg.analyze(d, m=[8])
        g = res.groups[0]
        out["fit_a"] = np.array([g.a, g.a_err, g.gof])
        out["fit_alpha"] = np.asarray(g.alpha, float)
        out["fit_alpha_joint"] = np.asarray(g.alpha_joint, float)
        out["fit_delta_alpha"] = np.asarray(g.delta_alpha, float)
        out["fit_pairs"] = np.asarray(g.pairs)
    return {k: np.ascontiguousarray(v) for k, v in out.items()}


def digest(value: np.ndarray) -> str:
    return hashlib.sha256(value.dtype.str.encode() + repr(value.shape).encode() + value.tobytes()).hexdigest()[:16]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="record the pins")
    ap.add_argument("--check", action="store_true", help="compare bit for bit with the record")
    args = ap.parse_args(argv)
    now = compute()
    if args.write:
        np.savez_compressed(RECORD, **now)
        print(f"wrote {len(now)} pins to {RECORD}")
        return 0
    old = dict(np.load(RECORD))
    bad = 0
    for k in sorted(set(old) | set(now)):
        same = k in old and k in now and old[k].dtype == now[k].dtype and old[k].shape == now[k].shape \
            and old[k].tobytes() == now[k].tobytes()
        bad += not same
        print(f"{'same' if same else 'DIFFERS':8s} {k:24s} {digest(now[k]) if k in now else '-'}")
    print(f"{len(now) - bad} of {len(now)} pins equal bit for bit")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
