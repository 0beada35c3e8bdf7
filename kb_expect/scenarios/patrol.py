"""The patrol robot and the burglar (the paper's Figures 7 and 8), simulated.

An apartment at night (context ``phase: night``): a hallway (x 0-2 m, y 0-3 m) with the
locked front door in its west wall, a living room east of it (x 2-6 m) with a TV (12 kg)
on a TV stand, and a bedroom north of the living room; walls are fixed boxes 2 m tall, so
the planner, the physics and the sensor's rays all meet them, with doorways between the
rooms. Nobody else is home (no resident: the paper's five expectations are then exactly
five leaves, and the routine model of the ``human_activity`` source, a morning's, has
nothing to say at night). The burglar is an agent of the world from the start, standing
outside, where people are allowed at night.

The robot patrols three waypoints in a loop (:data:`WAYPOINTS`): the living room (looking
at the TV), the hallway by the door (looking at the door) and the hallway's south end
(looking at the doorway to the living room). Each leg is one navigation (SPEC §3: the
``navigation`` object at its start, ``null`` at the waypoint), so a robot standing at a
waypoint has no navigation expectation; at a waypoint it turns to look, then stays
:data:`STAY` (2 s). The world gives the robot's ``speed`` (:data:`ROBOT_SPEED`, its average
over a leg with the turns, below the 0.3 m/s it drives at), which makes the ``navigation``
source's T.

The burglar's script (:class:`Burglar`, a scripted
:class:`~kb_expect.sim.person.Person`):

1. He waits outside until the robot stands at the hallway waypoint, then opens the front
   door (``open: true, locked: false``) while the robot looks at it: the moment
   ``door_opened`` is the simulated time the door opened.
2. He walks through the hallway (not within the robot's safety distance) to the TV, picks
   it up (held in front of him, across), and waits with it by the TV stand, out of the
   robot's range, until the robot starts its next navigation, from the hallway's south end
   back to the living room.
3. He carries the TV toward the hallway, facing the robot, which sees the TV move and
   leave the living room (the moment ``tv_taken``: the TV's centre leaves the living
   room's box, in the simulation).
4. He comes within the robot's safety distance (the moment ``blocked``: the safety stop
   starts holding the robot while it navigates), steps round it, and stands still beside
   it, out of its sensor's view, until the robot's navigation has lasted more than twice
   its T (so the ``navigation`` expectation has decayed to 0), then slips out of the front
   door behind the robot's back.

The robot's last sight of the burglar and of the TV is then in the hallway, the TV moving,
and of the door, open: so the paper's curve (:attr:`PatrolScenario.paper`, the mean of its
five expectations) is 1 while all is well, drops at the open door and again at the person
in the hallway, drops further when the TV moves and leaves the living room, stays above 0
while the navigation is within T, and falls to 0 as the held navigation's expectation
decays.

Which "TV not moving" rule: the transient ``geometry:not_moving(tv)`` (the TV has not moved
since its previous detection), not the anchored ``geometry:unmoved_unattended(tv)``. The
anchored rule excuses a move made with a person near (the anchor moves along), and the
burglar carries the TV in his hands, so it never drops; the transient rule drops when the
robot sees the TV move, and because the robot never sees the TV standing still again it
stays low. The script keeps the TV out of view whenever it is still in the burglar's hands.

The seed perturbs the robot's start (±2 cm, ±0.05 rad), the burglar's start (±5 cm) and his
hesitations (each ±0.3 s), deterministically (``numpy.random.default_rng(seed)``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import numpy as np

from kb_expect.scenarios.base import ProgressCallback
from kb_expect.scene.transforms import yaw_quaternion
from kb_expect.sim.harness import Harness
from kb_expect.sim.person import Person
from kb_expect.sim.planner import path_length
from kb_expect.sim.recording import Recording
from kb_expect.sim.robot import angle_difference

__all__ = ["PatrolScenario", "Burglar", "Patrol", "apartment_world", "WAYPOINTS", "TV",
           "DOOR", "ROBOT", "BURGLAR", "ROBOT_SPEED", "STAY"]

TV = "tv"
"""The TV's entity id."""

DOOR = "front_door"
"""The front door's entity id."""

ROBOT = "robot"
"""The robot's agent id."""

BURGLAR = "burglar"
"""The burglar's agent id."""

ROBOT_SPEED = 0.18
"""The robot's average navigation speed in the world file (m/s): what T is made of. The
robot drives at up to 0.3 m/s, but turns on the spot at the start of each leg and slows
down at its end, so a leg takes about its length over 0.23 m/s."""

STAY = 2.0
LOOK_TOLERANCE = math.radians(4.0)
"""A look at a waypoint is done once the robot's heading is this close to it (rad)."""
"""Seconds the robot stays at a waypoint once it has turned to look."""

WAYPOINTS: tuple[tuple[str, tuple[float, float], float], ...] = (
    ("living_room", (3.0, 1.5), -0.45),
    ("hallway", (0.75, 2.35), math.atan2(1.5 - 2.35, 0.0 - 0.75)),
    ("hallway_south", (1.1, 0.85), math.atan2(1.5 - 0.85, 2.0 - 1.1)),
)
"""The patrol's waypoints, in order: (name, (x, y), heading to look at when there). A
name that is a region of the world is the navigation's goal (SPEC §3); any other goal is
reported as its point."""

REGIONS = ("hallway", "living_room", "bedroom", "outside")
"""The apartment's regions (and the world outside)."""

TV_STAND_AT = (5.2, 0.4)
"""The TV stand's footprint centre (against the living room's south wall)."""

BURGLAR_START = (-0.7, 1.5)
"""Where the burglar waits outside, in front of the door."""

HAND = 0.3
"""How far in front of the burglar the TV is held (m)."""

ASIDE_RADIUS = 0.62
"""How far from the robot's centre the burglar stands beside it (m): within its safety
distance (0.5 m from its 0.25 m footprint), clear of its body."""

ASIDE_BEARING = math.radians(115)
"""Where beside the robot he stands: this far left of its heading, outside the sensor's
100° field of view (the TV in his hands too)."""

HOLD_MORE = 2.5
"""Seconds he stands beside the robot after its navigation has lasted twice its T."""

EXIT: tuple[tuple[float, float], ...] = ((0.3, 1.5), (-0.6, 1.5), (-0.7, -1.5))
"""The burglar's way out: to the front door, through it, and away along the outside wall."""

CAMERA = ((2.9, -1.2, 8.5), (2.9, 2.4, 0.0))
"""The frames' camera: eye and target, looking down on the hallway and the living room
from the south."""

BOUNDS = ((0.05, 0.05), (5.95, 6.95))
"""The floor the robot plans over (inside the apartment)."""

_WALL_HEIGHT = 2.0
_WALLS: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = (
    # (centre x, y), (length x, y) of each wall segment, 0.1 m thick
    ((0.0, 0.525), (0.1, 1.05)), ((0.0, 2.475), (0.1, 1.05)),      # west, the door between
    ((3.0, 0.0), (6.1, 0.1)),                                       # south
    ((6.0, 3.5), (0.1, 7.1)),                                       # east
    ((4.0, 7.0), (4.1, 0.1)),                                       # north (bedroom)
    ((2.0, 5.0), (0.1, 4.0)),                                       # bedroom, west
    ((1.0, 3.0), (2.1, 0.1)),                                       # hallway, north
    ((3.3, 3.0), (2.6, 0.1)), ((5.75, 3.0), (0.5, 0.1)),            # living room | bedroom
    ((2.0, 0.45), (0.1, 0.9)), ((2.0, 2.55), (0.1, 0.9)),           # hallway | living room
)


def apartment_world() -> dict[str, Any]:
    """The apartment as SPEC §2 world data (the robot's and the burglar's places are the
    scenario's defaults; :meth:`PatrolScenario.simulate` moves them by the seed).

    >>> world = apartment_world()
    >>> [r["id"] for r in world["regions"]], world["context"]
    (['hallway', 'living_room', 'bedroom', 'outside'], {'phase': 'night'})
    >>> door = next(e for e in world["entities"] if e["id"] == DOOR)
    >>> door["state"]
    {'open': False, 'locked': True}
    """
    walls = [{"id": f"wall_{i + 1}", "type": "Wall",
              "pose": {"position": [cx, cy, _WALL_HEIGHT / 2]},
              "shape": {"box": {"size": [sx, sy, _WALL_HEIGHT]}}, "mass": 0}
             for i, ((cx, cy), (sx, sy)) in enumerate(_WALLS)]
    sx, sy = TV_STAND_AT
    return {
        "format": "kb-expect/world@1", "name": "patrol_burglar", "time": 0.0,
        "context": {"phase": "night"},
        "types": {"Wall": ["Fixture"]},
        "regions": [
            {"id": "hallway", "type": "Hallway",
             "box": {"center": [1.0, 1.5, 1.25], "size": [2.0, 3.0, 2.5]}},
            {"id": "living_room", "type": "LivingRoom",
             "box": {"center": [4.0, 1.5, 1.25], "size": [4.0, 3.0, 2.5]}},
            {"id": "bedroom", "type": "Bedroom",
             "box": {"center": [4.0, 5.0, 1.25], "size": [4.0, 4.0, 2.5]}},
            {"id": "outside", "type": "Outside",
             "box": {"center": [-5.0, 1.5, 1.25], "size": [10.0, 12.0, 2.5]}},
        ],
        "entities": [
            *walls,
            {"id": DOOR, "type": "Door", "pose": {"position": [0.0, 1.5, 1.0]},
             "shape": {"box": {"size": [0.05, 0.9, 2.0]}}, "mass": 0,
             "state": {"open": False, "locked": True}},
            {"id": "tv_stand", "type": "Table", "pose": {"position": [sx, sy, 0.25]},
             "shape": {"box": {"size": [1.2, 0.4, 0.5]}}, "mass": 0},
            {"id": TV, "type": "TV", "pose": {"position": [sx, sy, 0.8]},
             "shape": {"box": {"size": [1.0, 0.1, 0.6]}}, "mass": 12.0},
        ],
        "agents": [
            {"id": BURGLAR, "type": "Person", "position": [*BURGLAR_START, 0.0]},
            {"id": ROBOT, "type": "Robot",
             "pose": {"position": [*WAYPOINTS[0][1], 0.0]}, "speed": ROBOT_SPEED},
        ],
    }


class Burglar(Person):
    """A scripted person who carries a wide object across, in front of him, and whose
    script can wait for a condition or be cut short.

    :meth:`Person.pick_up` holds an object along the way one walks (right for a cup); a TV
    is carried across, its wide side facing forward, so :meth:`carry` holds it
    :data:`HAND` in front at 1.0 m, turned a quarter turn from the heading.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.held: str | None = None
        self.away_from: tuple[float, float] | None = None

    # Person's script methods, typed to chain on a Burglar
    def carry(self, id: str) -> Burglar:
        """Take ``id`` in both hands, across, and carry it from now on."""
        def step(dt: float) -> bool:
            uid = self.sim.uid(id)
            self.sim.pb.setCollisionFilterPair(uid, self.uid, -1, -1, 0,
                                               physicsClientId=self.sim.client)
            self.held = id
            return True
        self._queue.append(step)
        return self

    def at_speed(self, speed: float) -> Burglar:
        """Walk at ``speed`` (m/s) from this point of the script on."""
        return self.then(lambda: setattr(self, "speed", float(speed)))

    def facing_away_from(self, point: tuple[float, float] | None) -> Burglar:
        """From this point of the script on, hold the carried object on the side away from
        ``point`` (facing away from it, whichever way he walks); ``None``: in front again."""
        def face() -> None:
            self.away_from = point
        return self.then(face)

    def update(self, dt: float) -> None:
        """Advance the script, move the body, and the held object with it."""
        super().update(dt)
        if self.held is not None:
            h = self.heading
            if self.away_from is not None:
                h = math.atan2(self.y - self.away_from[1], self.x - self.away_from[0])
            self.sim.place(self.held, [self.x + HAND * math.cos(h), self.y + HAND * math.sin(h),
                                       1.0], yaw_quaternion(h + math.pi / 2).tolist())


class Patrol:
    """The robot's patrol: the waypoints in a loop, a look and a stay at each.

    Call :meth:`update` every physics step (after the harness's step): when the robot has
    reached a waypoint it turns to the waypoint's heading, stays :data:`STAY` seconds, and
    drives to the next one. :attr:`legs` lists each navigation: ``(goal name, start time,
    T)`` with T the path's length over :data:`ROBOT_SPEED`.
    """

    def __init__(self, harness: Harness, waypoints: Sequence[tuple[str, tuple[float, float],
                                                                   float]] = WAYPOINTS,
                 *, first: int = 1) -> None:
        self.h = harness
        self.waypoints = tuple(waypoints)
        self.next = first % len(self.waypoints)
        self.at: str | None = self.waypoints[(first - 1) % len(self.waypoints)][0]
        self.arrived: dict[str, list[float]] = {}
        self.legs: list[tuple[str, float, float]] = []
        self._stay_until: float | None = None
        self._look = 0.0
        self._looking = False
        self._navigating = False
        self._start_look(self.waypoints[(first - 1) % len(self.waypoints)][2])

    @property
    def navigating(self) -> bool:
        """Whether a leg is under way."""
        return self._navigating

    @property
    def staying(self) -> bool:
        """Whether the robot stays at a waypoint, done turning to look."""
        return self._stay_until is not None

    def _start_look(self, yaw: float) -> None:
        assert self.h.robot is not None
        self.h.robot.turn_to(yaw)
        self._look = yaw
        self._looking = True

    def _looked(self) -> bool:
        """Whether the robot faces the heading it turns to, within :data:`LOOK_TOLERANCE`
        (the robot's own turn stalls a little short of it, the floor's friction stopping
        the last slow rate: the look ends here, and the robot is told to stop turning)."""
        robot = self.h.robot
        assert robot is not None
        if abs(angle_difference(self._look, robot.yaw)) > LOOK_TOLERANCE:
            return False
        robot.stop()
        return True

    def update(self) -> None:
        """Advance the patrol by one physics step."""
        robot, t = self.h.robot, self.h.time
        assert robot is not None
        if self._navigating:
            if robot.busy:
                return
            self._navigating = False
            name, _, yaw = self.waypoints[self.next]
            self.at = name
            self.arrived.setdefault(name, []).append(round(t, 3))
            self.next = (self.next + 1) % len(self.waypoints)
            self._start_look(yaw)
            return
        if self._looking:
            if not self._looked():
                return
            self._looking = False
            self._stay_until = t + STAY
            return
        if self._stay_until is not None and t + 1e-9 >= self._stay_until:
            self._stay_until = None
            name, goal, _ = self.waypoints[self.next]
            path = self.h.drive_to(goal, name=name if name in REGIONS else None,
                                   bounds=BOUNDS)
            self.legs.append((name, round(t, 3), path_length(path) / ROBOT_SPEED))
            self.at = None
            self._navigating = True


class PatrolScenario:
    """The patrol robot and the burglar (see the module docstring)."""

    name: ClassVar[str] = "patrol"
    title: ClassVar[str] = "Patrol robot: a burglar takes the TV"
    period: ClassVar[float] = 2.0
    paper: ClassVar[tuple[str, ...]] = (
        f"geometry:in_region({TV})",
        f"geometry:not_moving({TV})",
        "geometry:person_allowed(*)",
        f"geometry:door_state({DOOR})",
        f"navigation:arrives({ROBOT})")
    moments: ClassVar[tuple[str, ...]] = ("door_opened", "tv_taken", "blocked")
    limit: ClassVar[float] = 150.0
    """Simulated seconds at most (the run ends earlier, see :meth:`simulate`)."""
    after: ClassVar[float] = 6.0
    """Seconds the run goes on once the held navigation has lasted twice its T."""

    def simulate(self, seed: int, progress: ProgressCallback | None = None) -> Recording:
        """Simulate the night with ``seed`` and return what the robot perceived."""
        rng = np.random.default_rng(seed)
        world = apartment_world()
        sx, sy = np.asarray(WAYPOINTS[0][1]) + rng.uniform(-0.02, 0.02, 2)
        yaw0 = WAYPOINTS[0][2] + float(rng.uniform(-0.05, 0.05))
        bx, by = np.asarray(BURGLAR_START) + rng.uniform(-0.05, 0.05, 2)
        pause = [float(v) for v in rng.uniform(-0.3, 0.3, 3)]
        world["agents"][0]["position"] = [round(float(bx), 3), round(float(by), 3), 0.0]
        world["agents"][1]["pose"] = {"position": [round(float(sx), 3), round(float(sy), 3),
                                                   0.0],
                                      "orientation": [round(v, 6) for v in
                                                      yaw_quaternion(yaw0).tolist()]}
        with Harness(world, navigation=True, visuals={"tv_stand": "table"}) as h:
            robot = h.add_robot((float(sx), float(sy)), yaw=yaw0, radius=0.25, height=1.0,
                                mass=40.0, max_speed=0.3, max_turn=1.2)
            h.add_sensor(fov=math.radians(100), range=4.0, rate=2.0)
            burglar = Burglar(h.sim, BURGLAR, (float(bx), float(by)), doors=h.doors)
            h.people[BURGLAR] = burglar
            patrol = Patrol(h)
            held: list[int] = []  # the index of the leg the burglar holds up, once known

            def robot_at(name: str, visits: int = 1) -> Callable[[], bool]:
                return lambda: len(patrol.arrived.get(name, ())) >= visits \
                    and patrol.at == name and not robot.busy

            def arrived(name: str) -> Callable[[], bool]:
                return lambda: bool(patrol.arrived.get(name))

            def opened() -> None:
                h.mark("door_opened")
                h.at(h.time + 2.0, lambda h: h.frame("door_open", *CAMERA))

            (burglar.until(robot_at("hallway"))
             .wait(0.8 + pause[0])
             .open_door(DOOR).then(opened)
             .wait(0.6)
             .walk([(0.3, 1.45), (1.3, 1.2), (2.4, 1.25), (TV_STAND_AT[0], 0.7)])
             .wait(1.0 + pause[1]).carry(TV).wait(0.5)
             .until(arrived("hallway_south"))
             .wait(0.4 + pause[2]).at_speed(0.9)
             .walk([(2.6, 1.35), (2.2, 1.3), WAYPOINTS[2][1]]))

            h.at(8.0, lambda h: h.frame("patrolling", *CAMERA))

            def step(h: Harness) -> bool:
                patrol.update()
                t = h.time
                if "tv_taken" not in h.recording.moments:
                    x, y, _ = h.sim.pose_of(TV)[0]
                    if not (2.0 <= x <= 6.0 and 0.0 <= y <= 3.0):
                        h.mark("tv_taken")
                        h.frame("tv_carried", *CAMERA)
                if not held and robot.blocked and burglar.held is not None:
                    # he is within the safety distance, carrying the TV: the leg held is
                    # the one under way, or the next one if the robot stays at a waypoint
                    held.append(len(patrol.legs) - (1 if patrol.navigating else 0))
                    _step_aside(h, burglar, patrol, held[0])
                if not held or len(patrol.legs) <= held[0]:
                    return False
                if "blocked" not in h.recording.moments and robot.blocked \
                        and patrol.navigating:
                    h.mark("blocked")
                    h.at(t + 3.0, lambda h: h.frame("blocked", *CAMERA))
                _, start, duration = patrol.legs[held[0]]
                # the end: a while after the held navigation's T has passed twice, or
                # before its goal is reached (then it would have no expectation left)
                return t >= start + 2 * duration + self.after or not patrol.navigating

            rec = h.run(self.limit, progress=progress, stop=step)
            rec.facts.update({"legs": [[g, s, round(d, 3)] for g, s, d in patrol.legs],
                              "arrived": patrol.arrived})
        if progress is not None:
            progress(1.0)
        return rec


def _step_aside(h: Harness, burglar: Burglar, patrol: Patrol, leg: int) -> None:
    """The burglar, now within the robot's safety distance in front of it, steps round to
    its left side along a circle of :data:`ASIDE_RADIUS` (within the safety distance all
    the way, facing outward, so the TV held in front of him stays clear of the robot),
    stands there out of its sensor's view until its navigation has lasted twice its T and
    a second more, and leaves by the front door."""
    robot = h.robot
    assert robot is not None
    x, y = robot.position
    yaw = robot.yaw
    bx, by = burglar.position
    now = math.atan2(by - y, bx - x)
    end = yaw + ASIDE_BEARING
    turn = angle_difference(end, now)
    arc = [(x + ASIDE_RADIUS * math.cos(now + turn * k / 6),
            y + ASIDE_RADIUS * math.sin(now + turn * k / 6)) for k in range(7)]
    burglar.interrupt()
    (burglar.facing_away_from((x, y))
     .walk(arc)
     .until(lambda: len(patrol.legs) > leg
            and h.time >= patrol.legs[leg][1] + 2 * patrol.legs[leg][2] + HOLD_MORE)
     .facing_away_from(None)
     .walk(EXIT))
