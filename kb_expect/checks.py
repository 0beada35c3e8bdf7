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

__all__ = ["check_number", "check_int", "check_probability", "check_finite_tree", "check_mapping",
           "check_keys", "line_of", "reject_json_constant"]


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


def check_int(value: Any, field: str, *, minimum: int) -> int:
    """``value`` as a whole number of at least ``minimum``, or :class:`InputError` naming
    ``field`` (booleans are not numbers here).

    >>> check_int(16, "samples", minimum=1)
    16
    """
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InputError(f"must be a whole number of at least {minimum}, got {value!r}",
                         field=field)
    return value


def check_probability(value: Any, field: str) -> float:
    """``value`` as a float in [0, 1], or :class:`InputError` naming ``field``.

    >>> check_probability(0.25, "skip")
    0.25
    """
    p = check_number(value, field)
    if not 0.0 <= p <= 1.0:
        raise InputError(f"must be a probability in [0, 1], got {value!r}", field=field)
    return p


def line_of(obj: Any, key: str) -> int | None:
    """The line a key of a parsed document mapping was read from (the YAML reader of
    :mod:`kb_expect.world` records them), or ``None``."""
    return getattr(obj, "lines", {}).get(key)


def check_mapping(value: Any, field: str) -> Mapping[str, Any]:
    """``value`` if it is a mapping, else :class:`InputError` naming ``field``."""
    if not isinstance(value, Mapping):
        raise InputError(f"must be a mapping, got {type(value).__name__}", field=field)
    return value


def check_keys(obj: Mapping[str, Any], allowed: set[str], field: str) -> None:
    """Refuse a key of ``obj`` outside ``allowed``, naming it (``field.key``, or ``key`` at
    the top of a document, where ``field`` is empty) and its line."""
    extra = sorted(set(obj) - allowed, key=str)
    if extra:
        raise InputError(f"unknown field {extra[0]!r}; expected one of {sorted(allowed)}",
                         field=f"{field}.{extra[0]}" if field else str(extra[0]),
                         line=line_of(obj, extra[0]))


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
