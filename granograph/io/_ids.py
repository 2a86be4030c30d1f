"""File ids of grains: kept in a packing's metadata so contact files can refer to them.

Readers sort grains by their file id. When the ids are exactly ``1 .. N``
(LAMMPS, CSV written by granograph) grain ``k`` has id ``k + 1`` and nothing
is stored; otherwise the sorted ids go to ``metadata["ids"]``.
"""
from __future__ import annotations

import numpy as np

from ..packing import Packing
from ._text import TextFile, row_line

__all__ = ["ids_metadata", "packing_ids", "indices_of"]


def ids_metadata(sorted_ids: np.ndarray) -> dict:
    """``{"ids": [...]}`` unless the ids are ``1 .. N``."""
    n = sorted_ids.shape[0]
    if np.array_equal(sorted_ids, np.arange(1, n + 1)):
        return {}
    return {"ids": [int(i) for i in sorted_ids]}


def packing_ids(packing: Packing) -> np.ndarray:
    """The file id of every grain, (N,) int64."""
    ids = packing.metadata.get("ids")
    if ids is None:
        return np.arange(1, packing.n + 1, dtype=np.int64)
    return np.asarray(ids, dtype=np.int64)


def indices_of(f: TextFile, packing: Packing, ids: np.ndarray, lines, what: str) -> np.ndarray:
    """Grain index of each file id; FormatError for unknown ids.

    ``lines`` is the line of each id, or the line of the first one when the
    rows are contiguous.
    """
    known = packing_ids(packing)
    pos = np.searchsorted(known, ids)
    pos = np.clip(pos, 0, known.shape[0] - 1)
    bad = np.flatnonzero(known[pos] != ids)
    if bad.size:
        k = int(bad[0])
        raise f.error(f"{what} {int(ids[k])} is not a grain of the packing (ids {int(known[0])}..{int(known[-1])})",
                      row_line(lines, k))
    return pos.astype(np.int64)
