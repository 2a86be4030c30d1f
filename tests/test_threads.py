"""Four threads running the whole chain on different packings at once give the serial results, bit for bit."""
import threading

import pytest

import granograph as gg
from granograph import _pool

M = 16
ROUNDS = 3


@pytest.fixture(scope="module")
def packings():
    return [gg.fixed_phi(256, phi, rng=seed) for seed, phi in ((1, 0.88), (2, 0.9), (3, 0.92), (4, 0.95))]


def chain(pk):
    """Every array of the chain: contacts, void graph, heights, grain stresses, cells, clusters and Gamma_m."""
    net = gg.contacts(pk)
    v = gg.void_graph(net)
    h = gg.height_field(v)
    cells = gg.grain_cells(v)
    cs = gg.sample_clusters(v, M, rng=7, seeds=32)
    return {"edges": net.edges, "shifts": net.shifts, "forces": net.forces, "points": net.contact_points,
            "rattlers": net.rattlers, "active": net.active, "void_of": v.void_of, "rotation": v.rotation,
            "corner_images": v.corner_images, "centers": v.centers, "heights": h.heights, "jumps": h.jumps,
            "stress_heights": gg.grain_stresses(h), "stress_forces": gg.grain_stresses(net),
            "vertices": cells.vertices, "areas": cells.areas, "members": cs.members, "images": cs.images,
            "sigma_A": gg.cluster_stresses(h, cs), "gamma": gg.cluster_gamma(h, cs)}


def assert_same(got, want):
    assert got.keys() == want.keys()
    for k in want:
        assert got[k].dtype == want[k].dtype and got[k].shape == want[k].shape, k
        # bit for bit: the same bytes (NaN-safe, -0.0 distinct)
        assert got[k].tobytes() == want[k].tobytes(), k


def run_threads(packings, scoped):
    """Each of four threads runs the chain ROUNDS times on its own packing; returns every round's results."""
    out = [None] * len(packings)
    errors = []
    start = threading.Barrier(len(packings))

    def work(k):
        try:
            start.wait()
            if scoped:
                with gg.reuse_buffers():
                    out[k] = [chain(packings[k]) for _ in range(ROUNDS)]
            else:
                out[k] = [chain(packings[k]) for _ in range(ROUNDS)]
        except BaseException as exc:  # reported in the main thread
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(len(packings))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
    return out


@pytest.mark.parametrize("scoped", [False, True], ids=["plain", "reuse_buffers"])
def test_four_threads_give_the_serial_results(packings, scoped, monkeypatch):
    serial = [chain(pk) for pk in packings]
    serial = [{k: a.copy() for k, a in r.items()} for r in serial]
    # pool arrays from 256 bytes, so these small packings go through the scopes
    monkeypatch.setattr(_pool, "MIN_BYTES", 256)
    results = run_threads(packings, scoped)
    for k, rounds in enumerate(results):
        for r in rounds:
            assert_same(r, serial[k])
    # every kept result of the threads is still intact after all threads finished
    for k, rounds in enumerate(results):
        assert_same(rounds[0], serial[k])
