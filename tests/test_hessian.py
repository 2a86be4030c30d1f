"""gg.hessian: the sparse Hessian of the pair energy, against finite differences, and its zero modes."""
import pickle
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import granograph as gg
from granograph.hessian import Hessian, ZeroModes

# the module, not the function gg.hessian that shadows it on the package
hessian_mod = sys.modules["granograph.hessian"]


def _net_forces(pk, potential):
    net = gg.contacts(pk, potential)
    return net.net_forces().ravel(), set(map(tuple, np.column_stack([net.edges, net.shifts]).tolist()))


def _fd_hessian(pk, potential, h=1e-7):
    """-dF/dx by central differences, column by column (every grain, every contact)."""
    n = pk.n
    _, pairs = _net_forces(pk, potential)
    out = np.empty((2 * n, 2 * n))
    for a in range(2 * n):
        cols = []
        for s in (1.0, -1.0):
            x = pk.positions.copy()
            x[a // 2, a % 2] += s * h
            f, p = _net_forces(pk.replace(positions=x), potential)
            assert p == pairs  # the step must not change the contact set
            cols.append(f)
        out[:, a] = -(cols[0] - cols[1]) / (2 * h)
    return out


@pytest.fixture(scope="module")
def jammed64():
    return gg.jam(64, target_gamma=1e-4, rng=3)


@pytest.mark.parametrize("potential", ["soft-sphere", "linear-spring"])
def test_matches_finite_differences_of_the_forces(potential):
    pk = gg.fixed_phi(48, 0.92, rng=2, potential=potential)
    h = gg.hessian(pk, potential, include_rattlers=True)
    exact = h.matrix.toarray()
    fd = _fd_hessian(pk, potential)
    assert np.max(np.abs(fd - exact)) <= 1e-7 * np.max(np.abs(exact))
    # the tension term matters at this precision: without it the match fails
    stiff = gg.hessian(pk, potential, include_rattlers=True, stressed=False).matrix.toarray()
    assert np.max(np.abs(fd - stiff)) > 1e-5 * np.max(np.abs(exact))
    np.testing.assert_array_equal(exact, exact.T)


def test_pairs_touching_through_two_images_add_two_terms():
    # two grains in a box 2 wide touch directly and across the boundary: both springs act along x
    pk = gg.Packing([[0.5, 1.0], [1.5, 1.0]], [0.55, 0.55], gg.Box(2.0, 10.0))
    net = gg.ContactNetwork.from_forces(pk, [[0, 1], [0, 1]], [[0.1 / 1.21, 0.0], [-0.1 / 1.21, 0.0]],
                                        shifts=[[0, 0], [-1, 0]], rattler_threshold=2, frictional=False,
                                        potential="soft-sphere")
    m = gg.hessian(net, include_rattlers=True).matrix.toarray()
    k = 1 / 1.1 ** 2
    assert m[0, 0] == pytest.approx(2 * k) and m[0, 2] == pytest.approx(-2 * k)
    # across the branch, both tension terms: -2 f / r
    assert m[1, 1] == pytest.approx(-2 * (0.1 / 1.21) / 1.0)


def test_jammed_packing_has_exactly_the_two_translations(jammed64):
    net = gg.contacts(jammed64)
    assert net.jammed and net.n_rattlers > 0
    for stressed in (True, False):
        h = gg.hessian(jammed64, stressed=stressed)
        assert h.grains.tolist() == np.flatnonzero(~net.rattlers).tolist()
        zm = h.zero_modes()
        assert (zm.n_translations, zm.n_extra, zm.n_negative, zm.rigid) == (2, 0, 0, True)
        assert zm.method == "dense eigvalsh"
        # the translations are in the null space
        t = np.zeros(h.n_dof)
        t[0::2] = 1.0
        assert np.max(np.abs(h.matrix @ t)) <= 1e-13
    # with the rattlers kept, each contactless rattler adds two zero modes
    free = int(np.count_nonzero(np.bincount(net.edges.ravel(), minlength=net.n_grains) == 0))
    assert gg.hessian(jammed64, include_rattlers=True, stressed=False).zero_modes().n_extra >= 2 * free > 0


@pytest.mark.parametrize("shrink", [1e-7, 3e-7])
def test_floppy_packing_has_more_zero_modes_and_is_unjammed(jammed64, shrink):
    # shrinking every grain a little opens the weakest contacts: the network falls below isostatic
    # (at fixed box one contact less than jammed, N_c = 2 (N' - 1), is still rigid: shrink further)
    floppy = jammed64.replace(radii=jammed64.radii * (1 - shrink))
    net = gg.contacts(floppy)
    assert not net.jammed and 0 < net.n_contacts < 2 * (net.n_nonrattlers - 1)
    zm = gg.hessian(floppy, stressed=False).zero_modes()
    assert zm.n_translations == 2 and zm.n_extra >= 1 and not zm.rigid
    # a hypostatic network has at least 2 (N' - 1) - N_c floppy modes
    assert zm.n_extra >= 2 * (net.n_nonrattlers - 1) - net.n_contacts


def test_sparse_method_agrees_with_dense(monkeypatch, jammed64):
    h = gg.hessian(jammed64)
    dense = h.zero_modes()
    monkeypatch.setattr(hessian_mod, "DENSE_LIMIT", 10)
    sparse = h.zero_modes(k=4)
    assert sparse.method == "shift-invert eigsh"
    assert (sparse.n_zero, sparse.n_extra, sparse.n_negative) == (dense.n_zero, dense.n_extra, dense.n_negative)
    assert sparse.eigenvalues[2] == pytest.approx(dense.eigenvalues[2], rel=1e-8)


def test_floppy_square_lattice_sparse_doubles_k(monkeypatch):
    # a 4 x 4 square lattice: 4 + 4 sliding rows and columns, two of them the translations
    xs = [[0.5 + 0.9 * a, 0.5 + 0.9 * b] for a in range(4) for b in range(4)]
    pk = gg.Packing(xs, [0.5] * 16, gg.Box(3.6, 3.6))
    monkeypatch.setattr(hessian_mod, "DENSE_LIMIT", 4)
    zm = gg.hessian(pk, stressed=False).zero_modes(k=2)
    assert (zm.n_zero, zm.n_extra) == (8, 6)
    # the prestressed lattice buckles: the sliding modes go negative
    assert gg.hessian(pk).zero_modes().n_negative == 6


@settings(max_examples=20, deadline=None)
@given(dx=st.floats(-0.05, 0.03), dy=st.floats(-0.05, 0.05), ratio=st.floats(0.8, 1.25))
def test_pair_block_is_k_nn_minus_tension(dx, dy, ratio):
    r1 = 0.5
    r2 = 0.5 * ratio
    pk = gg.Packing([[2.0, 2.0], [2.0 + 0.95 * (r1 + r2) + dx, 2.0 + dy]], [r1, r2], gg.Box(6.0, 6.0))
    h = gg.hessian(pk, "linear-spring", include_rattlers=True).matrix.toarray()
    b = pk.positions[1] - pk.positions[0]
    r = np.hypot(*b)
    n = b / r
    f = r1 + r2 - r
    block = np.outer(n, n) - (f / r) * (np.eye(2) - np.outer(n, n))
    np.testing.assert_allclose(h[2:, 2:], block, atol=1e-14)
    np.testing.assert_allclose(h[:2, 2:], -block, atol=1e-14)


def test_values_travel_and_validation(jammed64):
    h = gg.hessian(jammed64)
    back = pickle.loads(pickle.dumps(h))
    assert isinstance(back, Hessian) and back == h and not back.data.flags.writeable
    zm = h.zero_modes()
    assert isinstance(zm, ZeroModes) and pickle.loads(pickle.dumps(zm)) == zm
    with pytest.raises(gg.ValidationError, match="periodic"):
        gg.hessian(gg.Packing([[0, 0], [0.9, 0]], [0.5, 0.5], gg.Box(5.0, 5.0, periodic=False)))
    with pytest.raises(gg.ValidationError, match="Packing or a ContactNetwork"):
        gg.hessian(np.zeros((3, 2)))
    with pytest.raises(gg.ValidationError, match="tol"):
        h.zero_modes(tol=-1.0)
    with pytest.raises(gg.ValidationError, match="k must"):
        h.zero_modes(k=0)
