"""Checks every model's constructor shares: numbers that are numbers, arrays of a shape.

Each raises a :class:`~qvision.errors.ValidationError` naming the field and the fix, so a
string where an array was meant is one line, not numpy's ``could not convert string``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from qvision.errors import ValidationError

__all__ = ["finite_number", "whole_number", "numeric_array"]


def finite_number(value: Any, field: str, fix: str) -> float:
    """``value`` as a finite float (a bool or a string is refused).

    >>> finite_number(2, "beta", "use a small negative number")
    2.0
    >>> finite_number("-0.1", "beta", "use a small negative number")
    Traceback (most recent call last):
    ...
    qvision.errors.ValidationError: beta: is '-0.1', not a number; use a small negative number
    """
    if isinstance(value, (bool, str, bytes)) or not isinstance(value, (int, float, np.number)):
        raise ValidationError(field, f"is {value!r}, not a number", fix)
    number = float(value)
    if not math.isfinite(number):
        raise ValidationError(field, f"is {number}, not finite", fix)
    return number


def whole_number(value: Any, field: str, fix: str, *, low: int | None = None,
                 high: int | None = None) -> int:
    """``value`` as an int (``3.0`` is accepted, ``2.5`` and ``"3"`` are not), from ``low``
    to ``high`` where given (a budget on a size knob)."""
    number = finite_number(value, field, fix)
    if not number.is_integer() or (low is not None and number < low) or (high is not None and number > high):
        raise ValidationError(field, f"is {value!r}", fix)
    return int(number)


def numeric_array(value: Any, field: str, fix: str, *, columns: int | None = None) -> np.ndarray:
    """``value`` as a float array (rows of ``columns`` values where given); a string, a
    ragged list or non-numbers are refused."""
    if isinstance(value, (str, bytes)):
        raise ValidationError(field, f"is the string {value[:40]!r}, not an array of numbers", fix)
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(field, "is not an array of numbers (or is ragged)", fix) from None
    if columns is not None and array.size and (array.ndim != 2 or array.shape[1] != columns):
        raise ValidationError(field, f"has shape {array.shape}, not rows of {columns} values", fix)
    return array
