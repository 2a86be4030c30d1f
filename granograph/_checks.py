"""Checks of user-given parameters: each returns the value in its canonical type or raises one
:class:`~granograph.errors.ValidationError` that names the parameter and what came instead.

Every public entry checks its arguments with these once, before any work, so a bad value is reported in
the caller's words and never as a traceback from deep inside numpy or a kernel.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import ValidationError

__all__ = ["integer", "positive_int", "nonnegative_number", "positive_number", "flag", "one_of"]


def integer(name: str, value, minimum: int) -> int:
    """``value`` as an ``int >= minimum`` (bools refused): "NAME must be an integer >= MINIMUM"."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValidationError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def positive_int(name: str, value) -> int:
    """``value`` as an ``int > 0`` (bools refused): "NAME must be a positive integer"."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValidationError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _number(name: str, value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be a number, got {value!r}") from None


def nonnegative_number(name: str, value) -> float:
    """``value`` as a finite ``float >= 0``."""
    v = _number(name, value)
    if not math.isfinite(v) or v < 0:
        raise ValidationError(f"{name} must be finite and >= 0, got {value!r}")
    return v


def positive_number(name: str, value) -> float:
    """``value`` as a finite ``float > 0`` (bools refused)."""
    v = _number(name, value)
    if isinstance(value, (bool, np.bool_)) or not math.isfinite(v) or v <= 0:
        raise ValidationError(f"{name} must be finite and > 0, got {value!r}")
    return v


def flag(name: str, value) -> bool:
    """``value`` as a bool; only True and False (and numpy's) are accepted."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValidationError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def one_of(name: str, value, choices):
    """``value`` itself when it is one of ``choices``, else "NAME must be one of A, B; got X"."""
    if value not in choices:
        raise ValidationError(f"{name} must be one of {', '.join(map(str, choices))}; got {value!r}")
    return value
