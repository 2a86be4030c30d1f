"""Measuring the cost model on this machine: :func:`calibrate`, and the calibration a run records and reuses.

A few small packings of a scale's protocols are timed (the compiled kernels
loaded first) into a :class:`~granograph.study.Calibration`;
:func:`~granograph.study.reproduce` keeps it in its output folder
(:data:`CALIBRATION_FILE`) and reuses it when the same machine resumes the run.
"""
from __future__ import annotations

import json
import math
import os
import time

from .._atomic import atomic_open
from .._provenance import machine
from ..errors import ConvergenceError
from .cost import Calibration
from .scales import Scale

__all__ = ["calibrate", "CALIBRATION_N", "CALIBRATION_FILE"]

#: Grains of the calibration packings of :func:`calibrate` (the scale's smallest N when that is smaller).
CALIBRATION_N = 256
#: File in reproduce's output folder that keeps the calibration of the machine that ran it.
CALIBRATION_FILE = "calibration.json"


def calibrate(scale: Scale, n: int | None = None) -> Calibration:
    """Time a few small packings of ``scale``'s protocols on this machine, for :meth:`Scale.expected_seconds`.

    One packing of each protocol at N = 16 first loads the compiled kernels
    (not timed); then three jammed packings at N = ``n`` (default
    :data:`CALIBRATION_N`, or the scale's smallest N if smaller), one at
    each of the low, middle and high target Gamma_N, and one fixed-phi
    packing at each of the scale's phi.
    """
    from ..generate import fixed_phi, jam, member_seed

    n = min(CALIBRATION_N, min(scale.n)) if n is None else int(n)
    t0 = time.monotonic()
    fixed_phi(16, 0.9, rng=0)
    jam(16, target_gamma=1e-3, rng=0)
    lo, hi = scale.gamma_range
    targets = (lo, math.sqrt(lo * hi), hi)
    t = time.monotonic()
    for k, g in enumerate(targets):
        try:
            jam(n, target_gamma=g, rng=member_seed(scale.seed, k))
        except ConvergenceError:  # its time counts: failures are part of the cost
            pass
    t_jam = (time.monotonic() - t) / len(targets)
    t = time.monotonic()
    for k, phi in enumerate(scale.phis):
        try:
            fixed_phi(n, phi, rng=member_seed(scale.seed, k))
        except ConvergenceError:
            pass
    t_phi = (time.monotonic() - t) / max(1, len(scale.phis))
    return Calibration(n, t_jam, t_phi, time.monotonic() - t0, machine())


def _calibration(sc: Scale, out_dir: str):
    """``(calibration, reused)``: the one recorded in ``out_dir`` when this machine made it, else a new one."""
    path = os.path.join(out_dir, CALIBRATION_FILE)
    want = {"n": min(CALIBRATION_N, min(sc.n)), "gamma_range": list(sc.gamma_range), "phis": list(sc.phis)}
    try:
        with open(path) as fh:
            rec = json.load(fh)
        cal = Calibration.from_dict(rec)
        if rec.get("scale") == want and cal.machine == machine():
            return cal, True
    except (OSError, ValueError, KeyError, TypeError):
        pass
    cal = calibrate(sc)
    os.makedirs(out_dir, exist_ok=True)
    with atomic_open(path, "w") as fh:
        json.dump({**cal.to_dict(), "scale": want}, fh, indent=1)
    return cal, False
