"""Expectations about observed things: a logical expectation that goes *stale*.

Under partial observability an entity that has not been seen for a while keeps its last
pose, but a judgement about it is no longer trustworthy. :class:`ObservedFact` is a logical
expectation that reports :attr:`~kb_expect.expectations.status.Status.STALE` (unknown) when any of
its
subjects was last seen more than ``max_age`` seconds ago. The scene must offer ``last_seen(id)``
(see :class:`kb_expect.scene.graph.SceneView`).
"""

from __future__ import annotations

import math
from typing import Any

from kb_expect.expectations.expectation import Measurement, SceneView, Unknown
from kb_expect.expectations.logical import LogicalExpectation
from kb_expect.expectations.status import Status

__all__ = ["ObservedFact", "stale"]

_logical_measure = LogicalExpectation.measure  # called directly: no super() on the hot path
_nextafter, _INF = math.nextafter, math.inf


class ObservedFact(LogicalExpectation):
    """A :class:`~kb_expect.expectations.logical.LogicalExpectation` that is stale when a subject
    is old.

    Parameters
    ----------
    max_age:
        Seconds since a subject was last seen beyond which the fact is unknown (stale);
        ``None`` never goes stale.
    """

    __slots__ = ("max_age", "_fresh")

    def __init__(self, id: str, statement: str, *, max_age: float | None = None,
                 **kwargs: Any) -> None:
        super().__init__(id, statement, **kwargs)
        self.max_age = max_age
        self._fresh: tuple[float, float | None] | None = None
        """``(t, oldest sighting)`` of the last measurement that found every subject fresh:
        :meth:`revalidate_at` at the same ``t`` answers from it. (Sightings only grow, so
        an answer from it is never later than the truth; at worst a reminder comes early.)"""

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        max_age = self.max_age
        if max_age is not None:
            last_seen = scene.last_seen
            oldest = None
            for s in self.subjects:
                seen = last_seen(s)
                if seen is not None:
                    if t - seen > max_age:
                        self._fresh = None
                        return stale(s, t - seen, max_age)
                    if oldest is None or seen < oldest:
                        oldest = seen
            self._fresh = (t, oldest)
        return _logical_measure(self, scene, t)

    def revalidate_at(self, scene: SceneView, t: float) -> float | None:
        """When the oldest subject will go stale, if it has not yet."""
        max_age = self.max_age
        if max_age is None:
            return None
        fresh = self._fresh
        if fresh is not None and fresh[0] == t:  # measured just now: every subject fresh
            oldest = fresh[1]
            return None if oldest is None else _nextafter(oldest + max_age, _INF)
        future = None
        last_seen = scene.last_seen
        for s in self.subjects:
            seen = last_seen(s)
            if seen is not None:
                when = _nextafter(seen + max_age, _INF)
                if when > t and (future is None or when < future):
                    future = when
        return future


def stale(subject: str, age: float, max_age: float) -> Unknown:
    """The unknown result of an expectation whose ``subject`` was last seen ``age`` seconds
    ago, more than ``max_age``.

    >>> stale("cup_1", 75.0, 60.0).reason
    'cup_1 was last seen 75 s ago (more than 60 s)'
    """
    return Unknown(f"{subject} was last seen {age:.3g} s ago (more than {max_age:g} s)",
                   Status.STALE)
