"""Which packings are fitted together: the grouping rules of :func:`granograph.analyze` (``--group-by``).

- ``"protocol"`` (the default of an ensemble): :func:`group_key`, packings of
  one protocol, potential (and friction coefficient) and N (and, but for ``jam`` and
  ``frictional-jam``, nominal phi);
- ``"run"`` (the default of a trajectory whose frames carry no protocol):
  every frame of one potential and N together;
- ``"gamma:K"``: K bins of Gamma_N / N', of equal width in log, over the
  range of the packings of one protocol, potential and N;
- ``"phi:K"``: K bins of phi, of equal width, the same way.

A bin edge belongs to the bin above it (the largest value to the last bin);
empty bins make no group. The rule is one exact formula on the table's
numbers (no BLAS), so a packing falls in the same bin on every CPU.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ValidationError

__all__ = ["GroupBy", "group_by_arg", "group_key", "group_rows", "GROUP_BY"]

#: The grouping rules (``K`` a number of bins >= 1).
GROUP_BY = ("protocol", "run", "gamma:K", "phi:K")


@dataclass(frozen=True)
class GroupBy:
    """A grouping rule: ``kind`` (``"protocol"``, ``"run"``, ``"gamma"``, ``"phi"``) and ``bins`` (binned kinds)."""

    kind: str
    bins: int = 0

    def __str__(self) -> str:
        return f"{self.kind}:{self.bins}" if self.bins else self.kind


def group_by_arg(group_by) -> GroupBy | None:
    """``group_by`` (None, a :class:`GroupBy`, or text of :data:`GROUP_BY`) checked; None keeps the default.

    Raises
    ------
    ValidationError
        Anything else, naming the choices.
    """
    if group_by is None or isinstance(group_by, GroupBy):
        return group_by
    text = str(group_by).strip().lower()
    kind, _, count = text.partition(":")
    if kind in ("protocol", "run") and not count:
        return GroupBy(kind)
    if kind in ("gamma", "phi") and count.strip().isdigit() and int(count) >= 1:
        return GroupBy(kind, int(count))
    raise ValidationError(f"group_by must be one of {', '.join(GROUP_BY)} (K >= 1 bins), got {group_by!r}")


#: Protocols whose packings span a range of Gamma_N (or pressure) at no one phi: grouped without phi.
NEAR_JAMMING_PROTOCOLS = ("jam", "frictional-jam")


def _law(table, k: int) -> str:
    """The potential of row ``k``, with `` mu=MU`` for a frictional one (packings of two mu never mix)."""
    potential = table["potential"][k]
    mu = float(table["mu"][k]) if "mu" in table else math.nan
    return f"{potential} mu={mu:g}".strip() if math.isfinite(mu) else potential


def group_key(table, k: int) -> tuple:
    """The group of table row ``k``: ``(protocol, law, N)`` for the near-jamming protocols
    (:data:`NEAR_JAMMING_PROTOCOLS`) or ``(protocol, law, N, phi)``.

    ``law`` is the potential, with `` mu=MU`` for frictional packings.

    phi is rounded to 3 decimals, so imported packings made at one nominal
    packing fraction fall into one group.
    """
    protocol = table["protocol"][k] or "imported"
    n = int(table["n"][k])
    if protocol in NEAR_JAMMING_PROTOCOLS:
        return (protocol, _law(table, k), n)
    return (protocol, _law(table, k), n, round(float(table["phi"][k]), 3))


def _base(table, k: int, run: bool) -> tuple:
    return ("run" if run else table["protocol"][k] or "imported", _law(table, k), int(table["n"][k]))


def _label(key) -> str:
    text = f"{key[0]} N={key[2]}"
    if len(key) == 4:
        text += f" phi={key[3]:g}"
    elif len(key) > 4:
        name = "Gamma_N/N'" if key[3] == "gamma" else "phi"
        text += f" {name} {key[5]:.4g}..{key[6]:.4g}"
    return text + (f" {key[1]}" if key[1] else "")


def _value(table, k: int, kind: str) -> float:
    if kind == "phi":
        return float(table["phi"][k])
    return math.log(float(table["gamma"][k]) / float(table["n_nonrattlers"][k]))


def _edges(values, bins: int):
    lo, hi = min(values), max(values)
    width = (hi - lo) / bins
    return lo, width


def _bin(value: float, lo: float, width: float, bins: int) -> int:
    if width <= 0.0:
        return 0
    return min(bins - 1, max(0, math.floor((value - lo) / width)))


def group_rows(table, rows, group_by: GroupBy | None, trajectory: bool = False) -> tuple[dict, dict]:
    """The groups of table ``rows``: ``({key: [row, ...]}, {key: label})``, rows in table order.

    ``group_by`` None is the default: ``"protocol"``, or for a
    ``trajectory`` ``"run"`` unless its frames carry a protocol.
    A binned key is ``(protocol or "run", potential, N, kind, bin, lo, hi)``
    (``lo``, ``hi`` the bin's range of Gamma_N / N' or phi).
    """
    rows = [int(r) for r in rows]
    if group_by is None:
        carries = any(table["protocol"][k] for k in rows)
        group_by = GroupBy("run" if trajectory and not carries else "protocol")
    groups: dict = {}
    if group_by.kind == "protocol":
        for k in rows:
            groups.setdefault(group_key(table, k), []).append(k)
    elif group_by.kind == "run":
        for k in rows:
            groups.setdefault(_base(table, k, True), []).append(k)
    else:
        bases: dict = {}
        for k in rows:
            bases.setdefault(_base(table, k, trajectory), []).append(k)
        for base, members in bases.items():
            values = {k: _value(table, k, group_by.kind) for k in members}
            if not all(math.isfinite(v) for v in values.values()):
                raise ValidationError(f"group_by {group_by}: a packing of {base[0]} N={base[2]} has no finite "
                                      f"{'phi' if group_by.kind == 'phi' else 'Gamma_N / N_prime'}")
            lo, width = _edges(values.values(), group_by.bins)
            for k in members:
                i = _bin(values[k], lo, width, group_by.bins)
                a, b = lo + i * width, lo + (i + 1) * width if width > 0 else lo
                if group_by.kind == "gamma":
                    a, b = math.exp(a), math.exp(b)
                groups.setdefault(base + (group_by.kind, i, a, b), []).append(k)
    keys = sorted(groups, key=lambda kk: tuple(str(v) for v in kk[:4]) + tuple(kk[4:5]))
    return {key: groups[key] for key in keys}, {key: _label(key) for key in keys}
