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
    :class:`kb_expect.scene.graph.SceneTolerances`). This is the *anchored* reading of "not
    moving": once violated it stays so until someone near puts the object somewhere.
``not_moving(X)``
    The paper's *transient* reading: movable bodies (mass > 0, furniture such as a movable
    table included) are expected not to move *between two detections*: violated when X's
    pose at its latest detection differs from its pose at its previous detection by more
    than the scene's movement tolerances (2 cm / 5°), whoever was near; it holds again at
    the next detection that finds X where it was. X's pose in the world file counts as its
    first detection, and an X not seen keeps its last verdict (it goes stale as every rule
    here does). The source keeps each body's latest detected pose itself (in
    :meth:`GeometrySource.observe`, after every event), so one source instance serves one
    monitor.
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
from kb_expect.scene.transforms import Pose

__all__ = ["GeometrySource", "GeometryConfig", "Detection"]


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
        self._detections: dict[str, Detection] = {}
        """Each movable body's latest two detections (what ``not_moving`` compares)."""
        self._revision = -1
        """The scene revision :meth:`observe` last looked at."""

    category_of = by_rule  # <source>/<rule> in the tree

    def setup(self, scene: SceneView) -> None:
        """Take every movable body's pose now (the world file's) as its first detection."""
        t = scene.time
        for e in scene.entities():
            if e.id != FLOOR_ID and not e.fixed:
                self._detections[e.id] = Detection(e.pose, t)
        self._revision = scene.revision

    def observe(self, scene: SceneView, t: float) -> bool:
        """Record each movable body detected by the event just applied (its ``seen:ID``
        change: a pose in the frame, or its id in ``seen``) for ``not_moving``. Only the
        event's own changes are read, so this costs the event's size, not the scene's."""
        changes = scene.changes_since(self._revision)
        self._revision = scene.revision
        if not changes:
            return False
        detections = self._detections
        if "structure" in changes:  # added bodies start where they were added; removed go
            present = {e.id: e for e in scene.entities() if e.id != FLOOR_ID and not e.fixed}
            for id in [i for i in detections if i not in present]:
                del detections[id]
            for id, e in present.items():
                if id not in detections:
                    detections[id] = Detection(e.pose, t)
        for key in changes:
            if key[:5] != "seen:":
                continue
            id = key[5:]
            if id not in scene or scene.kind(id) != "entity":
                detections.pop(id, None)
                continue
            e = scene.entity(id)
            if e.fixed:
                continue
            last = detections.get(id)
            detections[id] = Detection(e.pose, t) if last is None else last.then(
                e.pose, t)
        return False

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
                yield fact("not_moving", f"{e.id} has not moved since its last detection",
                           _not_moving(e.id, self._detections), reads=[f"pose:{e.id}"])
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


@dataclass(frozen=True, slots=True)
class Detection:
    """A body's latest detection and how far it had moved since the one before.

    >>> import numpy as np
    >>> first = Detection(Pose(np.array([0.0, 0.0, 0.8])), 0.0)
    >>> later = first.then(Pose(np.array([0.1, 0.0, 0.8])), 2.0)
    >>> later.t, later.previous_t, round(later.distance, 3)
    (2.0, 0.0, 0.1)
    """

    pose: Pose
    """Its pose at the latest detection."""
    t: float
    """When that was (s)."""
    previous_t: float | None = None
    """When the detection before it was, ``None`` for a first detection."""
    distance: float = 0.0
    """Metres between the two detected poses."""
    angle: float = 0.0
    """Radians between the two detected poses."""

    def then(self, pose: Pose, t: float) -> Detection:
        """The next detection: ``pose`` at ``t``, compared with this one's pose."""
        d, a = self.pose.distance(pose)
        return Detection(pose, t, self.t, d, a)


def _not_moving(id: str, detections: Mapping[str, Detection]) -> Any:
    def holds(scene: SceneView, t: float) -> tuple[bool, str]:
        last = detections.get(id)
        if last is None or last.previous_t is None:
            return True, f"detected once (t = {last.t:g} s)" if last is not None else \
                "not detected yet"
        tol = scene.tolerances
        between = f"between its detections at t = {last.previous_t:g} s and {last.t:g} s"
        if last.distance <= tol.moved_distance and last.angle <= tol.moved_angle:
            return True, f"still {between} ({last.distance:.3f} m)"
        return False, (f"moved {last.distance:.3f} m and turned "
                       f"{math.degrees(last.angle):.1f}° {between}")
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
