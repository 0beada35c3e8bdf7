"""The detection sensor reports what is in its view and line of sight, and nothing else."""

from __future__ import annotations

import math

from kb_expect.sim.harness import Harness

from .conftest import box, world


def _cube(id: str, x: float, y: float) -> dict[str, object]:
    return box(id, "Box", [x, y, 0.5], [0.2, 0.2, 1.0], mass=1.0)


def _frame(*entities: dict[str, object], people: dict[str, tuple[float, float]] | None = None,
           **sensor: object) -> dict[str, object]:
    with Harness(world(*entities, people=tuple(people or ()))) as h:
        h.add_robot((0.0, 0.0), radius=0.2, height=0.5)
        for pid, at in (people or {}).items():
            h.add_person(pid, at)
        h.add_sensor(**sensor)
        h.run(0.01)
        return h.recording.events[0]


def test_an_object_in_view_is_reported_with_its_pose() -> None:
    frame = _frame(_cube("ahead", 2.0, 0.3))
    assert frame["seen"] == ["ahead"]
    assert frame["pose"]["ahead"]["position"][:2] == [2.0, 0.3]


def test_nothing_behind_a_wall_outside_the_angle_or_beyond_range() -> None:
    wall = box("wall", "Wall", [2.0, -1.5, 1.0], [0.1, 2.0, 2.0])
    frame = _frame(_cube("ahead", 2.0, 0.3), wall, _cube("hidden", 3.0, -1.5),
                   _cube("aside", 0.0, 2.0), _cube("behind", -2.0, 0.0),
                   _cube("far", 6.0, 0.0), fov=math.radians(100), range=4.0)
    assert frame["seen"] == ["ahead", "wall"]
    assert set(frame["pose"]) == {"ahead", "wall"}


def test_the_robots_own_body_hides_what_lies_beside_it_from_its_head() -> None:
    # a flat box on the floor just ahead of the robot (radius 0.2, 0.5 tall): every ray
    # from the head (1.1 m) to it passes through the robot's body
    low = box("low", "Box", [0.3, 0.0, 0.01], [0.1, 0.1, 0.02])
    assert _frame(low, _cube("ahead", 2.0, 0.3))["seen"] == ["ahead"]
    # further out, the rays pass above the body
    assert _frame(box("low", "Box", [0.9, 0.0, 0.01], [0.1, 0.1, 0.02]))["seen"] == ["low"]
    # a sensor mounted inside the body's shape still sees out of it
    assert _frame(_cube("ahead", 2.0, 0.3), height=0.3)["seen"] == ["ahead"]


def test_a_wider_view_and_longer_range_see_more() -> None:
    frame = _frame(_cube("aside", 0.3, 2.0), _cube("far", 6.0, 0.0),
                   fov=math.radians(170), range=7.0)
    assert frame["seen"] == ["aside", "far"]


def test_people_in_view_are_reported_and_those_out_of_view_not() -> None:
    frame = _frame(people={"anna": (2.0, 0.0), "ben": (-2.0, 0.0)})
    assert set(frame["agents"]) == {"anna", "robot"}
    assert frame["agents"]["anna"]["position"] == [2.0, 0.0, 0.0]


def test_a_doors_state_is_reported_while_in_view() -> None:
    door = box("door", "Door", [2.0, 0.0, 1.0], [0.05, 0.9, 2.0],
               state={"open": False, "locked": True})
    frame = _frame(door)
    assert frame["state"] == {"door": {"open": False, "locked": True}}


def test_frames_come_at_the_sensors_rate() -> None:
    with Harness(world(_cube("ahead", 2.0, 0.0))) as h:
        h.add_robot((0.0, 0.0))
        h.add_sensor(rate=4.0)
        rec = h.run(2.0)
    assert [e["t"] for e in rec.events] == [0.004, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75,
                                            2.0]
