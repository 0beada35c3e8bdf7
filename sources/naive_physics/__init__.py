"""The ``naive_physics`` knowledge source: fast, every-update checks that the scene obeys
naive physics, from python-fcl contacts and support polygons (extra ``physics``). It is the
fast filter; the ``projection`` source (physics rollouts) is the accurate one.

Rules, one expectation of each per movable body X (mass > 0, with a shape); fixed bodies
(mass 0) need no support and get none. Each expectation's evidence says what was measured.

``supported(X)`` (graded)
    The centre of mass of X's *load* (X together with what it carries, recursively, see
    :meth:`~kb_expect.sources.naive_physics.analysis.Analysis.load`; for a body carrying
    nothing, its own centre of mass), projected on the ground plane, lies inside X's support
    polygon: the convex hull of the support points its carriers give (see
    :mod:`~kb_expect.sources.naive_physics.analysis`). Normality 1 when it lies at least the
    *full margin* inside, falling linearly to 0 at the edge, 0 beyond; 0 when nothing
    carries X. The full margin is ``com_margin`` (1 cm), or half the polygon's own depth
    (the margin of its centroid) when that is less, so a thin knife lying flat is fully
    supported. Counting the load lets a counterweight hold an overhanging plank down.
``not_floating(X)`` (logical)
    X is within ``contact_tolerance`` (5 mm) of some body or the floor.
``no_interpenetration(X)`` (logical)
    X sinks into no body, the floor included, deeper than ``penetration_tolerance`` (1 cm):
    fcl's penetration depth; for the floor, how far X's lowest point lies below z = 0. One
    per body, not per pair (pairs come and go with every move): the deepest partner is
    named in the evidence, and a pair shows in both bodies' expectations.
``stack_stable(X)`` (graded)
    The stack under X is statically plausible: every movable body beneath X, recursively
    (its carriers from below, theirs, ...), bears its load inside its own support polygon;
    the worst of them graded as ``supported``. Met (1) when X stands on fixed bodies or the
    floor only. With ``supported`` this is the issue's stack rule: each body is supported by
    the ones beneath with the combined centre of mass of everything above inside each
    support polygon; a failure shows as ``supported`` of the body where the load leaves its
    footing and ``stack_stable`` of every body above it.

Relations, for every source, through ``scene.related(relation, id)`` once the provider is
attached (the monitor does it); each a sorted tuple of ids, empty for a body without shape:

``in_contact``
    The bodies (the floor included) within ``contact_tolerance`` of it.
``supported_by``
    Its carriers: the bodies that carry it from below (the floor included) and, for a
    movable body, the fixed bodies it leans on from the side (a wall, a cupboard; not a
    shelf board it touches from underneath).
``resting_on``
    Its carriers from below, when the centre of mass of its load lies inside its support
    polygon (margin above 0); else none. :meth:`kb_expect.scene.graph.SceneGraph.on` answers with
    this relation once the provider is attached.

Ids: ``naive_physics:<rule>(<id>)``; tree paths ``naive_physics/<rule>``. Expectations are
regenerated only when bodies come or go (``structure``). Each is revalidated when the
contact model says its inputs changed (:class:`.rules.StampTrigger`, asked once per
validation for every body): for
``not_floating`` and ``no_interpenetration``, the body's contacts (it, or a partner it had
or now has, moved); for ``supported``, also anything it carries; for ``stack_stable``,
anything in the stack beneath it. A body's neighbours change as things move, so this is
asked of the model at every validation rather than listed as fixed ``reads`` keys (which
would miss a table slid under a floating cup).

The floor (``floor``) is the half-space z ≤ 0: in the broadphase it is a box of half-width
``floor_extent`` (1 km) whose top face is z = 0, and contacts with it are measured exactly
from the body's hull points (a cylinder's is its circumscribed 16-gon prism, within 2 % of
the radius; a sphere's its bounding box, so a ball stands on a square of its diameter).

Limits: support is static (no friction, no tipping dynamics); a movable body leaning on
another *movable* body from the side gets no support from it; a body resting on several
carriers shares its load by the lever rule, one of many statically possible splits.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar

from kb_expect.errors import NotFoundError
from kb_expect.expectations.expectation import Expectation, SceneView
from kb_expect.plugins.source import KnowledgeSource, Reads, by_rule
from kb_expect.scene.graph import FLOOR_ID, SceneGraph, SceneKey
from kb_expect.scene.relations import RelationProvider

from .analysis import Analysis, key_of
from .rules import RULES, make

__all__ = ["NaivePhysicsSource", "NaivePhysicsConfig", "ContactRelations", "RELATIONS"]

RELATIONS = frozenset({"supported_by", "in_contact", "resting_on"})


@dataclass(frozen=True)
class NaivePhysicsConfig:
    """The thresholds of the naive-physics source (see the module docstring).

    Attributes
    ----------
    contact_tolerance:
        Bodies at most this far apart (m) are in contact (5 mm: perception noise).
    support_band:
        Hull points within this height (m) of a contact form its support face (5 mm).
    penetration_tolerance:
        Deeper penetrations (m) violate ``no_interpenetration`` (1 cm).
    com_margin:
        A centre of mass this far (m) inside its support polygon is fully supported (1 cm;
        less for a thin polygon, see the module docstring).
    height_eps:
        A centre of mass must lie this far (m) above or below a contact to count as above or
        below it (0.1 mm).
    max_contacts:
        Contact points asked of fcl per pair of parts.
    floor_extent:
        Half-width (m) of the floor's box in the broadphase.
    query_gap:
        Two bodies whose bounds lie further apart than this (m) on some axis cannot
        collide, so fcl's collision query is skipped for them and only their gap is
        measured (1e-5: far above fcl's own solver tolerances, 1e-6 and less, and far
        below ``contact_tolerance``). A speed setting: any value above fcl's tolerances
        gives the same answers.
    """

    contact_tolerance: float = 0.005
    support_band: float = 0.005
    penetration_tolerance: float = 0.01
    com_margin: float = 0.01
    height_eps: float = 1e-4
    max_contacts: int = 16
    floor_extent: float = 1000.0
    query_gap: float = 1e-5


class NaivePhysicsSource(KnowledgeSource):
    """Support, contact and penetration rules from python-fcl (see the module docstring)."""

    name: ClassVar[str] = "naive_physics"
    description: ClassVar[str] = ("objects supported, not floating, not interpenetrating, "
                                  "stacks statically plausible (python-fcl)")
    reads: ClassVar[Reads] = Reads(entity_types=frozenset({"*"}), relations=RELATIONS)
    requires: ClassVar[tuple[tuple[str, str], ...]] = (("fcl", "physics"),
                                                       ("trimesh", "physics"))

    def __init__(self, config: NaivePhysicsConfig | None = None) -> None:
        self.config = config or NaivePhysicsConfig()
        self._analyses: weakref.WeakKeyDictionary[SceneKey, Analysis] = \
            weakref.WeakKeyDictionary()
        """One analysis per scene, under the scene's identity (the graph's and its views'
        :class:`~kb_expect.scene.graph.SceneKey`): it goes when the scene goes."""
        self._made: weakref.WeakKeyDictionary[SceneKey, dict[str, tuple[Expectation, ...]]] \
            = weakref.WeakKeyDictionary()

    def analysis(self, scene: SceneGraph | SceneView) -> Analysis:
        """The analysis of ``scene`` (the graph or a view of it), made on first use and
        brought up to date."""
        key = key_of(scene)
        found = self._analyses.get(key)
        if found is None:
            found = self._analyses[key] = Analysis(scene, self.config)
        found.sync(scene)
        return found

    def setup(self, scene: SceneView) -> None:
        """Build the contact model of the scene the monitor watches, before the first
        :meth:`generate` (which then finds it made, as the relations do)."""
        self.analysis(scene)

    category_of = by_rule  # <source>/<rule> in the tree

    def generate(self, scene: SceneView) -> Iterator[Expectation]:
        """One expectation of each rule per movable body, sorted by body. A body's
        expectations are made once per scene and handed out again while it stays movable,
        so regenerating after a body came or went costs little more than the new ones."""
        analysis = self.analysis(scene)
        bodies = analysis.model.bodies
        made = self._made.setdefault(key_of(scene), {})
        movable = sorted(id for id, b in bodies.items() if id != FLOOR_ID and not b.fixed)
        for id in [i for i in made if i not in bodies or bodies[i].fixed]:
            del made[id]
        for id in movable:
            mine = made.get(id)
            if mine is None:
                mine = made[id] = tuple(make(rule, self.name, id, analysis) for rule in RULES)
            yield from mine

    def relation_provider(self) -> ContactRelations:
        return ContactRelations(self)


class ContactRelations(RelationProvider):
    """``supported_by``, ``in_contact`` and ``resting_on`` from a source's analysis (see the
    package docstring for what each means)."""

    names: ClassVar[frozenset[str]] = RELATIONS

    def __init__(self, source: NaivePhysicsSource) -> None:
        self.source = source

    def related(self, scene: SceneGraph, relation: str, id: str) -> tuple[str, ...]:
        if relation not in RELATIONS:
            raise NotFoundError(f"naive_physics does not provide the relation {relation!r}")
        scene.entity(id)  # an unknown id, or not an entity: NotFoundError
        analysis = self.source.analysis(scene)
        if id not in analysis.model.bodies:
            return ()
        if relation == "in_contact":
            return tuple(analysis.partners(id))
        if id == FLOOR_ID:
            return ()
        support = analysis.support(id)
        if relation == "supported_by":
            return support.carriers
        return support.from_below if analysis.load_grade(id)[1] > 0 else ()
