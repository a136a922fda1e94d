"""Small checks used wherever a user-supplied parameter is set.

Each check raises :class:`fragdem.errors.ValidationError` with a message that names the parameter,
the value as the user wrote it (:func:`as_written`) and the allowed range; nothing is ever
clamped silently.
"""
from __future__ import annotations

import difflib
import math
from collections.abc import Iterable

import numpy as np

from .errors import ValidationError


def as_written(value) -> str:
    """A value for an error message, as the user wrote it: NumPy scalars and arrays shown as the
    Python numbers and lists they hold (``-1.0``, ``[0.0, 1.0]``), not ``np.float64(-1.0)`` or
    ``array([0., 1.])``; everything else as its repr (strings quoted)."""
    if isinstance(value, np.generic):
        return repr(value.item())
    if isinstance(value, np.ndarray):
        return repr(value.tolist())
    if isinstance(value, list):
        return "[" + ", ".join(as_written(item) for item in value) + "]"
    if isinstance(value, tuple):
        items = [as_written(item) for item in value]
        return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"
    return repr(value)


def finite(name: str, value) -> float:
    """A finite number."""
    return _as_float(name, value)


def _not_a_number(value) -> bool:
    """Values that float() would take but that are not numbers: booleans (True -> 1.0) and
    strings ("2e-3")."""
    return isinstance(value, (bool, np.bool_, str, bytes))


def _as_float(name: str, value) -> float:
    if _not_a_number(value):
        raise ValidationError(f"{name} = {as_written(value)} is not a number")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} = {as_written(value)} is not a number") from None
    if not math.isfinite(number):
        raise ValidationError(f"{name} = {as_written(value)} must be a finite number")
    return number


def positive(name: str, value) -> float:
    """A finite number > 0."""
    number = _as_float(name, value)
    if not number > 0.0:
        raise ValidationError(f"{name} = {as_written(value)} is out of range: must be > 0")
    return number


def non_negative(name: str, value) -> float:
    """A finite number >= 0."""
    number = _as_float(name, value)
    if not number >= 0.0:
        raise ValidationError(f"{name} = {as_written(value)} is out of range: must be >= 0")
    return number


def in_range(name: str, value, low: float, high: float, *, low_open: bool = False,
             high_open: bool = False) -> float:
    """A finite number in the interval given by low/high (open or closed at each end)."""
    number = _as_float(name, value)
    ok_low = number > low if low_open else number >= low
    ok_high = number < high if high_open else number <= high
    if not (ok_low and ok_high):
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise ValidationError(f"{name} = {as_written(value)} is out of range: "
                              f"must be in {interval}")
    return number


def integer_at_least(name: str, value, minimum: int) -> int:
    """An integer >= minimum (bools are refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ValidationError(f"{name} = {as_written(value)} must be an integer >= {minimum}")
    if value < minimum:
        raise ValidationError(f"{name} = {as_written(value)} is out of range: "
                              f"must be an integer >= {minimum}")
    return int(value)


def vector3(name: str, value) -> np.ndarray:
    """A sequence of three finite numbers."""
    if _not_a_number(value) or (isinstance(value, (list, tuple))
                                and any(_not_a_number(component) for component in value)):
        raise ValidationError(f"{name} = {as_written(value)} must be three numbers (x, y, z)")
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} = {as_written(value)} "
                              "must be three numbers (x, y, z)") from None
    if array.shape != (3,):
        raise ValidationError(f"{name} = {as_written(value)} must be three numbers (x, y, z)")
    if not np.all(np.isfinite(array)):
        raise ValidationError(f"{name} = {as_written(value)} must contain finite numbers only")
    return array


def choice(name: str, value, allowed: Iterable[str]) -> str:
    """One of the allowed strings; suggests the closest one otherwise."""
    allowed = list(allowed)
    if value in allowed:
        return value
    raise ValidationError(f"{name} = {as_written(value)} is not allowed: choose one of {allowed}"
                          + suggestion(str(value), allowed))


#: a candidate is suggested when its similarity to the word (difflib's ratio, ignoring case)
#: is at least this: a typo ("densty", "scael", "rotate") is, another key ("move" for "name",
#: "rolling_friction" for "unresolved_fragmentation", about 0.5) is not
SUGGESTION_CUTOFF = 0.7


def suggestion(word: str, candidates: Iterable[str]) -> str:
    """' (did you mean 'x'?)' for a close candidate (a typo, or the start of the candidate), or
    an empty string: the callers list every candidate in their messages anyway."""
    candidates = list(candidates)
    lowered = {candidate.lower(): candidate for candidate in reversed(candidates)}
    key = word.lower()
    close = difflib.get_close_matches(key, list(lowered), n=1, cutoff=SUGGESTION_CUTOFF)
    if not close and len(key) >= 3:
        close = [candidate for candidate in lowered if candidate.startswith(key)][:1]
    return f" (did you mean {lowered[close[0]]!r}?)" if close else ""
