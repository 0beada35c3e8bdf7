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
import reprlib
from collections.abc import Mapping
from typing import Any

from kb_expect.base.limits import change_hint, limits
from kb_expect.errors import InputError

__all__ = ["check_number", "check_int", "check_probability", "check_finite_tree", "check_mapping",
           "check_keys", "check_limit", "check_document", "line_of", "reject_json_constant",
           "unique_pairs", "shown", "over_limit", "kind_of", "too_deep"]

_SHOW = reprlib.Repr()
_SHOW.maxlevel, _SHOW.maxstring, _SHOW.maxother = 3, 60, 60
_SHOW.maxlist = _SHOW.maxtuple = _SHOW.maxdict = _SHOW.maxset = 6


def shown(value: Any) -> str:
    """``repr(value)`` cut to a readable length and depth, for error messages: a value from
    outside may be a string of a megabyte or a list nested thousands of levels deep.

    >>> shown("x" * 1000)[:12], len(shown("x" * 1000)) < 80
    ("'xxxxxxxxxxx", True)
    >>> shown([[[[[1]]]]])
    '[[[[...]]]]'
    """
    return _SHOW.repr(value)


def over_limit(value: Any, field: str, limit: str, bound: float, *, unit: str = "",
               below: bool = False) -> InputError:
    """The error for ``value`` beyond the bound ``bound`` of :class:`kb_expect.base.limits.Limits`
    named ``limit``: it names the field, the value, the bound and how to raise it.

    >>> print(over_limit(1e200, "entities[0].shape.box.size", "size_max", 1000.0, unit=" m"))
    entities[0].shape.box.size: 1e+200 is more than the limit of 1000 m (size_max; \
KB_EXPECT_LIMITS="size_max=..." changes it)
    """
    text = f"{value:g}" if isinstance(value, float) else shown(value)
    word = "less" if below else "more"
    return InputError(f"{text} is {word} than the limit of {bound:g}{unit} "
                      f"{change_hint(limit)}", field=field)


def check_number(value: Any, field: str, *, minimum: float | None = None,
                 positive: bool = False) -> float:
    """``value`` as a finite float, or :class:`InputError` naming ``field``.

    Booleans are not numbers here; integers too large for a float are refused.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"must be a finite number, got {shown(value)}", field=field)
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
        raise InputError(f"must be a whole number of at least {minimum}, got {shown(value)}",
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


def check_limit(value: Any, field: str, limit: str, *, unit: str = "",
                low: float | None = None, low_limit: str | None = None) -> float:
    """``value`` as a finite float whose magnitude is within the bound named ``limit`` of
    the limits in force (:func:`kb_expect.base.limits.limits`), and, with ``low``, at least
    ``low`` (``low_limit`` names that bound, if it is one); else :class:`InputError`.

    >>> check_limit(0.5, "mass", "mass", unit=" kg")
    0.5
    >>> check_limit(1e12, "mass", "mass", unit=" kg")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: mass: 1e+12 is more than the limit of 100000 kg (mass; \
KB_EXPECT_LIMITS="mass=..." changes it)
    """
    x = check_number(value, field)
    bound = getattr(limits(), limit)
    if abs(x) > bound:
        raise over_limit(x, field, limit, bound, unit=unit)
    if low is not None and x < low:
        if low_limit is not None:
            raise over_limit(x, field, low_limit, low, unit=unit, below=True)
        raise InputError(f"must be at least {low:g}{unit}, got {x:g}", field=field)
    return x


def check_document(value: Any, field: str, depth: int | None = None) -> Any:
    """``value`` unchanged, after checking, without recursion, what any parsed document
    must hold before its fields are read: mappings and lists nest at most ``depth`` levels
    (default: the ``depth`` limit in force), and no string (a key or a value) holds a lone
    surrogate, which JSON's ``\\ud800`` and YAML's ``"\\ud800"`` escapes can make but no
    UTF-8 output (a JSON line, the history database) can hold.

    >>> check_document([[1]], "context", 2)
    [[1]]
    >>> check_document([[[1]]], "context", 2)
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: context: nested deeper than 2 levels (depth; \
KB_EXPECT_LIMITS="depth=..." changes it)
    >>> check_document({"name": "a\\ud800"}, "world")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: world: the text 'a\\ud800' holds a lone surrogate (U+D800), \
which UTF-8 cannot encode
    """
    if depth is None:
        depth = limits().depth
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, str):
            if not item.isascii():
                _check_text(item, field)
            continue
        if isinstance(item, Mapping):
            children: Any = item.values()
            for key in item:
                if isinstance(key, str) and not key.isascii():
                    _check_text(key, field)
        elif isinstance(item, list | tuple):
            children = item
        else:
            continue
        if level >= depth:
            raise InputError(too_deep(depth), field=field)
        stack.extend((child, level + 1) for child in children)
    return value


def too_deep(depth: int) -> str:
    """The message for a document nested deeper than ``depth`` levels, wherever the
    nesting is found (a YAML composer, a JSON decoder's recursion, a walk of a document).

    >>> too_deep(32)
    'nested deeper than 32 levels (depth; KB_EXPECT_LIMITS="depth=..." changes it)'
    """
    return f"nested deeper than {depth} levels {change_hint('depth')}"


def _check_text(text: str, field: str) -> None:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise InputError(f"the text {shown(text)} holds a lone surrogate "
                         f"(U+{ord(text[exc.start]):04X}), which UTF-8 cannot encode",
                         field=field) from None


def line_of(obj: Any, key: str) -> int | None:
    """The line a key of a parsed document mapping was read from (the YAML reader of
    :mod:`kb_expect.io.world` records them), or ``None``."""
    return getattr(obj, "lines", {}).get(key)


def check_mapping(value: Any, field: str) -> Mapping[str, Any]:
    """``value`` if it is a mapping, else :class:`InputError` naming ``field``."""
    if not isinstance(value, Mapping):
        raise InputError(f"must be a mapping, got {kind_of(value)}", field=field)
    return value


def kind_of(value: Any) -> str:
    """What ``value`` is, in the words of a document: a list, a string, a number..."""
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if value is None:
        return "null"
    return type(value).__name__


def check_keys(obj: Mapping[str, Any], allowed: set[str], field: str) -> None:
    """Refuse a key of ``obj`` outside ``allowed``, naming it (``field.key``, or ``key`` at
    the top of a document, where ``field`` is empty) and its line."""
    extra = sorted(set(obj) - allowed, key=str)
    if extra:
        raise InputError(f"unknown field {extra[0]!r}; expected one of {sorted(allowed)}",
                         field=f"{field}.{extra[0]}" if field else str(extra[0]),
                         line=line_of(obj, extra[0]))


def check_finite_tree(value: Any, field: str, depth: int | None = None) -> Any:
    """``value`` unchanged, after checking a free-fact value (``context``, ``state``: nested
    mappings and lists) as world files and events both need it: at most ``depth`` levels
    deep (default: the ``depth`` limit), keys are strings, and every number is finite and
    fits a float (no NaN, no infinity, no integer of 400 digits). The error names the
    nested field.

    >>> check_finite_tree({"x": [1, 2.5, "a"]}, "context")
    {'x': [1, 2.5, 'a']}
    >>> check_finite_tree({"x": [1, 10**400]}, "context")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: context.x[1]: must be a finite number, got an integer of 401 digits
    """
    check_document(value, field, depth)
    _check_facts(value, field)
    return value


def _check_facts(value: Any, field: str) -> None:
    if isinstance(value, float):
        if not math.isfinite(value):
            raise InputError(f"must be finite, got {value!r}", field=field)
    elif isinstance(value, int) and not isinstance(value, bool):
        if not -_BIG_INT < value < _BIG_INT:
            check_number(value, field)  # raises, naming the digits
    elif isinstance(value, Mapping):
        for k, v in value.items():
            if not isinstance(k, str):
                raise InputError(f"keys must be strings, got {shown(k)}", field=field)
            _check_facts(v, f"{field}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_facts(v, f"{field}[{i}]")


_BIG_INT = 10**300


def unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``object_pairs_hook`` for :mod:`json` that refuses a key given twice in one object
    (Python's json keeps the last silently: ``{"t": 2, "t": 0}`` would mean ``t = 0``)."""
    out = dict(pairs)
    if len(out) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise ValueError(f"key {key!r} appears twice")
            seen.add(key)
    return out


def reject_json_constant(name: str) -> Any:
    """``parse_constant`` for :mod:`json`: Python's json reads ``NaN`` and ``Infinity`` by
    default, which no valid kb-expect input contains; raise ValueError instead."""
    raise ValueError(f"{name} is not a number JSON allows")
