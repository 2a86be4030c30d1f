"""Block bootstrap of binned counts (DESIGN §7).

Clusters grown from every seed overlap, so the Gamma_m samples of a packing
are correlated; resampling single samples would pretend they are not. The
bootstrap here resamples whole blocks (spatial blocks of a packing, or whole
packings when several are pooled) with replacement, the same number of blocks
as there are, and recounts the histogram.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse

from ._common import edges_array, labels, n_boot_value, rng_of, sample
from .bins import bin_index

__all__ = ["bootstrap_counts", "block_bootstrap"]


def bootstrap_counts(g, edges, *, blocks=None, n_boot: int = 200, rng=None):
    """Histogram counts of ``g`` and of ``n_boot`` block-bootstrap replicates.

    Each replicate draws ``n_blocks`` blocks uniformly with replacement and
    sums their histograms, so a replicate's counts are
    ``multiplicity @ block_counts``.

    Parameters
    ----------
    g : (n,) array
        Samples of one packing.
    edges : (B + 1,) array
        Bin edges.
    blocks : (n,) int array, optional
        Block label of each sample; None: every sample is its own block.
    n_boot : int
        Number of replicates (>= 2).
    rng : int, numpy Generator or None

    Returns
    -------
    counts : (B,) int64
        The counts of ``g`` itself.
    replicates : (n_boot, B) int64
        The counts of each replicate.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph.stats import bootstrap_counts
    >>> g = np.repeat([0.5, 1.5], 10)
    >>> counts, reps = bootstrap_counts(g, [0.0, 1.0, 2.0], blocks=np.repeat([0, 1], 10), n_boot=50, rng=1)
    >>> counts.tolist(), set(map(tuple, reps.tolist())) <= {(0, 20), (10, 10), (20, 0)}
    ([10, 10], True)
    """
    x = sample(g, "g")
    e = edges_array(edges)
    counts, _, reps, _ = block_bootstrap(x, e, labels(blocks, x.size, "blocks"), n_boot_value(n_boot), rng_of(rng))
    return counts, reps


def block_bootstrap(x, edges, lab, n_boot, gen):
    """Counts and sums of ``x`` per bin, for the sample and for ``n_boot`` block-bootstrap replicates.

    Inputs validated: ``x`` (n,) float64, ``edges`` (B + 1,), ``lab`` (n,) labels 0..n_blocks-1, a Generator.
    Returns ``counts (B,) int64, sums (B,), rep_counts (n_boot, B) int64, rep_sums (n_boot, B)``; the sums of
    G per bin give the replicates' in-bin means.
    """
    n_bins = edges.size - 1
    k = bin_index(x, edges)
    inside = k >= 0
    n_blocks = int(lab.max()) + 1
    shape = (n_blocks, n_bins)
    # sparse (block, bin) tables: with many small blocks most entries are zero, and a sparse product
    # costs one operation per sample and replicate
    per_block = sparse.csr_matrix((np.ones(int(inside.sum())), (lab[inside], k[inside])), shape=shape)
    per_block_sum = sparse.csr_matrix((x[inside], (lab[inside], k[inside])), shape=shape)
    # multiplicities of the blocks drawn: n_blocks draws with replacement per replicate
    draws = gen.integers(0, n_blocks, size=(n_boot, n_blocks)) + n_blocks * np.arange(n_boot)[:, None]
    mult = np.bincount(draws.ravel(), minlength=n_boot * n_blocks).reshape(n_boot, n_blocks).astype(np.float64)
    rep_counts = np.asarray((per_block.T @ mult.T).T)
    rep_sums = np.asarray((per_block_sum.T @ mult.T).T)
    counts = np.asarray(per_block.sum(axis=0)).ravel()
    sums = np.asarray(per_block_sum.sum(axis=0)).ravel()
    # the counts are sums of integers far below 2**53: exact in float64
    return np.rint(counts).astype(np.int64), sums, np.rint(rep_counts).astype(np.int64), rep_sums
