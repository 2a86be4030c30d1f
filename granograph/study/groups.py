"""Which groups of an analysis the study shows: the near-jamming group, the one nearest a phi, by protocol and m.

Shared by the figures (:mod:`granograph.study.figures`) and the report
(:mod:`granograph.study.report`).
"""
from __future__ import annotations

from ..analysis import Analysis
from ..errors import InsufficientDataError


def _groups(analysis: Analysis, protocol=None, m=None):
    return [g for g in analysis.groups if (protocol is None or g.key[0] == protocol) and (m is None or g.m == m)]


def _jam_group(analysis, m=None):
    gs = [g for g in _groups(analysis, "jam", m) if g.n_packings > 1]
    if not gs:
        raise InsufficientDataError("no near-jamming (jam) group with two or more packings")
    return max(gs, key=lambda g: (g.n_packings, -g.m))


def _phi_group(analysis, phi=0.95, m=None):
    gs = [g for g in analysis.groups if g.key[0] != "jam" and (m is None or g.m == m)]
    if not gs:
        raise InsufficientDataError("no fixed-phi group")
    return min(gs, key=lambda g: (abs(g.phi - phi), g.m, -g.n_packings))
