"""The incremental contact model: a broadphase over the bodies and the floor, with fcl
narrow-phase contacts, brought up to date with the scene's change log.

Broadphase
    An fcl ``DynamicAABBTreeCollisionManager`` of the bodies' own fcl objects and the
    floor's, a box of half-width ``floor_extent`` whose top face is the plane z = 0
    (:mod:`.broadphase`). Two bodies whose objects' bounding boxes lie less than
    ``contact_tolerance`` apart are a candidate pair, so bodies a few millimetres apart
    (perception noise) still meet.
Narrow phase
    For each candidate pair of bodies, ``fcl.collide`` on the real geometry
    (:mod:`.fcl_shapes`, every part against every part) gives the contact points and the
    penetration depth; without a collision, ``fcl.distance`` gives the gap and the nearest
    points. A pair is *in contact* when the gap is at most ``contact_tolerance``. The floor is
    the half-space z ≤ 0 and is met exactly, from the body's hull points: the gap is the
    lowest point's height, the depth how far it lies below z = 0.
Which body is below
    At a contact of height ``h`` (the mean height of the contact points; without points, the
    middle of the two bodies' overlapping height range), the body whose centre of mass lies
    below ``h`` while the other's lies above (each by more than ``height_eps``) carries the
    other *from below*. A fixed body also carries a movable one from below at a contact
    under the movable body's centre of mass and within ``support_band`` of its lowest point,
    wherever the fixed body's own centre lies (the bottom board of a hollow cupboard, whose
    centre is half way up). The floor carries from below every body whose centre of mass is above
    z = 0. This is decided from positions, never from the sign of a contact normal, which fcl
    does not orient consistently across shape pairs.
Updates
    :meth:`ContactModel.sync` reads ``scene.changes_since(revision)``: a ``structure`` change
    adds and removes bodies; a ``pose:<id>`` change updates that body alone (its fcl objects
    moved, the manager updating those alone), drops its old contacts and asks the manager for
    its partners. The bodies *touched* by a sync, those moved
    and every partner they had or now have, are stamped with the scene revision in
    :attr:`ContactModel.touched`. The
    cyclic garbage collector is paused while a sync runs (the model makes many small objects
    and no cycles; the previous state is restored after).

Entities without a shape are not modelled. Everything is keyed and iterated by sorted id, so
results never depend on the order candidate pairs are found in.
"""

from __future__ import annotations

import functools
import gc
import math
import weakref
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from kb_expect.base.extras import require
from kb_expect.scene.graph import FLOOR_ID, Entity, SceneGraph, SceneKey, SceneView
from kb_expect.scene.shapes import Shape, hull_of, local_com
from kb_expect.scene.transforms import IDENTITY_QUATERNION, Array, Pose

from .broadphase import Broadphase
from .fcl_shapes import Triple, fcl_parts, fcl_transform, shape_frame
from .support import Face, convex_hull

if TYPE_CHECKING:
    from . import NaivePhysicsConfig

__all__ = ["Body", "Contact", "ContactModel", "is_modelled", "paused_gc"]

_tuple_new = tuple.__new__  # a named tuple made without its Python-level __new__


@contextmanager
def paused_gc(*, promote: bool = False) -> Iterator[None]:
    """The cyclic garbage collector paused for the block, its previous state restored after.

    With ``promote`` (a model's build), the objects made in the block are also moved to the
    oldest generation when it ends. A build makes the model's records, many small acyclic
    objects that live as long as the model; left young, the first collection after the
    pause would traverse every one of them (about 12 ms for 5,000 bodies) to find nothing.
    ``gc.freeze()`` then ``gc.unfreeze()`` moves them with two list splices and no
    traversal, where only full collections look at them. It moves whatever else was young
    too, so it is done once per build, never at the incremental updates of a running
    monitor. A process that froze objects itself (``gc.get_freeze_count() > 0``: kb-expect's
    replay does) keeps them frozen, and its young objects are left to the collector.
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            if promote and gc.get_freeze_count() == 0:
                gc.freeze()
                gc.unfreeze()
            gc.enable()


class Contact(NamedTuple):
    """Two bodies within ``contact_tolerance`` of each other (``a < b`` by id); a named
    tuple, as thousands are made per full check.

    Attributes
    ----------
    distance:
        The gap in metres (0 when touching or penetrating).
    depth:
        The penetration depth in metres (0 when apart or touching).
    points:
        World contact points: fcl's contact points, the nearest points across a gap, or for
        an exact touch (where the collision query finds nothing and the distance is 0) the
        witness points of fcl's signed distance; empty on the floor (the body's bottom face
        is its patch there) and when fcl gives no points at all.
    height:
        The contact's height (see the module docstring).
    below:
        The id of the body that carries the other from below, or ``None``.
    """

    a: str
    b: str
    distance: float
    depth: float
    points: tuple[tuple[float, float, float], ...]
    height: float
    below: str | None


class Body:
    """One modelled entity at the pose last synchronised: its fcl objects, bounds and centre
    of mass, and (computed when first asked, until it moves) its world hull points and its
    top and bottom faces."""

    __slots__ = ("id", "entity", "fixed", "mass", "objects", "parts",
                 "lo", "hi", "com", "_hull", "_faces")

    id: str
    entity: Entity | None
    fixed: bool
    mass: float
    objects: list[Any]
    parts: tuple[tuple[Any, Pose | None], ...]
    """The shape's fcl parts (:func:`.fcl_shapes.fcl_parts`), one per object."""
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    com: tuple[float, float, float]
    _hull: Array | None
    _faces: dict[tuple[bool, float], Face] | None

    def hull(self) -> Array:
        """The shape's hull points in the world (n×3, read-only; none for the floor)."""
        if self._hull is None:
            if self.entity is None or self.entity.shape is None:
                self._hull = np.zeros((0, 3))
            else:
                self._hull = self.entity.pose.transform(hull_of(self.entity.shape))
            self._hull.setflags(write=False)
        return self._hull

    def face(self, *, top: bool, band: float) -> Face:
        """The 2-D hull of the hull points within ``band`` of the body's top (``top``) or
        bottom."""
        key = (top, band)
        faces = self._faces
        if faces is None:
            faces = self._faces = {}
        found = faces.get(key)
        if found is None:
            entity = self.entity
            if entity is not None and entity.shape is not None and \
                    entity.pose.orientation is IDENTITY_QUATERNION:  # the shape's own, shifted
                x, y, _ = entity.pose.position.tolist()
                found = local_face(entity.shape, top, band).moved(x, y)
            else:
                found = _face_of(self.hull(), self.lo[2], self.hi[2], top, band)
            faces[key] = found
        return found

    def band(self, height: float, band: float) -> Face:
        """The 2-D hull of the hull points within ``band`` of ``height``."""
        hull = self.hull()
        return Face(convex_hull(hull[abs(hull[:, 2] - height) <= band][:, :2].tolist()))


def is_modelled(entity: Entity) -> bool:
    """Whether the contact model holds ``entity``: every entity with a shape, and the floor."""
    return entity.shape is not None or entity.id == FLOOR_ID


class ContactModel:
    """Contacts between the bodies of one scene, kept up to date incrementally.

    Parameters
    ----------
    scene:
        The scene it follows: the graph or a read-only view of it. The model holds only
        the scene's :class:`~kb_expect.scene.graph.SceneKey`, weakly, and reads the scene
        through the key's read-only view.
    config:
        The thresholds (:class:`~kb_expect.sources.naive_physics.NaivePhysicsConfig`).
    """

    def __init__(self, scene: SceneGraph | SceneView, config: NaivePhysicsConfig) -> None:
        fcl: Any = require("fcl", "physics")
        self._fcl = fcl
        self._key: weakref.ref[SceneKey] = weakref.ref(scene.key)
        self.config = config
        self.revision = -1
        """The scene revision the model reflects (-1: not built yet)."""
        self.bodies: dict[str, Body] = {}
        self.contacts: dict[str, dict[str, Contact]] = {}
        """For each body, its contacts by partner id (symmetric)."""
        self.touched: dict[str, int] = {}
        """For each body, the scene revision at which its contacts last changed."""
        self._broad = Broadphase(fcl, config.contact_tolerance)
        self._shapes: dict[int, tuple[Shape, tuple[tuple[Any, Pose | None], ...],
                                      tuple[Triple, Triple, Triple]]] = {}
        """By ``id(shape)``: the shape (held, so the id stays its own), its fcl parts and its
        frame (:func:`.fcl_shapes.shape_frame`), looked up without hashing the shape."""
        e = config.floor_extent
        self._floor = fcl.CollisionObject(fcl.Box(2 * e, 2 * e, e),
                                          fcl.Transform(np.array([0.0, 0.0, -e / 2])))
        """The floor's object in the broadphase (its contacts are measured exactly)."""
        self._request = fcl.CollisionRequest(num_max_contacts=config.max_contacts,
                                             enable_contact=True)
        self._distance_request = fcl.DistanceRequest(enable_nearest_points=True)
        self._signed_request = fcl.DistanceRequest(enable_nearest_points=True,
                                                   enable_signed_distance=True)
        self._result = fcl.CollisionResult()
        self._distance_result = fcl.DistanceResult()

    # -- bringing the model up to date ---------------------------------------------------------
    def sync(self, scene: SceneGraph | SceneView | None = None) -> set[str]:
        """Bring the model up to the scene's revision; the ids of the bodies touched (those
        removed included). ``scene`` is the scene it follows, when the caller has it at
        hand (it saves a look-up); without it the model reads the scene through its key
        (nothing to do once the scene is gone)."""
        if scene is None:
            key = self._key()
            scene = None if key is None else key.view()
            if scene is None:
                return set()
        if scene.revision == self.revision:
            return set()
        with paused_gc(promote=self.revision < 0):
            if self.revision < 0:
                touched = self._build(scene)
            else:
                touched = self._update(scene)
        self.revision = scene.revision
        revision = self.revision
        bodies, stamps = self.bodies, self.touched
        for id in touched:
            if id in bodies:
                stamps[id] = revision
        return touched

    def _build(self, scene: SceneGraph | SceneView) -> set[str]:
        objects = {}
        for e in sorted((e for e in scene.entities() if is_modelled(e)), key=lambda e: e.id):
            objects[e.id] = self._objects(self._add(e))
        self.contacts = {id: {} for id in self.bodies}
        bodies, contacts = self.bodies, self.contacts
        for a, b in self._broad.build(objects):  # sorted by (a, b)
            A, B = bodies[a], bodies[b]
            if A.entity is None or B.entity is None:
                self._narrow(A.id, B.id)
                continue
            contact = self._body_contact(A, B)
            if contact is not None:
                contacts[A.id][B.id] = contact
                contacts[B.id][A.id] = contact
        return set(self.bodies)

    def _update(self, scene: SceneGraph | SceneView) -> set[str]:
        changes = scene.changes_since(self.revision)
        touched: set[str] = set()
        dirty: set[str] = set()
        if "structure" in changes:
            current = {e.id: e for e in scene.entities() if is_modelled(e)}
            for id in sorted(self.bodies.keys() - current.keys()):
                touched |= self._drop_contacts(id)
                touched.add(id)
                self.bodies.pop(id)
                self._broad.remove(id)
                del self.contacts[id]
                self.touched.pop(id, None)
            for id in sorted(current.keys() - self.bodies.keys()):
                self._broad.add(id, self._objects(self._add(current[id])))
                self.contacts[id] = {}
                dirty.add(id)
        moved = sorted(k[5:] for k in changes if k.startswith("pose:") and
                       k[5:] in self.bodies and k[5:] not in dirty)
        placed = []
        for id in moved:
            entity = scene.entity(id)
            body = self.bodies[id]
            if entity is body.entity:
                continue
            self._place(body, entity)
            placed.append(id)
            dirty.add(id)
        self._broad.move(placed)
        for id in sorted(dirty):
            touched |= self._drop_contacts(id)
        done: set[tuple[str, str]] = set()
        for id in sorted(dirty):
            for other in self._broad.partners(id):
                pair = (id, other) if id <= other else (other, id)
                if pair in done:
                    continue
                done.add(pair)
                contact = self._narrow(*pair)
                if contact is not None:
                    touched.add(contact.a)
                    touched.add(contact.b)
        return touched | dirty

    def _drop_contacts(self, id: str) -> set[str]:
        partners = self.contacts.get(id, {})
        for other in partners:
            del self.contacts[other][id]
        self.contacts[id] = {}
        return set(partners)

    # -- the broadphase -----------------------------------------------------------------------
    def _objects(self, body: Body) -> list[Any]:
        """``body``'s objects in the broadphase: its own, or the floor's box."""
        return body.objects if body.entity is not None else [self._floor]

    # -- bodies ------------------------------------------------------------------------------
    def _add(self, entity: Entity) -> Body:
        """Model ``entity`` (registering its objects in the broadphase is the caller's)."""
        fcl = self._fcl
        body = Body()
        body.id = entity.id
        body.fixed = entity.fixed
        body.mass = float(entity.mass)
        body._faces = None
        body._hull = None
        if entity.shape is None:  # the floor: z <= 0
            e = self.config.floor_extent
            body.entity = None
            body.objects, body.parts = [], ()
            body.lo, body.hi = (-e, -e, -e), (e, e, 0.0)
            body.com = (0.0, 0.0, -math.inf)
        else:
            shape = entity.shape
            known = self._shapes.get(id(shape))
            if known is None or known[0] is not shape:
                known = self._shapes[id(shape)] = (shape, fcl_parts(shape), shape_frame(shape))
            body.parts = parts = known[1]
            pose = entity.pose
            if pose.orientation is IDENTITY_QUATERNION and len(parts) == 1 and \
                    parts[0][1] is None:  # one part, not turned: _place, in fewer steps
                body.entity = entity
                px, py, pz = pose.position.tolist()
                (ax, ay, az), (bx, by, bz), (cx, cy, cz) = known[2]
                body.lo = (ax + px, ay + py, az + pz)
                body.hi = (bx + px, by + py, bz + pz)
                body.com = (cx + px, cy + py, cz + pz)
                body.objects = [fcl.CollisionObject(parts[0][0], fcl.Transform(pose.position))]
            else:
                body.objects = [fcl.CollisionObject(geom) for geom, _ in parts]
                self._place(body, entity)
        self.bodies[body.id] = body
        return body

    def _place(self, body: Body, entity: Entity) -> None:
        """Put a body at its entity's pose: fcl transforms, bounds and centre of mass (telling
        the broadphase is the caller's)."""
        shape = entity.shape
        assert shape is not None
        fcl = self._fcl
        pose = entity.pose
        body.entity = entity
        body._hull = None
        body._faces = None
        if pose.orientation is IDENTITY_QUATERNION:  # bounds and centre shifted, no hull
            px, py, pz = pose.position.tolist()
            (ax, ay, az), (bx, by, bz), (cx, cy, cz) = shape_frame(shape)
            body.lo = (ax + px, ay + py, az + pz)
            body.hi = (bx + px, by + py, bz + pz)
            body.com = (cx + px, cy + py, cz + pz)
            turn = None
        else:
            hull = body.hull()
            lo, hi = hull.min(axis=0).tolist(), hull.max(axis=0).tolist()
            body.lo, body.hi = (lo[0], lo[1], lo[2]), (hi[0], hi[1], hi[2])
            com = pose.transform(local_com(shape)[None, :])[0].tolist()
            body.com = (com[0], com[1], com[2])
            x, y, z, w = pose.orientation.tolist()
            turn = np.array([w, x, y, z])
        for obj, (_, local) in zip(body.objects, body.parts):
            if local is not None:
                obj.setTransform(fcl_transform(pose.compose(local)))
            elif turn is None:
                obj.setTransform(fcl.Transform(pose.position))
            else:
                obj.setTransform(fcl.Transform(turn, pose.position))

    # -- narrow phase ------------------------------------------------------------------------
    def _narrow(self, a: str, b: str) -> Contact | None:
        """Test one candidate pair; record and return its contact, if any."""
        if a == FLOOR_ID or b == FLOOR_ID:
            contact = self._floor_contact(b if a == FLOOR_ID else a)
        else:
            contact = self._body_contact(self.bodies[a], self.bodies[b])
        if contact is not None:
            self.contacts[a][b] = contact
            self.contacts[b][a] = contact
        return contact

    def _floor_contact(self, id: str) -> Contact | None:
        body = self.bodies[id]
        cfg = self.config
        low = body.lo[2]
        if body.entity is None or low > cfg.contact_tolerance:
            return None
        below = FLOOR_ID if body.com[2] > cfg.height_eps else None
        a, b = sorted((id, FLOOR_ID))
        return Contact(a, b, max(low, 0.0), max(-low, 0.0), (), 0.0, below)

    def _touch_points(self, oa: Any, ob: Any) -> list[tuple[float, float, float]]:
        """Where two objects that touch exactly meet: the witness points of fcl's signed
        distance (the unsigned query gives none); empty if it gives none either."""
        fcl = self._fcl
        result = fcl.DistanceResult()
        d = fcl.distance(oa, ob, self._signed_request, result)
        if not (math.isfinite(d) and d <= self.config.contact_tolerance):
            return []
        return [(x, y, z) for x, y, z in (p.tolist() for p in result.nearest_points)]

    def _body_contact(self, A: Body, B: Body) -> Contact | None:
        fcl = self._fcl
        cfg = self.config
        points: list[tuple[float, float, float]] = []
        depth = 0.0
        (ax, ay, az), (bx, by, bz) = A.lo, A.hi
        (cx, cy, cz), (dx, dy, dz) = B.lo, B.hi
        tol = cfg.contact_tolerance
        # bounds further apart than the tolerance on some axis: not in contact (the bounds
        # hold the shape, so the gap is at least that); the broadphase's superset ends here
        if (ax - dx > tol or cx - bx > tol or ay - dy > tol or cy - by > tol or
                az - dz > tol or cz - bz > tol):
            return None
        # bounds further apart than any solver tolerance: no collision, only a gap to measure
        apart = cfg.query_gap
        if not (ax - dx > apart or cx - bx > apart or ay - dy > apart or
                cy - by > apart or az - dz > apart or cz - bz > apart):
            result, request, collide = self._result, self._request, fcl.collide
            found = result.contacts  # one result object, emptied before each query
            for oa in A.objects:
                for ob in B.objects:
                    found.clear()
                    result.is_collision = False
                    collide(oa, ob, request, result)
                    for c in found:
                        points.append(tuple(c.pos.tolist()))
                        d = float(c.penetration_depth)
                        if d > depth:
                            depth = d
        gap = 0.0
        if not points:
            gap = math.inf
            nearest, request, distance = self._distance_result, self._distance_request, \
                fcl.distance
            for oa in A.objects:
                for ob in B.objects:
                    nearest.min_distance = math.inf
                    d = distance(oa, ob, request, nearest)
                    if d <= 0:  # an exact touch: no distance and no points, unless signed
                        gap, points = 0.0, self._touch_points(oa, ob)
                        break
                    if d < gap:
                        gap = d
                        points = [tuple(p.tolist()) for p in nearest.nearest_points]
                if gap == 0.0:
                    break
            if gap > tol:
                return None
        if points:
            height = sum([p[2] for p in points]) / len(points)
        else:  # the middle of the overlapping height range
            height = (max(az, cz) - tol + min(bz, dz) + tol) / 2.0
        eps = cfg.height_eps
        below = None
        if A.com[2] + eps < height < B.com[2] - eps:
            below = A.id
        elif B.com[2] + eps < height < A.com[2] - eps:
            below = B.id
        elif A.fixed != B.fixed:  # a fixed body carries at the contact, wherever its centre
            lower, upper = (A, B) if A.fixed else (B, A)
            if height < upper.com[2] - eps and height <= upper.lo[2] + cfg.support_band:
                below = lower.id
        return _tuple_new(Contact, (A.id, B.id, gap, depth, tuple(points), height, below))


def _face_of(hull: Array, low: float, high: float, top: bool, band: float) -> Face:
    z = hull[:, 2]
    near = hull[z >= high - band] if top else hull[z <= low + band]
    return Face(convex_hull(near[:, :2].tolist()))


@functools.lru_cache(maxsize=4096)
def local_face(shape: Shape, top: bool, band: float) -> Face:
    """The top or bottom face of ``shape`` in its own frame (cached; do not change it)."""
    (_, _, low), (_, _, high), _ = shape_frame(shape)
    return _face_of(hull_of(shape), low, high, top, band)
