"""Synthetic samples of the canonical ensemble for the granograph.stats tests.

Model: Omega(G) = G^k, so G ~ Gamma(shape k + 1, rate alpha_p); the scaling form in x is a gamma law with
shape m a + 1 and rate a. Correlated samples share a gamma component within each block of ``block``
samples: Gamma(s1) + Gamma(s2) with the same rate is Gamma(s1 + s2), so the marginal law is exact while
samples of one block have correlation ``share``.
"""
import numpy as np


def gamma_samples(rng, shape, rate, n, *, block=None, share=0.5):
    """(samples (n,), block labels (n,) or None): Gamma(shape, rate), correlated within blocks when asked."""
    if block is None:
        return rng.gamma(shape, 1.0 / rate, n), None
    n_blocks = n // block
    common = np.repeat(rng.gamma(share * shape, 1.0 / rate, n_blocks), block)
    own = rng.gamma((1.0 - share) * shape, 1.0 / rate, n_blocks * block)
    return common + own, np.repeat(np.arange(n_blocks), block)


def coverage(estimates, errors, truth):
    """Fraction of the 1-sigma intervals estimate +- error that cover the truth."""
    z = (np.asarray(estimates) - np.asarray(truth)) / np.asarray(errors)
    return float(np.mean(np.abs(z) < 1.0))


def two_constraint_samples(rng, alpha, alpha_a, n, *, shapes=(4.0, 4.0, 4.0), block=None, share=0.5):
    """(G (n,), A (n,), labels) from Omega(G, A) exp(-alpha G - alpha_a A), G and A correlated.

    G = U + V and A = U + W with U, V, W of power-law densities u^(s - 1) (``shapes``), one Omega(G, A) for
    every (alpha, alpha_a): the tilt makes U ~ Gamma(s_u, rate alpha + alpha_a), V ~ Gamma(s_v, alpha),
    W ~ Gamma(s_w, alpha_a). Each part is correlated within blocks as in :func:`gamma_samples` (labels None
    without blocks); G and A share U, so they are positively correlated.
    """
    su, sv, sw = shapes
    u, lab = gamma_samples(rng, su, alpha + alpha_a, n, block=block, share=share)
    v, _ = gamma_samples(rng, sv, alpha, n, block=block, share=share)
    w, _ = gamma_samples(rng, sw, alpha_a, n, block=block, share=share)
    return u + v, u + w, lab
