import numpy as np
import pytest
from hypothesis import given, strategies as st

import granograph as gg


def test_box_validation():
    with pytest.raises(gg.ValidationError):
        gg.Box(-1.0, 2.0)
    with pytest.raises(gg.ValidationError):
        gg.Box(float("nan"), 2.0)
    b = gg.Box(3.0, 2.0)
    assert b.area == 6.0
    d, s = b.minimum_image([[2.9, -1.9]])
    np.testing.assert_allclose(d, [[-0.1, 0.1]], atol=1e-12)
    assert s.tolist() == [[-1, 1]]


def test_packing_is_frozen_and_validated():
    pk = gg.Packing([[0.0, 0.0], [1.0, 1.0]], [0.5, 0.5], gg.Box(4.0, 4.0))
    with pytest.raises(ValueError):
        pk.positions[0, 0] = 3.0
    with pytest.raises(gg.ValidationError):
        gg.Packing([[0.0, float("nan")]], [0.5], gg.Box(4.0, 4.0))
    with pytest.raises(gg.ValidationError):
        gg.Packing([[0.0, 0.0]], [0.0], gg.Box(4.0, 4.0))
    with pytest.raises(gg.ValidationError):
        gg.Packing(np.zeros((0, 2)), [], gg.Box(4.0, 4.0))
    with pytest.raises(gg.ValidationError):
        gg.Packing([[0.0, 0.0]], [0.5, 0.2], gg.Box(4.0, 4.0))
    # species: integers that fit int64, else one ValidationError (no bare numpy error, no wrapped value)
    for bad in (["small"], [None], [1.5], [float("nan")], [2**70], [1e21], [10**400]):
        with pytest.raises(gg.ValidationError, match="species"):
            gg.Packing([[0.0, 0.0]], [0.5], gg.Box(4.0, 4.0), bad)
    for good, want in (([True], 1), ([3.0], 3), (np.array([7], np.uint32), 7), ([-(2**62)], -(2**62))):
        assert gg.Packing([[0.0, 0.0]], [0.5], gg.Box(4.0, 4.0), good).species.tolist() == [want]


@given(st.integers(1, 30), st.integers(0, 2**32 - 1))
def test_npz_round_trip(tmp_path_factory, n, seed):
    rng = np.random.default_rng(seed)
    box = gg.Box(float(rng.uniform(5, 10)), float(rng.uniform(5, 10)))
    pk = gg.Packing(rng.uniform(0, 5, (n, 2)), rng.uniform(0.1, 0.5, n), box, rng.integers(0, 2, n),
                    {"potential": "soft-sphere", "seed": int(seed), "protocol_params": {"phi": 0.9}})
    path = tmp_path_factory.mktemp("rt") / "p.npz"
    pk.save(path)
    back = gg.load(path)
    assert back == pk
    assert back.positions.tobytes() == pk.positions.tobytes()


def test_load_bad_files(tmp_path):
    with pytest.raises(gg.FormatError, match="no such file"):
        gg.load(tmp_path / "missing.npz")
    p = tmp_path / "junk.npz"
    p.write_bytes(b"not a zip")
    with pytest.raises(gg.FormatError):
        gg.load(p)
    pk = gg.Packing([[0.0, 0.0]], [0.5], gg.Box(4.0, 4.0))
    good = tmp_path / "good.npz"
    pk.save(good)
    raw = good.read_bytes()
    trunc = tmp_path / "trunc.npz"
    trunc.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(gg.FormatError, match="trunc.npz"):
        gg.load(trunc)


def test_load_rejects_a_box_header_with_a_non_boolean_periodic(tmp_path):
    # a header saying "periodic": "false" must not silently give a periodic box
    import json

    path = tmp_path / "bad-box.npz"
    header = {"format": "granograph-packing", "format_version": 1,
              "box": {"lx": 4.0, "ly": 4.0, "periodic": "false", "origin": [0.0, 0.0]}, "metadata": {}}
    np.savez_compressed(path, positions=np.zeros((1, 2)), radii=np.full(1, 0.5), species=np.zeros(1, np.int64),
                        header=np.array(json.dumps(header)))
    with pytest.raises(gg.FormatError, match="periodic"):
        gg.load(path)
    assert gg.Box.from_dict(gg.Box(4.0, 3.0, periodic=False).to_dict()) == gg.Box(4.0, 3.0, periodic=False)
