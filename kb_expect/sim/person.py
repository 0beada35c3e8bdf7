"""A scripted person: kinematic, walking waypoints, opening doors, carrying objects.

A :class:`Person` is a standing cylinder (0.2 m radius, 1.7 m tall) with no dynamics of its
own: the harness moves it each step (:meth:`Person.update`) by resetting its pose, so it
pushes light things aside but is never pushed (people are not simulated, they are
scripted). That cylinder is what collides and what the sensor's rays meet; what the camera
sees (``look="humanoid"``, the default) is ``pybullet_data``'s humanoid of the same height
(:func:`kb_expect.sim.assets.humanoid_parts`), a visual-only body moved with it and facing
its heading, while the cylinder is drawn transparent; ``look="shape"`` shows the cylinder.

Its script is a queue of actions, done one after another:

* :meth:`Person.walk` to waypoints at ``speed`` (1 m/s by default), facing the way it goes;
* :meth:`Person.wait` some seconds;
* :meth:`Person.open_door`: the door's state becomes ``open: true`` and the door body stops
  colliding (and blocking the sensor's rays): the door is open, its world pose unchanged;
* :meth:`Person.pick_up`: the object is held at the person's hand (0.35 m in front, 1.0 m
  up), moved with it each step, and does not collide with it;
* :meth:`Person.put_down`: the object is placed at a pose and released to the physics.

Examples
--------
>>> from kb_expect.sim.world import SimWorld
>>> world = {"format": "kb-expect/world@1", "name": "hall", "entities": [],
...          "agents": [{"id": "anna", "type": "Person", "position": [0, 0, 0]}]}
>>> with SimWorld(world) as sim:
...     anna = Person(sim, "anna", (0.0, 0.0)).walk([(1.0, 0.0)]).wait(1.0)
...     for _ in range(240 * 3):
...         anna.update(1 / 240)
...     anna.position, anna.idle
((1.0, 0.0), True)
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, MutableMapping, Sequence
from typing import Any, Self

from kb_expect.errors import InputError
from kb_expect.scene.transforms import yaw_quaternion
from kb_expect.sim.assets import humanoid_parts
from kb_expect.sim.world import SimWorld

__all__ = ["Person"]

Action = Callable[[float], bool]
"""One step of an action, given dt; True when the action is done."""


class Person:
    """A scripted person in a simulated world (see the module docstring).

    Parameters
    ----------
    sim:
        The world (the person gets a body of its own, id ``id``).
    id:
        The agent id, as in the world's ``agents``.
    start:
        The ground point (x, y) at the start.
    speed:
        Walking speed (m/s).
    doors:
        The doors' state facts by door id, shared with the harness (what the sensor reports);
        :meth:`open_door` changes them.
    look:
        ``"humanoid"`` (the camera sees the humanoid asset) or ``"shape"`` (the cylinder).

    Attributes
    ----------
    uid:
        The cylinder's body (what collides).
    look_uid:
        The humanoid's visual-only body, or ``None`` with ``look="shape"``.
    """

    def __init__(self, sim: SimWorld, id: str, start: Sequence[float], *, speed: float = 1.0,
                 radius: float = 0.2, height: float = 1.7,
                 doors: MutableMapping[str, dict[str, Any]] | None = None,
                 look: str = "humanoid") -> None:
        if not isinstance(speed, (int, float)) or not 0 < speed <= 5:
            raise InputError(f"must be in (0, 5] m/s, got {speed!r}", field="speed")
        if look not in ("humanoid", "shape"):
            raise InputError(f"must be 'humanoid' or 'shape', got {look!r}", field="look")
        self.sim = sim
        self.id = id
        self.speed = float(speed)
        self.height = float(height)
        self.doors = doors if doors is not None else {}
        self.x, self.y = float(start[0]), float(start[1])
        self.heading = 0.0
        self.uid = sim.add_body(id, {"cylinder": {"radius": radius, "height": height}},
                                mass=0.0, position=[self.x, self.y, height / 2],
                                rgba=(0.2, 0.4, 0.8, 1.0),
                                visual="hidden" if look == "humanoid" else None)
        self.look_uid: int | None = None
        if look == "humanoid":
            self.look_uid = sim.add_visual(f"{id}/look", humanoid_parts(self.height),
                                           position=[self.x, self.y, 0.0])
        self.carrying: str | None = None
        self._queue: deque[Action] = deque()

    # -- where it is -------------------------------------------------------------------------
    @property
    def position(self) -> tuple[float, float]:
        """Its ground point (x, y)."""
        return (round(self.x, 6), round(self.y, 6))

    @property
    def idle(self) -> bool:
        """Whether its script is done."""
        return not self._queue

    def hand(self) -> list[float]:
        """Where a carried object is held: 0.35 m ahead, 1.0 m up."""
        return [self.x + 0.35 * math.cos(self.heading),
                self.y + 0.35 * math.sin(self.heading), 1.0]

    # -- the script --------------------------------------------------------------------------
    def walk(self, waypoints: Iterable[Sequence[float]]) -> Self:
        """Walk to each waypoint in turn."""
        for p in waypoints:
            self._queue.append(self._walker(float(p[0]), float(p[1])))
        return self

    def wait(self, seconds: float) -> Self:
        """Stand still for ``seconds``."""
        left = [float(seconds)]

        def step(dt: float) -> bool:
            left[0] -= dt
            return left[0] <= 1e-9
        self._queue.append(step)
        return self

    def open_door(self, door: str) -> Self:
        """Open ``door`` (its state ``open: true``, ``locked: false``; no longer colliding)."""
        def step(dt: float) -> bool:
            uid = self.sim.uid(door)
            self.doors.setdefault(door, {}).update(open=True, locked=False)
            self.sim.pb.setCollisionFilterGroupMask(uid, -1, 0, 0,
                                                    physicsClientId=self.sim.client)
            return True
        self._queue.append(step)
        return self

    def pick_up(self, id: str) -> Self:
        """Take ``id`` in the hand and carry it from now on."""
        def step(dt: float) -> bool:
            uid = self.sim.uid(id)
            self.sim.pb.setCollisionFilterPair(uid, self.uid, -1, -1, 0,
                                               physicsClientId=self.sim.client)
            self.carrying = id
            return True
        self._queue.append(step)
        return self

    def put_down(self, position: Sequence[float],
                 orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0)) -> Self:
        """Place the carried object at a pose and let go of it."""
        def step(dt: float) -> bool:
            if self.carrying is None:
                raise InputError(f"{self.id} carries nothing to put down", field="put_down")
            self.sim.place(self.carrying, position, orientation)
            self.carrying = None
            return True
        self._queue.append(step)
        return self

    def then(self, action: Callable[[], Any]) -> Self:
        """Run ``action()`` once, in the script's order (to mark a moment, say)."""
        def step(dt: float) -> bool:
            action()
            return True
        self._queue.append(step)
        return self

    def until(self, condition: Callable[[], bool]) -> Self:
        """Stand still until ``condition()`` is true (asked once every step)."""
        self._queue.append(lambda dt: bool(condition()))
        return self

    def interrupt(self) -> None:
        """Drop the rest of the script (what the person does now stops at once)."""
        self._queue.clear()

    def _walker(self, tx: float, ty: float) -> Action:
        def step(dt: float) -> bool:
            dx, dy = tx - self.x, ty - self.y
            d = math.hypot(dx, dy)
            move = self.speed * dt
            if d <= move:
                self.x, self.y = tx, ty
                return True
            self.heading = math.atan2(dy, dx)
            self.x += dx / d * move
            self.y += dy / d * move
            return False
        return step

    # -- once per physics step ---------------------------------------------------------------
    def update(self, dt: float) -> None:
        """Advance the script by ``dt`` and move the body (and what it carries)."""
        while self._queue:
            if not self._queue[0](dt):
                break
            self._queue.popleft()  # done: the next action starts in the same step
        pb, c = self.sim.pb, self.sim.client
        q = yaw_quaternion(self.heading).tolist()
        pb.resetBasePositionAndOrientation(self.uid, [self.x, self.y, self.height / 2], q,
                                           physicsClientId=c)
        if self.look_uid is not None:
            self.sim.move_visual(f"{self.id}/look", [self.x, self.y, 0.0], q)
        if self.carrying is not None:
            self.sim.place(self.carrying, self.hand(), q)
