"""The ``storage`` knowledge source: where things belong once they are put away.

KnowRob inferred where an object is kept from storage-place rules in its ontology
(``Refrigerator ⊑ ∃typePrimaryFunction-StoragePlaceFor.Perishable``). This source does the
same with :mod:`kb_expect.sources.storage.rules` over the world's ontology (the household ontology,
``ontology/household.ttl``, plus the world's declared types): every movable object whose
class has storage places is expected in one of them, *when the context says things should
be put away*.

When (context keys, :class:`StorageConfig`)
    ``phase`` in ``put_away_phases`` (default ``after_meal``, ``night``, ``away``,
    ``tidy``) turns the expectations on; any other phase (``breakfast``, ``lunch``,
    ``dinner``, ``meal``...) or none leaves them off: during a meal, food on the table is
    normal. ``put_away: true`` or ``false`` in the context overrides the phase. The source
    reads both keys, so the monitor regenerates its expectations when either changes: they
    appear when the phase turns to ``after_meal`` and disappear when it turns back.

``storage:stored(X)`` (type ``probabilistic``, :class:`StoredExpectation`)
    A distribution over where X is found (see :func:`locate`): each of its storage places,
    sharing 1 − 0.06 − 0.03 − 0.01 in proportion to the place's prior (``priors``:
    Refrigerator, Freezer, Cupboard, Drawer, Dishwasher and Pantry 1.0, Shelf 0.5; an
    unlisted place ``default_prior`` 1.0); ``other storage place`` 0.06 (``p_other``: milk
    in the cupboard); ``elsewhere`` 0.03 (``p_elsewhere``: on the table, held); and each
    class X must never stand on by a placement rule of the ontology (kitchen items: the
    Floor) 0.01 (``p_forbidden``). Without a placement rule the forbidden share goes to the
    places. In the default ``pvalue`` mode milk in the fridge scores 1, in the cupboard 0.1,
    on the table 0.04 and on the floor 0.01.
    The evidence names where X was found and why X belongs where it does: ``found in
    fridge_inside (Refrigerator): Refrigerator, P = 0.9 (pvalue); milk_1 belongs in a
    Refrigerator because Milk ⊑ DairyProduct ⊑ Perishable and a Refrigerator is a storage
    place for Perishable``.
    Where X is found: the storage region it lies in, else what it rests on (a Shelf,
    ``surface_places``, counts from on top; another storage place only from inside), else
    elsewhere; see :func:`locate`.
    It is unknown (stale) once X was last seen more than ``max_age`` (60 s) ago. It is
    validated at every validation, since what X rests on changes when others move.

Tree paths are ``storage/stored``. Fixed bodies (furniture, the map) get no expectation,
nor do classes no rule covers (a table, fresh fruit).
"""

from __future__ import annotations

from collections.abc import Hashable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from kb_expect.base.checks import check_number, check_probability
from kb_expect.errors import InputError
from kb_expect.expectations.expectation import Expectation, SceneView
from kb_expect.expectations.probabilistic import check_mode
from kb_expect.plugins.source import KnowledgeSource, Reads, by_rule
from kb_expect.scene.graph import FLOOR_ID

from .expectation import ELSEWHERE, OTHER, StoredExpectation
from .locate import Location, locate

__all__ = ["StorageSource", "StorageConfig", "StoredExpectation", "Location", "locate",
           "OTHER", "ELSEWHERE"]


def _default_priors() -> dict[str, float]:
    return {"Refrigerator": 1.0, "Freezer": 1.0, "Cupboard": 1.0, "Drawer": 1.0,
            "Dishwasher": 1.0, "Pantry": 1.0, "Shelf": 0.5}


@dataclass(frozen=True)
class StorageConfig:
    """The phases and priors of the storage source (see the module docstring)."""

    put_away_phases: tuple[str, ...] = ("after_meal", "night", "away", "tidy")
    priors: Mapping[str, float] = field(default_factory=_default_priors)
    default_prior: float = 1.0
    p_other: float = 0.06
    p_elsewhere: float = 0.03
    p_forbidden: float = 0.01
    mode: str = "pvalue"
    max_age: float | None = 60.0
    surface_places: tuple[str, ...] = ("Shelf",)
    ontology_files: tuple[str, ...] = ()
    """Ontology files to read the rules and the class hierarchy from instead of the
    world's ontology (for example ``household.ttl`` beside ``knowrob_hydro.owl``); loaded
    when the source is made, so a broken file is an :class:`InputError` at once. Types a
    world declares are then unknown to the rules."""

    def __post_init__(self) -> None:
        for name in ("p_other", "p_elsewhere", "p_forbidden"):
            value = getattr(self, name)
            if check_probability(value, name) == 1.0:
                raise InputError(f"must be a probability in [0, 1), got {value!r}", field=name)
        if self.p_other + self.p_elsewhere + self.p_forbidden >= 1.0:
            raise InputError("p_other + p_elsewhere + p_forbidden must be below 1",
                             field="p_other")
        for place, prior in {**self.priors, "default": self.default_prior}.items():
            check_number(prior, f"priors.{place}", positive=True)
        check_mode(self.mode)

    def prior(self, place: str) -> float:
        """The prior weight of a storage place class."""
        return float(self.priors.get(place, self.default_prior))


class StorageSource(KnowledgeSource):
    """Objects are put away in their storage places (see the module docstring)."""

    name: ClassVar[str] = "storage"
    description: ClassVar[str] = ("objects put away where the ontology's storage rules say "
                                  "they belong, when the phase says so")
    reads: ClassVar[Reads] = Reads(entity_types=frozenset({"*"}),
                                   context=frozenset({"phase", "put_away"}))
    requires: ClassVar[tuple[tuple[str, str], ...]] = (("rdflib", "ontology"),)

    def __init__(self, config: StorageConfig | None = None) -> None:
        self.config = config or StorageConfig()
        self._ontology: Any = None
        if self.config.ontology_files:
            from kb_expect.ontology.hierarchy import Ontology

            self._ontology = Ontology.load(list(self.config.ontology_files))

    category_of = by_rule  # <source>/<rule> in the tree

    def put_away(self, context: Mapping[str, Any]) -> bool:
        """Whether ``context`` says things should be put away."""
        explicit = context.get("put_away")
        if isinstance(explicit, bool):
            return explicit
        return str(context.get("phase")) in self.config.put_away_phases

    def generate(self, scene: SceneView) -> Iterator[Expectation]:
        if not self.put_away(scene.context):
            return
        from kb_expect.ontology.hierarchy import default_ontology
        from kb_expect.sources.storage.rules import StorageRules, or_join

        onto = self._ontology if self._ontology is not None else scene.ontology
        if onto is None:  # a world loaded without an ontology
            onto = default_ontology()
        rules = StorageRules.of(onto)
        all_places = _most_specific_first(rules.places(), onto)
        for e in scene.entities():
            if e.id == FLOOR_ID or e.fixed:
                continue
            placements = rules.places_of(e.type)
            if not placements:
                continue
            forbidden = rules.forbidden_for(e.type)
            names = [p.place for p in placements]
            yield StoredExpectation(
                f"{self.name}:stored({e.id})", f"{e.id} is put away in a {or_join(names)}",
                subject=e.id, placements=placements, forbidden=forbidden,
                all_places=all_places, distribution=self._distribution(names, forbidden),
                mode=self.config.mode, max_age=self.config.max_age,
                surfaces=self.config.surface_places)

    def _distribution(self, places: list[str], forbidden: Any) -> dict[Hashable, float]:
        cfg = self.config
        out: dict[Hashable, float] = {OTHER: cfg.p_other, ELSEWHERE: cfg.p_elsewhere}
        for f in forbidden:
            out[f.place] = cfg.p_forbidden
        mass = 1.0 - sum(out.values())
        total = sum(cfg.prior(p) for p in places)
        for p in places:
            out[p] = mass * cfg.prior(p) / total
        return out


def _most_specific_first(places: list[str], onto: Any) -> list[str]:
    """Places sorted so that a subclass comes before its superclass (then by name)."""
    return sorted(places, key=lambda p: (-len(onto.superclasses(p)) if onto.known(p) else 0, p))
