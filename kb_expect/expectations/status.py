"""The outcome of validating one expectation.

The machine-readable result (:class:`Status` and ``normality``) is kept apart from the human
message (``evidence``), as py_trees keeps ``status`` apart from ``feedback_message``.

The message may be *deferred*: an :class:`Evidence` holds a formatting function and the
values it reads, and is formatted only when the text is read. A monitor validates thousands
of expectations for every one it reports, so an expectation type on a hot path (the
naive-physics rules) measures its numbers and leaves the words for later, as ``logging``
leaves ``%``-formatting to the handler that prints.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from typing import Any, NamedTuple

__all__ = ["Evidence", "Status", "Validation"]


class Status(enum.Enum):
    """How a validation ended. Only :attr:`VALID` carries a normality."""

    VALID = "valid"
    """Validated: the normality is a number in [0, 1]."""

    UNREADY = "unready"
    """The expectation cannot be validated yet (its outcome is not known yet)."""

    STALE = "stale"
    """What the expectation reads is too old to judge."""

    FAILED = "failed"
    """Validation raised, returned nonsense, or its knowledge source failed."""

    INVALID = "invalid"
    """Not validated at all (never checked): neither met nor violated."""

    @property
    def known(self) -> bool:
        """True when the status carries a normality."""
        return self is Status.VALID


class Evidence(tuple):  # type: ignore[type-arg]
    """Evidence text formatted when read: a function and the values it formats.

    ``str(evidence)`` is ``format(*values)``. The values must be immutable (numbers, strings,
    tuples of them), so the text is the one of the moment of measurement whenever it is read.
    It is a tuple, so it is made as fast as one (``tuple.__new__(Evidence, (f, *values))`` on
    a hot path) and two are equal when their function and values are.

    >>> def gap(d: float) -> str:
    ...     return f"{d:.3f} m from the wall"
    >>> e = Evidence(gap, 0.0125)
    >>> str(e)
    '0.013 m from the wall'
    >>> f"({e})"
    '(0.013 m from the wall)'
    """

    __slots__ = ()

    def __new__(cls, format: Callable[..., str], *values: Any) -> Evidence:
        return tuple.__new__(cls, (format, *values))

    def __str__(self) -> str:
        return str(self[0](*self[1:]))

    def __format__(self, spec: str) -> str:
        return format(str(self), spec)

    def __repr__(self) -> str:
        return f"Evidence({str(self)!r})"


class Validation(NamedTuple):
    """The result of validating one expectation at one time.

    Attributes
    ----------
    normality:
        In [0, 1] when ``status`` is :attr:`Status.VALID`, else ``None`` (unknown). An unknown
        is never counted as 0 or 1.
    status:
        How the validation ended.
    detail:
        What was measured, or why it is unknown: a string, or an :class:`Evidence` formatted
        when read. Read the text as :attr:`evidence`.
    time:
        The time of validation, in seconds.
    source:
        The registered name of the knowledge source that raised the expectation.
    """

    normality: float | None
    status: Status
    detail: str | Evidence
    time: float
    source: str

    @property
    def evidence(self) -> str:
        """What was measured, or why it is unknown, in words."""
        detail = self.detail
        return detail if type(detail) is str else str(detail)

    @property
    def known(self) -> bool:
        """True when the normality is a number."""
        return self.normality is not None

    @property
    def violated(self) -> bool:
        """True when known and below 1."""
        return self.normality is not None and self.normality < 1.0

    @staticmethod
    def never(source: str) -> Validation:
        """The placeholder of an expectation that was never validated."""
        return Validation(None, Status.INVALID, "not validated yet", math.nan, source)
