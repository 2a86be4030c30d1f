"""The pinned packings, clusters and fitted numbers (tests/pins.py) are what the code gives now.

Discrete outcomes and BLAS-free results bit for bit; results that pass through the Newton polish's SuperLU
(BLAS kernels picked by CPU) to 1e-9 relative. ``python tests/pins.py --check`` is the bit-for-bit form."""
import numpy as np
import pytest

from pins import BLAS_FREE, RECORD, compute, discrete


@pytest.fixture(scope="module")
def pinned():
    return dict(np.load(RECORD)), compute()


def test_the_same_pins_are_computed(pinned):
    old, now = pinned
    assert sorted(old) == sorted(now)


@pytest.mark.parametrize("name", sorted(np.load(RECORD).files))
def test_pin(pinned, name):
    old, now = pinned
    a, b = old[name], now[name]
    assert a.dtype == b.dtype and a.shape == b.shape
    if discrete(name, a) or name in BLAS_FREE:
        assert a.tobytes() == b.tobytes()
    else:
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12 * np.max(np.abs(a), initial=1.0))
