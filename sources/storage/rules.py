"""Storage and placement rules read from OWL restrictions: where things belong, and why.

KnowRob writes "a refrigerator is a storage place for perishable food" as an OWL
restriction on the place class::

    Refrigerator ⊑ ∃ typePrimaryFunction-StoragePlaceFor . Perishable

and "food vessels are stored in a cupboard" with the inverse property on the stored class::

    FoodVessel ⊑ ∃ storedAtPlace . Cupboard

:class:`StorageRules` reads both forms from an :class:`~kb_expect.ontology.hierarchy.Ontology`'s
graph (the project's ``household.ttl``, KnowRob's ``knowrob_hydro.owl``, or both) and
answers :meth:`StorageRules.places_of`: the storage places of a class, each with the chain
of subclass steps that justifies it. Milk belongs in a refrigerator *because* Milk ⊑
DairyProduct ⊑ Perishable and a refrigerator is a storage place for Perishable.

What is read (everything else in the graph is left alone):

- The restriction may be a direct ``rdfs:subClassOf`` (or ``owl:equivalentClass``) of the
  class, or one conjunct of an ``owl:intersectionOf`` the class is a subclass of or equal
  to.
- The filler (``owl:someValuesFrom``) may be a named class, an ``owl:unionOf`` (any member
  will do: KnowRob's Drawer stores FoodUtensil ⊔ FoodVessel) or an ``owl:intersectionOf``
  (every member must hold), nested. A filler with a conjunct that is not a named class (a
  restriction inside an intersection) cannot be decided from the class hierarchy alone,
  so that rule is skipped and listed in :attr:`StorageRules.skipped`.
- Placement rules: ``C ⊑ ¬∃ kbx:placedOn . P`` (an ``owl:complementOf`` of a restriction)
  says a C is never placed on a P; :meth:`StorageRules.forbidden_for` gives them. The
  household ontology says kitchen items are not placed on the floor.

Subclass reasoning is the ontology's told hierarchy (:meth:`Ontology.is_a` and
:meth:`Ontology.chain`): a rule for Perishable applies to every subclass of Perishable, and
a rule stated on a place class holds for its subclasses too (a region typed with a
subclass of Refrigerator is a refrigerator). The places returned are the classes the rules
name.

Examples
--------
>>> from kb_expect.ontology.hierarchy import default_ontology
>>> rules = StorageRules.of(default_ontology())
>>> [p.place for p in rules.places_of("Milk")]
['Refrigerator']
>>> print(rules.places_of("Milk")[0].reason("milk_1"))  # doctest: +NORMALIZE_WHITESPACE
milk_1 belongs in a Refrigerator because Milk ⊑ DairyProduct ⊑ Perishable
and a Refrigerator is a storage place for Perishable
>>> [p.place for p in rules.places_of("Fork")]
['Drawer']
>>> [f.place for f in rules.forbidden_for("Cup")]
['Floor']
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from kb_expect.ontology.hierarchy import HOUSEHOLD_NS, KNOWROB_NS, Ontology, local_name

__all__ = ["STORAGE_PLACE_FOR", "STORED_AT_PLACE", "PLACED_ON", "Rule", "Placement",
           "Forbidden", "StorageRules", "reasons", "or_join"]

STORAGE_PLACE_FOR = KNOWROB_NS + "typePrimaryFunction-StoragePlaceFor"
"""KnowRob's property: ``P ⊑ ∃STORAGE_PLACE_FOR.C`` makes P a storage place for C."""

STORED_AT_PLACE = KNOWROB_NS + "storedAtPlace"
"""Its inverse: ``C ⊑ ∃STORED_AT_PLACE.P`` stores C at P."""

PLACED_ON = HOUSEHOLD_NS + "placedOn"
"""``C ⊑ ¬∃PLACED_ON.P``: a C is never placed on a P."""

Filler = frozenset[frozenset[str]]
"""A class expression in disjunctive normal form: any one of the sets of named classes,
each of which must all hold. ``{{A}}`` is A, ``{{A}, {B}}`` is A ⊔ B, ``{{A, B}}`` A ⊓ B."""


@dataclass(frozen=True, slots=True)
class Rule:
    """One storage rule as the ontology states it.

    Attributes
    ----------
    place:
        The storage place class (local name).
    stored:
        The stored class expression (:data:`Filler`).
    property:
        ``"StoragePlaceFor"`` (stated on the place) or ``"storedAtPlace"`` (on the stored
        class).
    """

    place: str
    stored: Filler
    property: str

    def stored_text(self) -> str:
        """The stored class expression in words: ``Cutlery or Dishware``."""
        return " or ".join(" and ".join(sorted(alt)) for alt in sorted(self.stored, key=sorted))


@dataclass(frozen=True, slots=True)
class Placement:
    """A storage place of a class, with the chain that justifies it.

    Attributes
    ----------
    cls:
        The class asked about.
    place:
        The storage place class.
    chains:
        For each class the rule names, the subclass steps from ``cls`` up to it
        (``(('Milk', 'DairyProduct', 'Perishable'),)``).
    rule:
        The rule that applies.
    """

    cls: str
    place: str
    chains: tuple[tuple[str, ...], ...]
    rule: Rule

    def because(self) -> str:
        """The justification: ``Milk ⊑ DairyProduct ⊑ Perishable and a Refrigerator is a
        storage place for Perishable``."""
        return _because(self.chains, self.rule.property, f"a {self.place}")

    def reason(self, subject: str | None = None) -> str:
        """The whole sentence: ``milk_1 belongs in a Refrigerator because ...``."""
        return f"{subject or self.cls} belongs in a {self.place} because {self.because()}"


def reasons(placements: Iterable[Placement], subject: str | None = None) -> list[str]:
    """The sentences of :meth:`Placement.reason` for several places, one per justification:
    places that share their chain and rule are named together.

    >>> from kb_expect.ontology.hierarchy import default_ontology
    >>> rules = StorageRules.of(default_ontology())
    >>> reasons(rules.places_of("Plate"), "plate_1")  # doctest: +NORMALIZE_WHITESPACE
    ['plate_1 belongs in a Cupboard, a Dishwasher or a Drawer because Plate ⊑ Dishware
      and each is a storage place for Dishware']
    """
    groups: dict[tuple[tuple[tuple[str, ...], ...], str], list[Placement]] = {}
    for p in placements:
        groups.setdefault((p.chains, p.rule.property), []).append(p)
    out = []
    for (chains, prop), group in groups.items():
        if len(group) == 1:
            out.append(group[0].reason(subject))
            continue
        where = or_join([f"a {p.place}" for p in group])
        out.append(f"{subject or group[0].cls} belongs in {where} because "
                   f"{_because(chains, prop, 'each')}")
    return out


def or_join(names: Sequence[str]) -> str:
    """``A``, ``A or B``, ``A, B or C``.

    >>> or_join(["a Cupboard", "a Dishwasher", "a Drawer"])
    'a Cupboard, a Dishwasher or a Drawer'
    """
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


def _because(chains: tuple[tuple[str, ...], ...], prop: str, place: str) -> str:
    """The subclass steps of ``chains`` and the rule's fact about ``place`` (``a
    Refrigerator``, or ``each`` of several named before)."""
    steps = " and ".join(" ⊑ ".join(chain) for chain in chains if len(chain) > 1)
    target = " and ".join(chain[-1] for chain in chains)
    if prop == "storedAtPlace":
        fact = f"a {target} is stored at {place}"
    else:
        fact = f"{place} is a storage place for {target}"
    return f"{steps} and {fact}" if steps else fact


@dataclass(frozen=True, slots=True)
class Forbidden:
    """A placement rule: ``cls`` (through ``chain``) is never placed on ``place``."""

    cls: str
    place: str
    chain: tuple[str, ...]

    def reason(self, subject: str | None = None) -> str:
        """``cup_1 should not be on a Floor because Cup ⊑ ... ⊑ KitchenItem and a
        KitchenItem is never placed on a Floor``."""
        steps = " ⊑ ".join(self.chain)
        head = f"{steps} and " if len(self.chain) > 1 else ""
        return (f"{subject or self.cls} should not be on a {self.place} because {head}"
                f"a {self.chain[-1]} is never placed on a {self.place}")


class StorageRules:
    """The storage and placement rules of an ontology, indexed once.

    Build with :meth:`of` (cached per ontology) or the constructor. Immutable.

    Attributes
    ----------
    ontology:
        The ontology whose graph the rules were read from and whose hierarchy they use.
    rules:
        Every storage rule, sorted.
    skipped:
        Restrictions on the storage properties that could not be read, each with why.
    """

    __slots__ = ("ontology", "rules", "skipped", "_forbidden", "_places")

    def __init__(self, ontology: Ontology) -> None:
        self.ontology = ontology
        rules, forbidden, skipped = _read(ontology.graph)
        self.rules: tuple[Rule, ...] = tuple(sorted(
            rules, key=lambda r: (r.place, r.property, sorted(map(sorted, r.stored)))))
        self._forbidden: tuple[tuple[str, str], ...] = tuple(sorted(forbidden))
        self.skipped: tuple[str, ...] = tuple(sorted(skipped))
        self._places: dict[str, tuple[Placement, ...]] = {}

    @staticmethod
    def of(ontology: Ontology) -> StorageRules:
        """The rules of ``ontology``, read once and shared (ontologies are immutable).

        >>> from kb_expect.ontology.hierarchy import default_ontology
        >>> StorageRules.of(default_ontology()) is StorageRules.of(default_ontology())
        True
        """
        return _cached_rules(ontology)

    def places(self) -> list[str]:
        """Every class some rule names as a storage place, sorted.

        >>> from kb_expect.ontology.hierarchy import default_ontology
        >>> StorageRules.of(default_ontology()).places()
        ['Cupboard', 'Dishwasher', 'Drawer', 'Freezer', 'Pantry', 'Refrigerator', 'Shelf']
        """
        return sorted({r.place for r in self.rules})

    def places_of(self, cls: str) -> tuple[Placement, ...]:
        """The storage places of ``cls``, sorted by place, each with its shortest
        justification (ties: the alphabetically first chain). Empty for an unknown class
        or one no rule covers.

        >>> from kb_expect.ontology.hierarchy import default_ontology
        >>> rules = StorageRules.of(default_ontology())
        >>> [p.place for p in rules.places_of("Cup")]
        ['Cupboard', 'Dishwasher', 'Drawer']
        >>> rules.places_of("Cup")[0].because()
        'Cup ⊑ Dishware and a Cupboard is a storage place for Dishware'
        >>> rules.places_of("Table")
        ()
        """
        hit = self._places.get(cls)
        if hit is None:
            hit = self._compute(cls)
            self._places[cls] = hit
        return hit

    def forbidden_for(self, cls: str) -> tuple[Forbidden, ...]:
        """The placement rules that apply to ``cls``: where it is never placed.

        >>> from kb_expect.ontology.hierarchy import default_ontology
        >>> rule = StorageRules.of(default_ontology()).forbidden_for("Milk")[0]
        >>> print(rule.reason("milk_1"))  # doctest: +NORMALIZE_WHITESPACE
        milk_1 should not be on a Floor because Milk ⊑ DairyProduct ⊑ Food ⊑ KitchenItem
        and a KitchenItem is never placed on a Floor
        """
        onto = self.ontology
        best: dict[str, tuple[str, ...]] = {}
        for owner, place in self._forbidden:
            chain = onto.chain(cls, owner)
            if chain is not None and (place not in best or _shorter(chain, best[place])):
                best[place] = tuple(chain)
        return tuple(Forbidden(cls, place, chain) for place, chain in sorted(best.items()))

    def __repr__(self) -> str:
        return f"StorageRules({len(self.rules)} rules over {self.ontology!r})"

    # -- reasoning ----------------------------------------------------------------------
    def _compute(self, cls: str) -> tuple[Placement, ...]:
        onto = self.ontology
        if not onto.known(cls):
            return ()
        best: dict[str, Placement] = {}
        for rule in self.rules:
            for alt in sorted(rule.stored, key=sorted):
                chains = [onto.chain(cls, c) for c in sorted(alt)]
                if any(chain is None for chain in chains):
                    continue
                found = Placement(cls, rule.place, tuple(tuple(c) for c in chains if c), rule)
                old = best.get(rule.place)
                if old is None or _key(found) < _key(old):
                    best[rule.place] = found
        return tuple(best[p] for p in sorted(best))


def _key(p: Placement) -> tuple[int, list[tuple[str, ...]], str]:
    return (sum(len(c) for c in p.chains), sorted(p.chains), p.rule.property)


def _shorter(a: Sequence[str], b: Sequence[str]) -> bool:
    return (len(a), list(a)) < (len(b), list(b))


@functools.lru_cache(maxsize=8)
def _cached_rules(ontology: Ontology) -> StorageRules:
    return StorageRules(ontology)


# ---------------------------------------------------------------------------------------
# reading the restrictions
# ---------------------------------------------------------------------------------------


def _read(graph: Any) -> tuple[set[Rule], set[tuple[str, str]], set[str]]:
    """The storage rules, the placement rules ``(class, place)`` and what was skipped."""
    from rdflib import OWL, RDFS, BNode, URIRef

    spf, sap, placed = URIRef(STORAGE_PLACE_FOR), URIRef(STORED_AT_PLACE), URIRef(PLACED_ON)
    rules: set[Rule] = set()
    forbidden: set[tuple[str, str]] = set()
    skipped: set[str] = set()

    def owners(node: Any) -> Iterator[str]:
        """The named classes that are subclasses of (or equal to) ``node``, directly or
        with ``node`` as a conjunct of an intersection they are below."""
        for prop in (RDFS.subClassOf, OWL.equivalentClass):
            for s in graph.subjects(prop, node):
                if isinstance(s, URIRef):
                    yield local_name(str(s))
        for lst in _lists_containing(graph, node):
            for expr in graph.subjects(OWL.intersectionOf, lst):
                yield from owners(expr)

    for prop, kind in ((spf, "StoragePlaceFor"), (sap, "storedAtPlace")):
        for restriction in sorted(graph.subjects(OWL.onProperty, prop), key=str):
            filler = graph.value(restriction, OWL.someValuesFrom)
            named = list(owners(restriction))
            if filler is None or not named:
                continue
            expr = _dnf(graph, filler)
            if expr is None:
                skipped.add(f"{', '.join(sorted(named))}: {kind} a class expression that is "
                            f"not built of named classes with unionOf/intersectionOf")
                continue
            for owner in named:
                if kind == "StoragePlaceFor":
                    rules.add(Rule(owner, expr, kind))
                else:  # C ⊑ ∃storedAtPlace.(P1 ⊔ P2): each place stores C
                    for alt in expr:
                        if len(alt) == 1:
                            rules.add(Rule(next(iter(alt)), frozenset({frozenset({owner})}),
                                           kind))
                        else:
                            skipped.add(f"{owner}: storedAtPlace an intersection of places")
    for restriction in graph.subjects(OWL.onProperty, placed):
        filler = graph.value(restriction, OWL.someValuesFrom)
        if not isinstance(filler, URIRef):
            continue
        for complement in graph.subjects(OWL.complementOf, restriction):
            if isinstance(complement, BNode):
                for owner in owners(complement):
                    forbidden.add((owner, local_name(str(filler))))
    return rules, forbidden, skipped


def _lists_containing(graph: Any, node: Any) -> Iterator[Any]:
    """The heads of the RDF lists that have ``node`` as a member."""
    from rdflib import RDF

    for cell in graph.subjects(RDF.first, node):
        head, seen = cell, {cell}
        while True:
            prev = next(iter(graph.subjects(RDF.rest, head)), None)
            if prev is None or prev in seen:
                break
            seen.add(prev)
            head = prev
        yield head


def _dnf(graph: Any, node: Any, depth: int = 0) -> Filler | None:
    """``node`` as a :data:`Filler`, or ``None`` when it is not made of named classes."""
    from rdflib import OWL, URIRef
    from rdflib.collection import Collection

    if isinstance(node, URIRef):
        return frozenset({frozenset({local_name(str(node))})})
    if depth > 8:
        return None
    union = graph.value(node, OWL.unionOf)
    inter = graph.value(node, OWL.intersectionOf)
    if union is not None:
        out: set[frozenset[str]] = set()
        for member in _members(Collection, graph, union):
            sub = _dnf(graph, member, depth + 1)
            if sub is None:
                return None
            out.update(sub)
        return frozenset(out) or None
    if inter is not None:
        product: set[frozenset[str]] = {frozenset()}
        for member in _members(Collection, graph, inter):
            sub = _dnf(graph, member, depth + 1)
            if sub is None:
                return None
            product = {a | b for a in product for b in sub}
        return frozenset(product) if product != {frozenset()} else None
    return None


def _members(collection: Any, graph: Any, head: Any) -> Iterable[Any]:
    try:
        return list(collection(graph, head))
    except Exception:  # noqa: BLE001 - a malformed list is simply not a class expression
        return []
