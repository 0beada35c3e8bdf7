"""The simulation loop: physics, robot, sensor and people, recorded as SPEC events.

A :class:`Harness` owns one :class:`~kb_expect.sim.world.SimWorld` and the
:class:`~kb_expect.sim.recording.Recording` it fills. A scenario builds its world as SPEC
§2 data, adds the robot, its sensor and the people, schedules timed actions, and runs:

>>> world = {"format": "kb-expect/world@1", "name": "corridor", "entities": [
...     {"id": "cup", "type": "Cup", "pose": {"position": [2.0, 0.0, 0.05]},
...      "shape": {"cylinder": {"radius": 0.04, "height": 0.1}}, "mass": 0.2}],
...     "agents": [{"id": "robot", "type": "Robot", "position": [0, 0, 0]}]}
>>> with Harness(world) as h:
...     robot = h.add_robot((0.0, 0.0), radius=0.2, height=0.5)
...     sensor = h.add_sensor(range=3.0)
...     path = h.drive_to((1.0, 0.0), bounds=((-1, -1), (3, 1)))
...     h.at(2.0, lambda h: h.mark("halfway"))
...     rec = h.run(6.0)
>>> rec.events[0]["seen"], rec.moments
(['cup'], {'halfway': 2.0})
>>> round(rec.events[-1]["agents"]["robot"]["position"][0], 1)
1.0

Each physics step (``time_step``, 1/240 s) runs, in order: the actions due (:meth:`at`),
the people's scripts (:meth:`Person.update`), the robot's controller (given every person's
position, for the safety stop), ``stepSimulation``; then, when the sensor is due (its
``rate``), one event: ``t`` (rounded to 1 ms), the sensor's frame (``pose``, ``seen``,
``state`` of doors in view, ``agents`` of people in view), and the robot's own pose in
``agents``. Navigation reports (SPEC §3: the ``navigation`` object when a path starts,
``null`` at its goal) go into the robot's entry of the next event when ``navigation`` is on.
The monitor is never called here: replay the recording afterwards.

The same world, script and seed give the same events, byte for byte: PyBullet ``DIRECT`` is
deterministic for the same sequence of calls, and every number written is rounded.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from types import TracebackType
from typing import Any

from kb_expect.errors import InputError
from kb_expect.sim.camera import snapshot
from kb_expect.sim.person import Person
from kb_expect.sim.planner import OccupancyGrid, occupancy_grid, plan_path
from kb_expect.sim.recording import Recording
from kb_expect.sim.robot import NOTHING, MobileRobot
from kb_expect.sim.sensor import DetectionSensor
from kb_expect.sim.world import SimWorld

__all__ = ["Harness"]

Action = Callable[["Harness"], Any]
"""A timed action: called with the harness once, when its time comes."""


class Harness:
    """A scenario's simulation: world, robot, sensor, people, timed actions, recording.

    Parameters
    ----------
    world:
        SPEC §2 world data: what is simulated and what ``world.yaml`` will hold. The robot
        and every person must be among its ``agents``.
    time_step:
        Physics step (s).
    navigation:
        Whether to report the robot's navigation (SPEC §3) in its ``agents`` entry.
    visuals:
        What the camera sees of some entities, by id (``"table"``: the textured table
        asset; see :class:`~kb_expect.sim.world.SimWorld`); the physics is the same.

    Attributes
    ----------
    sim:
        The PyBullet world (``sim.pb``, ``sim.client`` for direct calls).
    recording:
        What is recorded (its ``world`` is ``world``).
    doors:
        Each door's state facts now (the world's ``state`` at first); :meth:`Person.open_door`
        and the sensor share it.
    robot, sensor:
        Set by :meth:`add_robot` and :meth:`add_sensor`.
    people:
        The scripted people by id.
    """

    def __init__(self, world: Mapping[str, Any], *, time_step: float = 1.0 / 240.0,
                 navigation: bool = False, visuals: Mapping[str, str] | None = None) -> None:
        self.sim = SimWorld(world, time_step=time_step, visuals=visuals)
        self.recording = Recording(world=dict(world))
        self.navigation = bool(navigation)
        self.doors: dict[str, dict[str, Any]] = {
            e.id: dict(e.state) for e in self.sim.scene.entities()
            if self.sim.scene.is_a(e.type, "Door") or e.type == "Door"}
        self._agents = {a.id for a in self.sim.scene.agents()}
        self.robot: MobileRobot | None = None
        self.sensor: DetectionSensor | None = None
        self.people: dict[str, Person] = {}
        self._actions: list[tuple[float, int, Action]] = []
        self._pending_nav: list[dict[str, Any] | None] = []
        self._steps = 0

    @property
    def time(self) -> float:
        """Simulated seconds so far (steps × time_step, without accumulated rounding)."""
        return self._steps * self.sim.time_step

    # -- the cast ----------------------------------------------------------------------------
    def _check_agent(self, id: str) -> None:
        if id not in self._agents:
            raise InputError(f"{id!r} is not among the world's agents {sorted(self._agents)}",
                             field="agents")

    def add_robot(self, start: Sequence[float], yaw: float = 0.0, *, id: str = "robot",
                  **options: Any) -> MobileRobot:
        """Add the robot (see :class:`~kb_expect.sim.robot.MobileRobot` for ``options``)."""
        self._check_agent(id)
        self.robot = MobileRobot(self.sim, start, yaw, id=id, **options)
        return self.robot

    def add_sensor(self, **options: Any) -> DetectionSensor:
        """Mount the detection sensor on the robot (see
        :class:`~kb_expect.sim.sensor.DetectionSensor` for ``options``); it sees the world's
        entities and reports the doors' states from :attr:`doors`; the robot's own body
        hides what is behind it from the sensor, as any other body does."""
        if self.robot is None:
            raise InputError("add the robot before its sensor", field="sensor")
        doors = {d: (lambda d=d: self.doors[d]) for d in self.doors}
        self.sensor = DetectionSensor(self.sim, self.robot, doors=doors, **options)
        return self.sensor

    def add_person(self, id: str, start: Sequence[float], **options: Any) -> Person:
        """Add a scripted person (see :class:`~kb_expect.sim.person.Person`); script it
        through the returned object (``walk``, ``open_door``, ``pick_up``, ...)."""
        self._check_agent(id)
        person = Person(self.sim, id, start, doors=self.doors, **options)
        self.people[id] = person
        return person

    # -- the script --------------------------------------------------------------------------
    def at(self, t: float, action: Action) -> None:
        """Call ``action(harness)`` once, at the first step at or after ``t``."""
        if not isinstance(t, (int, float)) or not math.isfinite(t) or t < 0:
            raise InputError(f"must be a finite time >= 0, got {t!r}", field="t")
        self._actions.append((float(t), len(self._actions), action))
        self._actions.sort()

    def mark(self, moment: str) -> None:
        """Mark a moment of the scenario now (rounded to 1 ms, as the events)."""
        self.recording.mark(moment, round(self.time, 3))

    def grid(self, **options: Any) -> OccupancyGrid:
        """The occupancy grid of the world for the robot (its radius and height), see
        :func:`~kb_expect.sim.planner.occupancy_grid`."""
        if self.robot is None:
            raise InputError("add the robot first", field="robot")
        options.setdefault("radius", self.robot.radius)
        options.setdefault("height", self.robot.height)
        return occupancy_grid(self.recording.world, **options)

    def drive_to(self, goal: Sequence[float], *, name: Any = None,
                 grid: OccupancyGrid | None = None, **options: Any) -> list[tuple[float, float]]:
        """Plan a path from the robot to ``goal`` (x, y) and start following it; the goal is
        reported as ``name`` (a region id) if given. Returns the path."""
        if self.robot is None:
            raise InputError("add the robot first", field="robot")
        path = plan_path(grid or self.grid(**options), self.robot.position, goal)
        report = self.robot.follow(path, [round(float(goal[0]), 3), round(float(goal[1]), 3)]
                                   if name is None else name)
        self._pending_nav.append(report)
        return path

    def frame(self, name: str, eye: Sequence[float], target: Sequence[float],
              **options: Any) -> None:
        """Render a camera picture now and keep it as ``frames/<name>.png``."""
        self.recording.frames[name] = snapshot(self.sim, eye, target, **options)

    # -- running -----------------------------------------------------------------------------
    def step(self) -> None:
        """One physics step, with everything due before it (see the module docstring)."""
        t = self.time
        while self._actions and self._actions[0][0] <= t + 1e-9:
            _, _, action = self._actions.pop(0)
            action(self)
        dt = self.sim.time_step
        for person in self.people.values():
            person.update(dt)
        if self.robot is not None:
            report = self.robot.control([p.position for p in self.people.values()])
            if report is not NOTHING:
                self._pending_nav.append(report)
        self.sim.step()
        self._steps += 1
        if self.sensor is not None and self.sensor.due(self.time):
            self._record()

    def _record(self) -> None:
        assert self.sensor is not None and self.robot is not None
        people = {pid: p.position for pid, p in self.people.items()}
        event: dict[str, Any] = {"t": round(self.time, 3), **self.sensor.detect(people)}
        entry = self.robot.agent_entry()
        if self.navigation and self._pending_nav:
            entry["navigation"] = self._pending_nav[-1]
        self._pending_nav.clear()
        event["agents"] = {**event.get("agents", {}), self.robot.id: entry}
        self.recording.add_event(event)

    def run(self, until: float, *, progress: Callable[[float], None] | None = None,
            stop: Callable[[Harness], bool] | None = None) -> Recording:
        """Step until simulated time ``until`` (or until ``stop(harness)`` is true, checked
        every step); tell ``progress`` the fraction done about every simulated second.
        Returns :attr:`recording`."""
        if not isinstance(until, (int, float)) or not math.isfinite(until) or until < 0:
            raise InputError(f"must be a finite time >= 0, got {until!r}", field="until")
        per_second = max(1, round(1.0 / self.sim.time_step))
        total = max(1, round(until / self.sim.time_step))
        while self._steps < total:
            self.step()
            if stop is not None and stop(self):
                break
            if progress is not None and self._steps % per_second == 0:
                progress(min(1.0, self._steps / total))
        return self.recording

    def close(self) -> None:
        """Disconnect the simulation."""
        self.sim.close()

    def __enter__(self) -> Harness:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
