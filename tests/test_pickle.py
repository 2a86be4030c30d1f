"""Values travel: every value type pickles, deep-copies and crosses a spawn process pool, and comes back
equal (arrays bit for bit, metadata equal) and as read-only as it left."""
import copy
import multiprocessing
import pickle
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import granograph as gg
from granograph import stats
from granograph._value import FrozenMap, FrozenValue
from stats_synthetic import gamma_samples


def _arrays(value, path=()):
    """(path, writeable) of every array reachable from a value: its fields, nested values, mappings, tuples."""
    if isinstance(value, np.ndarray):
        return [(path, bool(value.flags.writeable))]
    if isinstance(value, FrozenValue):
        items = ((f, getattr(value, f)) for f in value.__dataclass_fields__)
    elif isinstance(value, Mapping):
        items = value.items()
    elif isinstance(value, (tuple, list)):
        items = enumerate(value)
    else:
        return []
    return [r for k, v in items for r in _arrays(v, path + (k,))]


def _frozen_maps(value, seen=None):
    """Every metadata-like mapping reachable from a value that claims to be frozen (a FrozenMap)."""
    seen = [] if seen is None else seen
    if isinstance(value, FrozenMap):
        seen.append(value)
    if isinstance(value, FrozenValue):
        for f in value.__dataclass_fields__:
            _frozen_maps(getattr(value, f), seen)
    elif isinstance(value, Mapping):
        for v in value.values():
            _frozen_maps(v, seen)
    elif isinstance(value, (tuple, list)):
        for v in value:
            _frozen_maps(v, seen)
    return seen


def _in_child(value):
    """Runs in a spawned worker: the value as it arrived, with its arrays' flags seen there."""
    return value, _arrays(value)


@pytest.fixture(scope="module")
def values(tmp_path_factory):
    pk = gg.fixed_phi(64, 0.9, rng=1)
    net = gg.contacts(pk)
    voids = gg.void_graph(net)
    h = gg.height_field(voids)
    cells = gg.grain_cells(voids)
    clusters = gg.sample_clusters(net, m=8)
    d = tmp_path_factory.mktemp("ens")
    gg.make_ensemble("fixed-phi", 3, d, seed=5, n=64, phi=0.95)
    ens = gg.open_ensemble(d)
    analysis = gg.analyze(d, m=[4])
    rng = np.random.default_rng(0)
    gp, bp = gamma_samples(rng, 20.0, 2.0, 400, block=4)
    gq, bq = gamma_samples(rng, 20.0, 2.2, 400, block=4)
    edges = stats.shared_bins([gp, gq], bins=12)
    tilt = stats.delta_alpha_tilt(gp, gq, blocks_p=bp, blocks_q=bq)
    alphas = stats.alphas_joint([gp, gq, gq * 0.9], blocks=[bp, bq, bq])
    return {
        "Box": pk.box,
        "Packing": pk,
        "ContactNetwork": net,
        "VoidGraph": voids,
        "HeightField": h,
        "GrainCells": cells,
        "Cluster": clusters[0],
        "ClusterSet": clusters,
        "Ensemble": ens,
        "GammaSamples": ens.samples(4),
        "Analysis": analysis,
        "GroupResult": analysis.groups[0],
        "Histograms": stats.histograms([gp, gq], edges),
        "DeltaAlpha": tilt,
        "RatioTest": stats.ratio_test(gp, gq, edges, blocks_p=bp, blocks_q=bq, n_boot=20, rng=1),
        "Rescaling": stats.rescaling_test(gp, gq, edges),
        "GammaLawFit": stats.fit_gamma_law(gp, 4, blocks=bp),
        "Alphas": alphas,
        "AlphaGammaFit": stats.fit_alpha_gamma(alphas.alpha, alphas.cov, [64, 64, 64], [10.0, 11.0, 12.5]),
    }


NAMES = ["Box", "Packing", "ContactNetwork", "VoidGraph", "HeightField", "GrainCells", "Cluster", "ClusterSet",
         "Ensemble", "GammaSamples", "Analysis", "GroupResult", "Histograms", "DeltaAlpha", "RatioTest", "Rescaling",
         "GammaLawFit", "Alphas", "AlphaGammaFit"]


def _check_same(name, value, back):
    assert type(back) is type(value) and back is not value, name
    assert back == value, name
    assert _arrays(back) == _arrays(value), name  # same arrays, each as read-only as before
    for m in _frozen_maps(back):
        with pytest.raises(TypeError):
            m["new"] = 1


@pytest.mark.parametrize("name", NAMES)
def test_pickle_and_deepcopy_round_trip(values, name):
    value = values[name]
    assert type(value).__name__ == name
    _check_same(name, value, pickle.loads(pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)))
    _check_same(name, value, copy.deepcopy(value))


def _mutable_containers(value):
    """Paths to the dicts and lists reachable from a value (none should be: values are read-only)."""
    if isinstance(value, (dict, list)):
        return [type(value).__name__]
    if isinstance(value, FrozenValue):
        items = ((f, getattr(value, f)) for f in value.__dataclass_fields__)
    elif isinstance(value, Mapping):
        items = value.items()
    elif isinstance(value, tuple):
        items = enumerate(value)
    else:
        return []
    return [f"{k}.{p}" for k, v in items for p in _mutable_containers(v)]


@pytest.mark.parametrize("name", NAMES)
def test_values_are_read_only_before_and_after_a_round_trip(values, name):
    # every array read-only, every mapping a FrozenMap, before and after
    for v in (values[name], pickle.loads(pickle.dumps(values[name])), copy.deepcopy(values[name])):
        assert not any(w for _, w in _arrays(v)), name
        assert _mutable_containers(v) == [], name
    back = copy.deepcopy(values["Packing"])
    assert isinstance(back.metadata, FrozenMap) and back.metadata == values["Packing"].metadata_dict()
    with pytest.raises(ValueError):
        back.positions[0, 0] = 1.0


def test_values_cross_a_spawn_process_pool(values):
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        results = list(pool.map(_in_child, [values[n] for n in NAMES]))
    for name, (back, child_flags) in zip(NAMES, results):
        assert child_flags == _arrays(values[name]), name  # read-only in the worker too
        _check_same(name, values[name], back)


def test_a_round_trip_keeps_the_chain_working(values):
    # the travelled values are full values: the next stage runs on them and gives the same numbers
    h = pickle.loads(pickle.dumps(values["HeightField"]))
    cs = gg.sample_clusters(h.voids.network, m=8)
    assert cs == values["ClusterSet"]
    assert np.array_equal(gg.cluster_gamma(h, cs), gg.cluster_gamma(values["HeightField"], values["ClusterSet"]))
    # sent together, a height field and clusters of its network still share that network
    h2, cs2 = pickle.loads(pickle.dumps((values["HeightField"], values["ClusterSet"])))
    assert cs2.network is h2.voids.network
    assert np.array_equal(gg.cluster_gamma(h2, cs2), gg.cluster_gamma(h, cs))


def test_equality_is_by_value():
    pk = gg.Packing([[0.0, 0.0], [1.0, 0.0]], [0.5, 0.5], gg.Box(3.0, 3.0), metadata={"x": [1, {"y": float("nan")}]})
    same = gg.Packing([[0.0, 0.0], [1.0, 0.0]], [0.5, 0.5], gg.Box(3.0, 3.0), metadata={"x": [1, {"y": float("nan")}]})
    assert pk == same  # NaN metadata equal to NaN
    assert pk != pk.replace(positions=[[0.0, 0.0], [1.0, 1e-16]])
    assert pk != pk.replace(metadata={"x": 2})
    assert pk != pk.replace(species=[0, 1])
    with pytest.raises(TypeError):
        hash(pk)
