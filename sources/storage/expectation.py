"""The storage expectation: a distribution over where an object is put away.

One :class:`StoredExpectation` per movable object whose class has storage places. Its
outcomes are

- each storage place ``P`` of the object's class (``Refrigerator``), sharing the mass left
  by the others in proportion to the place's prior;
- ``other storage place``: put away, but somewhere its class has no rule for (milk in the
  cupboard);
- ``elsewhere``: in no storage place (on the table, on the counter, held);
- each forbidden class (``Floor``, from a placement rule of the ontology): the least
  probable outcome.

It is a :class:`~kb_expect.expectations.probabilistic.ProbabilisticExpectation`, so the mode
decides how
the observed outcome's probability becomes a normality (``pvalue`` by default: any most
probable place scores 1). The evidence names the place found, its probability and the
reason the object belongs where it does.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from typing import Any

from kb_expect.expectations.expectation import Measurement, SceneView, Unknown
from kb_expect.expectations.observed import stale
from kb_expect.expectations.probabilistic import ProbabilisticExpectation
from kb_expect.sources.storage.rules import Forbidden, Placement, reasons

from .locate import locate

__all__ = ["OTHER", "ELSEWHERE", "StoredExpectation"]

OTHER = "other storage place"
"""The outcome 'in a storage place its class has no rule for'."""

ELSEWHERE = "elsewhere"
"""The outcome 'in no storage place'."""


class StoredExpectation(ProbabilisticExpectation):
    """Where an object is put away (see the module docstring).

    Parameters
    ----------
    id, statement:
        As for every expectation; ``subjects`` is the object.
    subject:
        The object's id.
    placements:
        Its storage places with their reasons (:meth:`StorageRules.places_of`).
    forbidden:
        The placement rules that apply to it (:meth:`StorageRules.forbidden_for`).
    all_places:
        Every storage place class of the rules, most specific first.
    distribution:
        Outcome → probability (place names, :data:`OTHER`, :data:`ELSEWHERE`, forbidden
        class names).
    max_age:
        Seconds since the object was last seen after which it is unknown (stale); ``None``
        never.
    surfaces:
        Storage place classes things are put away on rather than in (see :func:`locate`).
    """

    __slots__ = ("subject", "placements", "forbidden", "all_places", "max_age", "surfaces")

    def __init__(self, id: str, statement: str, *, subject: str,
                 placements: Sequence[Placement], forbidden: Sequence[Forbidden],
                 all_places: Sequence[str], distribution: Mapping[Hashable, float],
                 max_age: float | None = None, surfaces: Sequence[str] = ("Shelf",),
                 **kwargs: Any) -> None:
        super().__init__(id, statement, distribution=distribution, subjects=(subject,),
                         **kwargs)
        self.subject = subject
        self.placements = tuple(placements)
        self.forbidden = tuple(forbidden)
        self.all_places = tuple(all_places)
        self.max_age = max_age
        self.surfaces = tuple(surfaces)

    def is_ready(self, scene: SceneView, t: float) -> bool:
        return True

    def outcome(self, scene: SceneView, t: float) -> Hashable | None:
        """The observed outcome (a place name, :data:`OTHER`, :data:`ELSEWHERE` or a
        forbidden class)."""
        return self._observe(scene)[0]

    def _observe(self, scene: SceneView) -> tuple[str, str]:
        forbidden = {f.place for f in self.forbidden}
        found = locate(scene, self.subject, self.all_places, forbidden,
                       surfaces=self.surfaces)
        if found.forbidden is not None:
            return found.forbidden, found.where
        if found.place is None:
            return ELSEWHERE, found.where
        for p in self.placements:
            if p.place == found.place:
                return p.place, found.where
        return OTHER, found.where

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        if self.max_age is not None:
            seen = scene.last_seen(self.subject)
            if seen is not None and t - seen > self.max_age:
                return stale(self.subject, t - seen, self.max_age)
        outcome, where = self._observe(scene)
        p = self.probability(outcome)
        if outcome not in {x.place for x in self.placements}:  # OTHER, ELSEWHERE, forbidden
            why = reasons(self.placements, self.subject)
        else:
            why = reasons([x for x in self.placements if x.place == outcome], self.subject)
        why += [f.reason(self.subject) for f in self.forbidden if f.place == outcome]
        return Measurement(self.score(outcome),
                           f"found {where}: {outcome}, P = {p:.3g} ({self.mode.value}); "
                           + "; ".join(why))
