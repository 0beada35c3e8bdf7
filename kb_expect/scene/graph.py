"""The shared scene graph: regions, entities and agents, with derived relations.

The graph (networkx underneath) holds one node per region, entity and agent, with its
type, pose, shape, mass, state, and when it was last seen. Derived relations (``in_region``,
``near``, ``on``) are computed lazily, cached against the graph's revision, and handed out
read-only. Every change bumps the revision and is logged by *key*:

================= ==============================================
key               what changed
================= ==============================================
``pose:ID``       an entity's pose
``state:ID``      an entity's state facts
``agent:ID``      an agent's position
``navigation:ID`` a robot's navigation started, was replanned or ended
``context:K``     the context key K
``structure``     something was added or removed
``type:T``        an entity or agent of ontology class T was added or removed
``agents``        an agent was added or removed
``seen:ID``       an entity was observed again (no pose change)
================= ==============================================

so a source regenerates, and an expectation revalidates, only when what it reads changed
(:meth:`SceneGraph.changes_since`). Knowledge sources get a :class:`SceneView`, which has
the reading methods only. The graph and all its views share one :class:`SceneKey`, the
scene's identity, which sources key what they work out about a scene on.
"""

from __future__ import annotations

import bisect
import math
import weakref
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

import networkx as nx
import numpy as np

from kb_expect.base.records import slot_setters
from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.errors import InputError, KbExpectError, NotFoundError
from kb_expect.scene.relations import PLACEHOLDER_RELATIONS, RelationProvider
from kb_expect.scene.shapes import Shape, aabb, local_bounds
from kb_expect.scene.transforms import IDENTITY_QUATERNION, Array, Pose, yaw_quaternion

__all__ = ["Region", "Entity", "Agent", "Navigation", "SceneGraph", "SceneView", "SceneKey",
           "SceneTolerances", "FLOOR_ID"]

FLOOR_ID = "floor"


@dataclass(frozen=True, slots=True)
class SceneTolerances:
    """Thresholds of the scene's own derived data (documented here, used everywhere).

    Attributes
    ----------
    moved_distance, moved_angle:
        A pose change beyond 2 cm or 5° counts as a movement.
    near_distance:
        An agent within 1.0 m (horizontal distance from its ground point to the body's
        bounds) is *near* a body.
    on_gap:
        A body is *on* another when its lowest point is within 2 cm of the other's top and
        their footprints overlap.
    floor_gap:
        A body whose lowest point is within 2 cm of z = 0 rests on the floor.
    """

    moved_distance: float = 0.02
    moved_angle: float = math.radians(5.0)
    near_distance: float = 1.0
    on_gap: float = 0.02
    floor_gap: float = 0.02


@dataclass(frozen=True, slots=True)
class Region:
    """A non-physical volume (a room, a storage space): a box with an optional yaw."""

    id: str
    type: str
    center: Array
    size: Array
    yaw: float = 0.0

    def contains(self, point: Array) -> bool:
        """True when ``point`` lies inside the box (boundary included)."""
        px, py, pz = (float(v) for v in point)
        cx, cy, cz = self.center.tolist()
        sx, sy, sz = self.size.tolist()
        dx, dy, dz = px - cx, py - cy, pz - cz
        if self.yaw:
            c, s = math.cos(-self.yaw), math.sin(-self.yaw)
            dx, dy = c * dx - s * dy, s * dx + c * dy
        eps = DEFAULT_TOLERANCES.region_slack
        return abs(dx) <= sx / 2 + eps and abs(dy) <= sy / 2 + eps and abs(dz) <= sz / 2 + eps

    @property
    def volume(self) -> float:
        """The box's volume in m³."""
        x, y, z = self.size.tolist()
        return x * y * z

    def pose(self) -> Pose:
        """The box centre with its yaw."""
        return Pose(self.center, yaw_quaternion(self.yaw))


@dataclass(frozen=True, slots=True, eq=False)
class Entity:
    """A physical body.

    ``reference`` is its pose as the world file gives it (the map); ``anchor`` its pose when
    it last moved with a person near (or the reference); ``last_seen`` the time of its last
    observation.
    """

    id: str
    type: str
    pose: Pose
    shape: Shape | None
    mass: float
    friction: float | None = None
    state: Mapping[str, Any] = field(default_factory=dict)
    last_seen: float = 0.0
    reference: Pose | None = None
    anchor: Pose | None = None
    moved_unattended_at: float | None = None
    # Derived values, computed at most once per record (a record is immutable; every
    # observation makes a new one): not fields of the constructor, never copied by replace().
    _aabb: tuple[Array, Array] | None = field(default=None, init=False, repr=False)
    _regions: tuple[int, tuple[str, ...]] | None = field(default=None, init=False, repr=False)
    _offset: tuple[float, float] | None = field(default=None, init=False, repr=False)

    @property
    def fixed(self) -> bool:
        """True for mass 0: fixed to the world, needing no support."""
        return self.mass == 0

    def bounds(self) -> tuple[Array, Array]:
        """World axis-aligned bounds (read-only arrays); a shapeless body is a point.
        Computed once per record."""
        box = self._aabb
        if box is None:
            if self.shape is None:
                box = (self.pose.position, self.pose.position)
            else:
                lo, hi = aabb(self.shape, self.pose)
                lo.setflags(write=False)  # shared: read-only (cheaper than the flags object)
                hi.setflags(write=False)
                box = (lo, hi)
            _set_aabb(self, box)
        return box

    def bottom(self) -> float:
        """The body's lowest z (the lower z of :meth:`bounds`), found without making the
        bounds when the body is not rotated."""
        box = self._aabb
        if box is not None:
            return float(box[0][2])
        pose = self.pose
        if self.shape is None:
            return float(pose.position[2])
        if pose.orientation is IDENTITY_QUATERNION:
            return float(local_bounds(self.shape)[0][2]) + float(pose.position[2])
        return float(self.bounds()[0][2])

    def offset_from_anchor(self) -> tuple[float, float]:
        """(metres, radians) from the anchor (where it was last put) to the pose; the scene
        measures it when it records the observation."""
        offset = self._offset
        if offset is None:
            anchor = self.anchor if self.anchor is not None else self.pose
            offset = anchor.distance(self.pose)
            _set_offset(self, offset)
        return offset

    def observed(self, pose: Pose, t: float, anchor: Pose | None,
                 moved_unattended_at: float | None,
                 offset: tuple[float, float] | None = None) -> Entity:
        """A copy seen at ``pose`` at time ``t``: ``Entity(self.id, ..., t, self.reference,
        anchor, moved_unattended_at)``, made on the hot path of perception without the
        frozen dataclass's ``__init__`` (one ``object.__setattr__`` per field); ``offset``
        is its :meth:`offset_from_anchor` if the caller measured it."""
        e = _new(Entity)
        _set_id(e, self.id)
        _set_type(e, self.type)
        _set_pose(e, pose)
        _set_shape(e, self.shape)
        _set_mass(e, self.mass)
        _set_friction(e, self.friction)
        _set_state(e, self.state)
        _set_last_seen(e, t)
        _set_reference(e, self.reference)
        _set_anchor(e, anchor)
        _set_moved_unattended_at(e, moved_unattended_at)
        _set_aabb(e, None)
        _set_regions(e, None)
        _set_offset(e, offset)
        return e

    def seen_at(self, t: float) -> Entity:
        """A copy seen at time ``t`` where it was (``replace(self, last_seen=t)``, made as
        :meth:`observed` makes its copies); the pose is the same, so what was derived from
        it (bounds, regions, offset) carries over."""
        e = self.observed(self.pose, t, self.anchor, self.moved_unattended_at, self._offset)
        _set_aabb(e, self._aabb)
        _set_regions(e, self._regions)
        return e


_new = object.__new__
(_set_id, _set_type, _set_pose, _set_shape, _set_mass, _set_friction, _set_state,
 _set_last_seen, _set_reference, _set_anchor, _set_moved_unattended_at, _set_aabb,
 _set_regions, _set_offset) = slot_setters(Entity)


@dataclass(frozen=True, slots=True)
class Navigation:
    """A robot's navigation as it reported it (SPEC §3): toward ``goal`` along ``path``.

    Attributes
    ----------
    goal:
        A region id, or a point ``(x, y)`` in the world frame.
    path:
        The planned path, 2-D points in the world frame from the robot to the goal (at
        least one point).
    length:
        The path's length in metres: the sum of its segments (0 for a single point).
    started:
        When the navigation toward this goal started (kept when it is replanned).
    planned:
        When ``path`` was planned: ``started``, or the time of the latest replan.

    Examples
    --------
    >>> nav = Navigation.plan("wp_2", [(1.0, 2.0), (3.0, 2.0), (3.0, 5.0)], t=10.0)
    >>> nav.length, nav.started, nav.planned
    (5.0, 10.0, 10.0)
    >>> nav.replanned(Navigation.plan("wp_2", [(2.0, 2.0), (2.0, 5.0)], t=12.0)).started
    10.0
    """

    goal: str | tuple[float, float]
    path: tuple[tuple[float, float], ...]
    length: float
    started: float
    planned: float

    @classmethod
    def plan(cls, goal: str | tuple[float, float], path: Iterable[Iterable[float]],
             t: float) -> Navigation:
        """A navigation toward ``goal`` along ``path`` that starts (is planned) at ``t``."""
        points = tuple((float(x), float(y)) for x, y in path)
        length = math.fsum(math.hypot(bx - ax, by - ay)
                           for (ax, ay), (bx, by) in zip(points, points[1:]))
        return cls(goal, points, length, float(t), float(t))

    def replanned(self, new: Navigation) -> Navigation:
        """``new`` as a replan of this navigation: the same goal keeps this one's start
        (the time spent so far still counts); another goal is a new navigation."""
        if new.goal != self.goal:
            return new
        return replace(new, started=self.started)


@dataclass(frozen=True, slots=True)
class Agent:
    """A person or a robot; ``position`` is its ground point.

    ``speed`` is a robot's average navigation speed in m/s (``None``: not given, a source
    uses its default); ``navigation`` the robot's current navigation, ``None`` while it
    is not navigating (see :meth:`SceneGraph.set_navigation`).
    """

    id: str
    type: str
    position: Array
    orientation: Array | None = None
    last_seen: float = 0.0
    speed: float | None = None
    navigation: Navigation | None = None


class SceneGraph:
    """The scene: a networkx graph of regions, entities and agents, revisioned.

    Build it with :func:`kb_expect.io.world.load_world`, or add nodes directly. Every mutating
    method validates before it changes anything.
    """

    def __init__(self, name: str = "world", *, time: float = 0.0,
                 context: Mapping[str, Any] | None = None, ontology: Any = None,
                 tolerances: SceneTolerances | None = None, floor: bool = True) -> None:
        self.name = name
        self.graph: nx.DiGraph = nx.DiGraph()
        self.time = float(time)
        self.context: dict[str, Any] = dict(context or {})
        self.ontology = ontology
        self.tolerances = tolerances or SceneTolerances()
        self.revision = 0
        self._last_change: dict[str, int] = {}
        self._log_revs: list[int] = []   # the change log, in revision order
        self._log_keys: list[str] = []
        self._log_floor = 0              # revisions at or below this are no longer logged
        self._kinds: dict[str, dict[str, None]] = {"region": {}, "entity": {}, "agent": {}}
        self._attrs: dict[str, dict[str, Any]] = {}  # id -> the graph's own node attribute dict
        self._cache: dict[tuple[str, str], tuple[int, Any]] = {}
        self._boxes: tuple[int, tuple[tuple[Any, ...], ...]] | None = None  # _region_boxes
        self._providers: dict[str, RelationProvider] = {}
        self._observation_keys: dict[str, tuple[str, str]] = {}  # set_pose's change keys
        self.has_floor = floor
        self.meta: dict[str, Any] = {}
        """Where the world came from (file, mesh folders, type check), for the event reader."""
        self.key = SceneKey(self)
        """This scene's identity, the same for every view of it (:class:`SceneKey`)."""
        if floor:
            self._add_node(FLOOR_ID, "entity", Entity(
                FLOOR_ID, "Floor", Pose(np.zeros(3)), None, 0.0, reference=Pose(np.zeros(3))))

    # -- change log --------------------------------------------------------------------------
    _LOG_LIMIT = 200_000

    def _touch(self, *keys: str) -> None:
        self.revision += 1
        rev = self.revision
        for k in keys:
            self._last_change[k] = rev
            self._log_revs.append(rev)
            self._log_keys.append(k)
        if len(self._log_revs) > self._LOG_LIMIT:  # keep the log bounded
            half = len(self._log_revs) // 2
            self._log_floor = self._log_revs[half - 1]
            del self._log_revs[:half], self._log_keys[:half]

    def changes_since(self, revision: int) -> set[str]:
        """The keys that changed after ``revision`` (cost: the number of changes since)."""
        if revision >= self.revision:
            return set()
        if revision < self._log_floor:
            return {k for k, r in self._last_change.items() if r > revision}
        start = bisect.bisect_right(self._log_revs, revision)
        return set(self._log_keys[start:])

    # -- adding and removing -----------------------------------------------------------------
    def _add_node(self, id: str, kind: str, data: Any) -> None:
        self.graph.add_node(id, kind=kind, data=data)
        self._kinds[kind][id] = None
        self._attrs[id] = self.graph.nodes[id]

    def _check_new_id(self, id: str, field: str) -> None:
        if not isinstance(id, str) or not id:
            raise InputError(f"must be a non-empty string, got {id!r}", field=field)
        if id in self.graph:
            raise InputError(f"duplicate id {id!r}", field=field)

    def add_region(self, region: Region) -> None:
        """Add a region; ids are unique across regions, entities and agents."""
        self._check_new_id(region.id, "regions.id")
        self._add_node(region.id, "region", region)
        self._touch("structure", f"region:{region.id}")

    def add_entity(self, entity: Entity) -> None:
        """Add an entity (its reference and anchor default to its pose)."""
        self._check_new_id(entity.id, "entities.id")
        if entity.reference is None or entity.anchor is None:
            entity = replace(entity, reference=entity.reference or entity.pose,
                             anchor=entity.anchor or entity.pose)
        self._add_node(entity.id, "entity", entity)
        self._touch("structure", f"type:{entity.type}", f"pose:{entity.id}", f"state:{entity.id}")

    def add_agent(self, agent: Agent) -> None:
        """Add an agent."""
        self._check_new_id(agent.id, "agents.id")
        self._add_node(agent.id, "agent", agent)
        self._touch("structure", "agents", f"type:{agent.type}", f"agent:{agent.id}")

    def remove(self, id: str) -> None:
        """Remove an entity or agent (not the floor, not a region)."""
        kind = self.kind(id)
        if kind == "region" or id == FLOOR_ID:
            raise InputError(f"{id!r} cannot be removed", field="remove")
        type_ = self.node(id).type  # type: ignore[union-attr]
        self.graph.remove_node(id)
        del self._kinds[kind][id]
        del self._attrs[id]
        self._touch("structure", f"type:{type_}", f"removed:{id}",
                    *(("agents",) if kind == "agent" else ()))

    # -- reading -----------------------------------------------------------------------------
    def kind(self, id: str) -> str:
        """``region``, ``entity`` or ``agent``; NotFoundError for an unknown id."""
        try:
            return self._attrs[id]["kind"]  # type: ignore[no-any-return]
        except KeyError:
            raise NotFoundError(f"no region, entity or agent {id!r} in the scene") from None

    def __contains__(self, id: object) -> bool:
        return id in self._attrs

    def node(self, id: str) -> Region | Entity | Agent:
        """The record of a region, entity or agent."""
        try:
            return self._attrs[id]["data"]  # type: ignore[no-any-return]
        except KeyError:
            raise NotFoundError(f"no region, entity or agent {id!r} in the scene") from None

    def _typed(self, id: str, kind: str) -> Any:
        attrs = self._attrs.get(id)
        if attrs is None or attrs["kind"] != kind:
            raise NotFoundError(f"{id!r} is not an {kind}" if kind != "region" else
                                f"{id!r} is not a region")
        return attrs["data"]

    def entity(self, id: str) -> Entity:
        """The entity ``id``; NotFoundError if it is not an entity."""
        return self._typed(id, "entity")  # type: ignore[no-any-return]

    def agent(self, id: str) -> Agent:
        """The agent ``id``; NotFoundError if it is not an agent."""
        return self._typed(id, "agent")  # type: ignore[no-any-return]

    def region(self, id: str) -> Region:
        """The region ``id``; NotFoundError if it is not a region."""
        return self._typed(id, "region")  # type: ignore[no-any-return]

    def last_seen(self, id: str) -> float | None:
        """When an entity or agent was last seen; ``None`` for a region or an unknown id."""
        attrs = self._attrs.get(id)
        if attrs is None or attrs["kind"] == "region":
            return None
        return attrs["data"].last_seen  # type: ignore[no-any-return]

    def _of_kind(self, kind: str) -> Iterator[Any]:
        attrs = self._attrs
        for id in self._kinds[kind]:
            yield attrs[id]["data"]

    def entities(self) -> list[Entity]:
        """Every entity (the floor included), in the order added."""
        return list(self._of_kind("entity"))

    def regions(self) -> list[Region]:
        """Every region, in the order added."""
        return list(self._of_kind("region"))

    def agents(self) -> list[Agent]:
        """Every agent, in the order added."""
        return list(self._of_kind("agent"))

    def is_a(self, type: str, cls: str) -> bool:
        """Whether ontology class ``type`` is ``cls`` or below it (no ontology: equality)."""
        if self.ontology is None:
            return type == cls
        return bool(self.ontology.is_a(type, cls))

    def age(self, id: str) -> float:
        """Seconds since the entity or agent was last seen."""
        seen = self.last_seen(id)
        if seen is None:
            self.kind(id)  # unknown ids raise
            return 0.0
        return self.time - seen

    # -- changing ----------------------------------------------------------------------------
    def set_pose(self, id: str, pose: Pose, t: float) -> None:
        """Observe an entity at ``pose`` at time ``t``.

        The entity's *anchor* is where it was last put with a person near (at first, its
        world-file pose). A pose beyond the movement tolerances from the anchor is a
        movement: with a person near (at the old or the new pose) the anchor moves along;
        with nobody near it stays, and ``moved_unattended_at`` records when the object
        first left it. Small steps add up: an object that creeps away is caught too.
        """
        e = self.entity(id)
        tol = self.tolerances
        anchor = e.anchor if e.anchor is not None else e.pose
        offset = anchor.distance(pose)
        d, a = offset
        if d <= tol.moved_distance and a <= tol.moved_angle:
            data = e.observed(pose, t, anchor, None, offset)
        elif self.people_near(id, pose=pose) or self.people_near(id):
            data = e.observed(pose, t, pose, None, (0.0, 0.0))
        else:
            data = e.observed(pose, t, anchor, e.moved_unattended_at
                              if e.moved_unattended_at is not None else t, offset)
        self._attrs[id]["data"] = data
        keys = self._observation_keys.get(id)
        if keys is None:  # the change keys of an observation, made once per id
            keys = self._observation_keys[id] = (f"pose:{id}", f"seen:{id}")
        self._touch(*keys)

    def see(self, id: str, t: float) -> None:
        """Note that an entity or agent was in view at ``t``."""
        data = self.node(id)
        if isinstance(data, Entity):
            self._attrs[id]["data"] = data.seen_at(t)
        elif isinstance(data, Agent):
            self._attrs[id]["data"] = replace(data, last_seen=t)
        else:
            return
        keys = self._observation_keys.get(id)
        self._touch(keys[1] if keys is not None else f"seen:{id}")

    def set_state(self, id: str, facts: Mapping[str, Any]) -> None:
        """Merge facts into an entity's state."""
        e = self.entity(id)
        self._attrs[id]["data"] = replace(e, state={**e.state, **facts})
        self._touch(f"state:{id}")

    def set_agent(self, id: str, position: Array, t: float,
                  orientation: Array | None = None) -> None:
        """Observe an agent at ``position``."""
        a = self.agent(id)
        self._attrs[id]["data"] = replace(a, position=position, last_seen=t,
                                               orientation=orientation
                                               if orientation is not None else a.orientation)
        self._touch(f"agent:{id}")

    def set_navigation(self, id: str, navigation: Navigation | None) -> None:
        """A robot's navigation started, was replanned, or ended (``None``).

        A navigation toward the goal of the one in progress is a replan: it keeps that
        one's ``started`` (:meth:`Navigation.replanned`); one toward another goal starts
        anew. ``None`` while none is in progress changes nothing (a robot may report that
        it is not navigating in every frame). A change is logged as ``navigation:ID``.
        """
        a = self.agent(id)
        current = a.navigation
        if navigation is None:
            if current is None:
                return
            new = None
        else:
            new = navigation if current is None else current.replanned(navigation)
        self._attrs[id]["data"] = replace(a, navigation=new)
        self._touch(f"navigation:{id}")

    def set_context(self, facts: Mapping[str, Any]) -> None:
        """Merge facts into the context."""
        self.context.update(facts)
        self._touch(*(f"context:{k}" for k in facts))

    def set_time(self, t: float) -> None:
        """Advance the scene's clock (time never runs back)."""
        if t < self.time:
            raise InputError(f"time must not decrease: {t:g} after {self.time:g}", field="t")
        self.time = float(t)

    # -- derived relations (cached against the revision) --------------------------------------
    def _cached(self, name: str, arg: str, compute: Any) -> Any:
        hit = self._cache.get((name, arg))
        if hit is not None and hit[0] == self.revision:
            return hit[1]
        value = compute()
        self._cache[(name, arg)] = (self.revision, value)
        return value

    def regions_of(self, id: str) -> tuple[str, ...]:
        """The regions containing the centre of entity or agent ``id``, smallest first."""
        data = self.node(id)
        if type(data) is Entity:  # cached on the record, against the regions' revision
            structure = self._last_change.get("structure", 0)
            known = data._regions
            if known is None or known[0] != structure:
                known = (structure, self._regions_containing(data.pose.position))
                _set_regions(data, known)
            return known[1]
        key = ("regions_of", id)
        hit = self._cache.get(key)
        if hit is not None and hit[0] == self.revision:
            return hit[1]  # type: ignore[no-any-return]
        if isinstance(data, Region):
            raise NotFoundError(f"{id!r} is a region, not an entity or agent")
        value = self._regions_containing(data.pose.position if isinstance(data, Entity)
                                         else data.position)
        self._cache[key] = (self.revision, value)
        return value

    def regions_at(self, point: Array) -> tuple[str, ...]:
        """The regions containing ``point``, smallest first (not cached)."""
        return self._regions_containing(point)

    def _regions_containing(self, point: Array) -> tuple[str, ...]:
        """The ids of the regions containing ``point``, smallest first: exactly
        ``[r for r in regions() if r.contains(point)]`` sorted by ``(volume, id)``, with each
        box's numbers taken from :meth:`_region_boxes` instead of the arrays every time."""
        try:
            px, py, pz = point.tolist()  # a numpy array: its elements as Python numbers
        except AttributeError:
            px, py, pz = point
        px, py, pz = float(px), float(py), float(pz)
        out = []
        for id, cx, cy, cz, hx, hy, hz, turn in self._region_boxes():
            dx, dy, dz = px - cx, py - cy, pz - cz
            if turn is not None:
                c, s = turn
                dx, dy = c * dx - s * dy, s * dx + c * dy
            if abs(dx) <= hx and abs(dy) <= hy and abs(dz) <= hz:
                out.append(id)
        return tuple(out)

    def _region_boxes(self) -> tuple[tuple[Any, ...], ...]:
        """Each region as ``(id, cx, cy, cz, hx, hy, hz, turn)``, smallest (then by id)
        first: the centre, the half sizes plus the tolerance of :meth:`Region.contains`,
        and ``(cos, sin)`` of minus the yaw (``None`` without yaw). Regions come and go only
        with a ``structure`` change, so the table is cached against that key's revision."""
        rev = self._last_change.get("structure", 0)
        if self._boxes is not None and self._boxes[0] == rev:
            return self._boxes[1]  # type: ignore[no-any-return]
        eps = DEFAULT_TOLERANCES.region_slack  # as in Region.contains
        boxes = []
        for r in sorted(self.regions(), key=lambda r: (r.volume, r.id)):
            cx, cy, cz = r.center.tolist()
            sx, sy, sz = r.size.tolist()
            turn = (math.cos(-r.yaw), math.sin(-r.yaw)) if r.yaw else None
            boxes.append((r.id, cx, cy, cz, sx / 2 + eps, sy / 2 + eps, sz / 2 + eps, turn))
        self._boxes = (rev, tuple(boxes))
        return self._boxes[1]

    def people_near(self, id: str, pose: Pose | None = None,
                    radius: float | None = None) -> tuple[str, ...]:
        """Agents whose type is a Person within ``radius`` (default ``near_distance``) of
        the body's bounds, measured horizontally."""
        e = self.entity(id)
        if pose is None or pose is e.pose:
            lo, hi = e.bounds()
        elif e.shape is None:
            lo = hi = pose.position
        else:
            lo, hi = aabb(e.shape, pose)
        r = self.tolerances.near_distance if radius is None else radius
        out = []
        for a in self.agents():
            if not self.is_a(a.type, "Person"):
                continue
            p = a.position
            dx = max(lo[0] - p[0], 0.0, p[0] - hi[0])
            dy = max(lo[1] - p[1], 0.0, p[1] - hi[1])
            if math.hypot(dx, dy) <= r:
                out.append(a.id)
        return tuple(out)

    def provide(self, provider: RelationProvider) -> None:
        """Attach a :class:`~kb_expect.scene.relations.RelationProvider` for its relations (each
        relation has at most one provider)."""
        taken = sorted(n for n in provider.names if n in self._providers)
        if taken:
            raise KbExpectError(f"relation {taken[0]!r} is already provided by "
                                f"{type(self._providers[taken[0]]).__name__}")
        for n in provider.names:
            self._providers[n] = provider

    def provides(self, relation: str) -> bool:
        """Whether an attached provider computes ``relation``."""
        return relation in self._providers

    def related(self, relation: str, id: str) -> tuple[str, ...]:
        """The ids ``id`` stands in ``relation`` to, from the relation's provider (cached
        against the revision); ``on``, ``supported_by`` and ``resting_on`` fall back to
        the placeholder :meth:`on` while no provider gives them."""
        provider = self._providers.get(relation)
        if provider is None:
            if relation in PLACEHOLDER_RELATIONS:
                return self.on(id)
            raise NotFoundError(f"no knowledge source provides the relation {relation!r}")
        return self._cached(  # type: ignore[no-any-return]
            relation, id, lambda: provider.related(self, relation, id))

    def on(self, id: str) -> tuple[str, ...]:
        """What the body rests on: ``resting_on`` from its provider (naive physics) if
        one is attached; else the geometric placeholder: the bodies whose top is within
        ``on_gap`` of this body's lowest point and whose footprint overlaps its own (the
        floor when its lowest point is within ``floor_gap`` of z = 0)."""
        if "resting_on" in self._providers:
            return self.related("resting_on", id)

        def compute() -> tuple[str, ...]:
            e = self.entity(id)
            if e.shape is None:
                return ()
            lo, hi = e.bounds()
            out = []
            if self.has_floor and abs(lo[2]) <= self.tolerances.floor_gap and id != FLOOR_ID:
                out.append(FLOOR_ID)
            for other in self.entities():
                if other.id in (id, FLOOR_ID) or other.shape is None:
                    continue
                olo, ohi = other.bounds()
                if abs(lo[2] - ohi[2]) <= self.tolerances.on_gap and \
                        lo[0] < ohi[0] and olo[0] < hi[0] and lo[1] < ohi[1] and olo[1] < hi[1]:
                    out.append(other.id)
            return tuple(out)
        return self._cached("on", id, compute)  # type: ignore[no-any-return]

    def view(self) -> SceneView:
        """A read-only view for knowledge sources and expectations: the same object as long
        as anyone holds one (see :meth:`SceneKey.view`)."""
        view = self.key.view()
        assert view is not None  # this graph is alive
        return view


class SceneKey:
    """The identity of one scene: the same object for a :class:`SceneGraph` and every
    :class:`SceneView` of it, for as long as the graph lives (``scene.key``).

    A knowledge source that works something out about a scene and keeps it up to date (the
    naive-physics source's incremental contact model, say) keys it on ``scene.key``: it
    finds it again whether it is handed the graph (as a relation provider is) or a view (as
    ``generate`` and the expectations are), and, kept in a
    :class:`weakref.WeakKeyDictionary`, it goes when the scene goes. The key is compared
    and hashed by identity and can be weakly referenced; the graph holds it, and it holds
    the graph only weakly, so a cache under it keeps no scene alive. What is kept under a
    key must not hold that key strongly (the entry would never go): hold it through
    ``weakref.ref(key)``.

    :meth:`view` hands the scene's read-only view back, for a model that must read the
    scene at a moment when nobody hands it the scene (when the pool asks its
    :class:`~kb_expect.expectations.hooks.Trigger`).

    Examples
    --------
    >>> scene = SceneGraph("kitchen")
    >>> scene.key is scene.view().key
    True
    >>> scene.key is SceneGraph("kitchen").key
    False
    >>> scene.key.view().name
    'kitchen'
    """

    __slots__ = ("_graph", "_view", "__weakref__")

    def __init__(self, graph: SceneGraph) -> None:
        self._graph = weakref.ref(graph)
        self._view: weakref.ref[SceneView] | None = None

    def view(self) -> SceneView | None:
        """The scene's read-only view, or ``None`` once the graph is gone. It is the same
        object while anyone holds it (a monitor does), so asking again costs a look-up."""
        view = None if self._view is None else self._view()
        if view is None:
            graph = self._graph()
            if graph is None:
                return None
            view = SceneView(graph)
            self._view = weakref.ref(view)
        return view

    def __repr__(self) -> str:
        graph = self._graph()
        return f"SceneKey({graph.name!r})" if graph is not None else "SceneKey(<gone>)"


class SceneView:
    """The reading side of a :class:`SceneGraph`: what sources and expectations may use.

    Its :attr:`key` is the scene's identity (:class:`SceneKey`), shared with the graph and
    every other view; :meth:`SceneGraph.view` hands out the same view while one is held.
    """

    _READERS = ("changes_since", "kind", "entity", "agent", "region", "entities", "regions",
                "agents", "is_a", "age", "last_seen", "regions_of", "regions_at", "on",
                "related", "provides")
    """The graph's reading methods, offered as they are (bound once, so a read through the
    view costs no more than one on the graph): see :class:`SceneGraph` for each."""

    __slots__ = ("_scene", "key", *_READERS, "__weakref__")

    key: SceneKey
    """The scene's identity (:class:`SceneKey`): the same as the graph's and every other
    view's. Key a cache of what a source works out about this scene on it."""

    changes_since: Any
    kind: Any
    entity: Any
    agent: Any
    region: Any
    entities: Any
    regions: Any
    agents: Any
    is_a: Any
    age: Any
    last_seen: Any
    regions_of: Any
    regions_at: Any
    on: Any
    related: Any
    provides: Any

    def __init__(self, scene: SceneGraph) -> None:
        self._scene = scene
        object.__setattr__(self, "key", scene.key)
        for name in self._READERS:
            object.__setattr__(self, name, getattr(scene, name))

    @property
    def name(self) -> str:
        """The world's name."""
        return self._scene.name

    @property
    def time(self) -> float:
        """The scene's current time."""
        return self._scene.time

    @property
    def revision(self) -> int:
        """The scene's revision."""
        return self._scene.revision

    @property
    def context(self) -> Mapping[str, Any]:
        """The context facts (read-only)."""
        return MappingProxyType(self._scene.context)

    @property
    def ontology(self) -> Any:
        """The ontology of the world's types."""
        return self._scene.ontology

    @property
    def tolerances(self) -> SceneTolerances:
        """The scene's tolerances."""
        return self._scene.tolerances

    def __contains__(self, id: object) -> bool:
        return id in self._scene

    def people_near(self, id: str, radius: float | None = None) -> tuple[str, ...]:
        return self._scene.people_near(id, radius=radius)



def entity_ids(scene: SceneGraph | SceneView, types: Iterable[str] | None = None) -> list[str]:
    """Ids of the entities (without the floor), optionally only those of ``types``."""
    wanted = None if types is None else tuple(types)
    return [e.id for e in scene.entities() if e.id != FLOOR_ID and (
        wanted is None or any(scene.is_a(e.type, c) for c in wanted))]
