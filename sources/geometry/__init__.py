"""The ``geometry`` knowledge source: placement rules read off the scene graph and ontology.

Rules (each expectation's evidence says what was measured):

``not_on_floor(X)``
    Kitchen items (ontology: ``KitchenItem``) are not expected on the floor: violated when
    X's lowest point is within ``floor_gap`` (2 cm) of z = 0.
``fixed_in_place(X)``
    Fixed bodies (mass 0) are not expected to move: violated when X's pose differs from its
    pose in the world file by more than ``fixed_distance`` (2 cm) or ``fixed_angle`` (5°).
``unmoved_unattended(X)``
    Movable objects are not expected to move while no person is near: violated when X has
    moved (beyond the scene's movement tolerances, 2 cm / 5°) away from where it was last
    put while a person was within ``near_distance`` (1.0 m, see
    :class:`kb_expect.scene.graph.SceneTolerances`).
``in_region(X)``
    An object is expected in the region the context places it in (``context:
    expected_regions: {X: region_id}``), else the smallest region its world-file pose lies
    in.
``door_state(D)``
    Doors have the state the context expects: ``context: door_states: {D: {locked: true}}``,
    else the phase rule (``phase: night`` → closed and locked).
``person_allowed(P)``
    People are expected only in the regions the context allows: ``context:
    allowed_regions: [ids or types]``, else the phase rule (``phase: night`` → Bedroom or
    Outside). A person in no region is Outside.

Expectations about entities go stale (unknown) once the entity was last seen more than
``max_age`` (60 s) ago; they are revalidated at that moment, and again when it is seen.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from kb_expect.expectations.expectation import Expectation, SceneView
from kb_expect.expectations.hooks import OnChange
from kb_expect.expectations.observed import ObservedFact
from kb_expect.plugins.source import KnowledgeSource, Reads, by_rule
from kb_expect.scene.graph import FLOOR_ID

__all__ = ["GeometrySource", "GeometryConfig"]


@dataclass(frozen=True)
class GeometryConfig:
    """The thresholds and phase rules of the geometry source (see the module docstring)."""

    floor_gap: float = 0.02
    fixed_distance: float = 0.02
    fixed_angle: float = math.radians(5.0)
    max_age: float | None = 60.0
    door_rules: Mapping[str, Mapping[str, Any]] = field(
        default_factory=lambda: {"night": {"open": False, "locked": True}})
    allowed_by_phase: Mapping[str, Sequence[str]] = field(
        default_factory=lambda: {"night": ("Bedroom", "Outside")})


class GeometrySource(KnowledgeSource):
    """Placement rules from the scene graph and the ontology (see the module docstring)."""

    name: ClassVar[str] = "geometry"
    description: ClassVar[str] = ("kitchen items off the floor, furniture in place, nothing "
                                  "moving unattended, objects, doors and people where expected")
    reads: ClassVar[Reads] = Reads(entity_types=frozenset({"*"}), agents=True,
                                   context=frozenset({"phase", "expected_regions",
                                                      "door_states", "allowed_regions"}))

    def __init__(self, config: GeometryConfig | None = None) -> None:
        self.config = config or GeometryConfig()

    category_of = by_rule  # <source>/<rule> in the tree

    def generate(self, scene: SceneView) -> Iterator[Expectation]:
        cfg = self.config
        ctx = scene.context
        phase = ctx.get("phase")
        expected_regions = ctx.get("expected_regions") or {}
        for e in scene.entities():
            if e.id == FLOOR_ID:
                continue
            fact = _fact_maker(self.name, e.id, cfg.max_age)
            if scene.is_a(e.type, "KitchenItem"):
                yield fact("not_on_floor", f"{e.id} is not on the floor", _not_on_floor(
                    e.id, cfg.floor_gap), reads=[f"pose:{e.id}"])
            if e.fixed:
                yield fact("fixed_in_place", f"{e.id} has not moved", _fixed_in_place(
                    e.id, cfg.fixed_distance, cfg.fixed_angle), reads=[f"pose:{e.id}"])
            else:
                yield fact("unmoved_unattended", f"{e.id} does not move while nobody is near",
                           _unattended(e.id), reads=[f"pose:{e.id}"])
            region = expected_regions.get(e.id) if isinstance(expected_regions, Mapping) \
                else None
            if region is None and e.reference is not None:
                at = scene.regions_at(e.reference.position)
                region = at[0] if at else None
            if region is not None and region in scene and scene.kind(region) == "region":
                yield fact("in_region", f"{e.id} is in {region}", _in_region(e.id, region),
                           reads=[f"pose:{e.id}"], subjects=(e.id, region))
            if scene.is_a(e.type, "Door"):
                wanted = (ctx.get("door_states") or {}).get(e.id) \
                    or cfg.door_rules.get(str(phase))
                if wanted:
                    state = ", ".join(f"{k}={v}" for k, v in sorted(wanted.items()))
                    yield fact("door_state", f"{e.id} is {state}",
                               _door_state(e.id, dict(wanted)), reads=[f"state:{e.id}"])
        allowed = ctx.get("allowed_regions") or cfg.allowed_by_phase.get(str(phase))
        if allowed:
            for a in scene.agents():
                if scene.is_a(a.type, "Person"):
                    yield ObservedFact(
                        f"{self.name}:person_allowed({a.id})",
                        f"{a.id} is only in {' or '.join(allowed)}", subjects=(a.id,),
                        holds=_person_allowed(a.id, tuple(allowed)),
                        reads=[f"agent:{a.id}"], hooks=(OnChange(),))


def _fact_maker(source: str, id: str, max_age: float | None) -> Any:
    def make(rule: str, statement: str, holds: Any, *, reads: Iterable[str],
             subjects: Sequence[str] | None = None) -> ObservedFact:
        return ObservedFact(f"{source}:{rule}({id})", statement, max_age=max_age,
                            subjects=subjects or (id,), holds=holds,
                            reads=[*reads, f"seen:{id}"], hooks=(OnChange(),))
    return make


def _not_on_floor(id: str, gap: float) -> Any:
    tail = f" m (floor within {gap:g} m)"  # formatted once

    def holds(scene: SceneView, t: float) -> tuple[bool, str]:
        z = scene.entity(id).bottom()
        return z > gap, f"lowest point at z = {z:.3f}{tail}"
    return holds


def _fixed_in_place(id: str, max_d: float, max_a: float) -> Any:
    def holds(scene: SceneView, t: float) -> tuple[bool, str]:
        e = scene.entity(id)
        d, a = e.reference.distance(e.pose)
        return d <= max_d and a <= max_a, \
            f"moved {d:.3f} m and turned {math.degrees(a):.1f}° from its place in the map"
    return holds


def _unattended(id: str) -> Any:
    def holds(scene: SceneView, t: float) -> tuple[bool, str]:
        e = scene.entity(id)
        tol = scene.tolerances
        d, a = e.offset_from_anchor()
        if d <= tol.moved_distance and a <= tol.moved_angle:
            return True, f"{d:.3f} m from where it was last put"
        when = e.moved_unattended_at
        since = f" since t = {when:g} s" if when is not None else ""
        return False, (f"moved {d:.3f} m and turned {math.degrees(a):.1f}° from where it was "
                       f"last put{since}, with no person within {tol.near_distance:g} m")
    return holds


def _in_region(id: str, region: str) -> Any:
    def holds(scene: SceneView, t: float) -> tuple[bool, str]:
        inside = scene.regions_of(id)
        return region in inside, f"{id} is in {', '.join(inside) or 'no region'}"
    return holds


def _door_state(id: str, wanted: dict[str, Any]) -> Any:
    def holds(scene: SceneView, t: float) -> tuple[bool, str]:
        state = scene.entity(id).state
        wrong = [f"{k}={state.get(k)!r} (expected {v!r})" for k, v in sorted(wanted.items())
                 if state.get(k) != v]
        return not wrong, "; ".join(wrong) if wrong else f"state {dict(sorted(state.items()))}"
    return holds


def _person_allowed(id: str, allowed: tuple[str, ...]) -> Any:
    def holds(scene: SceneView, t: float) -> tuple[bool, str]:
        inside = scene.regions_of(id)
        types = [scene.region(r).type for r in inside] or ["Outside"]
        ok = any(r in allowed for r in inside) or any(
            scene.is_a(ty, cls) for ty in types for cls in allowed)
        where = ", ".join(inside) if inside else "no region (outside)"
        return ok, f"{id} is in {where}"
    return holds
