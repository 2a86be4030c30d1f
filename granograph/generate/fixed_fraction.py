"""The fixed packing fraction protocol of DESIGN §2: :func:`fixed_phi`, a uniform random start relaxed."""
from __future__ import annotations

from .._checks import nonnegative_number, one_of
from ..packing import Packing
from .initial import initial
from .minimize import minimize_run
from .settings import NUMBERINGS, FireParams, minimizer_settings

__all__ = ["fixed_phi"]


def fixed_phi(n, phi, rng=None, *, potential="soft-sphere", size_ratio=1.4, fraction_small=0.5, aspect=1.0,
              tol=1e-12, atol=None, max_steps=1_000_000, stall_steps=50_000, skin=0.3,
              energy_floor=1e-30, fire: FireParams = FireParams(), strict=True, numbering="hilbert") -> Packing:
    """A packing at fixed packing fraction: uniform random start, then :func:`relax`.

    Parameters
    ----------
    n : int
        Number of grains (> 0; the box must hold at least a few grains).
    phi : float
        Packing fraction ``sum(pi R^2) / (lx ly)``, > 0.
    rng : int, numpy.random.Generator or None
        Seed or generator of the initial positions; the same seed gives
        bit-identical arrays.
    potential : {"soft-sphere", "linear-spring"}
    size_ratio, fraction_small : float
        The binary mixture (see :func:`bidisperse`); default 1.4 and 0.5.
    aspect : float
        Box aspect ratio ``lx / ly`` (1 = square).
    tol, atol, max_steps, stall_steps, skin, energy_floor, fire, strict
        Minimizer settings, see :func:`granograph.relax`.
    numbering : {"hilbert", "drawn"}
        Grain order of the result: ``"hilbert"`` (default) renumbers the
        finished packing along a Hilbert curve (neighbours get close indices:
        the graph chain runs faster at large N); ``"drawn"`` keeps the order
        of the initial state (small grains first, as the LAMMPS peer scripts
        number them). The physics is the same either way.

    Returns
    -------
    Packing
        Wrapped positions, metadata with ``protocol = "fixed-phi"``,
        ``protocol_params``, ``seed`` and the minimizer record of
        :func:`granograph.relax` (``status`` is ``unjammed-zero-energy``
        below jamming).

    Examples
    --------
    >>> import granograph as gg
    >>> pk = gg.fixed_phi(64, 0.9, rng=1)
    >>> pk.metadata["protocol"], pk.metadata["status"]
    ('fixed-phi', 'converged')
    """
    start, seed, _ = initial(n, phi, rng, size_ratio, fraction_small, aspect)
    settings = minimizer_settings(start.box, start.radii, potential, tol=tol, atol=atol, max_steps=max_steps,
                                  stall_steps=stall_steps, skin=skin, fire=fire)
    energy_floor = nonnegative_number("energy_floor", energy_floor)
    numbering = one_of("numbering", numbering, NUMBERINGS)
    # a Hilbert curve through the final positions numbers the grains (neighbours get close indices:
    # the graph chain finds its data in cache at large N); only the order of the rows changes
    run = minimize_run(start, settings, energy_stop=energy_floor * start.n, renumber=numbering == "hilbert")
    params = {"n": int(n), "phi": float(phi), "potential": settings.potential, "size_ratio": float(size_ratio),
              "fraction_small": float(fraction_small), "aspect": float(aspect), "tol": settings.tol,
              "atol": atol, "max_steps": settings.max_steps, "stall_steps": settings.stall_steps,
              "skin": settings.skin, "energy_floor": energy_floor, "fire": fire.to_dict(), "numbering": numbering}
    if strict and run.status in ("max_steps", "stalled"):
        raise run.error()
    meta = {"protocol": "fixed-phi", "protocol_params": params, "seed": seed, **run.metadata(start.n)}
    return run.packing.replace(metadata=meta)
