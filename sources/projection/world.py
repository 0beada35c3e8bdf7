"""A PyBullet world built from the scene graph: one DIRECT client, built once, reused.

:class:`BulletWorld` connects its own DIRECT client and passes that client id on every call
(no global client, never shared across processes), then builds one body per entity:

* **the floor** (the scene's ``floor`` entity) is a fixed plane z = 0 with the configured
  ``floor_friction``;
* **fixed bodies** (mass 0) are static; a fixed mesh is loaded as a concave triangle mesh
  (``GEOM_FORCE_CONCAVE_TRIMESH``), which Bullet supports for static bodies only;
* **movable bodies** get their mass and lateral friction from the world file (default
  ``default_friction``). A movable mesh must be convex in Bullet, so it becomes a compound
  of convex hulls, one per connected piece of the mesh: one hull for a plain mesh, one per
  part for a convex decomposition such as the ocrtoc ``collision.obj`` files;
* **meshes reach PyBullet only as OBJ files this module writes** (into a temporary folder
  owned by the world) from the vertices and faces trimesh read, each connected piece an
  ``o`` group. PyBullet never parses a user's file: its own STL reader crashes the whole
  process (a segmentation fault) on an ASCII STL that trimesh reads without trouble;
* **parts** (SPEC ``parts``) become one compound collision shape with a frame per part;
* an entity without a shape (a point) is left out of the simulation.

The centre of mass of a box, cylinder or sphere is its centre; that of a mesh the centre of
its vertices' bounding box; that of a compound the bounding-box-volume-weighted mean of its
parts' centres. PyBullet's base pose is the centre-of-mass frame, so poses are converted at
this boundary: callers always give and get the entity's own pose (SPEC §1).

Bullet's own sleeping is disabled on every movable body (its criterion, 2 s below
0.22 m/s, is not the projection's), and overlapping pairs are kept in a deterministic
order. The projection puts bodies to sleep itself, once they have settled
(:mod:`kb_expect.sources.projection.settling`): :meth:`BulletWorld.sleep` and
:meth:`BulletWorld.wake`. Fixed bodies sleep from the start: a sleeping static body costs
nothing while the bodies on it sleep too, and still collides with every awake one. The state
right after building is saved once; :meth:`BulletWorld.restore` returns to it (the poses
and velocities) and wakes every movable body, because ``restoreState`` restores neither
Bullet's activation states nor its sleep timers (bullet3 issue #3993). Nor does it clear
the contact cache with which Bullet warm-starts its solver: a contact that existed at the
end of the rollout before (a cup resting on the table) starts the next one with that
rollout's last impulses, where a fresh world starts from none. So a rollout after others is
the same as in a fresh world to within about 0.1 mm, not bit for bit (measured on the
tests' table scene; this was so before copies and sleeping too), and the same sequence of
rollouts in the same world always gives the same numbers.

**Copies.** With ``copies`` = N > 1 the world holds N copies of every body except the
floor plane, copy k shifted by k × ``spacing`` along x (at least 100 m, and more than twice
the scene's size), so that N samples are simulated side by side by one ``stepSimulation``
(the per-step overhead is shared). Copies cannot touch: every body of copy k has
collision group and mask bit k (the shared floor has all of them), so they do not interact
even if a body rolls out of its copy's place. Poses given to and read from a copy are in
the scene's frame (:meth:`BulletWorld.place`, :meth:`BulletWorld.poses`). A copy's result
is the same as that of a world of its own to within about 10 µm, not bit for bit: Bullet
solves all contacts of a step together and stops iterating once the residual of all of
them is small, so one copy can take an iteration more or less because of another.
All copies of an entity are made by one ``createMultiBody`` call (``batchPositions``) and
share one collision shape. Building is still not free (measured: a box about 0.03 ms a
copy, a cylinder about 0.5 ms, because PyBullet turns each one into a convex hull, a mesh
next to nothing once its hull is made; connecting and the floor plane about 25 and 15 ms,
once per world), while a copy saves some 15 µs of per-step overhead, so only small scenes
get many copies (:meth:`~kb_expect.sources.projection.config.ProjectionConfig.copies_for`).

**Worlds that are refused before they are simulated** (each an
:class:`~kb_expect.errors.InputError`, which ``kb-expect project`` prints as the world's
error line and the monitor reports as the source's failure):

* more bodies than :attr:`kb_expect.base.limits.Limits.project_bodies` (1,000;
  ``KB_EXPECT_LIMITS="project_bodies=..."`` changes it);
* movable bodies that *start deep inside one another* (:class:`StartOverlapError`): two
  movable bodies whose penetration, as Bullet's own narrow phase measures it
  (``getClosestPoints``, which leaves the world's state alone), is deeper than
  ``overlap_fraction`` (half) of the thinner body's smallest extent and deeper than
  ``overlap_slack`` (1 cm). Perception noise of a few millimetres passes; a pile of boxes
  at one spot does not. Why refuse instead of simulating: such a world has no physical
  meaning (Bullet would shoot the bodies apart), and it is ruinous to step. PyBullet
  builds every body as a ``btMultiBody``, and on the first step after a body's contacts
  appear, ``btMultiBodyConstraintSolver::setupMultiBodyContactConstraint`` grows its
  Jacobian arrays by exactly one row's worth per contact row (``btAlignedObjectArray::
  resize``, which reallocates and zero-fills the whole array each time): that step costs
  the square of the number of contact rows. Measured here: 500 unit boxes at one spot make
  about 500,000 contact points; the first step of 40 such boxes takes 1.7 s, of 80 boxes
  51 s, and of 500 boxes hours. Later steps are cheap (the arrays keep their capacity), so
  worlds with many *touching* bodies are fine: a 10 × 10 grid of touching boxes projects in
  under a second per rollout. The check costs a bounding-box sweep and one narrow-phase
  query per pair of movable bodies whose boxes overlap; it stops at the first deep pair.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kb_expect.base.checks import over_limit
from kb_expect.base.extras import load_pybullet, stdout_muted
from kb_expect.base.limits import limits
from kb_expect.errors import InputError
from kb_expect.scene.graph import FLOOR_ID, Entity
from kb_expect.scene.shapes import Box, Compound, Cylinder, Mesh, Shape, Sphere, local_bounds
from kb_expect.scene.transforms import Array, Pose, quaternion_to_matrix

from .config import MAX_COPIES

__all__ = ["BulletWorld", "PhysicsLoadError", "StartOverlapError", "Body", "load_pybullet",
           "stdout_muted", "check_body_count", "copy_spacing", "MAX_COPIES"]

MIN_SPACING = 100.0
"""Copies of a scene are at least this far apart (m)."""

SPACING_MARGIN = 10.0
"""Metres added to twice a large scene's size for its copies' spacing (rounded up to a whole
metre), room for a body that rolls beyond its copy's bounds.

Neither this nor :data:`MIN_SPACING` is a setting of
:class:`~kb_expect.sources.projection.config.ProjectionConfig`: they say nothing about the
physics or about when a body counts as moved, only where the copies are laid out, and
copies do not collide with one another anyway (each has a collision bit of its own)."""


class PhysicsLoadError(InputError):
    """Raised when PyBullet cannot build a body of the world (a mesh it cannot read, a
    degenerate shape); the message names the entity."""


class StartOverlapError(PhysicsLoadError):
    """Raised when two movable bodies start deep inside one another (see the module
    docstring); the message names both and the depth."""


def check_body_count(entities: Iterable[Entity]) -> None:
    """Refuse a world with more simulated bodies (the entities with a shape; the floor
    plane is not counted) than :attr:`kb_expect.base.limits.Limits.project_bodies`."""
    n = sum(1 for e in entities if e.shape is not None)
    bound = limits().project_bodies
    if n > bound:
        raise over_limit(n, "entities", "project_bodies", bound, unit=" bodies")


def copy_spacing(entities: Iterable[Entity]) -> float:
    """How far apart copies of the scene are put (m): :data:`MIN_SPACING`, or twice the
    size of the scene's bodies (their bounds' largest extent) plus :data:`SPACING_MARGIN`,
    rounded up to a whole metre, when that is more."""
    boxes = []
    for e in entities:
        if e.shape is not None:
            try:
                boxes.append(e.bounds())
            except NotImplementedError:  # a shape Bullet cannot build either: it says so
                continue
    if not boxes:
        return MIN_SPACING
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    return max(MIN_SPACING, float(np.ceil(2.0 * float(np.max(hi - lo)) + SPACING_MARGIN)))


@dataclass(frozen=True, slots=True)
class Body:
    """One simulated entity: its PyBullet body ids (one per copy of the world; the floor,
    shared by all copies, has one) and its centre-of-mass offset (in the entity's frame)."""

    id: str
    uids: tuple[int, ...]
    movable: bool
    com: Array
    thickness: float = 0.0
    """The smallest extent of the body's bounding box in its own frame (m)."""

    @property
    def uid(self) -> int:
        """The body id in the first copy."""
        return self.uids[0]


def _com_of(shape: Shape) -> Array:
    """The centre of mass of ``shape`` in its own frame (see the module docstring): the
    bounds' centre, volume-weighted over parts by their bounds. Known difference, left for
    its own change: naive_physics uses :func:`kb_expect.scene.shapes.local_com` (a closed mesh's
    volume centroid, parts weighted by their volume), up to 2.8 cm away on the shared
    meshes, so the two sources judge slightly different bodies."""
    if isinstance(shape, Mesh):
        lo, hi = local_bounds(shape)
        return np.asarray((lo + hi) / 2.0, dtype=float)
    if isinstance(shape, Compound):
        centres, weights = [], []
        for part, pose in shape.parts:
            lo, hi = local_bounds(part)
            centres.append(pose.transform(((lo + hi) / 2.0)[None, :])[0])
            weights.append(float(np.prod(hi - lo)))
        return np.average(np.array(centres), axis=0, weights=np.array(weights))
    return np.zeros(3)


class BulletWorld:
    """The scene's bodies in a private PyBullet DIRECT client (see the module docstring).

    Use it as a context manager, or call :meth:`close`: the client is disconnected then.

    Parameters
    ----------
    entities:
        The scene's entities (the one with id ``floor`` becomes the floor plane).
    time_step, solver_iterations, gravity:
        The engine's settings.
    solver_residual:
        The squared residual at which Bullet's solver stops iterating within a step
        (``None``: PyBullet's default, 1e-7).
    default_friction, floor_friction:
        Lateral frictions of bodies that give none, and of the floor.
    overlap_fraction, overlap_slack:
        How deep two movable bodies may start inside one another (see the module
        docstring); ``overlap_fraction=None`` skips the check.
    copies:
        How many copies of the scene the world holds (1 to :data:`MAX_COPIES`; see the
        module docstring).

    Raises
    ------
    PhysicsLoadError
        When PyBullet cannot build a body; the client is closed again.
    StartOverlapError
        When movable bodies start deep inside one another.
    InputError
        When the world has more bodies than the limit (before PyBullet is started).
    """

    def __init__(self, entities: Iterable[Entity], *, time_step: float,
                 solver_iterations: int, gravity: float = 9.8,
                 default_friction: float = 0.5, floor_friction: float = 1.0,
                 overlap_fraction: float | None = 0.5, overlap_slack: float = 0.01,
                 copies: int = 1, solver_residual: float | None = None) -> None:
        entities = list(entities)
        check_body_count(entities)
        if not 1 <= copies <= MAX_COPIES:
            raise ValueError(f"copies must be from 1 to {MAX_COPIES}, got {copies}")
        self.copies = copies
        self.spacing = copy_spacing(entities) if copies > 1 else MIN_SPACING
        self.offsets: Array = np.array([[k * self.spacing, 0.0, 0.0] for k in range(copies)])
        self.pb: Any = load_pybullet()
        pb = self.pb
        self.client: int = pb.connect(pb.DIRECT)
        if self.client < 0:
            raise PhysicsLoadError("PyBullet could not start a DIRECT client")
        self.bodies: dict[str, Body] = {}
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self._objs: dict[int, tuple[Mesh, str]] = {}
        try:
            pb.setPhysicsEngineParameter(fixedTimeStep=time_step,
                                         numSolverIterations=solver_iterations,
                                         numSubSteps=0, deterministicOverlappingPairs=1,
                                         physicsClientId=self.client)
            if solver_residual is not None:
                pb.setPhysicsEngineParameter(solverResidualThreshold=solver_residual,
                                             physicsClientId=self.client)
            pb.setGravity(0.0, 0.0, -gravity, physicsClientId=self.client)
            for e in sorted(entities, key=lambda e: e.id):
                self._add(e, default_friction, floor_friction)
            self.movable: tuple[str, ...] = tuple(i for i, b in self.bodies.items()
                                                  if b.movable)
            if overlap_fraction is not None:
                self._refuse_deep_overlaps(overlap_fraction, overlap_slack)
            if copies > 1:
                self._separate_copies()
            self._movable_uids = [u for i in self.movable for u in self.bodies[i].uids]
            self._fixed_uids = [u for b in self.bodies.values() if not b.movable
                                for u in b.uids]
            self._state: int = pb.saveState(physicsClientId=self.client)
        except BaseException:
            self.close()
            raise
        finally:  # PyBullet has read the files
            self._objs.clear()
            if self._tmp is not None:
                self._tmp.cleanup()
                self._tmp = None

    # -- building ----------------------------------------------------------------------------
    def _call(self, entity: str, what: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            result = fn(*args, physicsClientId=self.client, **kwargs)
        except self.pb.error as exc:
            raise PhysicsLoadError(f"entity {entity!r}: PyBullet cannot {what} ({exc})") \
                from None
        if isinstance(result, int) and result < 0:
            raise PhysicsLoadError(f"entity {entity!r}: PyBullet cannot {what}")
        return result

    def _obj(self, entity: str, mesh: Mesh) -> str:
        """The OBJ file PyBullet reads for ``mesh`` (written once per mesh)."""
        key = id(mesh)
        if key in self._objs:
            return self._objs[key][1]
        if len(mesh.faces) == 0:
            raise PhysicsLoadError(f"entity {entity!r}: mesh {str(mesh.file)!r} has no faces")
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="kb-expect-projection-")
        path = Path(self._tmp.name) / f"mesh_{len(self._objs)}.obj"
        path.write_text(_obj_text(mesh.vertices, mesh.faces), encoding="ascii")
        self._objs[key] = (mesh, str(path))  # the mesh is kept, so its id stays unique
        return str(path)

    def _shape(self, entity: Entity) -> int:
        pb, shape = self.pb, entity.shape
        concave = entity.fixed
        if isinstance(shape, Compound):
            kinds, radii, halves, lengths, files, scales, flags, poss, orns = (
                [] for _ in range(9))
            for part, pose in shape.parts:
                kind, radius, half, length = _primitive(pb, part, entity.id)
                file = self._obj(entity.id, part) if isinstance(part, Mesh) else ""
                kinds.append(kind)
                radii.append(radius)
                halves.append(half)
                lengths.append(length)
                files.append(file)
                scales.append([1.0] * 3)
                flags.append(pb.GEOM_FORCE_CONCAVE_TRIMESH
                             if concave and isinstance(part, Mesh) else 0)
                poss.append(pose.position.tolist())
                orns.append(pose.orientation.tolist())
            return int(self._call(entity.id, "build its parts",
                                  pb.createCollisionShapeArray, shapeTypes=kinds,
                                  radii=radii, halfExtents=halves, lengths=lengths,
                                  fileNames=files, meshScales=scales, flags=flags,
                                  collisionFramePositions=poss,
                                  collisionFrameOrientations=orns))
        assert shape is not None
        kind, radius, half, length = _primitive(pb, shape, entity.id)
        if isinstance(shape, Mesh):
            return int(self._call(entity.id, f"load the mesh {str(shape.file)!r}",
                                  pb.createCollisionShape, pb.GEOM_MESH,
                                  fileName=self._obj(entity.id, shape),
                                  flags=pb.GEOM_FORCE_CONCAVE_TRIMESH if concave else 0))
        return int(self._call(entity.id, f"build its {shape.kind}", pb.createCollisionShape,
                              kind, radius=radius, halfExtents=half, height=length))

    def _add(self, entity: Entity, default_friction: float, floor_friction: float) -> None:
        pb = self.pb
        if entity.id == FLOOR_ID and entity.shape is None:
            plane = self._call(entity.id, "build the floor", pb.createCollisionShape,
                               pb.GEOM_PLANE, planeNormal=[0.0, 0.0, 1.0])
            uid = self._call(entity.id, "build the floor", pb.createMultiBody, 0.0, plane)
            friction = floor_friction
            body = Body(entity.id, (int(uid),), False, np.zeros(3))
        elif entity.shape is None:
            return
        else:
            com = _com_of(entity.shape)
            shape = self._shape(entity)
            # createMultiBody places the body's own frame (the entity's); reading and
            # resetting a pose later use the centre-of-mass frame (_com_pose)
            origin = [float(x) for x in entity.pose.position]
            where: dict[str, Any] = (
                {"basePosition": origin} if self.copies == 1 else
                {"batchPositions": [[x + dx for x, dx in zip(origin, offset)]
                                    for offset in self.offsets.tolist()]})
            made = self._call(entity.id, "create its body", pb.createMultiBody,
                              float(entity.mass), shape,
                              baseOrientation=[float(x) for x in entity.pose.orientation],
                              baseInertialFramePosition=com.tolist(), **where)
            uids = (int(made),) if self.copies == 1 else tuple(int(u) for u in made)
            friction = default_friction if entity.friction is None else entity.friction
            lo, hi = local_bounds(entity.shape)
            body = Body(entity.id, uids, not entity.fixed, com, float(np.min(hi - lo)))
        for uid in body.uids:
            self._call(entity.id, "set its dynamics", pb.changeDynamics, uid, -1,
                       lateralFriction=float(friction),
                       activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING)
        self.bodies[entity.id] = body

    def _separate_copies(self) -> None:
        """Give every body of copy k collision group and mask bit k, the floor all bits:
        bodies of different copies never collide."""
        pb, client = self.pb, self.client
        every = (1 << self.copies) - 1
        for body in self.bodies.values():
            for k, uid in enumerate(body.uids):
                bits = every if len(body.uids) == 1 else 1 << k
                pb.setCollisionFilterGroupMask(uid, -1, bits, bits, physicsClientId=client)

    def _refuse_deep_overlaps(self, fraction: float, slack: float) -> None:
        """Raise :class:`StartOverlapError` for the first pair of movable bodies (in the
        order of their ids) that start deeper inside one another than allowed."""
        pb, client = self.pb, self.client
        bodies = [self.bodies[i] for i in self.movable]
        if len(bodies) < 2:
            return
        boxes = np.array([np.concatenate(pb.getAABB(b.uid, physicsClientId=client))
                          for b in bodies])
        lo, hi = boxes[:, :3], boxes[:, 3:]
        for i, a in enumerate(bodies[:-1]):
            near = np.nonzero((lo[i + 1:] <= hi[i]).all(axis=1)
                              & (hi[i + 1:] >= lo[i]).all(axis=1))[0]
            for j in (near + i + 1).tolist():
                b = bodies[j]
                points = pb.getClosestPoints(a.uid, b.uid, 0.0, physicsClientId=client)
                depth = -min((p[8] for p in points), default=0.0)
                allowed = max(slack, fraction * min(a.thickness, b.thickness))
                if depth > allowed:
                    share = "half" if fraction == 0.5 else f"{fraction:g} ×"
                    raise StartOverlapError(
                        f"movable bodies {a.id!r} and {b.id!r} start {depth:.3g} m inside one "
                        f"another, more than {share} the thinner one's size "
                        f"({min(a.thickness, b.thickness):.3g} m); a physics projection needs "
                        "bodies that at most touch", field="entities")

    # -- using -------------------------------------------------------------------------------
    def restore(self) -> None:
        """Return to the state saved right after building (no velocities, no contacts),
        every movable body awake and fixed bodies asleep (see the module docstring)."""
        self.pb.restoreState(stateId=self._state, physicsClientId=self.client)
        self.wake(self._movable_uids)
        self.sleep(self._fixed_uids)

    def place(self, poses: Mapping[str, Pose], copy: int = 0) -> None:
        """Put the named bodies of copy ``copy`` at these entity poses (in the scene's
        frame), at rest. The floor plane, shared by all copies, is placed with copy 0."""
        pb, client = self.pb, self.client
        offset = self.offsets[copy]
        for id, pose in poses.items():
            body = self.bodies[id]
            if copy >= len(body.uids):
                continue
            position, orientation = _com_pose(pose, body.com)
            if copy:
                position = [x + float(dx) for x, dx in zip(position, offset)]
            uid = body.uids[copy]
            pb.resetBasePositionAndOrientation(uid, position, orientation,
                                               physicsClientId=client)
            pb.resetBaseVelocity(uid, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                                 physicsClientId=client)

    def step(self) -> None:
        """One simulation step (of every copy)."""
        self.pb.stepSimulation(physicsClientId=self.client)

    def sleep(self, uids: Iterable[int]) -> None:
        """Put these bodies to sleep: Bullet no longer moves them or solves their contacts
        while no awake body's bounding box overlaps theirs."""
        pb, client = self.pb, self.client
        state = pb.ACTIVATION_STATE_ENABLE_SLEEPING | pb.ACTIVATION_STATE_SLEEP
        for uid in uids:
            pb.changeDynamics(uid, -1, activationState=state, physicsClientId=client)

    def wake(self, uids: Iterable[int]) -> None:
        """Wake these bodies, with Bullet's own sleeping disabled again."""
        pb, client = self.pb, self.client
        state = pb.ACTIVATION_STATE_WAKE_UP | pb.ACTIVATION_STATE_DISABLE_SLEEPING
        for uid in uids:
            pb.changeDynamics(uid, -1, activationState=state, physicsClientId=client)

    def poses(self, ids: Iterable[str], copy: int = 0) -> dict[str, Pose]:
        """The current entity poses of the named bodies of copy ``copy``, in the scene's
        frame."""
        pb, client = self.pb, self.client
        offset = self.offsets[copy]
        out = {}
        for id in ids:
            body = self.bodies[id]
            position, orientation = pb.getBasePositionAndOrientation(body.uids[copy],
                                                                     physicsClientId=client)
            q = np.array(orientation, dtype=float)
            q = q / np.linalg.norm(q)
            if q[3] < 0:
                q = -q
            p = np.array(position, dtype=float) - quaternion_to_matrix(q) @ body.com - offset
            out[id] = Pose(p, q)
        return out

    def close(self) -> None:
        """Disconnect the client (closing twice does nothing)."""
        client, self.client = getattr(self, "client", -1), -1
        if client >= 0:
            try:
                self.pb.disconnect(physicsClientId=client)
            except self.pb.error:
                pass

    def __enter__(self) -> BulletWorld:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _com_pose(pose: Pose, com: Array) -> tuple[list[float], list[float]]:
    """PyBullet's base pose (the centre-of-mass frame) of an entity at ``pose``."""
    position = pose.position + quaternion_to_matrix(pose.orientation) @ com \
        if com.any() else pose.position
    return [float(x) for x in position], [float(x) for x in pose.orientation]


def _primitive(pb: Any, shape: Shape, entity: str) -> tuple[int, float, list[float], float]:
    """(type, radius, half extents, length) of one non-compound shape."""
    if isinstance(shape, Box):
        return pb.GEOM_BOX, 0.0, [s / 2.0 for s in shape.size], 0.0
    if isinstance(shape, Cylinder):
        return pb.GEOM_CYLINDER, shape.radius, [0.0] * 3, shape.height
    if isinstance(shape, Sphere):
        return pb.GEOM_SPHERE, shape.radius, [0.0] * 3, 0.0
    if isinstance(shape, Mesh):
        return pb.GEOM_MESH, 0.0, [0.0] * 3, 0.0
    raise PhysicsLoadError(f"entity {entity!r}: a {shape.kind!r} shape cannot be simulated")


def _pieces(n_vertices: int, faces: NDArray[np.int64]) -> list[NDArray[np.int64]]:
    """The faces grouped by connected piece (faces sharing a vertex are connected)."""
    parent = np.arange(n_vertices)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = int(parent[i])
        return i

    for a, b, c in faces.tolist():
        ra, rb, rc = root(a), root(b), root(c)
        parent[rb] = ra
        parent[root(rc)] = ra
    labels = np.array([root(int(f[0])) for f in faces])
    return [faces[labels == label] for label in dict.fromkeys(labels.tolist())]


def _obj_text(vertices: Array, faces: NDArray[np.int64]) -> str:
    """A Wavefront OBJ of the mesh, one ``o`` group per connected piece."""
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices.tolist()]
    for k, piece in enumerate(_pieces(len(vertices), faces)):
        lines.append(f"o piece_{k}")
        lines.extend(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in piece.tolist())
    return "\n".join(lines) + "\n"
