"""Checks of plain numbers at the boundary: one place that says what a valid number is.

>>> check_number(2, "mass")
2.0
>>> check_number(10**400, "mass")
Traceback (most recent call last):
...
kb_expect.errors.InputError: mass: must be a finite number, got an integer of 401 digits
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from .errors import InputError

__all__ = ["check_number", "check_finite_tree", "reject_json_constant"]


def check_number(value: Any, field: str, *, minimum: float | None = None,
                 positive: bool = False) -> float:
    """``value`` as a finite float, or :class:`InputError` naming ``field``.

    Booleans are not numbers here; integers too large for a float are refused.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"must be a finite number, got {value!r}", field=field)
    try:
        x = float(value)
    except OverflowError:
        raise InputError(f"must be a finite number, got an integer of "
                         f"{len(str(abs(value)))} digits", field=field) from None
    if not math.isfinite(x):
        raise InputError(f"must be a finite number, got {value!r}", field=field)
    if positive and x <= 0:
        raise InputError(f"must be a positive number, got {value!r}", field=field)
    if minimum is not None and x < minimum:
        raise InputError(f"must be at least {minimum:g}, got {value!r}", field=field)
    return x


def check_finite_tree(value: Any, field: str) -> Any:
    """``value`` unchanged, after checking that no float inside it (in nested mappings and
    lists, as free facts may hold) is NaN or infinite; the error names the nested field."""
    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"must be finite, got {value!r}", field=field)
    if isinstance(value, Mapping):
        for k, v in value.items():
            check_finite_tree(v, f"{field}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            check_finite_tree(v, f"{field}[{i}]")
    return value


def reject_json_constant(name: str) -> Any:
    """``parse_constant`` for :mod:`json`: Python's json reads ``NaN`` and ``Infinity`` by
    default, which no valid kb-expect input contains; raise ValueError instead."""
    raise ValueError(f"{name} is not a number JSON allows")
