"""Discrete outcomes that must not depend on the CPU (docs/analysis.md, "The tie rule").

The cluster growth key is ``dx*dx + dy*dy`` with ``dx = (x_o + t_x Lx) - x_seed``, every operation a
separately rounded IEEE double operation: no fused multiply-add, no BLAS. These tests build a case where
that formula and an FMA order two neighbours differently and check that the kernel, on this CPU and
compiled for any (``.ci/run`` runs this file again under ``NUMBA_CPU_NAME=generic``), follows the formula.
"""
import importlib
import re
from fractions import Fraction

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

import granograph as gg
from force_networks import compression, growth_key, reference_growth, triangular_lattice

# Grain 0 sits at the origin of a 6 x 6 triangular lattice; its neighbours 1 (at 0 degrees) and 6 (at 60
# degrees) are moved in to about 0.99 (the other four stay at 1), to these points, found by a search over
# doubles: by the documented key grain 6 is one ulp nearer than grain 1, while both fused forms,
# fma(dy, dy, dx*dx) and fma(dx, dx, dy*dy), give the two the same key, so an FMA (in the kernel, or in a
# BLAS dot of a reference) would take grain 1, queued first, where the rule takes grain 6.
A = (0.981603102073338, 0.1285)
B = (0.4533, 0.8801)


def fma(a, b, c):
    """``a * b + c`` rounded once (exact rational arithmetic, then one rounding to the nearest double)."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def fma_y(dx, dy):
    return fma(dy, dy, dx * dx)


def fma_x(dx, dy):
    return fma(dx, dx, dy * dy)


def _last_bit_network():
    pos, box, edges, shifts = triangular_lattice(6, 6)
    pos[1] = A
    pos[6] = B
    pk = gg.Packing(pos, np.full(pos.shape[0], 0.5), box)
    return gg.ContactNetwork.from_forces(pk, edges, compression(pos, box, edges, shifts), shifts)


def test_the_case_separates_the_formula_from_an_fma():
    # the premise: by the documented key grain 6 is nearer by exactly one ulp; both fused forms tie
    ka, kb = growth_key(*A), growth_key(*B)
    assert ka - kb == np.spacing(kb)
    assert fma_y(*A) == fma_y(*B) and fma_x(*A) == fma_x(*B)
    # the seed is at the origin and both neighbours are in its image: dx, dy are the coordinates themselves
    net = _last_bit_network()
    assert net.packing.positions[0].tolist() == [0.0, 0.0]
    assert not net.rattlers.any()
    # and with either fused key the rule (queue order breaking the tie) would take grain 1 second
    assert [g for g, _ in reference_growth(net, 0, 3)] == [0, 6, 1]
    assert [g for g, _ in reference_growth(net, 0, 3, key=fma_y)] == [0, 1, 6]
    assert [g for g, _ in reference_growth(net, 0, 3, key=fma_x)] == [0, 1, 6]


@pytest.mark.parametrize("method", ["grow", "disjoint"])
def test_growth_picks_by_the_documented_formula(method):
    net = _last_bit_network()
    cs = gg.sample_clusters(net, 3, seeds=[0], method=method)
    assert cs[0].grains.tolist() == [0, 6, 1]
    assert cs[0].images.tolist() == [[0, 0]] * 3
    assert [g for g, _ in reference_growth(net, 0, 3)] == cs[0].grains.tolist()


def test_every_seed_of_the_last_bit_case_follows_the_reference():
    net = _last_bit_network()
    cs = gg.sample_clusters(net, 12)
    for c, seed in zip(cs, np.flatnonzero(~net.rattlers)):
        ref = reference_growth(net, int(seed), 12)
        assert c.grains.tolist() == [g for g, _ in ref]
        assert c.images.tolist() == [list(t) for _, t in ref]


#: Kernel modules whose results decide discrete outcomes (contacts, rattlers, faces, growth, the minimizer's
#: counts and sums): compiled without fastmath, so LLVM may neither contract a * b + c into an FMA nor
#: reorder a sum. (fne.py alone opts in, for its hit-and-run chords: continuous samples, no decision.)
STRICT_MODULES = ["autocorrelation", "cells", "clusters", "csr", "ddouble", "faces", "fire", "forces", "heights",
                  "hessian", "neighbors", "rattlers"]


@pytest.mark.parametrize("name", STRICT_MODULES)
def test_decision_kernels_are_compiled_without_fastmath(name):
    mod = importlib.import_module(f"granograph._kernels.{name}")
    kernels = [v for v in vars(mod).values() if isinstance(v, CPUDispatcher)]
    assert kernels
    for k in kernels:
        assert not k.targetoptions.get("fastmath"), f"{name}.{k.__name__} is compiled with fastmath"


def test_growth_kernel_ir_has_no_contraction():
    # numba without fastmath emits no 'contract' or 'fast' flag and no fmuladd, and LLVM fuses nothing
    # without them: checked on the IR of a fresh (uncached) compilation with the kernel's own options
    from granograph._kernels import clusters as kc
    from granograph.clusters.sampling import _adjacency
    from numba import njit

    opts = {k: v for k, v in kc.grow_clusters.targetoptions.items() if k not in ("cache", "nopython")}
    fresh = njit(**opts)(kc.grow_clusters.py_func)
    net = _last_bit_network()
    pk = net.packing
    members = np.empty((1, 3), np.int64)
    images = np.empty((1, 3, 2), np.int64)
    fresh(np.array([0]), 3, _adjacency(net, None), pk.positions, (pk.box.lx, pk.box.ly), net.n_grains, False,
          (members, images))
    assert members[0].tolist() == [0, 6, 1]
    ir = fresh.inspect_llvm(fresh.signatures[0])
    assert re.search(r"= fmul double", ir)  # the IR was read
    assert not re.findall(r"\bf(?:mul|add|sub)\s+(?:fast|contract|reassoc)", ir)
    assert "llvm.fmuladd" not in ir and "llvm.fma." not in ir
    asm = fresh.inspect_asm(fresh.signatures[0])
    assert not re.findall(r"\bvfn?m(?:add|sub)\d{3}[sp]d\b", asm)


# Two unit disks (sigma = 1) whose centres are (TX, TY) apart: dx*dx + dy*dy rounds to exactly 1.0, so they
# touch and are no contact (the test is r^2 < sigma^2, and the overlap 1 - sqrt(1.0) is 0), while either
# fused form rounds to 1 - 2^-53, an overlap of 5.6e-17: an FMA would find a contact with a force.
TX, TY = 0.75242, 0.6586836445517681


def test_exact_touching_is_no_contact_by_the_documented_formula():
    assert TX * TX + TY * TY == 1.0
    assert fma_y(TX, TY) < 1.0 and fma_x(TX, TY) < 1.0
    for box in (gg.Box(5.0, 5.0), gg.Box(5.0, 5.0, periodic=False)):
        pk = gg.Packing([[0.0, 0.0], [TX, TY]], [0.5, 0.5], box)
        assert gg.contacts(pk).edges.shape[0] == 0
        assert gg.find_pairs(pk, 0.0)[0].shape[0] == 0
    # the minimizer's count of contacts (overlap > 0) over a pair list that holds the pair
    from granograph._kernels.forces import list_forces

    out = np.empty((2, 2))
    pos = np.array([[0.0, 0.0], [TX, TY]])
    one = np.array([1.0])
    for first, second in ((0, 1), (1, 0)):
        energy, sum_f, nc, gamma = list_forces(pos, (np.array([first]), np.array([second]), np.zeros(1),
                                                     np.zeros(1), one), 0, out)
        assert (nc, energy, sum_f, gamma) == (0, 0.0, 0.0, 0.0)
    # one ulp nearer in y is a contact, in both
    ty = np.nextafter(TY, 0.0)
    assert TX * TX + ty * ty < 1.0
    pk = gg.Packing([[0.0, 0.0], [TX, ty]], [0.5, 0.5], gg.Box(5.0, 5.0))
    net = gg.contacts(pk)
    assert net.edges.tolist() == [[0, 1]] and net.overlaps[0] > 0.0


def test_stress_and_gamma_follow_the_documented_sum():
    # Sigma_ab = sum over contacts, in contact order, of the rounded products b_a * f_b, added one at a time
    # (plain Python floats: the same on every CPU); Gamma = Sigma_xx + Sigma_yy; the jam search compares it
    # (or P = Gamma / (2 A)) with its window
    from force_networks import generated

    for net in (generated(0.88), _last_bit_network()):
        b = net.branches.tolist()
        f = net.forces.tolist()
        s = [[0.0, 0.0], [0.0, 0.0]]
        for bc, fc in zip(b, f):
            for a in range(2):
                for c in range(2):
                    s[a][c] += bc[a] * fc[c]
        assert net.stress.tolist() == s
        assert net.gamma == s[0][0] + s[1][1]
        assert net.pressure == net.gamma / (2.0 * net.packing.box.area)
        fm = [(fx * fx + fy * fy) ** 0.5 for fx, fy in f]
        assert net.mean_force == float(np.mean(np.array(fm)[net.active]))


def test_a_pair_found_with_zero_overlap_is_no_contact():
    # a large and a small grain (sigma = 0.5 + 0.5 / 1.4) with r^2 one ulp below sigma^2, so the search keeps the
    # pair, while sqrt(r^2) rounds to sigma: the overlap is 0, and a contact is a pair of positive overlap (the
    # minimizer's count), so it is none
    radii = [0.5, 0.5 / 1.4]
    sigma = radii[0] + radii[1]
    dx, dy = 0.727936, 0.45255171798924854
    assert dx * dx + dy * dy < sigma * sigma and sigma - (dx * dx + dy * dy) ** 0.5 == 0.0
    pk = gg.Packing([[0.0, 0.0], [dx, dy]], radii, gg.Box(5.0, 5.0))
    assert gg.find_pairs(pk, 0.0)[0].shape[0] == 1
    assert gg.contacts(pk).edges.shape[0] == 0
    from granograph._kernels.forces import list_forces

    nc = list_forces(pk.positions, (np.array([0]), np.array([1]), np.zeros(1), np.zeros(1), np.array([sigma])), 0,
                     np.empty((2, 2)))[2]
    assert nc == 0


_JAM_BITS = """
import hashlib, warnings
warnings.simplefilter("ignore")
import granograph as gg
pk = gg.jam(64, target_gamma=1e-3, rng=3)
print(hashlib.sha1(pk.positions.tobytes()).hexdigest(), repr(pk.metadata["gamma"]))
"""


@pytest.mark.xfail(strict=True, reason="known (issue 22): the Newton polish and the linear-response starts solve "
                   "with scipy's SuperLU, which calls OpenBLAS, whose kernels differ by CPU; jam's packing then "
                   "differs in the last bits (generate/newton.py factor_hessian, rattler_steps)")
def test_jam_gives_the_same_bits_with_any_blas_kernel():
    import os
    import platform
    import subprocess
    import sys

    if platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip("OPENBLAS_CORETYPE names x86 kernels")
    got = []
    for core in ("Prescott", "Haswell"):  # SSE3 and AVX2 kernels: every x86-64 CI machine runs both
        env = dict(os.environ, OPENBLAS_CORETYPE=core)
        out = subprocess.run([sys.executable, "-c", _JAM_BITS], env=env, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr
        got.append(out.stdout.split())
    assert got[0] == got[1]
