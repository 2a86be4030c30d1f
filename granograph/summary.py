"""One-dictionary summaries of a packing and its contact network (``info --json``)."""
from __future__ import annotations

import math
import warnings

import numpy as np

from .clusters import cluster_stresses, sample_clusters
from .contacts import ContactNetwork
from .generate.granular import carried_network
from .errors import ClosureWarning, GranographError
from .heights import expected_jumps, height_field
from .packing import Packing
from .stress import grain_cells, total_stress
from .voids import void_graph

__all__ = ["summarize", "STRESS_SAMPLE"]

#: Clusters of ``m`` grains grown from ``seeds`` random non-rattlers (generator seed ``rng``)
#: for ``stress_identity_error``.
STRESS_SAMPLE = {"m": 16, "seeds": 64, "rng": 0}


def _num(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _matrix(a):
    a = np.asarray(a, dtype=np.float64)
    return [[_num(v) for v in row] for row in a.tolist()]


def _energy_per_grain(net: ContactNetwork):
    """Potential energy per grain; for forces without a potential, the energy the file recorded (or None)."""
    e = _num(net.energy / net.packing.n)
    if e is None and net.metadata.get("energy") is not None:
        e = _num(float(net.metadata["energy"]) / net.packing.n)
    return e


def summarize(obj: Packing | ContactNetwork) -> dict:
    """JSON-able summary of a packing (its contact network is built) or a network.

    Packing and network keys: ``n``, ``n_rattlers``, ``n_contacts``, ``z``
    (mean contacts per non-rattler), ``phi``, ``gamma`` (Gamma_N),
    ``pressure``, ``energy_per_grain``, ``residual`` (relative), ``jammed``,
    ``potential``, ``mu`` (friction coefficient, null when unknown),
    ``protocol``, ``seed``, ``box``, ``precision`` (``"float64"`` or
    ``"double-double"``, :attr:`granograph.Packing.precision`). ``energy_per_grain`` of
    imported forces without a potential is the file's own energy (the LAMMPS
    ``eng`` column, ``net.metadata["energy"]``) when it had one, else null.

    Graph keys (void graph, heights, stresses of the non-rattlers):

    - ``n_voids``: faces of the embedded contact graph (boundary voids included);
    - ``euler``: ``V - E + F`` (0 on the torus, 2 in the plane);
    - ``closure_error``: largest height mismatch over the non-tree edges,
      relative to the mean contact force; ``torque_residual``: largest net
      torque on a grain relative to mean force times mean radius;
    - ``cell_area_error``: ``|sum of grain cells - box area| / box area``
      (an open packing: the area inside its external loads; null without loads);
    - ``stress_identity_error``: largest ``||Sigma_A(boundary) - Sigma_A(bulk)|| /
      ||Sigma_A(bulk)||`` (Frobenius) over a fixed sample of clusters
      (:data:`STRESS_SAMPLE`: m = 16 grains grown from 64 seeds, ``rng = 0``;
      fewer when the packing is smaller);
    - ``kappa``: ``det Sigma`` of the total stress of the non-rattlers;
    - ``jump_vectors``: ``[H_x, H_y]`` (two 2-lists, force units) on the torus,
      null for an open box; ``jump_error``: their largest difference from the
      total-stress prediction (:func:`granograph.expected_jumps`), relative to
      the largest predicted component;
    - ``graph_error``: null, or the message of the :class:`GranographError`
      that stopped the graph analysis (an unjammed packing with no contacts
      between non-rattlers, a disconnected or crossing network); the graph
      keys are null then.

    Non-finite numbers become ``null``. A multivalued height field is reported
    through ``closure_error``, not warned about.
    """
    net = obj if isinstance(obj, ContactNetwork) else carried_network(obj)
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
        "energy_per_grain": _energy_per_grain(net),
        "residual": _num(net.residual),
        "jammed": net.jammed,
        "potential": net.potential,
        "mu": net.mu,
        "protocol": meta.get("protocol"),
        "seed": meta.get("seed"),
        "box": pk.box.to_dict(),
        "precision": pk.precision,
    }
    out.update(_graph_summary(net))
    return out


_GRAPH_KEYS = ("n_voids", "euler", "closure_error", "torque_residual", "cell_area_error", "stress_identity_error",
               "kappa", "jump_vectors", "jump_error")


def _graph_summary(net: ContactNetwork) -> dict:
    out = dict.fromkeys(_GRAPH_KEYS)
    out["graph_error"] = None
    try:
        voids = void_graph(net)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ClosureWarning)
            heights = height_field(voids)
    except GranographError as exc:
        out["graph_error"] = str(exc)
        return out
    box = net.packing.box
    sigma = total_stress(net)
    out["n_voids"] = voids.n_voids
    out["euler"] = voids.euler
    out["closure_error"] = _num(heights.closure_error)
    out["torque_residual"] = _num(heights.torque_residual)
    out["cell_area_error"] = _num(grain_cells(voids).area_error)
    try:
        out["stress_identity_error"] = _num(_stress_identity_error(heights))
    except GranographError as exc:  # e.g. clusters too large for the image range: report, do not crash
        out["graph_error"] = f"stress_identity_error: {exc}"
    out["kappa"] = _num(np.linalg.det(sigma))
    if box.periodic:
        want = expected_jumps(sigma, box)
        out["jump_vectors"] = _matrix(heights.jumps)
        scale = float(np.abs(want).max())
        diff = float(np.abs(heights.jumps - want).max())
        out["jump_error"] = _num(diff / scale if scale > 0 else diff)
    return out


def _stress_identity_error(heights) -> float:
    net = heights.network
    n_nonr = net.n_nonrattlers
    m = min(STRESS_SAMPLE["m"], n_nonr)
    clusters = sample_clusters(heights.voids, m, rng=STRESS_SAMPLE["rng"], seeds=min(STRESS_SAMPLE["seeds"], n_nonr))
    bnd = cluster_stresses(heights, clusters, "boundary")
    bulk = cluster_stresses(heights, clusters, "bulk")
    diff = np.sqrt(np.sum((bnd - bulk) ** 2, axis=(1, 2)))
    size = np.sqrt(np.sum(bulk ** 2, axis=(1, 2)))
    rel = np.where(size > 0, diff / np.where(size > 0, size, 1.0), np.where(diff > 0, np.inf, 0.0))
    return float(rel.max()) if rel.size else 0.0
