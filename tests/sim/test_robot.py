"""The robot: a dynamic body that a fixed box stops, with a safety stop for people."""

from __future__ import annotations

import pytest

from kb_expect.errors import InputError
from kb_expect.sim.harness import Harness

from .conftest import box, world


def test_a_fixed_box_stops_the_robot_it_drives_into() -> None:
    wall = box("crate", "Box", [2.0, 0.0, 0.5], [0.2, 1.0, 1.0])
    with Harness(world(wall)) as h:
        robot = h.add_robot((0.0, 0.0), radius=0.25)
        robot.follow([(0.0, 0.0), (4.0, 0.0)])  # straight through the box: not planned
        h.run(12.0)
        x, y = robot.position
        assert robot.busy  # it never got there
        # the crate's face is at x = 1.9; the robot's centre stops a radius before it
        assert 1.6 <= x <= 1.9 - 0.25 + 0.01
        assert abs(y) < 0.05
        assert h.sim.pose("crate")["position"] == [2.0, 0.0, 0.5]


def test_the_safety_stop_holds_while_a_person_is_within_half_a_metre() -> None:
    with Harness(world(people=("anna",))) as h:
        robot = h.add_robot((0.0, 0.0), radius=0.25)
        anna = h.add_person("anna", (1.2, 1.0))
        # she steps in front of the robot at t = 1 s, stays 3 s, and walks off
        anna.wait(1.0).walk([(1.2, 0.0)]).wait(3.0).walk([(1.2, 3.0)])
        h.drive_to((3.0, 0.0), bounds=((-1, -2), (4, 4)), obstacles=())
        log = []
        h.at(0.0, lambda h: None)
        while h.time < 14.0:
            h.step()
            log.append((h.time, robot.position[0], robot.blocked))
    blocked = [t for t, _, b in log if b]
    assert blocked, "the robot never stopped for her"
    first, last = blocked[0], blocked[-1]
    # held: no progress while she is near
    xs = [x for t, x, b in log if first + 0.2 <= t <= last]
    assert max(xs) - min(xs) < 0.01
    assert 2.0 < last - first < 6.0
    # it goes on after, and arrives
    assert log[-1][1] > 2.9 and not log[-1][2]


def _push(max_force: float | None) -> tuple[float, float]:
    """Drive at a 30 kg crate (sliding it takes 0.8 × 30 kg × g ≈ 235 N) for 8 s; return
    how far the crate moved and where the robot's centre ended."""
    crate = box("crate", "Box", [1.5, 0.0, 0.25], [0.3, 1.0, 0.5], mass=30.0, friction=0.8)
    with Harness(world(crate)) as h:
        robot = h.add_robot((0.0, 0.0), radius=0.25, max_force=max_force)
        robot.follow([(0.0, 0.0), (4.0, 0.0)])
        h.run(8.0)
        return h.sim.pose("crate")["position"][0] - 1.5, robot.position[0]


def test_a_force_limited_drive_stalls_against_a_crate_the_velocity_drive_shoves() -> None:
    shoved, _ = _push(None)  # the velocity set every step: an unbounded force
    assert shoved > 0.8
    moved, x = _push(150.0)  # 150 N < the 235 N the crate's friction holds
    assert moved < 0.05
    assert 1.0 < x < 1.5 - 0.15 - 0.25 + moved + 0.01  # held at the crate's face


def test_a_force_limited_drive_still_follows_its_path() -> None:
    with Harness(world()) as h:
        robot = h.add_robot((0.0, 0.0), radius=0.25, max_force=150.0)
        robot.follow([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0)])
        h.run(16.0)
        x, y = robot.position
        assert not robot.busy
        assert abs(x - 2.0) < 0.03 and abs(y - 1.0) < 0.03


def test_max_force_must_be_a_positive_force() -> None:
    with Harness(world()) as h, pytest.raises(InputError) as err:
        h.add_robot((0.0, 0.0), max_force=0.0)
    assert err.value.field == "max_force"
