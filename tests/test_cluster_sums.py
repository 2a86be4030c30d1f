"""Bulk and boundary sums of a cluster's stress agree (DESIGN §7) on random force-balanced networks."""
import numpy as np
from hypothesis import given, settings, strategies as st

import granograph as gg
from force_networks import frictional_lattice, frictional_patch, lattice_network, loaded_patch

_stress = st.tuples(st.floats(0.2, 2.0), st.floats(0.2, 2.0), st.floats(-0.3, 0.3))


@st.composite
def balanced_networks(draw):
    """A force-balanced network: a periodic lattice under a random stress plus random self-stresses
    (wheels, or frictional ones balanced in torque too), or an open loaded patch, frictional or not."""
    kind = draw(st.sampled_from(["lattice", "frictional lattice", "patch", "frictional patch"]))
    seed = draw(st.integers(0, 2**16))
    if kind.endswith("patch"):
        rings = draw(st.integers(2, 4))
        return frictional_patch(rings, rng=seed) if kind.startswith("frictional") else loaded_patch(rings)
    nx, ny = draw(st.sampled_from([4, 6, 8])), draw(st.sampled_from([4, 6, 8]))
    if kind.startswith("frictional"):
        return frictional_lattice(nx, ny, rng=seed, stress=draw(_stress))
    return lattice_network(nx, ny, rng=seed, wheels=draw(st.integers(0, min(nx * ny, 8))), stress=draw(_stress))


@settings(max_examples=40, deadline=None)
@given(balanced_networks(), st.floats(0.05, 0.9), st.sampled_from(["grow", "disjoint"]), st.integers(0, 2**16))
def test_bulk_and_boundary_sums_agree(net, fraction, method, rng):
    m = max(1, int(fraction * net.n_nonrattlers))
    h = gg.height_field(gg.void_graph(net))
    clusters = gg.sample_clusters(net, m=m, rng=rng, method=method)
    boundary = gg.cluster_stresses(h, clusters, "boundary")
    bulk = gg.cluster_stresses(h, clusters, "bulk")
    assert boundary.shape == bulk.shape == (len(clusters), 2, 2) and len(clusters) > 0
    scale = m * np.abs(net.forces).max()
    np.testing.assert_allclose(boundary, bulk, rtol=0, atol=1e-11 * scale)
