"""The mobile robot: a dynamic body driven by a velocity controller along a planned path.

:class:`MobileRobot` is a rigid body of its own shape and mass in a
:class:`~kb_expect.sim.world.SimWorld`. It is *driven*, never teleported: before every
physics step :meth:`MobileRobot.control` sets the base's velocity (a heading rate and a
forward speed, like a differential drive) and Bullet's contact solver does the rest, so the
robot is stopped by a wall it drives into and pushes a table it clips (with its own inertia
against the table's). The base does not tip over (its roll and pitch inertia is huge, its roll and
pitch rates are zeroed each step, and a tilt beyond about 2° is stood up again); position
and heading come from the physics.

**Force limit** (optional, ``max_force``): by default the base's velocity is *set* every
step, which is an unbounded force: whatever the robot meets is shoved aside at the
commanded speed however heavy it is, and a light object caught between the robot and
furniture is squeezed out at any speed. With ``max_force`` (N) the controller instead
pushes the base toward the commanded velocity with a horizontal force of at most
``max_force`` (``applyExternalForce`` at the centre of mass, the force that would reach the
wanted velocity in one step, capped), so the robot meets a table with a motor's strength
and its own inertia, and slows down or stalls against what it cannot move. The heading
rate is set as before.

The controller follows waypoints (:meth:`MobileRobot.follow`, typically a path from
:func:`kb_expect.sim.planner.plan_path`): it turns toward the next waypoint, drives at up to
``max_speed`` (0.3 m/s, the ``navigation`` source's default) while the heading error is
small, slows down on the last ``slow_down`` metres, and passes a waypoint within
``tolerance``. :meth:`MobileRobot.turn_to` turns in place to a heading.

**Safety stop** (the paper's laser scanner): while any person is within
``safety_distance`` (0.5 m) of the robot's footprint (its centre distance less its
``radius``), the commanded speed is zero, turning too; the robot resumes by itself once
nobody is that close. :attr:`MobileRobot.blocked` says whether it holds now.

**Look**: the camera sees the robot as a Husky (``pybullet_data``'s mobile base, scaled to a
footprint ``2 × radius`` long) carrying the parts of its shape that stand above the Husky
(:func:`kb_expect.sim.assets.robot_parts`); ``look="shape"`` shows the shape itself. Either
way the body collides as its shape: only the visual differs.

Navigation reports (SPEC §3) are returned by :meth:`MobileRobot.follow` (the ``navigation``
object: goal and path) and by :meth:`MobileRobot.control` once the goal is reached (``None``):
the harness puts them in the robot's ``agents`` entry.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from kb_expect.errors import InputError
from kb_expect.scene.transforms import yaw_quaternion
from kb_expect.sim.assets import robot_parts
from kb_expect.sim.world import SimWorld, parse_body_shape, yaw_of

__all__ = ["MobileRobot", "angle_difference"]

_UNSET: Any = object()


def angle_difference(a: float, b: float) -> float:
    """``a - b`` wrapped into (-π, π].

    >>> round(angle_difference(math.pi - 0.1, -math.pi + 0.1), 6)
    -0.2
    """
    d = (a - b) % (2 * math.pi)
    return d - 2 * math.pi if d > math.pi else d


class MobileRobot:
    """A robot base in a simulated world, driven by velocity.

    Parameters
    ----------
    sim:
        The world it drives in.
    start:
        Its ground point (x, y) at the start.
    yaw:
        Its heading at the start (radians about z).
    id:
        Its agent id (the robot's entry in SPEC ``agents``).
    shape:
        Its collision shape (a SPEC §2 shape or ``parts`` mapping, centred on the ground
        point at half the shape's height); default a cylinder of ``radius`` and 1 m.
    radius:
        The radius the planner inflates obstacles by and the safety stop measures from.
    mass:
        kg (the default 40 kg is a small service robot).
    max_speed, max_turn:
        Forward speed (m/s) and heading rate (rad/s) limits.
    safety_distance:
        The safety stop's distance (m) from the footprint.
    tolerance:
        A waypoint counts as reached within this distance (m).
    max_force:
        The drive's horizontal force limit (N), or ``None`` (the default) to set the
        velocity every step (see the module docstring).
    look:
        ``"husky"`` (the default) or ``"shape"``: what the camera sees (see the module
        docstring).
    """

    def __init__(self, sim: SimWorld, start: Sequence[float], yaw: float = 0.0, *,
                 id: str = "robot", shape: Mapping[str, Any] | None = None,
                 radius: float = 0.25, height: float = 1.0, mass: float = 40.0,
                 max_speed: float = 0.3, max_turn: float = 1.0,
                 safety_distance: float = 0.5, tolerance: float = 0.02,
                 slow_down: float = 0.3, friction: float = 0.3,
                 max_force: float | None = None, look: str = "husky") -> None:
        for name, value, low in (("radius", radius, 0.01), ("height", height, 0.01),
                                 ("max_speed", max_speed, 1e-3), ("max_turn", max_turn, 1e-3),
                                 ("safety_distance", safety_distance, 0.0),
                                 ("tolerance", tolerance, 1e-3), ("mass", mass, 1e-3)):
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < low:
                raise InputError(f"must be a number >= {low:g}, got {value!r}", field=name)
        if max_force is not None and (isinstance(max_force, bool) or not isinstance(
                max_force, (int, float)) or not math.isfinite(max_force) or max_force <= 0):
            raise InputError(f"must be a force in newtons > 0 or None, got {max_force!r}",
                             field="max_force")
        if look not in ("husky", "shape"):
            raise InputError(f"must be 'husky' or 'shape', got {look!r}", field="look")
        self.sim = sim
        self.mass = float(mass)
        self.max_force = None if max_force is None else float(max_force)
        self.id = id
        self.radius = float(radius)
        self.height = float(height)
        self.max_speed = float(max_speed)
        self.max_turn = float(max_turn)
        self.safety_distance = float(safety_distance)
        self.tolerance = float(tolerance)
        self.slow_down = float(slow_down)
        self.shape = dict(shape) if shape is not None else {
            "cylinder": {"radius": self.radius, "height": self.height}}
        z = self.height / 2 + 0.002
        parsed = parse_body_shape(self.shape)
        visual = robot_parts(parsed, self.radius, centre=self.height / 2) \
            if look == "husky" else None
        self.uid = sim.add_body(id, parsed, mass=mass, position=[start[0], start[1], z],
                                orientation=yaw_quaternion(yaw).tolist(), friction=friction,
                                visual=visual)
        # a base that does not tip: huge roll and pitch inertia, the yaw's of a solid disc
        sim.pb.changeDynamics(self.uid, -1, localInertiaDiagonal=[
            1e4, 1e4, 0.5 * mass * self.radius ** 2], physicsClientId=sim.client)
        self.path: list[tuple[float, float]] = []
        self.goal: Any = None
        self._target_yaw: float | None = None
        self.blocked = False
        self.moving = False

    # -- where it is -------------------------------------------------------------------------
    @property
    def position(self) -> tuple[float, float]:
        """Its ground point (x, y) now."""
        pos, _ = self.sim.pose_of(self.id)
        return float(pos[0]), float(pos[1])

    @property
    def yaw(self) -> float:
        """Its heading now (radians)."""
        return yaw_of(self.sim.pose_of(self.id)[1])

    def agent_entry(self, digits: int = 3) -> dict[str, Any]:
        """Its SPEC §3 ``agents`` entry: the ground point and the heading."""
        x, y = self.position
        half = self.yaw / 2
        return {"position": [round(x, digits) + 0.0, round(y, digits) + 0.0, 0.0],
                "orientation": [0.0, 0.0, round(math.sin(half), 4) + 0.0,
                                round(math.cos(half), 4) + 0.0]}  # + 0.0: no -0.0

    @property
    def busy(self) -> bool:
        """Whether it still has a path to follow or a turn to make."""
        return bool(self.path) or self._target_yaw is not None

    # -- commands ----------------------------------------------------------------------------
    def follow(self, path: Iterable[Sequence[float]], goal: Any = _UNSET) -> dict[str, Any]:
        """Start following ``path`` (waypoints, the first one where the robot is) toward
        ``goal`` (a region id or ``[x, y]``; default the path's end); return the SPEC §3
        ``navigation`` object."""
        points = [(float(p[0]), float(p[1])) for p in path]
        if not points:
            raise InputError("must have at least one waypoint", field="path")
        self.path = points[1:] if len(points) > 1 else points
        self.goal = [points[-1][0], points[-1][1]] if goal is _UNSET else goal
        self._target_yaw = None
        return {"goal": self.goal, "path": [[round(x, 3), round(y, 3)] for x, y in points]}

    def turn_to(self, yaw: float) -> None:
        """Turn in place to heading ``yaw`` (and drop any path)."""
        self.path = []
        self._target_yaw = float(yaw)

    def stop(self) -> None:
        """Drop the path and the turn, and stand still."""
        self.path = []
        self._target_yaw = None

    # -- the controller, once per physics step -----------------------------------------------
    def control(self, people: Iterable[Sequence[float]] = ()) -> dict[str, Any] | None | Any:
        """Set the base velocity for the next physics step.

        ``people`` are the ground points of the people in the world (whether or not the
        sensor sees them: the safety scanner sees all around). Returns ``None`` in the step
        the goal of a path is reached (the SPEC §3 ``navigation: null`` report), otherwise
        :data:`NOTHING`.
        """
        pb, c = self.sim.pb, self.sim.client
        pos, orn = pb.getBasePositionAndOrientation(self.uid, physicsClientId=c)
        yaw = yaw_of(orn)
        x, y = float(pos[0]), float(pos[1])
        self.blocked = any(math.hypot(px - x, py - y) - self.radius <= self.safety_distance
                           for px, py, *_ in people)
        speed, turn, report = 0.0, 0.0, NOTHING
        if self._target_yaw is not None:
            err = angle_difference(self._target_yaw, yaw)
            if abs(err) < 0.02:
                self._target_yaw = None
            else:
                turn = max(-self.max_turn, min(self.max_turn, 2.0 * err))
        elif self.path:
            tx, ty = self.path[0]
            dist = math.hypot(tx - x, ty - y)
            if dist <= self.tolerance:
                self.path.pop(0)
                if not self.path:
                    report = None
            else:
                err = angle_difference(math.atan2(ty - y, tx - x), yaw)
                turn = max(-self.max_turn, min(self.max_turn, 2.0 * err))
                left = dist + sum(math.dist(a, b) for a, b in zip(self.path, self.path[1:]))
                if abs(err) < math.radians(30):
                    speed = self.max_speed * math.cos(err) * min(1.0, max(
                        0.15, left / self.slow_down))
        if self.blocked:
            speed, turn = 0.0, 0.0
        self.moving = speed > 0 or turn != 0
        v, _ = pb.getBaseVelocity(self.uid, physicsClientId=c)
        if abs(orn[0]) + abs(orn[1]) > 0.02:  # tilted by more than about 2°: stand it up
            pb.resetBasePositionAndOrientation(self.uid, pos, yaw_quaternion(yaw).tolist(),
                                               physicsClientId=c)
        want = (speed * math.cos(yaw), speed * math.sin(yaw))
        if self.max_force is None:
            pb.resetBaseVelocity(self.uid, [want[0], want[1], min(float(v[2]), 0.0)],
                                 [0.0, 0.0, turn], physicsClientId=c)
            return report
        pb.resetBaseVelocity(self.uid, [float(v[0]), float(v[1]), min(float(v[2]), 0.0)],
                             [0.0, 0.0, turn], physicsClientId=c)
        push = self.mass / self.sim.time_step
        fx, fy = push * (want[0] - float(v[0])), push * (want[1] - float(v[1]))
        norm = math.hypot(fx, fy)
        if norm > self.max_force:
            fx, fy = fx * self.max_force / norm, fy * self.max_force / norm
        pb.applyExternalForce(self.uid, -1, [fx, fy, 0.0], list(pos), pb.WORLD_FRAME,
                              physicsClientId=c)
        return report


NOTHING: Any = _UNSET
"""What :meth:`MobileRobot.control` returns in a step with nothing to report."""

