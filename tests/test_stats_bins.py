"""granograph.stats: shared bins, histograms, bin index, block bootstrap, spatial blocks."""
import numpy as np
import pytest
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from granograph.errors import InsufficientDataError, ValidationError
from granograph.stats import bin_index, bootstrap_counts, histograms, shared_bins, spatial_blocks

finite = st.floats(-1e6, 1e6, allow_nan=False)


def test_shared_bins_equal_width_when_nothing_to_merge():
    rng = np.random.default_rng(0)
    a, b = rng.uniform(0, 1, 2000), rng.uniform(0.5, 2, 2000)
    e = shared_bins([a, b], 10, min_count=0)
    assert np.allclose(e, np.linspace(min(a.min(), b.min()), max(a.max(), b.max()), 11))


def test_shared_bins_merge_sparse_tails_to_min_count():
    rng = np.random.default_rng(1)
    samples = [rng.gamma(3.0, 1.0, 800), rng.gamma(3.0, 0.7, 800)]
    e = shared_bins(samples, 40, min_count=25)
    pooled = np.histogram(np.concatenate(samples), e)[0]
    assert pooled.min() >= 25 and pooled.sum() == 1600
    assert e.size - 1 < 40
    # the edges are a subset of the equal-width ones: only merges happened
    equal = np.linspace(e[0], e[-1], 41)
    assert np.all(np.min(np.abs(e[:, None] - equal[None, :]), axis=1) < 1e-9)
    # the right tail is sparse: its bin is wider than the bulk's
    w = np.diff(e)
    assert w[-1] > 2 * np.median(w)


@given(st.lists(arrays(np.float64, st.integers(1, 60), elements=finite), min_size=1, max_size=4),
       st.integers(1, 50), st.integers(0, 20))
def test_shared_bins_cover_every_sample_and_keep_min_count(samples, bins, min_count):
    pooled = np.concatenate(samples)
    if pooled.max() == pooled.min() or pooled.size < max(min_count, 1):
        with pytest.raises(InsufficientDataError):
            shared_bins(samples, bins, min_count=min_count)
        return
    e = shared_bins(samples, bins, min_count=min_count)
    assert np.all(np.diff(e) > 0) and e.size - 1 <= bins
    counts = np.histogram(pooled, e)[0]
    assert counts.sum() == pooled.size
    assert counts.min() >= min_count


def test_shared_bins_range_and_errors():
    e = shared_bins([[0.5, 1.5, 2.5, 9.0]], 2, range=(0, 3), min_count=0)
    assert e.tolist() == [0.0, 1.5, 3.0]
    h = histograms([[0.5, 1.5, 2.5, 9.0]], e)
    assert h.counts.tolist() == [[1, 2]] and h.n.tolist() == [3]
    with pytest.raises(InsufficientDataError):
        shared_bins([[]])
    with pytest.raises(InsufficientDataError):
        shared_bins([])
    with pytest.raises(InsufficientDataError):
        shared_bins([[1.0, 1.0]])
    with pytest.raises(InsufficientDataError, match="min_count"):
        shared_bins([[1.0, 2.0, 3.0]], min_count=10)
    with pytest.raises(ValidationError, match=r"samples\[1\]"):
        shared_bins([[1.0, 2.0], [np.nan]])
    with pytest.raises(ValidationError, match="bins"):
        shared_bins([[1.0, 2.0]], 0)
    with pytest.raises(ValidationError, match="min_count"):
        shared_bins([[1.0, 2.0]], min_count=-1)
    with pytest.raises(ValidationError, match="range"):
        shared_bins([[1.0, 2.0]], range=(2, 1))
    with pytest.raises(ValidationError, match="sequence"):
        shared_bins(np.array([1.0, 2.0]))


def test_histograms_fields_and_density():
    rng = np.random.default_rng(2)
    samples = [rng.normal(size=300), rng.normal(0.5, 1, 500)]
    e = shared_bins(samples, 15)
    h = histograms(samples, e)
    assert h.counts.shape == (2, e.size - 1) and h.counts.dtype == np.int64
    assert h.n.tolist() == [300, 500]
    assert np.allclose((h.density * h.widths).sum(axis=1), 1.0)
    assert np.allclose(h.centers, 0.5 * (e[1:] + e[:-1])) and np.allclose(h.widths, np.diff(e))
    for a in (h.edges, h.counts, h.density, h.n):
        assert not a.flags.writeable
    with pytest.raises(ValidationError, match="edges"):
        histograms(samples, [1.0, 0.0])
    # a packing with no sample inside the edges has a row of zeros, not NaN
    h = histograms([[0.5], [5.0]], [0.0, 1.0])
    assert h.density.tolist() == [[1.0], [0.0]]


@given(arrays(np.float64, st.integers(0, 40), elements=finite), st.integers(1, 10))
def test_bin_index_matches_numpy_histogram(x, n_bins):
    e = np.linspace(-1e5, 1e5, n_bins + 1)
    k = bin_index(x, e)
    assert np.array_equal(np.bincount(k[k >= 0], minlength=n_bins), np.histogram(x, e)[0])
    assert np.all((k >= 0) == ((x >= e[0]) & (x <= e[-1])))


def test_bootstrap_counts_resample_whole_blocks():
    rng = np.random.default_rng(3)
    # block b lives in bin b, so a replicate's counts are 10 x the multiplicity of each block
    blocks = np.repeat(np.arange(6), 10)
    g = blocks + rng.uniform(0.01, 0.99, 60)
    e = np.arange(7.0)
    counts, reps = bootstrap_counts(g, e, blocks=blocks, n_boot=300, rng=4)
    assert counts.tolist() == [10] * 6 and reps.shape == (300, 6)
    assert np.all(reps % 10 == 0) and reps.sum(axis=1).tolist() == [60] * 300
    # each block is drawn with probability 1/6, six times: mean multiplicity 1
    assert abs(reps.mean() / 10 - 1.0) < 0.1 and (reps == 0).any()
    # same seed, same replicates
    assert np.array_equal(bootstrap_counts(g, e, blocks=blocks, n_boot=300, rng=4)[1], reps)
    # without blocks every sample is resampled on its own
    _, iid = bootstrap_counts(g, e, n_boot=300, rng=4)
    assert np.any(iid % 10 != 0)
    with pytest.raises(ValidationError, match="n_boot"):
        bootstrap_counts(g, e, n_boot=-1)
    with pytest.raises(ValidationError, match="blocks"):
        bootstrap_counts(g, e, blocks=np.zeros(5))


def test_spatial_blocks_grid_and_wrapping():
    pts = np.array([[0.1, 0.1], [2.9, 0.1], [0.1, 1.9], [2.9, 1.9], [3.1, -0.1], [1.5, 1.0]])
    lab = spatial_blocks(pts, [3.0, 2.0], 3)
    assert lab.dtype == np.int64
    assert lab.tolist() == [0, 2, 6, 8, 6, 4]
    shifted = spatial_blocks(pts + [1.0, 1.0], [3.0, 2.0], 3, origin=(1.0, 1.0))
    assert shifted.tolist() == lab.tolist()
    assert spatial_blocks(np.zeros((0, 2)), [1.0, 1.0], 2).shape == (0,)
    with pytest.raises(ValidationError, match="points"):
        spatial_blocks(np.zeros((3, 3)), [1.0, 1.0], 2)
    with pytest.raises(ValidationError, match="lengths"):
        spatial_blocks(np.zeros((3, 2)), [1.0, -1.0], 2)
    with pytest.raises(ValidationError, match="n_side"):
        spatial_blocks(np.zeros((3, 2)), [1.0, 1.0], 0)


@given(arrays(np.float64, (20, 2), elements=st.floats(-50, 50, allow_nan=False)),
       st.integers(-3, 3), st.integers(-3, 3), st.integers(1, 6))
def test_spatial_blocks_are_periodic(pts, i, j, n_side):
    box = np.array([2.5, 1.5])
    lab = spatial_blocks(pts, box, n_side)
    assert np.all((lab >= 0) & (lab < n_side**2))
    moved = spatial_blocks(pts + np.array([i, j]) * box, box, n_side)
    # an image shift moves no point to another cell, except by round-off right at a cell wall
    frac = np.mod(pts / box, 1.0) * n_side
    near_wall = np.any(np.abs(frac - np.rint(frac)) < 1e-9, axis=1)
    assert np.array_equal(lab[~near_wall], moved[~near_wall])
