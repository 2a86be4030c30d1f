"""One-dictionary summaries of a packing and its contact network (``info --json``)."""
from __future__ import annotations

import math

from .contacts import ContactNetwork, contacts
from .packing import Packing

__all__ = ["summarize"]


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def summarize(obj: Packing | ContactNetwork) -> dict:
    """JSON-able summary of a packing (its contact network is built) or a network.

    Keys: ``n``, ``n_rattlers``, ``n_contacts``, ``z`` (mean contacts per
    non-rattler), ``phi``, ``gamma`` (Gamma_N), ``pressure``,
    ``energy_per_grain``, ``residual`` (relative), ``jammed``, ``potential``,
    ``protocol``, ``seed``, ``box``. Non-finite numbers become ``null``.
    """
    net = obj if isinstance(obj, ContactNetwork) else contacts(obj)
    pk = net.packing
    meta = pk.metadata
    out = {
        "n": pk.n,
        "n_rattlers": net.n_rattlers,
        "n_contacts": net.n_contacts,
        "z": net.z,
        "phi": pk.phi,
        "gamma": net.gamma,
        "pressure": net.pressure,
        "energy_per_grain": _num(net.energy / pk.n),
        "residual": _num(net.residual),
        "jammed": net.jammed,
        "potential": net.potential,
        "protocol": meta.get("protocol"),
        "seed": meta.get("seed"),
        "box": pk.box.to_dict(),
    }
    return out
