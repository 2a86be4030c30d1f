"""What every figure shares: the axes, the colours, input checks for arrays and duck-typed results.

Colours are the Okabe–Ito palette (Okabe & Ito 2008, "Color Universal
Design"), which stays distinguishable under the common colour-vision
deficiencies; each series also gets its own marker so that the figures read
in greyscale. Colour maps are "cividis" (perceptually uniform and
colour-blind safe).
"""
from __future__ import annotations

import numpy as np

from ..contacts import _ro
from ..errors import ValidationError

#: Okabe–Ito colours in the order series use them (yellow last: weakest on white).
OKABE_ITO = ("#0072B2", "#D55E00", "#009E73", "#E69F00", "#CC79A7", "#56B4E9", "#000000", "#F0E442")
#: Markers paired with the colours, so series differ in shape too.
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
#: The sequential colour map of the figures.
CMAP = "cividis"

# the roles colours play in the graph figures
GRAIN = "#E8E8E8"
GRAIN_EDGE = "0.55"
RATTLER = "#FAFAFA"
CLUSTER = "#7FCEB9"  # Okabe–Ito bluish green, lightened: both arrow colours stand out on it
HEIGHT = OKABE_ITO[1]
BOUNDARY = OKABE_ITO[0]


def series_style(k: int) -> dict:
    """Colour and marker of the k-th series (they cycle together over 8 series)."""
    return {"color": OKABE_ITO[k % len(OKABE_ITO)], "marker": MARKERS[k % len(MARKERS)]}


def axes(ax):
    """``ax``, or the axes of a new pyplot figure (constrained layout, so legends and colour bars fit).

    A new figure is pyplot's, so that ``plt.show()`` shows it, on the backend
    the caller's pyplot already uses: the library never picks one. Pass an
    ``ax`` of a :class:`matplotlib.figure.Figure` to draw without pyplot.
    """
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.figure(layout="constrained").add_subplot()
    return ax


def need(value, kind, name):
    """Raise a ValidationError unless ``value`` is a ``kind``; ``name`` is the function asking."""
    if not isinstance(value, kind):
        raise ValidationError(f"{name} needs a {kind.__name__}, got {type(value).__name__}")


def field(obj, name: str, what: str):
    """Attribute ``name`` of a duck-typed result, or a ValidationError saying which field ``what`` lacks."""
    try:
        return getattr(obj, name)
    except AttributeError:
        raise ValidationError(f"{what} needs a result with a field {name!r}, got {type(obj).__name__}") from None


def vector(a, name: str, n: int | None = None, *, missing: bool = False) -> np.ndarray:
    """``a`` as a read-only float64 (K,) array (``K = n`` when given), or a ValidationError naming ``name``.

    Values must be finite; with ``missing``, NaN is allowed too (a value an
    estimator could not give, which the figure leaves out).
    """
    try:
        shape = np.shape(a)
    except ValueError:
        raise ValidationError(f"{name} must be a 1-D array of numbers") from None
    if len(shape) != 1 or (n is not None and shape[0] != n):
        raise ValidationError(f"{name} must have shape ({n if n is not None else 'K'},), got {shape}")
    if not missing:
        return _ro(a, np.float64, name, shape)
    try:
        arr = np.array(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be numbers") from None
    if np.any(np.isinf(arr)):
        raise ValidationError(f"{name} must be finite or NaN; entry {int(np.flatnonzero(np.isinf(arr))[0])} is infinite")
    arr.setflags(write=False)
    return arr


def sequence(items, name: str) -> list:
    """One result or a sequence of them, as a list; a ValidationError when it is empty."""
    if isinstance(items, (list, tuple)):
        items = list(items)
    else:
        items = [items]
    if not items:
        raise ValidationError(f"{name} is empty: nothing to draw")
    return items


def labels_for(labels, count: int, name: str = "labels") -> list:
    """``count`` legend labels: the given ones, or ``"1"``, ``"2"``, ..."""
    if labels is None:
        return [str(k + 1) for k in range(count)]
    labels = [str(s) for s in labels]
    if len(labels) != count:
        raise ValidationError(f"{name} must give one label per series ({count}), got {len(labels)}")
    return labels


def positive(y: np.ndarray) -> np.ndarray:
    """``y`` with non-positive values as NaN: what a log axis cannot show is left out, not clipped."""
    return np.where(y > 0, y, np.nan)
