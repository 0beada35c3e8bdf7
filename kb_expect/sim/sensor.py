"""The robot's object-detection sensor: what is in its field of view and line of sight.

:class:`DetectionSensor` sits on the robot at ``height`` above its ground point, looking
along the robot's heading. An entity is *detected* when at least one of its probe points
(its centre, the centre of its top face and four points of its footprint, each pulled in a
little from the bounds) is

* within ``range`` (horizontal distance from the sensor),
* within half of ``fov`` of the heading (horizontal angle), and
* in line of sight: a ray from the sensor to the point (one ``rayTestBatch`` for all the
  probes of a frame) hits that entity's own body first, or nothing at all before it.

The robot's own body is a body like any other: a ray that enters it (a point on the floor
just beside the robot, seen from a head above it) is blocked. A ray that starts inside it
(a sensor mounted within the body's shape) is not, since Bullet reports no hit on a convex
shape that a ray leaves. So a head at height ``H`` on the axis of a body of radius ``r``
and height ``h < H`` does not see the floor within ``r * H / (H - h)`` of the robot: 2.75 m
for :class:`~kb_expect.sim.robot.MobileRobot`'s defaults (0.25 m, 1 m) and this sensor's
1.1 m (the patrol's robot), 1.4 m for the kitchen's (0.3 m, 1.1 m, its head at 1.4 m).
Raise the head, or make the body lower, to see the floor nearer.

A frame (:meth:`DetectionSensor.detect`) is one SPEC §3 event's perception part: the
``pose`` of every detected entity (its true simulated pose, rounded to 0.1 mm), ``seen``
(the detected ids, sorted), the ``state`` of the detected doors, and the ``agents`` entries
of the people in view (their probe: the chest, 1.2 m up). Nothing outside the view is
reported, not even as unseen. Frames come at ``rate`` (2 Hz by default):
:meth:`DetectionSensor.due` tells the harness when.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from kb_expect.errors import InputError
from kb_expect.sim.world import SimWorld

__all__ = ["DetectionSensor"]


class DetectionSensor:
    """A field-of-view detector mounted on a robot.

    Parameters
    ----------
    sim:
        The world.
    mount:
        What it is mounted on: anything with ``position`` (x, y) and ``yaw`` (the robot).
    targets:
        The entity ids it can detect (default: every simulated entity but the floor).
    fov:
        Horizontal field of view (radians; default 100°).
    range:
        Detection range (m; default 4 m).
    height:
        Sensor height above the ground (m).
    rate:
        Frames per second.
    doors:
        The door ids whose state is reported when in view, with a callable giving the
        state facts of a door now.
    """

    def __init__(self, sim: SimWorld, mount: Any, *, targets: Iterable[str] | None = None,
                 fov: float = math.radians(100), range: float = 4.0, height: float = 1.1,
                 rate: float = 2.0, doors: Mapping[str, Any] | None = None) -> None:
        for name, value, low, high in (("fov", fov, 1e-3, 2 * math.pi),
                                       ("range", range, 0.05, 100.0),
                                       ("rate", rate, 0.01, 100.0),
                                       ("height", height, 0.0, 5.0)):
            if not isinstance(value, (int, float)) or not low <= value <= high:
                raise InputError(f"must be a number in [{low:g}, {high:g}], got {value!r}",
                                 field=name)
        self.sim = sim
        self.mount = mount
        ids = [i for i in sim.scene.entities() if i.id != "floor" and i.id in sim.bodies]
        wanted = None if targets is None else set(targets)
        self.targets = [e.id for e in ids if wanted is None or e.id in wanted]
        if wanted is not None and wanted - set(self.targets):
            raise InputError(f"not simulated: {sorted(wanted - set(self.targets))}",
                             field="targets")
        self.fov = float(fov)
        self.range = float(range)
        self.height = float(height)
        self.period = 1.0 / float(rate)
        self.doors = dict(doors or {})
        self._next = 0.0

    def due(self, t: float) -> bool:
        """Whether a frame is due at time ``t``; True once per period (the first at 0)."""
        if t + 1e-9 >= self._next:
            self._next += self.period
            while self._next <= t:
                self._next += self.period
            return True
        return False

    def eye(self) -> np.ndarray:
        """The sensor's position in the world."""
        x, y = self.mount.position
        return np.array([x, y, self.height])

    def in_view(self, point: Sequence[float]) -> bool:
        """Whether a point is within range and angle (line of sight not checked)."""
        eye = self.eye()
        dx, dy = float(point[0]) - eye[0], float(point[1]) - eye[1]
        dist = math.hypot(dx, dy)
        if dist > self.range:
            return False
        if dist < 1e-6:
            return True
        bearing = math.atan2(dy, dx) - self.mount.yaw
        bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
        return abs(bearing) <= self.fov / 2

    def _probes(self, id: str) -> list[list[float]]:
        pb, c = self.sim.pb, self.sim.client
        lo, hi = (np.asarray(v) for v in pb.getAABB(self.sim.uid(id), physicsClientId=c))
        mid = (lo + hi) / 2
        inset = (hi - lo) * 0.3
        top = hi[2] - min(0.01, (hi[2] - lo[2]) / 4)
        pts = [mid, [mid[0], mid[1], top]]
        for sx, sy in ((-1, -1), (1, -1), (-1, 1), (1, 1)):
            pts.append([mid[0] + sx * inset[0], mid[1] + sy * inset[1], mid[2]])
        return [list(map(float, p)) for p in pts]

    def visible(self, probes: Mapping[str, list[list[float]]]) -> set[str]:
        """The keys of ``probes`` (id → world points, with the id's body uid in
        :attr:`SimWorld.bodies`) that have a point in view and in line of sight."""
        eye = self.eye().tolist()
        rays: list[tuple[str, list[float]]] = [
            (id, p) for id, pts in probes.items() for p in pts if self.in_view(p)]
        if not rays:
            return set()
        pb, c = self.sim.pb, self.sim.client
        hits = pb.rayTestBatch([eye] * len(rays), [p for _, p in rays], physicsClientId=c)
        seen: set[str] = set()
        for (id, _), hit in zip(rays, hits):
            uid = hit[0]
            if uid == self.sim.bodies[id] or uid == -1:
                seen.add(id)
        return seen

    def detect(self, people: Mapping[str, Sequence[float]] | None = None) -> dict[str, Any]:
        """One perception frame (without ``t``): ``pose``, ``seen``, and ``state`` and
        ``agents`` when a door or a person is in view."""
        probes = {id: self._probes(id) for id in self.targets}
        person_probes = {}
        for pid, pos in (people or {}).items():
            if pid in self.sim.bodies:
                person_probes[pid] = [[float(pos[0]), float(pos[1]), 1.2]]
        seen = sorted(self.visible(probes))
        frame: dict[str, Any] = {"pose": {id: self.sim.pose(id) for id in seen},
                                 "seen": seen}
        doors = {d: dict(state()) for d, state in sorted(self.doors.items()) if d in seen}
        if doors:
            frame["state"] = doors
        in_view = sorted(self.visible(person_probes)) if person_probes else []
        if in_view:
            assert people is not None
            frame["agents"] = {p: {"position": [round(float(people[p][0]), 3),
                                                round(float(people[p][1]), 3), 0.0]}
                               for p in in_view}
        return frame
