"""Immutable values that travel: frozen metadata and the pickling rule of every value type.

Every frozen value class of granograph (``Packing``, ``ContactNetwork``,
``VoidGraph``, ``HeightField``, ``GrainCells``, ``Cluster``, ``ClusterSet``,
``GammaSamples``, ``Ensemble``, ``Analysis``, ``GroupResult`` and the results of
:mod:`granograph.stats`) derives from :class:`FrozenValue`, which gives it

- pickling and ``copy.deepcopy`` that keep each array's read-only flag (numpy
  brings every unpickled or deep-copied array back writeable) and leave cached
  derived values (``functools.cached_property``) out: they are rebuilt on use;
- ``==``: same type and every dataclass field equal by :func:`same_value`
  (arrays bit for bit, NaN equal to NaN, mappings as plain dicts); values with
  arrays are not hashable.

Pickles are for trusted exchange between processes (pools, joblib, dask);
files stay ``.npz`` archives without pickles (:meth:`granograph.Packing.save`).
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["FrozenMap", "FrozenValue", "freeze_fields", "same_value"]


class FrozenMap(Mapping):
    """A read-only mapping that pickles (``types.MappingProxyType`` cannot).

    Holds its own copy of the items; compares equal to any mapping with the
    same items (``FrozenMap({"a": 1}) == {"a": 1}``).

    Examples
    --------
    >>> import pickle
    >>> from granograph._value import FrozenMap
    >>> m = FrozenMap({"seed": 3})
    >>> pickle.loads(pickle.dumps(m)) == {"seed": 3}, isinstance(m, dict)
    (True, False)
    """

    __slots__ = ("_items",)

    def __init__(self, items=()):
        object.__setattr__(self, "_items", dict(items))

    def __getitem__(self, key):
        return self._items[key]

    def __iter__(self):
        return iter(self._items)

    def __len__(self):
        return len(self._items)

    def __setattr__(self, name, value):
        raise AttributeError(f"FrozenMap is read-only (cannot set {name!r})")

    def __reduce__(self):
        return (FrozenMap, (self._items,))

    def __repr__(self):
        return f"FrozenMap({self._items!r})"

    __hash__ = None


def _thaw_json(obj: Any):
    """The plain, mutable deep copy of a frozen JSON-able object (mappings to dicts, tuples to lists)."""
    if isinstance(obj, Mapping):
        return {k: _thaw_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_thaw_json(v) for v in obj]
    return obj


def _frozen(obj):
    """``obj`` made read-only all the way down: arrays not writeable (a copy when they were), mappings as
    :class:`FrozenMap`, lists as tuples; values (and anything else) as they are."""
    if isinstance(obj, np.ndarray):
        if obj.flags.writeable:
            obj = obj.copy()
            obj.setflags(write=False)
        return obj
    if isinstance(obj, Mapping):
        return FrozenMap({k: _frozen(v) for k, v in obj.items()})
    if isinstance(obj, (tuple, list)):
        return tuple(_frozen(v) for v in obj)
    return obj


#: JSON-able metadata is frozen by the same rule (dicts to FrozenMap, lists to tuples)
_freeze_json = _frozen


def freeze_fields(value, *names):
    """Replace the named fields of a frozen dataclass ``value`` by read-only versions (:func:`_frozen`).

    For the ``__post_init__`` of values that are built from plain dicts and arrays.
    """
    for name in names:
        # a frozen dataclass refuses setattr; this is still its construction
        object.__setattr__(value, name, _frozen(getattr(value, name)))


def _children(obj):
    if isinstance(obj, Mapping):
        return obj.items()
    if isinstance(obj, (tuple, list)):
        return enumerate(obj)
    return ()


def _read_only_paths(obj, path=()):
    """Index paths, through mappings, tuples and lists, of the read-only arrays inside ``obj``."""
    if isinstance(obj, np.ndarray):
        return [] if obj.flags.writeable else [path]
    out = []
    for k, v in _children(obj):
        out.extend(_read_only_paths(v, path + (k,)))
    return out


def same_value(a, b) -> bool:
    """Whether two field values are the same value.

    Arrays: same dtype, shape and bytes (object arrays element by element);
    floats: equal, or both NaN; mappings: same keys and values; tuples and
    lists: same length and items; anything else by ``==``.

    Examples
    --------
    >>> import numpy as np
    >>> from granograph._value import same_value
    >>> same_value(np.array([np.nan, 1.0]), np.array([np.nan, 1.0])), same_value(np.zeros(2), np.zeros(2, np.int64))
    (True, False)
    """
    if a is b:
        return True
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)) or a.dtype != b.dtype or a.shape != b.shape:
            return False
        if a.dtype.hasobject:
            return all(same_value(x, y) for x, y in zip(a.flat, b.flat))
        return a.tobytes() == b.tobytes()
    if isinstance(a, Mapping) or isinstance(b, Mapping):
        return (isinstance(a, Mapping) and isinstance(b, Mapping) and a.keys() == b.keys()
                and all(same_value(a[k], b[k]) for k in a))
    if isinstance(a, (tuple, list)) or isinstance(b, (tuple, list)):
        return (isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)) and len(a) == len(b)
                and all(same_value(x, y) for x, y in zip(a, b)))
    if isinstance(a, (float, np.floating)) and isinstance(b, (float, np.floating)) and a != a and b != b:
        return True
    return bool(a == b)


class FrozenValue:
    """Mixin of the frozen value dataclasses: pickling that keeps arrays read-only, and field-wise ``==``.

    The pickled state is the dataclass fields only (cached derived values are
    rebuilt on use) plus the index paths of the arrays that were read-only;
    :meth:`__setstate__` sets those flags again, for ``pickle`` and
    ``copy.deepcopy`` alike.

    Examples
    --------
    >>> import copy, pickle, granograph as gg
    >>> pk = gg.Packing([[0.0, 0.0], [1.0, 0.0]], [0.5, 0.5], gg.Box(3.0, 3.0), metadata={"seed": 1})
    >>> back = pickle.loads(pickle.dumps(pk))
    >>> back == pk, back.positions.flags.writeable, copy.deepcopy(pk).metadata["seed"]
    (True, False, 1)
    """

    __slots__ = ()

    def __getstate__(self):
        state = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return state, _read_only_paths(state)

    def __setstate__(self, pickled):
        state, read_only = pickled
        for name, value in state.items():
            # frozen dataclasses refuse setattr; restoring a pickled value is construction
            object.__setattr__(self, name, value)
        for path in read_only:
            a = state
            for k in path:
                a = a[k]
            a.setflags(write=False)

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return all(same_value(getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self))

    __hash__ = None
