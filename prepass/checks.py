"""Input checks every module shares: what counts as a real number, an integer, an array of numbers,
a choice among strings, an on/off switch. One rule each, so the public API takes and refuses the
same values everywhere (a string such as "0.5" and a bool are never numbers; a 0-d array is)."""

from __future__ import annotations

import decimal
import numbers

import numpy as np

from .errors import ParameterError


def real_number(value) -> float:
    """A real number (any numbers.Real, a Decimal, a 0-d array) as a float; NaN (which every range check
    refuses) for anything else — a string, None, a bool, a sequence. (The scene's fields and the
    particle systems read numbers with it too.)"""
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, decimal.Decimal)):
        return float("nan")
    try:
        return float(value)
    except OverflowError:  # an int beyond float range: as far out of every range as ±inf
        return float("inf") if value > 0 else float("-inf")
    except ValueError:  # Decimal("sNaN"), which float() refuses
        return float("nan")


def real_or_none(value) -> float | None:
    """:func:`real_number` of ``value``, or None where it is no number at all (a string, a bool, a
    sequence) — a NaN float stays NaN, for the caller's range check to refuse: the callers that
    say "must be a number" before "must be in [lo, hi]"."""
    x = real_number(value)
    return None if x != x and not isinstance(value, (float, np.floating)) else x


def is_choice(value, choices) -> bool:
    """``value`` is one of the strings ``choices`` (an array is none: numpy's == would answer for
    ``in`` element by element, and a one-element array passed)."""
    return isinstance(value, str) and value in choices


def switch(value, name: str, choices=("auto",)):
    """An on/off option that may also be one of ``choices``: True, False (numpy's bools become
    Python's, so ``is False`` tests hold) or one of the strings; a ParameterError naming ``name``
    for anything else (1, 0.0, an array — numpy's == had let a one-element array pass)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if is_choice(value, choices):
        return value
    alts = " or ".join(f'"{c}"' for c in choices)
    raise ParameterError(f"{name} must be true, false or {alts}, got {value!r}")


def is_integer(value) -> bool:
    """An integer for a count or an index: a Python or numpy integer, not a bool (``True`` would
    pass for 1) and not a float that happens to be whole."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def real_array(value, what: str, copy: bool = False):
    """``value`` as a float64 numpy array (``copy``: always a new one, so the caller's stays
    theirs; else a float64 array comes back as it is); a ParameterError
    naming ``what`` where it is not real numbers — strings and bools too, which numpy would parse
    ("3") or take as 1 (True) — or holds an int past float range. An object array of real numbers
    (Fractions, Decimals, big ints) is read element by element; anything else in it is NaN, which
    the callers' finiteness checks refuse. One rule for every array a user passes (lights,
    transforms, colours, camera vectors)."""
    try:
        a = np.asarray(value)
        if a.dtype.kind == "O":
            a = np.vectorize(real_number, otypes=[np.float64])(a) if a.size else a.astype(np.float64)
        elif a.dtype.kind not in "iuf":
            raise TypeError
        return a.astype(np.float64, copy=copy)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{what} must be finite numbers, got {value!r}") from None
