"""Packing.spatially_sorted: a Hilbert-curve renumbering that changes no physics."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import granograph as gg
from granograph._kernels.cells import hilbert_keys


@settings(max_examples=10, deadline=None)
@given(bits=st.integers(1, 6))
def test_hilbert_keys_walk_every_cell_once_through_neighbours(bits):
    side = 1 << bits
    cy, cx = np.divmod(np.arange(side * side), side)
    centres = np.stack([cx + 0.5, cy + 0.5], 1) / side
    keys = hilbert_keys(centres, 1.0, 1.0, bits)
    assert sorted(keys.tolist()) == list(range(side * side))
    walk = np.argsort(keys)
    step = np.abs(np.diff(cx[walk])) + np.abs(np.diff(cy[walk]))
    assert np.all(step == 1)


@pytest.fixture(scope="module")
def shuffled():
    pk = gg.fixed_phi(n=256, phi=0.9, rng=4)
    perm = np.random.default_rng(0).permutation(pk.n)
    return gg.Packing(pk.positions[perm], pk.radii[perm], pk.box, pk.species[perm], pk.metadata)


def _contact_set(net, old_index=None):
    idx = np.arange(net.n_grains) if old_index is None else old_index
    out = {}
    for (i, j), s, f in zip(net.edges.tolist(), net.shifts.tolist(), net.forces.tolist()):
        a, b = int(idx[i]), int(idx[j])
        if a > b:
            a, b, s, f = b, a, [-s[0], -s[1]], [-f[0], -f[1]]
        out[(a, b, tuple(s))] = f
    return out


def test_sorted_packing_is_the_same_packing_renumbered(shuffled):
    pk = shuffled
    spk, order = pk.spatially_sorted()
    assert sorted(order.tolist()) == list(range(pk.n))
    assert not order.flags.writeable
    assert np.array_equal(spk.positions, pk.positions[order])
    assert np.array_equal(spk.radii, pk.radii[order])
    assert np.array_equal(spk.species, pk.species[order])
    assert spk.box == pk.box and spk.metadata_dict() == pk.metadata_dict()


def test_results_map_back_with_the_order(shuffled):
    pk = shuffled
    spk, order = pk.spatially_sorted()
    net, snet = gg.contacts(pk), gg.contacts(spk)
    a, b = _contact_set(net), _contact_set(snet, order)
    assert a.keys() == b.keys()
    # the same forces up to the rounding of b_ij = x_j + s L - x_i evaluated from the other end
    assert max(np.abs(np.subtract(a[k], b[k])).max() for k in a) < 1e-12 * net.mean_force
    back = np.empty_like(snet.rattlers)
    back[order] = snet.rattlers
    assert np.array_equal(back, net.rattlers)
    sig = gg.grain_stresses(gg.height_field(gg.void_graph(snet)))
    sig_back = np.empty_like(sig)
    sig_back[order] = sig
    ref = gg.grain_stresses(gg.height_field(gg.void_graph(net)))
    assert np.abs(sig_back - ref).max() < 1e-9 * net.mean_force


def test_neighbours_get_close_indices(shuffled):
    pk = shuffled
    gap = lambda p: np.median(np.abs(np.diff(gg.contacts(p).edges, axis=1)))
    assert gap(pk) > pk.n / 8  # random numbering: about n / 3
    assert gap(pk.spatially_sorted()[0]) < pk.n / 20


def test_open_box_and_unwrapped_positions():
    rng = np.random.default_rng(2)
    x = rng.uniform(0, 10, (200, 2))
    shifted = x + rng.integers(-3, 4, (200, 2)) * 10.0  # periodic images of the same points
    spk, order = gg.Packing(shifted, np.full(200, 0.3), gg.Box(10.0, 10.0)).spatially_sorted()
    _, order_wrapped = gg.Packing(x, np.full(200, 0.3), gg.Box(10.0, 10.0)).spatially_sorted()
    assert np.array_equal(order, order_wrapped)  # the order follows the wrapped positions
    assert np.array_equal(spk.positions, shifted[order])  # stored positions stay as given
    ospk, oorder = gg.Packing(x + 100.0, np.full(200, 0.3), gg.Box(1.0, 1.0, periodic=False)).spatially_sorted()
    assert sorted(oorder.tolist()) == list(range(200))
    steps = np.hypot(*np.diff(ospk.positions, axis=0).T)
    assert np.median(steps) < 1.0  # consecutive grains are neighbours (mean spacing about 0.7)
