"""The outcome of validating one expectation.

The machine-readable result (:class:`Status` and ``normality``) is kept apart from the human
message (``evidence``), as py_trees keeps ``status`` apart from ``feedback_message``.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

__all__ = ["Status", "Validation"]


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


class Validation(NamedTuple):
    """The result of validating one expectation at one time.

    Attributes
    ----------
    normality:
        In [0, 1] when ``status`` is :attr:`Status.VALID`, else ``None`` (unknown). An unknown
        is never counted as 0 or 1.
    status:
        How the validation ended.
    evidence:
        What was measured, or why it is unknown, in words.
    time:
        The time of validation, in seconds.
    source:
        The registered name of the knowledge source that raised the expectation.
    """

    normality: float | None
    status: Status
    evidence: str
    time: float
    source: str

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
