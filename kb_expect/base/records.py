"""Frozen records made fast, on the hot paths of perception and validation.

A frozen dataclass's ``__init__`` sets each field through ``object.__setattr__``, which costs
about a quarter of a microsecond a field. Where thousands of records are made per second
(an entity seen at a new pose, a leaf node, a pose), the modules make them with
``object.__new__(cls)`` and the slots' own setters instead: the same record, in half the
time. Each such constructor sets every field, and a test compares it with the dataclass's.

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True, slots=True)
... class Point:
...     x: float
...     y: float
>>> set_x, set_y = slot_setters(Point)
>>> p = object.__new__(Point); set_x(p, 1.0); set_y(p, 2.0)
>>> p == Point(1.0, 2.0)
True
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields
from typing import Any

__all__ = ["slot_setters"]


def slot_setters(cls: type) -> tuple[Callable[[Any, Any], None], ...]:
    """The setters of the fields of ``cls`` (a frozen ``slots=True`` dataclass), in field
    order."""
    return tuple(cls.__dict__[f.name].__set__ for f in fields(cls))
