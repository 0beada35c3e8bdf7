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
from collections.abc import Collection, Hashable
from dataclasses import dataclass
from typing import Protocol

__all__ = ["Hook", "Always", "Periodic", "OnChange", "OnEvent", "Trigger", "OnTrigger"]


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
        from kb_expect.base.checks import check_number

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


class Trigger(Protocol):
    """A source of changes shared by many expectations, asked once per validation.

    A knowledge source that tracks for itself what changed (a contact model knows whose
    contacts changed when anything moves) gives each of its expectations an
    :class:`OnTrigger` hook with the same trigger and the expectation's *key* (its body's
    id). At each validation the pool asks every trigger once for the keys that changed
    since it last asked, and validates the expectations of those keys: one question for
    thousands of expectations instead of one each. A trigger is a dictionary key in the
    pool, so it must be hashable (identity is fine).
    """

    def mark(self) -> Hashable:
        """A token standing for what the trigger has seen so far."""
        ...

    def changed_since(self, token: Hashable) -> Collection[Hashable] | None:
        """The keys that changed after ``token`` was made, or ``None`` if it cannot tell
        (then every key is due). Called before :meth:`mark` at each validation."""
        ...


@dataclass(frozen=True, slots=True)
class OnTrigger:
    """Validate when ``trigger`` reports ``key`` changed (see :class:`Trigger`).

    The pool asks the trigger, not this hook. Asked on its own, outside a pool, the hook
    cannot know what changed since the expectation was last validated, and says due.
    """

    trigger: Trigger
    key: Hashable

    def due(self, *, last_time: float, t: float, changed: frozenset[str] | None,
            events: frozenset[str], reads: frozenset[str]) -> bool:
        return True
