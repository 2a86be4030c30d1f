"""Double-double positions: the Packing data model, wrapping, and the graph chain against mpmath."""
import pickle
import warnings
from fractions import Fraction as F

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import granograph as gg
from granograph._kernels.cells import contact_forces
from granograph.contacts import FRICTIONLESS_THRESHOLD, _rattlers, find_pairs


def _lattice(nx=8, ny=8, delta=1e-7, jitter=1e-9, seed=0):
    """A triangular crystal of unit disks (sigma = 1) squeezed to overlaps of about ``delta``, jittered.

    Near jamming in the sense that matters here: every overlap is 1e-7 of the
    contact distance. The positions get random low-order parts of a third of
    an ulp, so that hi + lo is not hi.
    """
    rng = np.random.default_rng(seed)
    a = 1.0 - delta
    h = a * np.sqrt(3.0) / 2.0
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    pos = np.stack([(ix + 0.5 * (iy % 2)) * a, iy * h], -1).reshape(-1, 2) + 0.3
    pos += rng.uniform(-jitter, jitter, pos.shape)
    box = gg.Box(nx * a, ny * h)
    lo = rng.uniform(-1.0, 1.0, pos.shape) * np.spacing(pos) / 3.0
    return gg.Packing(pos, np.full(pos.shape[0], 0.5), box, metadata={"potential": "soft-sphere"}, positions_lo=lo)


def _mp_forces(pk, net):
    """Soft-sphere forces of the network's pairs from the exact positions hi + lo, with 50 digits."""
    out = []
    with mpmath.workdps(50):
        for (i, j), s in zip(net.edges.tolist(), net.shifts.tolist()):
            x = [mpmath.mpf(float(pk.positions[g, d])) + mpmath.mpf(float(pk.positions_lo[g, d]))
                 for g in (i, j) for d in (0, 1)]
            bx = x[2] + s[0] * mpmath.mpf(pk.box.lx) - x[0]
            by = x[3] + s[1] * mpmath.mpf(pk.box.ly) - x[1]
            r = mpmath.sqrt(bx * bx + by * by)
            # sigma is the pair's float64 contact distance fl(R_i + R_j), the model's convention
            sigma = mpmath.mpf(float(pk.radii[i] + pk.radii[j]))
            fm = (sigma - r) / sigma ** 2
            out.append((fm * bx / r, fm * by / r))
    return out


def _max_relative_error(forces, exact):
    worst = 0.0
    with mpmath.workdps(50):
        for (fx, fy), (ex, ey) in zip(forces.tolist(), exact):
            err = mpmath.sqrt((mpmath.mpf(fx) - ex) ** 2 + (mpmath.mpf(fy) - ey) ** 2) / mpmath.sqrt(ex * ex + ey * ey)
            worst = max(worst, float(err))
    return worst


def test_contact_forces_match_mpmath_to_round_off_where_float64_does_not():
    pk = _lattice()
    net = gg.contacts(pk)
    assert net.n_contacts == 3 * pk.n  # every crystal bond, through the periodic images too
    exact = _mp_forces(pk, net)
    assert _max_relative_error(net.forces, exact) <= 1e-14
    # the float64 path on the high parts alone: the same pairs, forces off by eps r / delta and more
    flat = gg.contacts(gg.Packing(pk.positions, pk.radii, pk.box, metadata=pk.metadata))
    assert np.array_equal(flat.edges, net.edges) and np.array_equal(flat.shifts, net.shifts)
    assert _max_relative_error(flat.forces, exact) > 1e-10
    # the overlaps and branch vectors of the network are formed the same way
    with mpmath.workdps(50):
        fm = [mpmath.sqrt(ex * ex + ey * ey) for ex, ey in exact]
    np.testing.assert_allclose(net.overlaps, [float(f) for f in fm], rtol=1e-14)


def test_contacts_across_the_box_edge_and_unwrapped_positions():
    # grains stored one and two box lengths away: the shifts take the images, the forces stay exact
    pk = _lattice(6, 6, seed=1)
    far = pk.positions.copy()
    far[::3] += 2.0 * pk.box.lengths
    far[1::3] -= pk.box.lengths
    moved = gg.Packing(far, pk.radii, pk.box, metadata=pk.metadata, positions_lo=pk.positions_lo)
    net = gg.contacts(moved)
    assert net.n_contacts == 3 * pk.n
    assert _max_relative_error(net.forces, _mp_forces(moved, net)) <= 1e-14


def _reference_float64(pk):
    """The float64 chain as it was before double-double positions: the kernels called directly."""
    edges, shifts = find_pairs(pk, 0.0)
    forces, cp, _ = contact_forces(pk.positions, pk.radii, edges, shifts, pk.box.lx, pk.box.ly, 0)
    rat, live = _rattlers(pk.n, edges, FRICTIONLESS_THRESHOLD)
    return gg.ContactNetwork(pk, edges, shifts, forces, cp, rat, live, "soft-sphere", False, FRICTIONLESS_THRESHOLD)


def test_float64_packings_take_the_float64_path_bit_for_bit():
    pk = gg.fixed_phi(64, 0.87, rng=5)
    assert pk.positions_lo is None and pk.precision == "float64"
    net, ref = gg.contacts(pk), _reference_float64(pk)
    assert net == ref
    b = pk.positions[net.edges[:, 1]] + net.shifts * pk.box.lengths - pk.positions[net.edges[:, 0]]
    assert np.array_equal(net.branches, b)
    assert np.array_equal(net.overlaps, pk.radii[net.edges].sum(axis=1) - np.hypot(b[:, 0], b[:, 1]))
    v, vr = gg.void_graph(net), gg.void_graph(ref)
    assert v == vr
    h, hr = gg.height_field(v), gg.height_field(vr)
    assert h == hr
    cs = gg.sample_clusters(net, m=8, rng=2)
    assert np.array_equal(gg.cluster_gamma(h, cs), gg.cluster_gamma(hr, gg.sample_clusters(ref, m=8, rng=2)))
    # a zero low part is a double-double packing: same pairs, forces within float64 round-off of the overlaps
    dd = gg.contacts(pk.replace(positions_lo=np.zeros_like(pk.positions)))
    assert np.array_equal(dd.edges, net.edges)
    np.testing.assert_allclose(dd.forces, net.forces, rtol=0, atol=1e-12)


def test_chain_runs_on_double_double_packings():
    # an unjittered crystal: in force balance up to what the low parts move
    pk = _lattice(6, 6, jitter=0.0, seed=2)
    net = gg.contacts(pk)
    h = gg.height_field(gg.void_graph(net))
    assert h.closure_error < 1e-6
    cs = gg.sample_clusters(net, m=6, rng=1)
    bulk = gg.cluster_stresses(h, cs, method="boundary")
    assert np.all(np.isfinite(bulk))


# ---- the Packing value ---------------------------------------------------------------

def test_packing_validates_and_renormalises_the_low_part():
    box = gg.Box(4.0, 4.0)
    with pytest.raises(gg.ValidationError, match="positions_lo"):
        gg.Packing([[1.0, 1.0]], [0.5], box, positions_lo=[[0.0, 0.0, 0.0]])
    with pytest.raises(gg.ValidationError, match="positions_lo must be finite"):
        gg.Packing([[1.0, 1.0]], [0.5], box, positions_lo=[[np.nan, 0.0]])
    pk = gg.Packing([[1.0, 1.0]], [0.5], box, positions_lo=[[0.75, 2.0**-60]])
    assert pk.positions.tolist() == [[1.75, 1.0]] and pk.positions_lo.tolist() == [[0.0, 2.0**-60]]
    assert not pk.positions_lo.flags.writeable
    assert "precision='double-double'" in repr(pk)
    assert "precision" not in repr(gg.Packing([[1.0, 1.0]], [0.5], box))


def test_packing_replace_sort_pickle_and_npz(tmp_path):
    pk = _lattice(4, 4)
    assert pk.replace(radii=pk.radii * 1.0).positions_lo.tobytes() == pk.positions_lo.tobytes()
    assert pk.replace(positions=pk.positions).positions_lo is None  # new positions: the old low part is dropped
    s, order = pk.spatially_sorted()
    assert np.array_equal(s.positions_lo, pk.positions_lo[order]) and s.precision == "double-double"
    back = pickle.loads(pickle.dumps(pk))
    assert back == pk and not back.positions_lo.flags.writeable
    pk.save(tmp_path / "p.npz")
    loaded = gg.Packing.load(tmp_path / "p.npz")
    assert loaded == pk and loaded.positions_lo.tobytes() == pk.positions_lo.tobytes()
    flat = gg.Packing(pk.positions, pk.radii, pk.box)
    flat.save(tmp_path / "f.npz")
    with np.load(tmp_path / "f.npz") as z:
        assert sorted(z.files) == ["header", "positions", "radii", "species"]
    assert gg.Packing.load(tmp_path / "f.npz").positions_lo is None


# ---- exactness of renormalisation and wrapping, checked with rationals ---------------

coord = st.floats(min_value=-30.0, max_value=60.0, allow_nan=False)
frac = st.floats(min_value=-0.5, max_value=0.5, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(coord, frac, st.integers(-80, 0)), min_size=2, max_size=2))
def test_renormalisation_and_wrapping_keep_hi_plus_lo(parts):
    hi = np.array([[p[0] for p in parts]])
    lo = np.array([[p[1] * np.spacing(abs(p[0]) or 1.0) * 2.0 ** p[2] * 4 for p in parts]])
    pk = gg.Packing(hi, [0.5], gg.Box(20.0, 20.0), positions_lo=lo)
    for d in range(2):
        h, l = pk.positions[0, d], pk.positions_lo[0, d]
        assert F(h) + F(l) == F(hi[0, d]) + F(lo[0, d])
        assert l == 0.0 or abs(l) <= np.spacing(abs(h)) / 2
    whi, wlo = pk.box.wrap(pk.positions, pk.positions_lo)
    for d in range(2):
        h, l = pk.positions[0, d], pk.positions_lo[0, d]
        exact = F(h) + F(l)
        k = (exact / 20).__floor__()
        got = F(whi[0, d]) + F(wlo[0, d])
        assert 0 <= got < 20
        assert wlo[0, d] == 0.0 or abs(wlo[0, d]) <= np.spacing(abs(whi[0, d])) / 2
        err = abs(got - (exact - 20 * k))
        if k == 0 or abs(h) >= 10.0:
            assert err == 0  # already inside, or hi - k L exact (Sterbenz)
        else:
            assert err <= F(2) ** -104 * 20


# ---- the closure warning follows the precision of the positions ----------------------

def _closure(pk):
    net = gg.contacts(pk)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        h = gg.height_field(gg.void_graph(net))
    return net, h, [w for w in caught if issubclass(w.category, gg.ClosureWarning)]


def test_closure_warning_fires_only_beyond_what_the_precision_explains():
    # a crystal squeezed to overlaps of 1e-10: its float64 positions are off the lattice by half an ulp,
    # which unbalances the forces by more than CLOSURE_TOLERANCE, all of it explained by float64
    pk = _lattice(8, 8, delta=1e-10, jitter=0.0)
    flat = gg.Packing(pk.positions, pk.radii, pk.box, metadata=pk.metadata)
    net, h, caught = _closure(flat)
    assert gg.heights.CLOSURE_TOLERANCE < h.closure_error < gg.heights.closure_floor(net)
    assert caught == []
    # the same grains with low parts of a third of an ulp: now the positions are known to eps^2 L and
    # the imbalance those parts make is real, so it is reported
    net, h, caught = _closure(pk)
    assert gg.heights.closure_floor(net) < 1e-12 < gg.heights.CLOSURE_TOLERANCE < h.closure_error
    assert len(caught) == 1 and "double-double" in str(caught[0].message)
    # an imbalance far beyond round-off warns in float64 too
    shaken = _lattice(8, 8, delta=1e-10, jitter=1e-12)
    net, h, caught = _closure(gg.Packing(shaken.positions, shaken.radii, shaken.box, metadata=shaken.metadata))
    assert h.closure_error > gg.heights.closure_floor(net) and len(caught) == 1
    # imported forces were not made from positions: the plain tolerance
    imported = gg.ContactNetwork.from_forces(net.packing, net.edges, net.forces, net.shifts)
    assert gg.heights.closure_floor(imported) == 0.0


def test_double_double_list_forces_match_the_network_and_mpmath():
    from granograph._kernels.forces import list_forces

    pk = _lattice(6, 6, seed=3)
    net = gg.contacts(pk)
    edges, shifts = find_pairs(pk, 0.8)  # a Verlet list reaching the second neighbours, which get no force
    out = np.empty((pk.n, 2))
    pairs = (edges[:, 0].copy(), edges[:, 1].copy(), shifts[:, 0] * pk.box.lx, shifts[:, 1] * pk.box.ly,
             pk.radii[edges[:, 0]] + pk.radii[edges[:, 1]])
    energy, sum_f, nc, gamma = list_forces(pk.positions, pairs, 0, out, pk.positions_lo)
    assert nc == net.n_contacts < edges.shape[0]
    exact = _mp_forces(pk, net)
    with mpmath.workdps(50):
        exact_sum = sum(mpmath.sqrt(x * x + y * y) for x, y in exact)
    assert abs(sum_f - float(exact_sum)) <= 1e-14 * float(exact_sum)
    np.testing.assert_allclose(out, net.net_forces(), rtol=0, atol=1e-14 * float(np.max(np.abs(net.forces))))


def test_from_forces_on_a_double_double_packing_uses_its_geometry():
    pk = _lattice(4, 4, seed=4)
    net = gg.contacts(pk)
    again = gg.ContactNetwork.from_forces(pk, net.edges, net.forces, net.shifts, potential="soft-sphere")
    assert np.array_equal(again.contact_points, net.contact_points)
    assert not again.frictional
    np.testing.assert_allclose(net.normal_forces, net.overlaps, rtol=1e-14)  # sigma = 1: |f| = delta
