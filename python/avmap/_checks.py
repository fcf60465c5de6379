"""The argument checks every entry point of the package shares.

Each turns what the caller passed into what the engine takes, or raises
ValueError (a wrong value: NaN, empty, ragged, out of range) or TypeError (a
wrong kind: complex, strings, objects) naming the argument, before anything
large is allocated. Nothing here computes a result.
"""
import math
import numbers

import numpy as np

__all__ = ["real_array", "sequences", "count", "number", "choice", "text_list"]


def real_array(x, name, ndim=None, min_rows=1, finite=True):
    """``x`` as a float64 array: real numbers only (TypeError for complex, strings or objects), of
    ``ndim`` dimensions, at least ``min_rows`` rows, and finite unless ``finite`` is false."""
    try:
        a = np.asarray(x)
    except ValueError as e:  # numpy: "inhomogeneous shape" for ragged nested lists
        raise ValueError(f"{name}: ragged input (rows of different lengths): {e}") from None
    if a.dtype == object:
        try:
            a = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: ragged or non-numeric input (dtype object)") from None
    if np.iscomplexobj(a):
        raise TypeError(f"{name}: complex values are not supported (pass .real or np.abs(...) explicitly)")
    if a.dtype.kind not in "fiub":
        raise TypeError(f"{name}: expected real numbers, got dtype {a.dtype}")
    a = np.asarray(a, dtype=np.float64)
    if ndim is not None and a.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-dimensional array, got {a.ndim} dimension(s) (shape {a.shape})")
    if a.ndim >= 1 and a.shape[0] < min_rows:
        raise ValueError(f"{name}: {a.shape[0]} rows; at least {min_rows} needed")
    if a.ndim >= 2 and a.shape[1] == 0:
        raise ValueError(f"{name}: no columns (shape {a.shape})")
    if finite and a.size and not np.isfinite(a).all():
        where = np.unravel_index(int(np.argmin(np.isfinite(a).ravel())), a.shape)
        raise ValueError(f"{name}: NaN or infinite value at index {tuple(int(i) for i in where)}")
    return a


def sequences(x, name, columns=None):
    """One (frames × dims) array, or a list of them with the same number of columns, as a list of float64 arrays."""
    if isinstance(x, np.ndarray) and x.ndim == 2:
        seqs = [real_array(x, name, ndim=2)]
    else:
        if isinstance(x, (str, bytes)) or not hasattr(x, "__iter__"):
            raise TypeError(f"{name}: expected an array or a list of arrays, got {type(x).__name__}")
        seqs = [real_array(s, f"{name}[{i}]", ndim=2) for i, s in enumerate(x)]
        if not seqs:
            raise ValueError(f"{name}: no sequences")
    widths = {s.shape[1] for s in seqs}
    if len(widths) > 1:
        raise ValueError(f"{name}: sequences of different widths {sorted(widths)}")
    if columns is not None and seqs[0].shape[1] != columns:
        raise ValueError(f"{name}: {seqs[0].shape[1]} columns, expected {columns}")
    return seqs


def count(value, name, low=1, high=None):
    """A whole number in [low, high] (bool and fractions refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and float(value).is_integer() and not isinstance(value, bool):
            value = int(value)
        else:
            raise TypeError(f"{name}: expected a whole number, got {value!r}")
    value = int(value)
    if value < low or (high is not None and value > high):
        raise ValueError(f"{name}: {value} is out of range ({low} to {high if high is not None else 'any'})")
    return value


def number(value, name, low=-math.inf, high=math.inf, low_open=False):
    """A finite real number in [low, high] ((low, high] with low_open)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value < low or value > high or (low_open and value == low):
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"
        raise ValueError(f"{name}: {value!r} must be a finite number in {interval}")
    return value


def choice(value, name, allowed):
    """One of ``allowed`` (a string)."""
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name}: {value!r} is not one of {', '.join(sorted(allowed))}")
    return value


def text_list(value, name):
    """A list of strings; a lone string is refused (it would be taken letter by letter)."""
    if isinstance(value, (str, bytes)):
        raise TypeError(f"{name}: expected a list of strings, got the string {value!r} (write [{value!r}])")
    try:
        items = list(value)
    except TypeError:
        raise TypeError(f"{name}: expected a list of strings, got {type(value).__name__}") from None
    for item in items:
        if not isinstance(item, str):
            raise TypeError(f"{name}: expected strings, got {item!r}")
    return items
