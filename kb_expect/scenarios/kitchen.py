"""The kitchen robot bumps the table (the paper's Figures 5 and 6), simulated.

A kitchen of 5 m × 4 m (walls, a door in the east wall) with a breakfast table (a light,
movable 5 kg table: a top and four legs, SPEC ``parts``, standing 45 cm from the north wall)
and the paper's seven objects on it: fork, knife, jam, hazelnut spread, cereals, bowl and
plate; the jars and the cereal box stand along the table's far (north) edge. The robot
starts in the west and drives to the kitchen door in the east along a path planned on the
*fixed* map: the table is movable furniture, not in the map, and the straight path passes
so close that the side of the robot's body (a 0.3 m cylinder from 0.72 m to 1.1 m up, over
a slim base) overlaps the table's near edge by 13 cm. Nothing is scripted after that: the
robot's drive is force-limited (``max_force`` 250 N, :class:`~kb_expect.sim.robot.MobileRobot`),
its side shoves the table some 13 cm north and lifts its near edge, so that the table leans
on the robot's body, tilted by 6–10° toward the north, while the robot passes along it
(about 4 s), and then drops back. What falls falls by physics: the cereal box (7 cm deep,
29 cm tall) topples off the far edge, and the jam, the bowl and the plate, smooth glass and
glazed china (``friction`` 0.06 in ``world.yaml``), slide down the tilted top and off it;
the fork, the knife and the hazelnut spread (``friction`` 0.3) stay on the table, jostled.
Bullet multiplies the two bodies' coefficients at a contact, and the table's is 2.0 (its
legs grip the floor, so it tilts rather than slides): on the top, the smooth things hold at
0.12 (about 7°, less than the tilt) and the others at 0.6 (31°). Four of the seven end on
the floor for every seed tried (0–9).

The robot's sensor (100° wide, 4 m, one frame a second, 1.4 m up on its head) sees the
table ahead as it hits it: with seed 0, the frame after the bump sees the table and five of
the objects moved, and as the robot passes, the table leaves the view, the cereal box, the
fork, the spread and the plate last seen moving. Past the table (at x = 3.6 m, clear of it)
the robot stops, and a second later, when everything lies still, its head turns back toward
the table for 5 s: it sees the table and the three objects on it where they came to rest,
and the floor beyond the table's east half, where the cereal box and the plate lie; the
table top hides the jam and the bowl, on the floor behind its west half. Then it drives on
to the door, looking ahead, waits, turns round (the moment ``turn``) toward the table, and
sees, under the table top, the floor where all four lie; it stays until the end (36 s).
What the robot sees and when is all that its pause and its head change: the robot touches
nothing once past the table, and every body ends where it would without them.

The moments (SPEC §5): ``bump``, the first contact between the robot and the table;
``turn``, when the robot starts turning round.

The paper's curve is the mean of its 15 expectations (:attr:`KitchenScenario.paper`): for
each object ``geometry:not_moving(X)`` and ``geometry:not_on_floor(X)``, and
``geometry:not_moving(table)``. The scenario uses ``not_moving``, the paper's *transient*
rule (X has not moved between its previous and its latest detection), not the project's
anchored ``unmoved_unattended`` rule: that one stays violated once an object was moved with
nobody near, so it cannot give the paper's rise at the end, when the moved objects lie still
and only ``not_on_floor`` is violated. Replayed with ``--period 2`` (seed 0): 1 before the
bump; 0.60 (six moved) and 0.67 to 11 s, while the four objects and the table last seen
moving keep that verdict out of view (the robot's own body hides the table from its head as
it drives past); 0.87 from 13 s to 25 s, once the look back has seen the table and the
objects on it still again and the cereal box and the plate on the floor (two
``not_on_floor``: the look's first frame, at 12 s, sees six of them away from where they
were last seen, but the validation at 13 s comes after its second frame, which sees them
where they were at 12 s); 0.60 after the turn (27 s), when the jam and the bowl are seen on the
floor, away from where they were last seen, on the table (their ``not_moving`` and their
``not_on_floor``, and the other two ``not_on_floor``); then a slight rise, to 0.73 (29 s) to
the end, once the two are seen still again and only the four ``not_on_floor`` are violated:
no higher than the plateau (with four on the floor the end can be no higher than 11/15).

Physics beyond SPEC §2 (so not in ``world.yaml``): the seven objects get a small rolling and
spinning friction (0.002), so that a jar that falls does not roll for ever.

The seed perturbs the robot's start along its path (±1 cm; not across it, which would
change the overlap that decides how far the table tilts) and every object's place on the
table (±5 mm, ±3° of yaw), deterministically (``numpy.random.default_rng(seed)``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from kb_expect.scenarios.base import ProgressCallback
from kb_expect.scene.transforms import yaw_quaternion
from kb_expect.sim.harness import Harness
from kb_expect.sim.recording import Recording

__all__ = ["KitchenScenario", "OBJECTS", "kitchen_world"]

TABLE_TOP = 0.75
"""Height of the table's top face (m)."""

TABLE_AT = (2.4, 3.05)
"""Centre of the table's footprint (x, y)."""

TABLE_SIZE = (1.2, 0.8)
"""The table top's length (x) and depth (y)."""

OBJECTS: dict[str, dict[str, Any]] = {
    # id: type, shape, mass (kg), place on the table relative to its centre (x, y), yaw and,
    # for the smooth ones that slide off the tilted top, friction
    "fork": {"type": "Fork", "shape": {"box": {"size": [0.19, 0.025, 0.012]}},
             "mass": 0.04, "at": (-0.30, -0.15), "yaw": 0.2},
    "knife": {"type": "Knife", "shape": {"box": {"size": [0.21, 0.02, 0.012]}},
              "mass": 0.06, "at": (0.32, -0.12), "yaw": -0.3},
    "jam": {"type": "Jam", "shape": {"cylinder": {"radius": 0.035, "height": 0.11}},
            "mass": 0.35, "at": (-0.15, 0.355), "yaw": 0.0, "friction": 0.06},
    "hazelnut_spread": {"type": "HazelnutSpread",
                        "shape": {"cylinder": {"radius": 0.04, "height": 0.13}},
                        "mass": 0.45, "at": (0.18, 0.35), "yaw": 0.0},
    "cereals": {"type": "Cereals", "shape": {"box": {"size": [0.19, 0.07, 0.29]}},
                "mass": 0.5, "at": (0.46, 0.355), "yaw": 0.0},
    "bowl": {"type": "Bowl", "shape": {"cylinder": {"radius": 0.07, "height": 0.06}},
             "mass": 0.3, "at": (-0.42, 0.18), "yaw": 0.0, "friction": 0.06},
    "plate": {"type": "Plate", "shape": {"cylinder": {"radius": 0.11, "height": 0.02}},
              "mass": 0.45, "at": (0.0, 0.05), "yaw": 0.0, "friction": 0.06},
}
"""The paper's seven objects, with plausible sizes and masses (and friction, where it is not
:data:`OBJECT_FRICTION`)."""

ROBOT_SHAPE = {"parts": [
    {"shape": {"cylinder": {"radius": 0.15, "height": 0.72}},
     "pose": {"position": [0.0, 0.0, -0.19]}},
    {"shape": {"cylinder": {"radius": 0.3, "height": 0.38}},
     "pose": {"position": [0.0, 0.0, 0.36]}}]}
"""The robot: a slim base (radius 0.15 m) under a wide body (0.3 m) from 0.72 m to 1.1 m up
(its shape is centred 0.55 m up): the body's side is what meets the table's top, above the
legs."""

ROBOT_START = (0.5, 2.48)
"""The robot's ground point at the start: its body reaches y = 2.78, the table's edge is at
2.65."""
DOOR_AT = (4.95, 2.47)
"""The kitchen door, in the east wall."""
GOAL = (4.4, 2.48)
"""Where the robot drives to: before the door."""
OBJECT_FRICTION = 0.3
"""An object's friction unless its entry in :data:`OBJECTS` gives one (the table's: 2.0, so
the table tilts more than it slides)."""
TABLE_MASS = 5.0
"""kg: a light table (a heavier one, 12 kg, tilts 5° and drops nothing)."""
SPEED = 0.3
"""The robot's speed (m/s), the navigation source's default."""
LEG_INSET = 0.1
"""The legs stand this far in from the top's edges, out of reach of the robot's body."""
MAX_FORCE = 250.0
"""The robot drive's force limit (N)."""
SENSOR_RATE = 1.0
"""Perception frames per second."""
ROLLING_FRICTION = 0.002
"""The objects' rolling and spinning friction (not in SPEC §2)."""
WAIT_AT_DOOR = 4.0
"""Seconds the robot waits at the door before it turns round."""
SENSOR_HEIGHT = 1.4
"""The sensor's height (m): on a mast 30 cm above the robot's body, so that it looks over
the body's rim (rays that leave through the robot's own body see through it) and the table
top hides the floor beyond the table from beside it."""
PAUSE_X = 3.6
"""Where (x) the robot stops past the table, clear of it (its body leaves the table at about
3.3), to look back at it; from there the table top hides the floor behind its west half."""
SETTLE = 1.0
"""Seconds it stands there before its head turns toward the table (everything lies still
by then)."""
LOOK_BACK = 5.0
"""Seconds its head stays on the table before it drives on to the door, looking ahead."""
BEHIND = ([0.4, 0.6, 2.2], [2.4, 3.2, 0.6])
"""A camera (eye, target) in the kitchen's south-west corner, toward the table."""
FROM_DOOR = ([4.7, 1.2, 1.8], [2.4, 3.3, 0.4])
"""A camera (eye, target) by the door, toward the table and the floor beside it."""


class _Head:
    """The robot's sensor head: it stands on the robot and looks where the robot looks, or,
    while :attr:`target` is set, at that point (x, y) of the floor plan, whatever the robot's
    heading. It is the sensor's ``mount`` (:class:`~kb_expect.sim.sensor.DetectionSensor`
    needs a ``position`` and a ``yaw``); it only turns what the sensor sees, never a body.

    >>> class Robot:
    ...     position, yaw = (1.0, 0.0), 0.0
    >>> head = _Head(Robot())
    >>> head.yaw
    0.0
    >>> head.target = (1.0, 2.0)
    >>> round(math.degrees(head.yaw))
    90
    """

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self.target: tuple[float, float] | None = None

    @property
    def position(self) -> tuple[float, float]:
        """The robot's ground point (x, y)."""
        x, y = self.robot.position
        return float(x), float(y)

    @property
    def yaw(self) -> float:
        """Where the head looks (radians): toward :attr:`target`, else the robot's heading."""
        if self.target is None:
            return float(self.robot.yaw)
        x, y = self.position
        return math.atan2(self.target[1] - y, self.target[0] - x)


def kitchen_world(rng: np.random.Generator) -> dict[str, Any]:
    """The kitchen as SPEC §2 data, the objects perturbed by ``rng``."""
    tx, ty = TABLE_AT
    lx, ly = TABLE_SIZE
    leg = TABLE_TOP - 0.04
    legs = [{"shape": {"box": {"size": [0.05, 0.05, leg]}},
             "pose": {"position": [sx * (lx / 2 - LEG_INSET), sy * (ly / 2 - LEG_INSET),
                                   -0.02 - leg / 2]}}
            for sx in (-1, 1) for sy in (-1, 1)]
    dy = DOOR_AT[1]
    walls = [("wall_west", [0.05, 2.0], [0.1, 4.0]),
             ("wall_south", [2.5, 0.05], [5.0, 0.1]),
             ("wall_north", [2.5, 3.95], [5.0, 0.1]),
             ("wall_east_south", [4.95, (dy - 0.45) / 2], [0.1, dy - 0.45]),
             ("wall_east_north", [4.95, (dy + 0.45 + 4.0) / 2], [0.1, 4.0 - dy - 0.45])]
    entities: list[dict[str, Any]] = [
        {"id": id, "type": "Wall", "pose": {"position": [x, y, 1.25]},
         "shape": {"box": {"size": [sx, sy, 2.5]}}, "mass": 0}
        for id, (x, y), (sx, sy) in walls]
    entities += [
        {"id": "table", "type": "Table",
         "pose": {"position": [tx, ty, TABLE_TOP - 0.02]},
         "parts": [{"shape": {"box": {"size": [lx, ly, 0.04]}},
                    "pose": {"position": [0.0, 0.0, 0.0]}}, *legs],
         "mass": TABLE_MASS, "friction": 2.0},
        {"id": "kitchen_door", "type": "Door", "pose": {"position": [*DOOR_AT, 1.0]},
         "shape": {"box": {"size": [0.05, 0.9, 2.0]}}, "mass": 0,
         "state": {"open": True}},
    ]
    for id, spec in OBJECTS.items():
        kind, dims = next(iter(spec["shape"].items()))
        height = dims["size"][2] if kind == "box" else dims["height"]
        dx, dy = rng.uniform(-0.005, 0.005, 2)
        yaw = spec["yaw"] + rng.uniform(-0.05, 0.05)
        entities.append({
            "id": id, "type": spec["type"],
            "pose": {"position": [round(float(tx + spec["at"][0] + dx), 4),
                                  round(float(ty + spec["at"][1] + dy), 4),
                                  round(TABLE_TOP + height / 2 + 0.001, 4)],
                     "orientation": [round(v, 6) for v in
                                     yaw_quaternion(float(yaw)).tolist()]},
            "shape": spec["shape"], "mass": spec["mass"],
            "friction": spec.get("friction", OBJECT_FRICTION)})
    return {
        "format": "kb-expect/world@1", "name": "kitchen_bump", "time": 0.0,
        "types": {"Wall": ["Fixture"]},
        "context": {"phase": "breakfast"},
        "regions": [{"id": "kitchen", "type": "Kitchen",
                     "box": {"center": [2.5, 2.0, 1.25], "size": [5.0, 4.0, 2.5]}}],
        "entities": entities,
        "agents": [{"id": "robot", "type": "Robot",
                    "pose": {"position": [*ROBOT_START, 0.0]}}],
    }


class KitchenScenario:
    """The kitchen robot bumps the table (see the module docstring)."""

    name: ClassVar[str] = "kitchen"
    title: ClassVar[str] = "Kitchen robot bumps the table"
    period: ClassVar[float] = 2.0
    paper: ClassVar[tuple[str, ...]] = (
        *(f"geometry:not_moving({id})" for id in OBJECTS),
        *(f"geometry:not_on_floor({id})" for id in OBJECTS),
        "geometry:not_moving(table)")
    moments: ClassVar[tuple[str, ...]] = ("bump", "turn")
    duration: ClassVar[float] = 36.0
    """Simulated seconds."""

    def simulate(self, seed: int, progress: ProgressCallback | None = None) -> Recording:
        """Simulate the run with ``seed`` and return what the robot perceived."""
        rng = np.random.default_rng(seed)
        world = kitchen_world(rng)
        start = np.asarray(ROBOT_START) + [rng.uniform(-0.01, 0.01), 0.0]
        with Harness(world, navigation=True, visuals={"table": "table"}) as h:
            robot = h.add_robot(tuple(start), yaw=0.0, radius=0.3, height=1.1, mass=60.0,
                                max_speed=SPEED, shape=ROBOT_SHAPE, friction=0.0,
                                max_force=MAX_FORCE)
            sensor = h.add_sensor(fov=math.radians(100), range=4.0, rate=SENSOR_RATE,
                                  height=SENSOR_HEIGHT)
            head = _Head(robot)
            sensor.mount = head
            table_uid = h.sim.uid("table")
            pb, c = h.sim.pb, h.sim.client
            for id in OBJECTS:
                pb.changeDynamics(h.sim.uid(id), -1, rollingFriction=ROLLING_FRICTION,
                                  spinningFriction=ROLLING_FRICTION, physicsClientId=c)
            bounds = ((0.2, 0.2), (4.8, 3.8))
            h.drive_to(GOAL, bounds=bounds)
            h.frame("before", *BEHIND)
            state = {"turned": False, "paused": False, "resumed": False}

            def _look(h: Harness) -> None:
                head.target = TABLE_AT
                h.at(h.time + LOOK_BACK, _resume)

            def _resume(h: Harness) -> None:
                head.target = None
                state["resumed"] = True
                h.drive_to(GOAL, bounds=bounds)

            def watch(h: Harness) -> bool:
                if "bump" not in h.recording.moments and pb.getContactPoints(
                        robot.uid, table_uid, physicsClientId=c):
                    h.mark("bump")
                    h.at(h.time + 0.6, lambda h: h.frame("bump", *BEHIND))
                if not state["paused"] and robot.position[0] >= PAUSE_X:
                    state["paused"] = True
                    robot.stop()
                    h.at(h.time + SETTLE, _look)
                if state["resumed"] and not state["turned"] and not robot.busy:
                    state["turned"] = True
                    h.at(h.time + WAIT_AT_DOOR, _turn)
                return False

            def _turn(h: Harness) -> None:
                h.mark("turn")
                robot.turn_to(math.pi * 0.93)
                h.at(h.time + 4.0, lambda h: h.frame("turn", *FROM_DOOR))

            rec = h.run(self.duration, progress=progress, stop=watch)
            h.frame("end", *FROM_DOOR)
            final = {id: h.sim.pose(id) for id in [*OBJECTS, "table"]}
        on_floor = sorted(id for id in OBJECTS if final[id]["position"][2] < 0.3)
        rec.facts.update({"fell": on_floor, "final_poses": final})
        if progress is not None:
            progress(1.0)
        return rec
