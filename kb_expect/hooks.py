"""When an expectation is (re)validated: hooks are values attached to an expectation.

The pool asks each hook whether the expectation is due at a validation. An expectation with
several hooks is due when any of them says so; one never validated is always due.

Examples
--------
>>> Periodic(2.0).due(last_time=0.0, t=1.0, changed=frozenset(), events=frozenset(),
...                   reads=frozenset())
False
>>> OnChange().due(last_time=0.0, t=1.0, changed=frozenset({"entity:cup_1"}), events=frozenset(),
...                reads=frozenset({"entity:cup_1"}))
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

__all__ = ["Hook", "Always", "Periodic", "OnChange", "OnEvent"]


class Hook(Protocol):
    """Decides whether an expectation is due for validation."""

    def due(
        self,
        *,
        last_time: float,
        t: float,
        changed: frozenset[str] | None,
        events: frozenset[str],
        reads: frozenset[str],
    ) -> bool:
        """True when the expectation should be validated at time ``t``.

        ``changed`` is the set of keys (``entity:cup_1``, ``context:phase``) that changed since
        the last validation, or ``None`` when unknown (then everything may have changed).
        """
        ...


@dataclass(frozen=True, slots=True)
class Always:
    """Validate at every validation of the pool (the default): for expectations that read
    time, such as a temporal expectation, and are validated continually."""

    def due(self, *, last_time: float, t: float, changed: frozenset[str] | None,
            events: frozenset[str], reads: frozenset[str]) -> bool:
        return True


@dataclass(frozen=True, slots=True)
class Periodic:
    """Validate when at least ``period`` seconds have passed since the last validation."""

    period: float

    def __post_init__(self) -> None:
        from .checks import check_number

        object.__setattr__(self, "period", check_number(self.period, "period", positive=True))

    def due(self, *, last_time: float, t: float, changed: frozenset[str] | None,
            events: frozenset[str], reads: frozenset[str]) -> bool:
        return math.isnan(last_time) or t - last_time >= self.period


@dataclass(frozen=True, slots=True)
class OnChange:
    """Validate when something the expectation reads (its ``reads`` keys) has changed."""

    def due(self, *, last_time: float, t: float, changed: frozenset[str] | None,
            events: frozenset[str], reads: frozenset[str]) -> bool:
        return changed is None or not reads.isdisjoint(changed)


@dataclass(frozen=True, slots=True)
class OnEvent:
    """Validate when one of the named events occurs (``"person_arrived"``)."""

    names: frozenset[str]

    def __init__(self, *names: str) -> None:
        object.__setattr__(self, "names", frozenset(names))

    def due(self, *, last_time: float, t: float, changed: frozenset[str] | None,
            events: frozenset[str], reads: frozenset[str]) -> bool:
        return not self.names.isdisjoint(events)
