"""A PyBullet world built from SPEC §2 world data: one private DIRECT client per simulation.

:class:`SimWorld` checks the world (:func:`kb_expect.io.world.parse_world`, so a bad world is
the same :class:`~kb_expect.errors.InputError` the monitor would give), connects its *own*
``DIRECT`` client (never PyBullet's global default; every call passes ``physicsClientId``) and
builds one body per entity:

* the floor (unless the world says ``floor: none``) is a fixed plane z = 0;
* ``box``, ``cylinder`` and ``sphere`` shapes become the matching Bullet primitives, a
  ``mesh`` its convex hull (Bullet's dynamic bodies are convex), ``parts`` one compound body;
* ``mass: 0`` is a fixed body, any other mass a dynamic one with the world's ``friction``
  (default 0.5); Bullet's sleeping is disabled, so the same calls give the same numbers.

PyBullet's base pose is the centre of mass; for a compound the centre of mass is the
volume-weighted centre of its parts, not the entity's origin, so poses are converted here:
callers always give and read the entity's own pose (SPEC §1), as :meth:`SimWorld.pose` does.

The ``projection`` source has a builder of its own (from a scene graph, with copies and
sleeping for rollouts); this one is the harness's, built from the world data the harness
writes, and the layers keep them apart (the framework never imports a source).

Examples
--------
>>> world = {"format": "kb-expect/world@1", "name": "drop", "entities": [
...     {"id": "cube", "type": "Box", "pose": {"position": [0, 0, 0.5]},
...      "shape": {"box": {"size": [0.1, 0.1, 0.1]}}, "mass": 0.2}]}
>>> with SimWorld(world) as sim:
...     sim.step(480)                       # 2 s at 1/240 s
...     round(sim.pose("cube")["position"][2], 3)
0.05
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from types import TracebackType
from typing import Any

import numpy as np

from kb_expect.base.extras import load_pybullet
from kb_expect.errors import InputError
from kb_expect.io.world import parse_world
from kb_expect.scene.graph import FLOOR_ID, Entity, SceneGraph
from kb_expect.scene.shapes import (
    Box,
    Compound,
    Cylinder,
    Mesh,
    Shape,
    Sphere,
    parse_shape,
    volume_of,
)
from kb_expect.scene.transforms import Pose
from kb_expect.sim.assets import VisualPart, apply_textures, table_parts, visual_shape

__all__ = ["SimWorld", "load_pybullet", "parse_body_shape", "spec_pose", "yaw_of"]

DEFAULT_FRICTION = 0.5
"""Lateral friction of a body whose world entry gives none."""


def spec_pose(position: Iterable[float], orientation: Iterable[float],
              digits: int = 4) -> dict[str, list[float]]:
    """A SPEC §1 pose, rounded to ``digits`` (0.1 mm by default) for stable bytes.

    >>> spec_pose([1.23456, 0, 0.5], [0, 0, 0, 1])
    {'position': [1.2346, 0.0, 0.5], 'orientation': [0.0, 0.0, 0.0, 1.0]}
    """
    def r(v: float) -> float:
        x = round(float(v), digits)
        return 0.0 if x == 0 else x  # no -0.0 in the files
    q = [float(v) for v in orientation]
    n = math.sqrt(sum(v * v for v in q)) or 1.0
    if q[3] < 0:  # one sign for the same rotation
        n = -n
    return {"position": [r(v) for v in position], "orientation": [r(v / n) for v in q]}


def yaw_of(orientation: Iterable[float]) -> float:
    """The heading (radians about z) of a quaternion ``[x, y, z, w]``.

    >>> round(yaw_of([0, 0, math.sin(0.5), math.cos(0.5)]), 6)
    1.0
    """
    x, y, z, w = (float(v) for v in orientation)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class SimWorld:
    """The bodies of a SPEC §2 world in a private PyBullet DIRECT client.

    Parameters
    ----------
    world:
        The world as JSON data (a SPEC §2 document). It is checked as a world file is.
    time_step:
        Seconds per :meth:`step` (Bullet's fixed step; 1/240 s by default).
    gravity:
        Gravity along z (m/s²).
    visuals:
        A different look for some entities in the camera's pictures, by entity id:
        ``"table"`` shows a table made of box parts (top and legs) as ``pybullet_data``'s
        textured ``table.obj`` (:func:`kb_expect.sim.assets.table_parts`), ``"hidden"`` shows
        nothing. Only what the camera sees changes: the collision shape stays the SPEC one.

    Attributes
    ----------
    pb:
        The ``pybullet`` module.
    client:
        This world's client id: pass it as ``physicsClientId`` to any direct PyBullet call.
    bodies:
        Body unique id by entity id (the floor's as ``floor``).
    scene:
        The checked world as a scene graph (its entities' shapes and masses).
    time:
        Simulated seconds since the world was built.
    visual_bodies:
        Body unique id of each visual-only body (:meth:`add_visual`) by its id: bodies with
        no collision shape, which neither rays nor contacts meet.
    """

    def __init__(self, world: Mapping[str, Any], *, time_step: float = 1.0 / 240.0,
                 gravity: float = -9.81, visuals: Mapping[str, str] | None = None) -> None:
        if not (isinstance(time_step, (int, float)) and 0 < time_step <= 0.1):
            raise InputError(f"must be a number of seconds in (0, 0.1], got {time_step!r}",
                             field="time_step")
        self.scene: SceneGraph = parse_world(dict(world))
        self.pb = pb = load_pybullet()
        self.client: int = pb.connect(pb.DIRECT)
        self.time_step = float(time_step)
        self.time = 0.0
        self.bodies: dict[str, int] = {}
        self.visual_bodies: dict[str, int] = {}
        self._com: dict[str, np.ndarray] = {}
        self._textures: dict[str, int] = {}
        self._looks = _check_visuals(visuals, {e.id for e in self.scene.entities()})
        try:
            pb.setGravity(0, 0, gravity, physicsClientId=self.client)
            pb.setTimeStep(self.time_step, physicsClientId=self.client)
            pb.setPhysicsEngineParameter(deterministicOverlappingPairs=1,
                                         physicsClientId=self.client)
            for e in self.scene.entities():
                if e.id == FLOOR_ID:
                    self._add_floor()
                elif e.shape is not None:
                    self._add(e)
        except BaseException:
            self.close()
            raise

    # -- building ----------------------------------------------------------------------------
    def _add_floor(self) -> None:
        pb, c = self.pb, self.client
        shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        uid = pb.createMultiBody(0, shape, physicsClientId=c)
        pb.changeDynamics(uid, -1, lateralFriction=DEFAULT_FRICTION, physicsClientId=c)
        self.bodies[FLOOR_ID] = uid
        self._com[FLOOR_ID] = np.zeros(3)

    def _add(self, e: Entity) -> None:
        pb, c = self.pb, self.client
        assert e.shape is not None
        com = _com(e.shape)
        look = self._looks.get(e.id)
        parts = table_parts(e.shape) if look == "table" else None
        collision, visual = self._shapes(e.shape, com, _colour(e), visual=(
            "hidden" if look == "hidden" else parts))
        pos, orn = _to_com(e.pose, com)
        uid = pb.createMultiBody(baseMass=float(e.mass), baseCollisionShapeIndex=collision,
                                 baseVisualShapeIndex=visual, basePosition=pos,
                                 baseOrientation=orn, physicsClientId=c)
        if parts is not None:
            apply_textures(pb, c, uid, parts, self._textures)
        if look == "hidden":
            _hide(pb, c, uid)
        friction = DEFAULT_FRICTION if e.friction is None else float(e.friction)
        pb.changeDynamics(uid, -1, lateralFriction=friction, physicsClientId=c)
        if not e.fixed:
            pb.changeDynamics(uid, -1, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                              physicsClientId=c)
        self.bodies[e.id] = uid
        self._com[e.id] = com

    def _shapes(self, shape: Shape, com: np.ndarray, rgba: list[float],
                visual: Sequence[VisualPart] | str | None = None) -> tuple[int, int]:
        """The collision shape of ``shape`` and its visual: the shape's own in ``rgba``
        (``visual`` None or "hidden": :func:`_hide` makes it transparent once the body is
        built), or ``parts`` (a list of :class:`VisualPart`)."""
        pb, c = self.pb, self.client
        parts = shape.parts if isinstance(shape, Compound) else ((shape, Pose(np.zeros(3))),)
        kinds, kw_c, kw_v = [], [], []
        for part, _local in parts:
            if isinstance(part, Compound):
                raise InputError("nested parts are not simulated", field="parts")
            kind, args = _primitive(pb, part)
            if "vertices" in args and len(parts) > 1:
                raise InputError("a mesh is simulated only as a whole shape, not as a part",
                                 field="parts")
            kinds.append(kind)
            kw_c.append(args)
            kw_v.append(args)
        positions = [(local.position - com).tolist() for _, local in parts]
        orientations = [local.orientation.tolist() for _, local in parts]
        collision = pb.createCollisionShapeArray(
            shapeTypes=kinds, radii=[a.get("radius", 0.0) for a in kw_c],
            halfExtents=[a.get("halfExtents", [0.0, 0.0, 0.0]) for a in kw_c],
            lengths=[a.get("height", 0.0) for a in kw_c],
            fileNames=["" for _ in kw_c], meshScales=[[1, 1, 1] for _ in kw_c],
            collisionFramePositions=positions, collisionFrameOrientations=orientations,
            physicsClientId=c) if not any("vertices" in a for a in kw_c) else \
            self._mesh_collision(kw_c[0], positions[0], orientations[0])
        if any("vertices" in a for a in kw_v):
            return collision, -1
        if not isinstance(visual, str) and visual is not None:
            return collision, visual_shape(pb, c, visual, com)
        own = pb.createVisualShapeArray(
            shapeTypes=kinds, radii=[a.get("radius", 0.0) for a in kw_v],
            halfExtents=[a.get("halfExtents", [0.0, 0.0, 0.0]) for a in kw_v],
            lengths=[a.get("height", 0.0) for a in kw_v],
            fileNames=["" for _ in kw_v], meshScales=[[1, 1, 1] for _ in kw_v],
            rgbaColors=[rgba for _ in kw_v],
            visualFramePositions=positions, visualFrameOrientations=orientations,
            physicsClientId=c)
        return collision, own

    def _mesh_collision(self, args: dict[str, Any], position: list[float],
                        orientation: list[float]) -> int:
        pb = self.pb
        return int(pb.createCollisionShape(pb.GEOM_MESH, vertices=args["vertices"],
                                           collisionFramePosition=position,
                                           collisionFrameOrientation=orientation,
                                           physicsClientId=self.client))

    def add_body(self, id: str, shape: Mapping[str, Any] | Shape, *, mass: float,
                 position: Iterable[float], orientation: Iterable[float] = (0, 0, 0, 1),
                 friction: float = DEFAULT_FRICTION,
                 rgba: Iterable[float] = (0.3, 0.3, 0.35, 1.0),
                 visual: Sequence[VisualPart] | str | None = None) -> int:
        """Add a body that is not one of the world's entities (the robot, a person): a
        SPEC §2 ``shape`` mapping, ``{"parts": [{"shape": ..., "pose": ...}, ...]}``, or a
        parsed shape, at a pose; returns its unique id, also
        kept in :attr:`bodies` under ``id``.

        ``visual`` is what the camera sees of it: by default its shape in ``rgba``; a list
        of :class:`~kb_expect.sim.assets.VisualPart` (in the shape's frame) instead; or
        ``"hidden"`` for nothing. It collides as ``shape`` whatever it looks like."""
        if id in self.bodies:
            raise InputError(f"duplicate body id {id!r}", field="id")
        if not isinstance(mass, (int, float)) or not (mass >= 0 and math.isfinite(mass)):
            raise InputError(f"must be a finite mass >= 0, got {mass!r}", field="mass")
        parsed = shape if isinstance(shape, Shape) else parse_body_shape(shape)
        pb, c = self.pb, self.client
        if isinstance(visual, str) and visual != "hidden":
            raise InputError(f"must be a list of visual parts or 'hidden', got {visual!r}",
                             field="visual")
        com = _com(parsed)
        collision, look = self._shapes(parsed, com, list(rgba), visual=visual)
        pos, orn = _to_com(Pose(np.asarray(list(position), float),
                                np.asarray(list(orientation), float)), com)
        uid = int(pb.createMultiBody(baseMass=float(mass), baseCollisionShapeIndex=collision,
                                     baseVisualShapeIndex=look, basePosition=pos,
                                     baseOrientation=orn, physicsClientId=c))
        pb.changeDynamics(uid, -1, lateralFriction=float(friction),
                          activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                          physicsClientId=c)
        self.bodies[id] = uid
        self._com[id] = com
        if not isinstance(visual, str) and visual is not None:
            apply_textures(pb, c, uid, visual, self._textures)
        if visual == "hidden":
            _hide(pb, c, uid)
        return uid

    def add_visual(self, id: str, parts: Sequence[VisualPart], *,
                   position: Iterable[float] = (0.0, 0.0, 0.0),
                   orientation: Iterable[float] = (0.0, 0.0, 0.0, 1.0)) -> int:
        """Add a body that only the camera sees: ``parts`` (in its own frame) with no
        collision shape, so no ray (``rayTestBatch``) and no contact ever meets it, and no
        mass (it moves only by :meth:`move_visual`). Returns its unique id, kept in
        :attr:`visual_bodies` under ``id`` (not in :attr:`bodies`: it is not simulated)."""
        if id in self.visual_bodies or id in self.bodies:
            raise InputError(f"duplicate body id {id!r}", field="id")
        pb, c = self.pb, self.client
        shape = visual_shape(pb, c, parts)
        uid = int(pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1,
                                     baseVisualShapeIndex=shape,
                                     basePosition=list(map(float, position)),
                                     baseOrientation=list(map(float, orientation)),
                                     physicsClientId=c))
        apply_textures(pb, c, uid, parts, self._textures)
        self.visual_bodies[id] = uid
        return uid

    def move_visual(self, id: str, position: Iterable[float],
                    orientation: Iterable[float] = (0.0, 0.0, 0.0, 1.0)) -> None:
        """Put a visual-only body (:meth:`add_visual`) at a pose."""
        try:
            uid = self.visual_bodies[id]
        except KeyError:
            raise InputError(f"no visual body {id!r}; visual bodies: "
                             f"{sorted(self.visual_bodies)}", field="id") from None
        self.pb.resetBasePositionAndOrientation(uid, list(map(float, position)),
                                                list(map(float, orientation)),
                                                physicsClientId=self.client)

    # -- running and reading -----------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance the simulation by ``n`` fixed steps."""
        for _ in range(n):
            self.pb.stepSimulation(physicsClientId=self.client)
            self.time += self.time_step

    def pose_of(self, id: str) -> tuple[list[float], list[float]]:
        """The entity's own pose (SPEC §1: the shape's centre, not the centre of mass) as
        ``(position, orientation)`` lists."""
        uid = self.uid(id)
        pos, orn = self.pb.getBasePositionAndOrientation(uid, physicsClientId=self.client)
        com = self._com[id]
        if not com.any():
            return list(pos), list(orn)
        rot = np.array(self.pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return (np.asarray(pos) - rot @ com).tolist(), list(orn)

    def pose(self, id: str, digits: int = 4) -> dict[str, list[float]]:
        """The entity's pose as SPEC §1 data, rounded (:func:`spec_pose`)."""
        return spec_pose(*self.pose_of(id), digits=digits)

    def place(self, id: str, position: Iterable[float],
              orientation: Iterable[float] = (0.0, 0.0, 0.0, 1.0)) -> None:
        """Put an entity at a pose (its own pose, SPEC §1) at rest: a kinematic move, for
        scripted bodies (a carried object, a door), never for the robot."""
        com = self._com[id]
        pos, orn = _to_com(Pose(np.asarray(list(position), float),
                                np.asarray(list(orientation), float)), com)
        uid = self.uid(id)
        self.pb.resetBasePositionAndOrientation(uid, pos, orn, physicsClientId=self.client)
        self.pb.resetBaseVelocity(uid, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)

    def speed(self, id: str) -> float:
        """The entity's linear speed (m/s)."""
        v, _ = self.pb.getBaseVelocity(self.uid(id), physicsClientId=self.client)
        return float(math.sqrt(sum(x * x for x in v)))

    def uid(self, id: str) -> int:
        """The body of entity ``id``; an :class:`~kb_expect.errors.InputError` if none."""
        try:
            return self.bodies[id]
        except KeyError:
            raise InputError(f"no simulated body {id!r}; bodies: {sorted(self.bodies)}",
                             field="id") from None

    def entity_of(self, uid: int) -> str | None:
        """The entity id of a body (``None`` for a body not built from the world)."""
        for id, u in self.bodies.items():
            if u == uid:
                return id
        return None

    def close(self) -> None:
        """Disconnect the client (calling it again does nothing)."""
        if getattr(self, "client", None) is not None and self.client >= 0:
            try:
                self.pb.disconnect(physicsClientId=self.client)
            finally:
                self.client = -1

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _hide(pb: Any, client: int, uid: int) -> None:
    """Make a body transparent: TinyRenderer draws nothing of alpha 0 (a body with no
    visual shape would be drawn as its collision shape instead)."""
    pb.changeVisualShape(uid, -1, rgbaColor=[0.0, 0.0, 0.0, 0.0], physicsClientId=client)


def _check_visuals(visuals: Mapping[str, str] | None, ids: set[str]) -> dict[str, str]:
    if visuals is None:
        return {}
    if not isinstance(visuals, Mapping):
        raise InputError(f"must be a mapping of entity id to look, got {visuals!r}",
                         field="visuals")
    looks = ("table", "hidden")
    for id, look in visuals.items():
        if id not in ids:
            raise InputError(f"no entity {id!r} in the world", field=f"visuals.{id}")
        if look not in looks:
            raise InputError(f"must be one of {list(looks)}, got {look!r}",
                             field=f"visuals.{id}")
    return dict(visuals)


def parse_body_shape(shape: Mapping[str, Any]) -> Shape:
    """A body's shape from a SPEC §2 shape mapping, or ``{parts: [{shape, pose}, ...]}``
    for a compound (an :class:`~kb_expect.errors.InputError` naming the field if bad).

    >>> parse_body_shape({"cylinder": {"radius": 0.2, "height": 1.0}}).kind
    'cylinder'
    """
    if isinstance(shape, Mapping) and set(shape) == {"parts"}:
        parts = shape["parts"]
        if not isinstance(parts, list) or not parts:
            raise InputError(f"must be a non-empty list, got {parts!r}", field="shape.parts")
        return Compound(tuple(
            (parse_shape(dict(part.get("shape", {})), f"shape.parts[{i}].shape", base=None,
                         allowed=()),
             Pose.parse(dict(part.get("pose", {"position": [0, 0, 0]})),
                        f"shape.parts[{i}].pose"))
            for i, part in enumerate(parts)))
    return parse_shape(dict(shape), "shape", base=None, allowed=())


def _primitive(pb: Any, shape: Shape) -> tuple[int, dict[str, Any]]:
    if isinstance(shape, Box):
        return pb.GEOM_BOX, {"halfExtents": [s / 2 for s in shape.size]}
    if isinstance(shape, Cylinder):
        return pb.GEOM_CYLINDER, {"radius": shape.radius, "height": shape.height}
    if isinstance(shape, Sphere):
        return pb.GEOM_SPHERE, {"radius": shape.radius}
    if isinstance(shape, Mesh):
        return pb.GEOM_MESH, {"vertices": np.asarray(shape.vertices, float).tolist()}
    raise InputError(f"cannot simulate a {shape.kind} shape", field="shape")


def _com(shape: Shape) -> np.ndarray:
    """The centre of mass in the entity's frame: its centre for a primitive, the
    volume-weighted centre of the parts for a compound (uniform density)."""
    if isinstance(shape, Compound):
        weights = np.array([volume_of(s) for s, _ in shape.parts])
        centres = np.array([p.position for _, p in shape.parts])
        if weights.sum() > 0:
            return np.asarray((weights[:, None] * centres).sum(axis=0) / weights.sum(), float)
        return np.asarray(centres.mean(axis=0), float)
    return np.zeros(3)


def _to_com(pose: Pose, com: np.ndarray) -> tuple[list[float], list[float]]:
    return (pose.position + pose.rotation @ com).tolist(), pose.orientation.tolist()


_PALETTE = {"Table": [0.55, 0.35, 0.2, 1], "Wall": [0.85, 0.85, 0.8, 1],
            "Door": [0.45, 0.3, 0.15, 1]}


def _colour(e: Entity) -> list[float]:
    """A colour per entity for the camera: by type for furniture, from the id otherwise."""
    if e.type in _PALETTE:
        return _PALETTE[e.type]
    h = sum(ord(ch) * (i + 1) for i, ch in enumerate(e.id)) % 360 / 360.0
    r, g, b = (0.5 + 0.45 * math.cos(2 * math.pi * (h + k / 3)) for k in range(3))
    return [r, g, b, 1.0]
