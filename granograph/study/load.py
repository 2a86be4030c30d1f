"""The analysis behind a folder, for figures drawn after a run: :func:`load_analysis` (``granograph plot``)."""
from __future__ import annotations

import json
import os

from ..analysis import Analysis, analyze
from ..errors import ValidationError

__all__ = ["load_analysis"]


def load_analysis(path, *, workers: int = 1, progress: bool = False) -> Analysis:
    """The analysis behind a folder: a reproduce output, an ``analyze -o`` folder, or packing folders.

    A folder with ``analysis/results.json`` (reproduce) or ``results.json``
    and ``packings.csv`` (``analyze -o``) is analysed again over the packing
    files its table lists, with the recorded m, method and boundary (the
    analysis is fast and exact, so figures never come from a stale copy).
    Any other folder is analysed as an ensemble with the default m.
    """
    import csv

    path = os.fspath(path)
    base = os.path.join(path, "analysis") if os.path.exists(os.path.join(path, "analysis", "results.json")) else path
    results = os.path.join(base, "results.json")
    table = os.path.join(base, "packings.csv")
    if os.path.exists(results) and os.path.exists(table):
        with open(results) as fh:
            rec = json.load(fh)
        with open(table, newline="") as fh:
            files = [row["file"] for row in csv.DictReader(fh)]
        ms = rec.get("m") or sorted({g["m"] for g in rec.get("groups", [])})
        return analyze(files, ms, method=rec.get("method", "grow"), boundary=rec.get("boundary", "half"),
                       workers=workers, progress=progress)
    if not os.path.isdir(path):
        raise ValidationError(f"no such folder: {path!r}")
    return analyze(path, workers=workers, progress=progress)
