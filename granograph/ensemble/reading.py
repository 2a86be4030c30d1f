"""Folders of packing files read into an :class:`Ensemble`: :func:`open_ensemble`.

Every file of the folders given that :func:`granograph.io.read` takes becomes
a row of the table (:data:`TABLE_COLUMNS`), in parallel with ``workers``; a
contacts file (``x_contacts.*``) is read as the forces of its packing
(``x.*``), and a file that cannot be read gets a row with the reason.
"""
from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from .._parallel import map_items
from ..contacts import ContactNetwork
from ..generate.granular import carried_network
from ..errors import GranographError, ValidationError
from .values import TABLE_COLUMNS, Ensemble, _column

__all__ = ["open_ensemble"]

_CONTACT_SUFFIXES = ("_contacts", ".contacts", "-contacts")


def _read(path, contacts_path):
    """A packing file (with its contacts file), or the frame a :class:`~granograph.io.FrameLocator` names."""
    from .. import io

    if isinstance(path, io.FrameLocator):
        frame = io.read_frame(path)
        return frame.packing if frame.network is None else frame.network
    return io.read(path, contacts=contacts_path)


def _network(obj) -> ContactNetwork:
    """A network read, or that of a packing (frictional when the frictional protocols made it)."""
    return obj if isinstance(obj, ContactNetwork) else carried_network(obj)


def _load_network(path, contacts_path) -> ContactNetwork:
    """The contact network of a packing file (its own forces when it has them, else the potential's)."""
    return _network(_read(path, contacts_path))


def _describe(path, contacts_path):
    """One table row for ``path`` (a dict) and its metadata, never raising for a bad file."""
    return _describe_network(path, contacts_path)[:2]


def _describe_network(path, contacts_path):
    """The table row, the metadata and the contact network (None when unreadable) of ``path``."""
    row = dict.fromkeys(TABLE_COLUMNS)
    row.update(file=getattr(path, "label", path), error="", status="", protocol="", potential="", jammed=False)
    try:
        obj = _read(path, contacts_path)
        net = _network(obj)
    except (GranographError, OSError) as exc:
        row["error"] = str(exc) or type(exc).__name__
        return row, {}, None
    pk = net.packing
    meta = pk.metadata_dict()
    params = meta.get("protocol_params") or {}
    seed = meta.get("seed")
    row.update(n=pk.n, n_nonrattlers=net.n_nonrattlers, phi=pk.phi, gamma=net.gamma, pressure=net.pressure,
               z=net.z, residual=net.residual, jammed=net.jammed, status=meta.get("status") or "",
               protocol=meta.get("protocol") or "", seed=seed if isinstance(seed, int) else None,
               potential=net.potential or meta.get("potential") or "",
               target_gamma=params.get("target_gamma"), target_pressure=params.get("target_pressure"),
               frictional=net.frictional, mu=net.mu if net.frictional else None)
    return row, meta, net


_DTYPES = {"file": object, "n": np.float64, "n_nonrattlers": np.float64, "phi": np.float64,
           "gamma": np.float64, "pressure": np.float64, "z": np.float64, "residual": np.float64,
           "jammed": bool, "status": object, "protocol": object, "seed": object, "potential": object,
           "target_gamma": np.float64, "target_pressure": np.float64, "error": object, "mu": np.float64}


def _table(rows) -> dict:
    table = {}
    for name in TABLE_COLUMNS:
        values = [r[name] for r in rows]
        if _DTYPES[name] is np.float64:
            values = [np.nan if v is None else float(v) for v in values]
        table[name] = _column(values, _DTYPES[name])
    return table


def _pair_contacts(names: Sequence[str]) -> tuple[list, dict]:
    """Split a folder listing into packing files and a map packing -> its contacts file.

    ``x_contacts.dump`` (also ``x.contacts.*``, ``x-contacts.*``) goes with
    ``x.dump`` (or any ``x.*``); a contacts file without its packing is dropped.
    """
    stems = {}
    for name in names:
        stems.setdefault(os.path.splitext(name)[0], []).append(name)
    contacts_of, packing_names = {}, []
    for name in names:
        stem, ext = os.path.splitext(name)
        owner = next((stem[: -len(s)] for s in _CONTACT_SUFFIXES if stem.endswith(s)), None)
        if owner is not None:
            if owner in stems:
                cands = [c for c in stems[owner] if os.path.splitext(c)[1] == ext] or stems[owner]
                contacts_of[cands[0]] = name
            continue
        packing_names.append(name)
    return packing_names, contacts_of


def open_ensemble(*dirs, pattern: str | None = None, workers: int = 1, executor=None,
                  progress: bool = False) -> Ensemble:
    """The packings in one or more folders, with a row of properties per file.

    Parameters
    ----------
    *dirs : path-like
        Folders (not searched recursively) or single packing files. Every
        regular file whose name does not start with ``.`` and that
        :func:`granograph.io.read` can read becomes a row; files named
        ``x_contacts.*`` (or ``x.contacts.*``) are read as the forces of
        ``x.*``. Files that cannot be read get a row with the reason in
        ``table["error"]`` (except files that are plainly not packings:
        names ending ``.json``, ``.md``, ``.txt``, ``.log``, ``.in``, ``.png``, ``.pdf``).
    pattern : str, optional
        A glob (``fnmatch``) that file names must match, e.g. ``"*.npz"``.
    workers : int
        Processes that read and describe the files.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Read them there instead (``workers`` must stay 1).
    progress : bool
        A progress bar on stderr.

    Raises
    ------
    ValidationError
        A folder that does not exist, or no packing file at all.

    Examples
    --------
    >>> import tempfile, granograph as gg
    >>> d = tempfile.mkdtemp()
    >>> _ = gg.make_ensemble("fixed-phi", 2, d, seed=1, n=64, phi=0.92)
    >>> ens = gg.open_ensemble(d)
    >>> len(ens), ens.table["protocol"].tolist(), bool(ens.usable.all())
    (2, ['fixed-phi', 'fixed-phi'], True)
    """
    items = _ensemble_files(dirs, pattern)
    described = map_items(_describe, items, workers=workers, executor=executor, progress=progress, unit="file",
                          desc="reading")
    return _ensemble(items, described)


def _ensemble(items, described) -> Ensemble:
    return Ensemble(files=tuple(p for p, _ in items), contacts_files=tuple(c for _, c in items),
                    table=_table([r for r, _ in described]), metadata=tuple(m for _, m in described))


def _ensemble_files(dirs, pattern):
    """``(packing file, contacts file or None)`` of every packing in ``dirs`` (folders or files), in order."""
    import fnmatch

    if not dirs:
        raise ValidationError("open_ensemble needs at least one folder")
    items = []
    for d in dirs:
        d = os.fspath(d)
        if os.path.isfile(d):
            items.append((d, None))
            continue
        if not os.path.isdir(d):
            raise ValidationError(f"no such folder: {d!r}")
        names = sorted(n for n in os.listdir(d) if not n.startswith(".") and os.path.isfile(os.path.join(d, n))
                       and not n.lower().endswith(_NOT_PACKINGS))
        if pattern is not None:
            names = [n for n in names if fnmatch.fnmatch(n, pattern)]
        packing_names, contacts_of = _pair_contacts(names)
        items += [(os.path.join(d, n), os.path.join(d, contacts_of[n]) if n in contacts_of else None)
                  for n in packing_names]
    if not items:
        raise ValidationError(f"no packing files in {', '.join(map(os.fspath, dirs))}")
    return items


_NOT_PACKINGS = (".json", ".md", ".txt", ".log", ".in", ".png", ".pdf", ".csv.gz", ".table")
