"""The ``geometry`` knowledge source, rule by rule, through the monitor.

Each test builds a real world file, runs a :class:`kb_expect.runtime.monitor.Monitor` with the
:class:`GeometrySource`, feeds it event lines and reads the validated tree.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from kb_expect import testing
from kb_expect.expectations.status import Status
from kb_expect.runtime.monitor import Monitor, Snapshot
from kb_expect.scene.graph import SceneGraph
from kb_expect.sources.geometry import GeometrySource
from kb_expect.testing import leaf, step

ROOT = Path(__file__).resolve().parents[3]
WORLDS = ROOT / "worlds"

KITCHEN = """\
format: kb-expect/world@1
name: kitchen
context: {context}
regions:
  - id: kitchen
    type: Kitchen
    box: {{center: [2.0, 1.5, 1.25], size: [4.0, 3.0, 2.5]}}
  - id: fridge_inside
    type: Refrigerator
    box: {{center: [3.6, 0.4, 0.9], size: [0.6, 0.6, 1.6]}}
entities:
  - id: table_1
    type: Table
    pose: {{position: [1.0, 1.0, 0.725]}}
    shape: {{box: {{size: [1.2, 0.8, 0.05]}}}}
    mass: 0
  - id: cup_1
    type: Cup
    pose: {{position: [1.0, 1.0, {cup_z}]}}
    shape: {{cylinder: {{radius: 0.04, height: 0.10}}}}
    mass: 0.2
  - id: plate_1
    type: Plate
    pose: {{position: [0.7, 1.0, 0.76]}}
    shape: {{cylinder: {{radius: 0.12, height: 0.02}}}}
    mass: 0.4
agents: {agents}
"""
# the table's top is at 0.725 + 0.025 = 0.75 m; a cup of height 0.1 standing on it has its
# centre at 0.80 m


def kitchen_world(tmp_path: Path, *, cup_z: float = 0.80, context: str = "{phase: breakfast}",
                  agents: str = "[]") -> Path:
    path = tmp_path / "kitchen.yaml"
    path.write_text(KITCHEN.format(cup_z=cup_z, context=context, agents=agents),
                    encoding="utf-8")
    return path


def start(path: Path) -> tuple[SceneGraph, Monitor, Snapshot]:
    return testing.start(path, GeometrySource())


def ids(snap: Snapshot) -> set[str]:
    return {n.key for _, n in snap.tree.walk() if n.is_leaf}


def violated(snap: Snapshot) -> list[str]:
    return [v.node.key for v in snap.violations]


def numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", text)]


def mentions_number(text: str, value: float, tol: float = 0.0015) -> bool:
    return any(math.isclose(x, value, abs_tol=tol) for x in numbers(text))


# -- not_on_floor ----------------------------------------------------------------------------


def test_cup_on_the_floor(tmp_path: Path) -> None:
    # centre at 0.05 m, height 0.1: its lowest point is at z = 0
    _, _, snap = start(kitchen_world(tmp_path, cup_z=0.05))
    node = leaf(snap, "geometry:not_on_floor(cup_1)")
    assert node.normality == 0.0
    assert node.status is Status.VALID
    assert node.expectation is not None
    assert node.expectation.source == "geometry"
    assert node.expectation.subjects == ("cup_1",)
    assert node.expectation.type == "logical"
    assert "geometry:not_on_floor(cup_1)" in violated(snap)
    v = next(v for v in snap.violations if v.node.key == "geometry:not_on_floor(cup_1)")
    assert v.path[0] == "situation" and v.path[-1] == node.name and "geometry" in v.path
    assert v.to_dict()["source"] == "geometry"
    # the plate on the table is fine
    assert leaf(snap, "geometry:not_on_floor(plate_1)").normality == 1.0
    assert snap.normality is not None and snap.normality < 1.0


@pytest.mark.parametrize("lowest,expected", [(0.0, 0.0), (0.015, 0.0), (0.03, 1.0),
                                             (0.75, 1.0)])
def test_not_on_floor_threshold(tmp_path: Path, lowest: float, expected: float) -> None:
    """Violated when the lowest point is within 2 cm of z = 0."""
    _, _, snap = start(kitchen_world(tmp_path, cup_z=lowest + 0.05))
    assert leaf(snap, "geometry:not_on_floor(cup_1)").normality == expected


def test_cup_falls_to_the_floor(tmp_path: Path) -> None:
    _, monitor, snap = start(kitchen_world(tmp_path))
    assert leaf(snap, "geometry:not_on_floor(cup_1)").normality == 1.0
    assert snap.normality == 1.0
    snap = step(monitor, {"t": 1.0, "pose": {"cup_1": {
        "position": [1.3, 1.0, 0.04], "orientation": [0.7071, 0, 0, 0.7071]}}})
    node = leaf(snap, "geometry:not_on_floor(cup_1)")
    assert node.normality == 0.0
    # lying on its side: the lowest point is 0.04 - 0.04 = 0 (the radius, not half the height)
    assert mentions_number(node.evidence, 0.0)


def test_only_kitchen_items_must_stay_off_the_floor(tmp_path: Path) -> None:
    _, _, snap = start(kitchen_world(tmp_path))
    got = ids(snap)
    assert "geometry:not_on_floor(cup_1)" in got
    assert "geometry:not_on_floor(plate_1)" in got
    assert "geometry:not_on_floor(table_1)" not in got  # a table is no kitchen item


# -- fixed_in_place --------------------------------------------------------------------------


def test_moved_fixed_table(tmp_path: Path) -> None:
    _, monitor, snap = start(kitchen_world(tmp_path))
    assert leaf(snap, "geometry:fixed_in_place(table_1)").normality == 1.0
    # 0.3 m in x and 0.4 m in y: 0.5 m from its place in the map
    snap = step(monitor, {"t": 2.5, "pose": {"table_1": {"position": [1.3, 1.4, 0.725]}},
                          "seen": ["table_1"]})
    node = leaf(snap, "geometry:fixed_in_place(table_1)")
    assert node.normality == 0.0
    assert mentions_number(node.evidence, 0.5), node.evidence
    assert "geometry:fixed_in_place(table_1)" in violated(snap)
    # movable things get no fixed_in_place expectation, fixed ones no unattended one
    assert "geometry:fixed_in_place(cup_1)" not in ids(snap)
    assert "geometry:unmoved_unattended(table_1)" not in ids(snap)


def test_fixed_table_within_tolerance(tmp_path: Path) -> None:
    _, monitor, _ = start(kitchen_world(tmp_path))
    snap = step(monitor, {"t": 1.0, "pose": {"table_1": {"position": [1.01, 1.0, 0.725]}}})
    assert leaf(snap, "geometry:fixed_in_place(table_1)").normality == 1.0


def test_fixed_table_turned(tmp_path: Path) -> None:
    _, monitor, _ = start(kitchen_world(tmp_path))
    yaw = math.radians(10.0)  # beyond the 5° tolerance, without moving its centre
    snap = step(monitor, {"t": 1.0, "pose": {"table_1": {
        "position": [1.0, 1.0, 0.725],
        "orientation": [0, 0, math.sin(yaw / 2), math.cos(yaw / 2)]}}})
    node = leaf(snap, "geometry:fixed_in_place(table_1)")
    assert node.normality == 0.0
    assert mentions_number(node.evidence, 10.0, tol=0.06), node.evidence


def test_breakfast_bump_moves_the_table() -> None:
    _, monitor, _ = start(WORLDS / "breakfast.yaml")
    snap = step(monitor, {"t": 2.5, "pose": {"table_1": {
        "position": [0.88, 1.03, 0.725], "orientation": [0, 0, 0.0698, 0.9976]}},
        "seen": ["table_1"]})
    node = leaf(snap, "geometry:fixed_in_place(table_1)")
    assert node.normality == 0.0
    assert mentions_number(node.evidence, math.hypot(0.12, 0.03)), node.evidence


# -- unmoved_unattended ----------------------------------------------------------------------

MOVE_CUP = {"t": 1.0, "pose": {"cup_1": {"position": [1.3, 1.0, 0.80]}}, "seen": ["cup_1"]}


def test_moved_with_nobody_near(tmp_path: Path) -> None:
    _, monitor, snap = start(kitchen_world(tmp_path))
    assert leaf(snap, "geometry:unmoved_unattended(cup_1)").normality == 1.0
    snap = step(monitor, MOVE_CUP)
    node = leaf(snap, "geometry:unmoved_unattended(cup_1)")
    assert node.normality == 0.0
    assert mentions_number(node.evidence, 0.3), node.evidence
    # still on the table and in the kitchen: only the unattended move is wrong (and the
    # transient not_moving, for this one detection: test_not_moving.py)
    assert sorted(violated(snap)) == ["geometry:not_moving(cup_1)",
                                      "geometry:unmoved_unattended(cup_1)"]


def test_moved_with_a_person_near(tmp_path: Path) -> None:
    # the person stands 0.66 m from the cup's side (the cup reaches down to y ≈ 0.96)
    agents = "[{id: person_1, type: Person, position: [1.0, 0.3, 0.0]}]"
    scene, monitor, _ = start(kitchen_world(tmp_path, agents=agents))
    snap = step(monitor, MOVE_CUP)
    assert leaf(snap, "geometry:unmoved_unattended(cup_1)").normality == 1.0
    # only the transient not_moving sees the move (a person near excuses none)
    assert violated(snap) == ["geometry:not_moving(cup_1)"]
    # the place it was put while the person was near is its new anchor
    assert scene.entity("cup_1").anchor.position.tolist() == [1.3, 1.0, 0.8]


def test_moved_with_a_person_too_far(tmp_path: Path) -> None:
    # 1.56 m from the cup's side, before and after the move: not near
    agents = "[{id: person_1, type: Person, position: [1.0, -0.6, 0.0]}]"
    _, monitor, _ = start(kitchen_world(tmp_path, agents=agents))
    snap = step(monitor, MOVE_CUP)
    assert leaf(snap, "geometry:unmoved_unattended(cup_1)").normality == 0.0


def test_a_robot_near_is_not_a_person(tmp_path: Path) -> None:
    agents = "[{id: robot, type: Robot, position: [1.0, 0.8, 0.0]}]"
    _, monitor, _ = start(kitchen_world(tmp_path, agents=agents))
    snap = step(monitor, MOVE_CUP)
    assert leaf(snap, "geometry:unmoved_unattended(cup_1)").normality == 0.0


def test_person_walks_up_then_moves_it(tmp_path: Path) -> None:
    agents = "[{id: person_1, type: Person, position: [4.0, 4.0, 0.0]}]"
    _, monitor, _ = start(kitchen_world(tmp_path, agents=agents))
    step(monitor, {"t": 0.5, "agents": {"person_1": {"position": [1.2, 0.5, 0.0]}}})
    snap = step(monitor, MOVE_CUP)
    assert leaf(snap, "geometry:unmoved_unattended(cup_1)").normality == 1.0
    # the person leaves; then the cup moves again: unattended
    step(monitor, {"t": 2.0, "agents": {"person_1": {"position": [4.0, 4.0, 0.0]}}})
    snap = step(monitor, {"t": 3.0, "pose": {"cup_1": {"position": [1.3, 1.3, 0.80]}}})
    node = leaf(snap, "geometry:unmoved_unattended(cup_1)")
    assert node.normality == 0.0
    # 0.3 m from where the person put it (not from the map's place, 0.42 m away)
    assert mentions_number(node.evidence, 0.3), node.evidence


def test_creeping_object_with_nobody_near(tmp_path: Path) -> None:
    """Seven observed steps of 1.5 cm each (each within the 2 cm perception noise) carry the
    cup 10.5 cm from where it was put, with nobody near: it has moved unattended, and the
    expectation must say so (normality 0), not fail."""
    _, monitor, _ = start(kitchen_world(tmp_path))
    snap = None
    for i in range(1, 8):
        snap = step(monitor, {"t": float(i), "pose": {"cup_1": {
            "position": [1.0 + 0.015 * i, 1.0, 0.80]}}})
    assert snap is not None
    node = leaf(snap, "geometry:unmoved_unattended(cup_1)")
    assert node.status is Status.VALID, node.evidence
    assert node.normality == 0.0


def test_creeping_object_with_a_person_near(tmp_path: Path) -> None:
    """The same creep, all of it while a person stands next to the cup: every step happened
    with a person near, so the cup has not moved unattended."""
    agents = "[{id: person_1, type: Person, position: [1.0, 0.5, 0.0]}]"
    _, monitor, _ = start(kitchen_world(tmp_path, agents=agents))
    snap = None
    for i in range(1, 8):
        snap = step(monitor, {"t": float(i), "pose": {"cup_1": {
            "position": [1.0 + 0.015 * i, 1.0, 0.80]}}})
    assert snap is not None
    node = leaf(snap, "geometry:unmoved_unattended(cup_1)")
    assert node.status is Status.VALID, node.evidence
    assert node.normality == 1.0


# -- in_region -------------------------------------------------------------------------------


def test_expected_region_from_the_map(tmp_path: Path) -> None:
    _, monitor, snap = start(kitchen_world(tmp_path))
    node = leaf(snap, "geometry:in_region(cup_1)")
    assert node.normality == 1.0
    assert node.expectation.subjects == ("cup_1", "kitchen")
    # out of the kitchen (x 0..4)
    snap = step(monitor, {"t": 1.0, "pose": {"cup_1": {"position": [5.0, 1.0, 0.80]}}})
    assert leaf(snap, "geometry:in_region(cup_1)").normality == 0.0


def test_expected_region_from_the_context(tmp_path: Path) -> None:
    agents = "[{id: person_1, type: Person, position: [3.0, 0.5, 0.0]}]"
    _, monitor, snap = start(kitchen_world(
        tmp_path, context="{phase: breakfast, expected_regions: {cup_1: fridge_inside}}",
        agents=agents))
    node = leaf(snap, "geometry:in_region(cup_1)")
    assert node.normality == 0.0
    assert node.expectation.subjects == ("cup_1", "fridge_inside")
    assert "fridge_inside" in node.expectation.statement
    # the person puts the cup into the fridge
    step(monitor, {"t": 1.0, "agents": {"person_1": {"position": [1.5, 0.5, 0.0]}}})
    step(monitor, {"t": 2.0, "agents": {"person_1": {"position": [3.2, 0.4, 0.0]}}})
    snap = step(monitor, {"t": 3.0, "pose": {"cup_1": {"position": [3.6, 0.4, 0.9]}}})
    assert leaf(snap, "geometry:in_region(cup_1)").normality == 1.0


def test_expected_region_set_by_an_event(tmp_path: Path) -> None:
    _, monitor, snap = start(kitchen_world(tmp_path))
    assert leaf(snap, "geometry:in_region(cup_1)").normality == 1.0
    snap = step(monitor, {"t": 1.0, "context": {"expected_regions": {"cup_1": "fridge_inside"}}})
    node = leaf(snap, "geometry:in_region(cup_1)")
    assert node.expectation.subjects == ("cup_1", "fridge_inside")
    assert node.normality == 0.0
    snap = step(monitor, {"t": 2.0, "context": {"expected_regions": {}}})
    node = leaf(snap, "geometry:in_region(cup_1)")
    assert node.expectation.subjects == ("cup_1", "kitchen")
    assert node.normality == 1.0


# -- door_state ------------------------------------------------------------------------------


def test_locked_door_at_night() -> None:
    _, monitor, snap = start(WORLDS / "patrol.yaml")
    node = leaf(snap, "geometry:door_state(front_door)")
    assert node.normality == 1.0
    assert node.expectation.subjects == ("front_door",)
    assert snap.normality == 1.0
    snap = step(monitor, {"t": 25.0, "state": {"front_door": {"locked": False}},
                          "seen": ["front_door"]})
    node = leaf(snap, "geometry:door_state(front_door)")
    assert node.normality == 0.0
    assert "locked" in node.evidence
    assert "geometry:door_state(front_door)" in violated(snap)
    snap = step(monitor, {"t": 30.0, "state": {"front_door": {"locked": True}}})
    assert leaf(snap, "geometry:door_state(front_door)").normality == 1.0


def test_open_door_at_night() -> None:
    _, monitor, _ = start(WORLDS / "patrol.yaml")
    snap = step(monitor, {"t": 1.0, "state": {"front_door": {"open": True}}})
    node = leaf(snap, "geometry:door_state(front_door)")
    assert node.normality == 0.0
    assert "open" in node.evidence


DOOR_WORLD = """\
format: kb-expect/world@1
name: flat
context: {context}
regions:
  - id: hallway
    type: Hallway
    box: {{center: [1.0, 1.5, 1.25], size: [2.0, 3.0, 2.5]}}
  - id: bedroom
    type: Bedroom
    box: {{center: [4.0, 1.5, 1.25], size: [4.0, 3.0, 2.5]}}
entities:
  - id: front_door
    type: Door
    pose: {{position: [0.0, 1.5, 1.0]}}
    shape: {{box: {{size: [0.05, 0.9, 2.0]}}}}
    mass: 0
    state: {{open: false, locked: true}}
agents:
  - id: alice
    type: Person
    position: [1.0, 1.0, 0.0]
"""


def door_world(tmp_path: Path, context: str = "{phase: breakfast}") -> Path:
    path = tmp_path / "flat.yaml"
    path.write_text(DOOR_WORLD.format(context=context), encoding="utf-8")
    return path


def test_door_states_from_the_context(tmp_path: Path) -> None:
    _, monitor, snap = start(door_world(
        tmp_path, "{phase: breakfast, door_states: {front_door: {open: true}}}"))
    node = leaf(snap, "geometry:door_state(front_door)")
    assert node.normality == 0.0  # expected open, it is closed
    snap = step(monitor, {"t": 1.0, "state": {"front_door": {"open": True}}})
    assert leaf(snap, "geometry:door_state(front_door)").normality == 1.0


# -- person_allowed ---------------------------------------------------------------------------


@pytest.mark.parametrize("position,ok", [
    ([4.5, 5.5, 0.0], True),     # bedroom
    ([1.0, 1.5, 0.0], False),    # hallway
    ([4.0, 1.5, 0.0], False),    # living room
    ([-3.0, 1.5, 0.0], True),    # the region 'outside' (type Outside)
    ([50.0, 50.0, 0.0], True),   # in no region at all: outside
])
def test_people_allowed_at_night(position: list[float], ok: bool) -> None:
    _, monitor, snap = start(WORLDS / "patrol.yaml")
    assert leaf(snap, "geometry:person_allowed(resident)").normality == 1.0
    snap = step(monitor, {"t": 5.0, "agents": {"resident": {"position": position}}})
    node = leaf(snap, "geometry:person_allowed(resident)")
    assert node.normality == (1.0 if ok else 0.0), node.evidence
    assert node.expectation.subjects == ("resident",)
    # the robot is no person: no such expectation about it
    assert "geometry:person_allowed(robot)" not in ids(snap)


def test_intruder_in_the_hallway() -> None:
    _, monitor, _ = start(WORLDS / "patrol.yaml")
    snap = step(monitor, {"t": 26.0, "add": [{"id": "intruder", "type": "Person",
                                              "position": [0.5, 1.5, 0.0]}]})
    node = leaf(snap, "geometry:person_allowed(intruder)")
    assert node.normality == 0.0
    assert "hallway" in node.evidence
    assert leaf(snap, "geometry:person_allowed(resident)").normality == 1.0


def test_allowed_regions_from_the_context(tmp_path: Path) -> None:
    _, _, snap = start(door_world(tmp_path, "{phase: breakfast, allowed_regions: [bedroom]}"))
    assert leaf(snap, "geometry:person_allowed(alice)").normality == 0.0  # alice: hallway
    _, _, snap = start(door_world(tmp_path, "{phase: breakfast, allowed_regions: [Hallway]}"))
    assert leaf(snap, "geometry:person_allowed(alice)").normality == 1.0  # by type


# -- stale: unseen for more than 60 s ---------------------------------------------------------


def _fallen_cup(tmp_path: Path) -> tuple[SceneGraph, Monitor]:
    """The cup falls to the floor at t = 10 (seen then), unattended; table and plate stay."""
    scene, monitor, _ = start(kitchen_world(tmp_path))
    step(monitor, {"t": 0.0, "seen": ["table_1", "cup_1", "plate_1"]})
    snap = step(monitor, {"t": 10.0, "pose": {"cup_1": {"position": [1.3, 1.0, 0.05]}},
                          "seen": ["cup_1"]})
    assert leaf(snap, "geometry:not_on_floor(cup_1)").normality == 0.0
    assert leaf(snap, "geometry:unmoved_unattended(cup_1)").normality == 0.0
    return scene, monitor


CUP_EXPECTATIONS = ["geometry:not_on_floor(cup_1)", "geometry:unmoved_unattended(cup_1)",
                    "geometry:in_region(cup_1)"]


def test_unseen_entity_goes_stale(tmp_path: Path) -> None:
    scene, monitor = _fallen_cup(tmp_path)
    snap = step(monitor, {"t": 71.0, "seen": ["table_1", "plate_1"]})
    assert scene.age("cup_1") == 61.0
    for id in CUP_EXPECTATIONS:
        node = leaf(snap, id)
        assert node.normality is None, (id, node.evidence)
        assert node.status is Status.STALE, id
    # and they are not counted: everything known is met, so the root is 1 and nothing is
    # listed as violated
    assert violated(snap) == []
    assert snap.normality == 1.0
    assert leaf(snap, "geometry:not_on_floor(plate_1)").normality == 1.0


def test_sixty_seconds_is_not_yet_stale(tmp_path: Path) -> None:
    scene, monitor = _fallen_cup(tmp_path)
    snap = step(monitor, {"t": 70.0, "seen": ["table_1", "plate_1"]})
    assert scene.age("cup_1") == 60.0
    assert leaf(snap, "geometry:not_on_floor(cup_1)").normality == 0.0


def test_seen_again_is_known_again(tmp_path: Path) -> None:
    _, monitor = _fallen_cup(tmp_path)
    snap = step(monitor, {"t": 71.0, "seen": ["table_1", "plate_1"]})
    assert leaf(snap, "geometry:not_on_floor(cup_1)").normality is None
    snap = step(monitor, {"t": 72.0, "seen": ["cup_1"]})
    assert leaf(snap, "geometry:not_on_floor(cup_1)").normality == 0.0
    assert leaf(snap, "geometry:unmoved_unattended(cup_1)").normality == 0.0


def test_everything_unseen_leaves_the_root_unknown(tmp_path: Path) -> None:
    """No agents, phase breakfast: every expectation is about an entity; a line with only
    t, 61 s after the last sighting, makes them all stale, and the root unknown (an unknown
    is never counted as 0 or 1)."""
    _, monitor, snap = start(kitchen_world(tmp_path))
    assert snap.normality == 1.0
    snap = step(monitor, {"t": 61.0})
    leaves = [n for _, n in snap.tree.walk() if n.is_leaf]
    assert leaves and all(n.status is Status.STALE for n in leaves)
    assert snap.normality is None


# -- context: phase breakfast -> night -> breakfast ------------------------------------------


def test_context_change_adds_and_removes_expectations(tmp_path: Path) -> None:
    _, monitor, snap = start(door_world(tmp_path))
    night_ids = {"geometry:door_state(front_door)", "geometry:person_allowed(alice)"}
    assert not night_ids & ids(snap)
    assert snap.normality == 1.0
    snap = step(monitor, {"t": 1.0, "context": {"phase": "night"}})
    assert night_ids <= ids(snap)
    assert leaf(snap, "geometry:door_state(front_door)").normality == 1.0  # locked, closed
    assert leaf(snap, "geometry:person_allowed(alice)").normality == 0.0  # in the hallway
    assert violated(snap) == ["geometry:person_allowed(alice)"]
    assert {e.id for e in monitor.expectations()} >= night_ids
    snap = step(monitor, {"t": 2.0, "context": {"phase": "breakfast"}})
    assert not night_ids & ids(snap)
    assert not night_ids & {e.id for e in monitor.expectations()}
    assert snap.normality == 1.0


def test_patrol_morning_drops_the_night_rules() -> None:
    _, monitor, snap = start(WORLDS / "patrol.yaml")
    assert "geometry:door_state(front_door)" in ids(snap)
    snap = step(monitor, {"t": 1.0, "context": {"phase": "morning"}})
    assert "geometry:door_state(front_door)" not in ids(snap)
    assert "geometry:person_allowed(resident)" not in ids(snap)
    assert "geometry:fixed_in_place(front_door)" in ids(snap)


# -- the tree ----------------------------------------------------------------------------------


def test_ids_stable_and_tree_layout() -> None:
    a = start(WORLDS / "breakfast.yaml")[2]
    b = start(WORLDS / "breakfast.yaml")[2]
    assert ids(a) == ids(b)
    for path, node in a.tree.walk():
        if node.is_leaf:
            assert node.key.startswith("geometry:")
            rule = node.key.split(":", 1)[1].split("(", 1)[0]
            assert path == ("situation", "geometry", rule, node.name)
