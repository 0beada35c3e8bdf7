"""The event stream (SPEC §3) applied to the scene graph: a rejected line changes nothing,
partial observability (last pose kept, age grows), add and remove, agents, state and
context merging, and the change log that the monitor reads."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from kb_expect.errors import InputError, KbExpectError
from kb_expect.io.events import apply_event, parse_event, read_events
from kb_expect.io.world import load_world
from kb_expect.scene.graph import Agent, Entity, SceneGraph

ROOT = Path(__file__).resolve().parents[2]
WORLDS = ROOT / "worlds"

BREAKFAST_BODIES = ["table_1", "plate_1", "bowl_1", "fork_1", "knife_1", "jam_1", "spread_1",
                    "cereals_1"]


@pytest.fixture
def breakfast() -> SceneGraph:
    return load_world(WORLDS / "breakfast.yaml")


@pytest.fixture
def patrol() -> SceneGraph:
    return load_world(WORLDS / "patrol.yaml")


def feed(scene: SceneGraph, obj: dict[str, Any] | str) -> None:
    line = obj if isinstance(obj, str) else json.dumps(obj)
    apply_event(scene, parse_event(line, scene))


def state_of(scene: SceneGraph) -> dict[str, Any]:
    """Everything an event may change, as plain values."""
    out: dict[str, Any] = {"revision": scene.revision, "time": scene.time,
                           "context": json.dumps(scene.context, sort_keys=True),
                           "ids": sorted(scene.graph.nodes)}
    for e in scene.entities():
        out[f"e:{e.id}"] = (e.pose.position.tolist(), e.pose.orientation.tolist(),
                            json.dumps(dict(e.state), sort_keys=True), e.last_seen,
                            None if e.anchor is None else e.anchor.position.tolist(),
                            e.moved_unattended_at)
    for a in scene.agents():
        out[f"a:{a.id}"] = (a.position.tolist(), a.last_seen)
    return out


# -- a rejected line changes nothing -------------------------------------------------------

GOOD_POSE = {"jam_1": {"position": [0.5, 1.0, 0.805]}}

REJECTED = {
    "unknown id in seen": {"t": 1.0, "pose": GOOD_POSE, "seen": ["jam_1", "ghost"]},
    "bad second pose": {"t": 1.0, "pose": {**GOOD_POSE, "spread_1": {
        "position": [1.0, 1.0, 0.8], "orientation": [0, 0, 0, 0]}}},
    "unknown entity in state": {"t": 1.0, "pose": GOOD_POSE,
                                "state": {"ghost": {"open": True}}},
    "region in pose": {"t": 1.0, "pose": {**GOOD_POSE, "kitchen": {"position": [0, 0, 0]}}},
    "floor in pose": {"t": 1.0, "pose": {**GOOD_POSE, "floor": {"position": [0, 0, 1]}}},
    "remove a region": {"t": 1.0, "pose": GOOD_POSE, "remove": ["kitchen"]},
    "remove the floor": {"t": 1.0, "pose": GOOD_POSE, "remove": ["floor"]},
    "unknown agent": {"t": 1.0, "pose": GOOD_POSE,
                      "agents": {"nobody": {"position": [0, 0, 0]}}},
    "entity as agent": {"t": 1.0, "agents": {"jam_1": {"position": [0, 0, 0]}},
                        "context": {"phase": "lunch"}},
    "duplicate add": {"t": 1.0, "pose": GOOD_POSE, "add": [
        {"id": "jam_1", "type": "Jam", "pose": {"position": [0, 0, 1]}, "mass": 0.1}]},
    "bad add": {"t": 1.0, "pose": GOOD_POSE, "add": [
        {"id": "cup_9", "type": "Cup", "pose": {"position": [0, 0, 1]}, "mass": -1}]},
    "unknown key": {"t": 1.0, "pose": GOOD_POSE, "colour": "red"},
    "pose of a removed id": {"t": 1.0, "remove": ["jam_1"], "pose": GOOD_POSE},
    "no t": {"pose": GOOD_POSE},
    "t not a number": {"t": "soon", "pose": GOOD_POSE},
    "t is a bool": {"t": True, "pose": GOOD_POSE},
}


@pytest.mark.parametrize("name", list(REJECTED))
def test_rejected_event_changes_nothing(breakfast: SceneGraph, name: str) -> None:
    feed(breakfast, {"t": 0.5, "seen": ["jam_1"]})
    before = state_of(breakfast)
    with pytest.raises(InputError):
        feed(breakfast, REJECTED[name])
    assert state_of(breakfast) == before


@pytest.mark.parametrize("line", [
    '{"t": 1.0, "pose": {"jam_1": {"position": [0.5, 1.0, 0.805]}}, "context": {"x": NaN}}',
    '{"t": 1.0, "pose": {"jam_1": {"position": [0.5, Infinity, 0.805]}}}',
    '{"t": 1.0, "pose": {"jam_1": {"position": [0.5, 1e999, 0.805]}}}',
    '{"t": 1.0, "state": {"table_1": {"height": -Infinity}}}',
    '{"t": 1.0, "pose": {"jam_1": ',
    '[1.0]',
])
def test_rejected_non_finite_or_broken_line(breakfast: SceneGraph, line: str) -> None:
    before = state_of(breakfast)
    with pytest.raises(InputError):
        feed(breakfast, line)
    assert state_of(breakfast) == before


def test_decreasing_t_is_rejected(breakfast: SceneGraph) -> None:
    feed(breakfast, {"t": 2.0, "seen": ["jam_1"]})
    before = state_of(breakfast)
    with pytest.raises(InputError, match="t"):
        feed(breakfast, {"t": 1.999, "pose": GOOD_POSE})
    assert state_of(breakfast) == before
    feed(breakfast, {"t": 2.0})  # the same t again is allowed: t never decreases
    assert breakfast.time == 2.0


def test_read_events_stops_at_the_bad_line(breakfast: SceneGraph) -> None:
    stream = io.StringIO(
        '{"t": 1.0, "pose": {"jam_1": {"position": [0.5, 1.0, 0.805]}}}\n'
        "\n"
        '{"t": 2.0, "pose": {"spread_1": {"position": [0.5, 1.2, 0.805]}}, "seen": ["ghost"]}\n'
        '{"t": 3.0}\n')
    events = read_events(stream, breakfast, file="frames.jsonl")
    first = next(events)
    assert first.t == 1.0
    apply_event(breakfast, first)  # the reader applies nothing: its caller does
    after_first = state_of(breakfast)
    with pytest.raises(InputError) as info:
        next(events)
    assert info.value.file == "frames.jsonl"
    assert info.value.line == 3  # the blank line 2 counts
    assert str(info.value).startswith("frames.jsonl:3: ")
    assert state_of(breakfast) == after_first
    assert breakfast.entity("jam_1").pose.position.tolist() == [0.5, 1.0, 0.805]
    assert breakfast.entity("spread_1").pose.position.tolist() == [1.05, 1.15, 0.805]


def test_read_events_changes_nothing(breakfast: SceneGraph) -> None:
    before = state_of(breakfast)
    stream = io.StringIO('{"t": 1.0, "pose": {"jam_1": {"position": [0.5, 1.0, 0.805]}}}\n'
                         '{"t": 0.5}\n')
    with pytest.raises(InputError, match="must not decrease") as info:
        list(read_events(stream, breakfast))
    assert state_of(breakfast) == before
    assert info.value.line == 2  # t must not decrease from line to line, applied or not


def test_read_events_yields_each_line_checked_against_the_scene_as_it_is_then(
        breakfast: SceneGraph) -> None:
    stream = io.StringIO('{"t": 1.0, "pose": {"jam_1": {"position": [0.5, 1.0, 0.805]}}}\n')
    (event,) = list(read_events(stream, breakfast))
    assert event.poses[0][0] == "jam_1"
    added = io.StringIO('{"t": 1.0, "add": [{"id": "cup_9", "type": "Cup", "pose": {"position":'
                        ' [1, 1, 0.8]}, "shape": {"sphere": {"radius": 0.03}}, "mass": 0.1}]}\n'
                        '{"t": 2.0, "pose": {"cup_9": {"position": [1, 1, 0.9]}}}\n')
    for event in read_events(added, breakfast):  # fed before the next line is read
        apply_event(breakfast, event)
    assert breakfast.entity("cup_9").pose.position.tolist() == [1.0, 1.0, 0.9]


def _accepted_or_rejected_cleanly(scene: SceneGraph, obj: dict[str, Any]) -> bool:
    """Either parse_event refuses the line (and nothing changed), or the parsed line applies
    without error. Returns whether it was applied."""
    before = state_of(scene)
    try:
        event = parse_event(json.dumps(obj), scene)
    except InputError:
        assert state_of(scene) == before
        return False
    apply_event(scene, event)  # a checked event must apply: it was checked
    return True


def test_remove_twice_in_one_line(breakfast: SceneGraph) -> None:
    """``remove: [jam_1, jam_1]``: refuse the line, or remove jam_1 once; an event that
    passed the check must not fail half-way through being applied."""
    if _accepted_or_rejected_cleanly(breakfast, {"t": 1.0, "remove": ["jam_1", "jam_1"]}):
        assert "jam_1" not in breakfast


def test_added_entity_moved_as_agent(breakfast: SceneGraph) -> None:
    """An entity added in a line, then given under ``agents`` in the same line: it is not an
    agent, so the line is bad. It must be refused before anything is applied."""
    before = state_of(breakfast)
    with pytest.raises(InputError):
        parse_event(json.dumps({
            "t": 1.0,
            "add": [{"id": "box_9", "type": "Cup", "pose": {"position": [0, 0, 1]}, "mass": 1}],
            "agents": {"box_9": {"position": [0, 0, 0]}}}), breakfast)
    assert state_of(breakfast) == before


@pytest.mark.parametrize("bad", [5, True, 2.5, {"id": "cup_9"}, "cup_9"])
def test_add_not_a_list_is_an_input_error(breakfast: SceneGraph, bad: object) -> None:
    before = state_of(breakfast)
    with pytest.raises(InputError):
        parse_event(json.dumps({"t": 1.0, "add": bad}), breakfast)
    assert state_of(breakfast) == before


# -- partial observability -----------------------------------------------------------------


def test_unseen_entity_keeps_pose_and_ages(breakfast: SceneGraph) -> None:
    feed(breakfast, {"t": 0.0, "seen": BREAKFAST_BODIES})
    cereals_pose = breakfast.entity("cereals_1").pose
    assert breakfast.age("cereals_1") == 0.0 and breakfast.age("jam_1") == 0.0
    feed(breakfast, {"t": 10.0, "pose": {"jam_1": {"position": [0.7, 1.15, 0.805]}},
                     "seen": ["jam_1"]})
    assert breakfast.age("jam_1") == 0.0
    assert breakfast.age("cereals_1") == 10.0
    feed(breakfast, {"t": 25.5, "seen": ["jam_1"]})
    # seen again: jam's age resets; cereals, unseen since 0, is 25.5 s old, and its pose
    # is still the last one known
    assert breakfast.age("jam_1") == 0.0
    assert breakfast.age("cereals_1") == 25.5
    assert breakfast.entity("cereals_1").pose is cereals_pose
    assert breakfast.entity("jam_1").pose.position.tolist() == [0.7, 1.15, 0.805]
    # a line with only t makes everyone older
    feed(breakfast, {"t": 40.0})
    assert breakfast.age("jam_1") == 14.5
    assert breakfast.age("cereals_1") == 40.0
    assert breakfast.age("robot") == 40.0


def test_a_pose_counts_as_seen(breakfast: SceneGraph) -> None:
    feed(breakfast, {"t": 30.0, "pose": {"spread_1": {"position": [1.05, 1.15, 0.805]}}})
    assert breakfast.age("spread_1") == 0.0
    assert breakfast.age("jam_1") == 30.0


def test_only_t_line(breakfast: SceneGraph) -> None:
    rev = breakfast.revision
    event = parse_event('{"t": 7.5}', breakfast)
    assert event.only_time
    apply_event(breakfast, event)
    assert breakfast.time == 7.5
    assert breakfast.revision == rev
    assert breakfast.changes_since(rev) == set()


# -- add and remove ------------------------------------------------------------------------


def test_add_then_remove(breakfast: SceneGraph) -> None:
    n = len(breakfast.entities())
    feed(breakfast, {"t": 4.0, "add": [{"id": "cup_2", "type": "Cup",
                                        "pose": {"position": [0, 0, 0.8]},
                                        "shape": {"sphere": {"radius": 0.03}}, "mass": 0.1}]})
    cup = breakfast.entity("cup_2")
    assert isinstance(cup, Entity)
    assert cup.type == "Cup" and cup.mass == 0.1 and not cup.fixed
    assert cup.pose.position.tolist() == [0.0, 0.0, 0.8]
    assert cup.reference is not None and cup.reference.position.tolist() == [0.0, 0.0, 0.8]
    assert cup.last_seen == 4.0 and breakfast.age("cup_2") == 0.0
    assert len(breakfast.entities()) == n + 1
    # the kitchen spans x 0..4, y 0..3, z 0..2.5, boundary included: (0, 0, 0.8) is in it
    assert breakfast.regions_of("cup_2") == ("kitchen",)
    assert "structure" in breakfast.changes_since(0)
    feed(breakfast, {"t": 5.0, "remove": ["cup_2"]})
    assert "cup_2" not in breakfast
    assert len(breakfast.entities()) == n
    with pytest.raises(InputError):
        feed(breakfast, {"t": 6.0, "pose": {"cup_2": {"position": [0, 0, 1]}}})


def test_add_person_agent_and_remove(patrol: SceneGraph) -> None:
    feed(patrol, {"t": 26.0, "add": [{"id": "intruder", "type": "Person",
                                      "position": [0.5, 1.5, 0.0]}]})
    intruder = patrol.agent("intruder")
    assert isinstance(intruder, Agent) and intruder.type == "Person"
    assert patrol.regions_of("intruder") == ("hallway",)
    feed(patrol, {"t": 30.0, "agents": {"intruder": {"position": [4.5, 1.0, 0.0]}}})
    assert patrol.regions_of("intruder") == ("living_room",)
    feed(patrol, {"t": 31.0, "remove": ["intruder"]})
    assert "intruder" not in patrol


def test_add_and_remove_in_one_line(breakfast: SceneGraph) -> None:
    feed(breakfast, {"t": 1.0, "add": [{"id": "crumb", "type": "Cup",
                                        "pose": {"position": [1, 1, 0.76]}, "mass": 0.001}],
                     "remove": ["crumb"]})
    assert "crumb" not in breakfast


def test_add_with_pose_and_state_in_the_same_line(breakfast: SceneGraph) -> None:
    feed(breakfast, {"t": 1.0,
                     "add": [{"id": "cup_3", "type": "Cup", "pose": {"position": [1, 1, 0.8]},
                              "mass": 0.2, "state": {"full": True}}],
                     "pose": {"cup_3": {"position": [1.5, 1.0, 0.8]}},
                     "state": {"cup_3": {"hot": True}}})
    cup = breakfast.entity("cup_3")
    assert cup.pose.position.tolist() == [1.5, 1.0, 0.8]
    assert dict(cup.state) == {"full": True, "hot": True}


# -- agents, state, context ----------------------------------------------------------------


def test_agents_move(breakfast: SceneGraph) -> None:
    feed(breakfast, {"t": 1.0, "agents": {"robot": {"position": [1.9, 1.0, 0.0]}}})
    assert breakfast.agent("robot").position.tolist() == [1.9, 1.0, 0.0]
    assert breakfast.age("robot") == 0.0
    feed(breakfast, {"t": 3.0, "agents": {"robot": {
        "pose": {"position": [1.7, 1.0, 0.0], "orientation": [0, 0, 0, 2]}}}})
    robot = breakfast.agent("robot")
    assert robot.position.tolist() == [1.7, 1.0, 0.0]
    assert robot.orientation is not None and robot.orientation.tolist() == [0, 0, 0, 1]
    # a position alone keeps the last orientation
    feed(breakfast, {"t": 4.0, "agents": {"robot": {"position": [1.6, 1.0, 0.0]}}})
    assert breakfast.agent("robot").orientation.tolist() == [0, 0, 0, 1]
    assert breakfast.age("robot") == 0.0
    with pytest.raises(InputError):
        feed(breakfast, {"t": 5.0, "agents": {"robot": {"position": [1.6, 1.0]}}})


def test_state_merges(patrol: SceneGraph) -> None:
    feed(patrol, {"t": 25.0, "state": {"front_door": {"open": True}}})
    assert dict(patrol.entity("front_door").state) == {"open": True, "locked": True}
    feed(patrol, {"t": 26.0, "state": {"front_door": {"locked": False, "damaged": "hinge"}}})
    assert dict(patrol.entity("front_door").state) == {"open": True, "locked": False,
                                                       "damaged": "hinge"}
    # state is a fact, not a sighting
    assert patrol.age("front_door") == 26.0


def test_context_merges(breakfast: SceneGraph) -> None:
    feed(breakfast, {"t": 1.0, "context": {"guests": 2}})
    assert breakfast.context == {"phase": "breakfast", "guests": 2}
    feed(breakfast, {"t": 3.0, "context": {"phase": "after_meal"}})
    assert breakfast.context == {"phase": "after_meal", "guests": 2}
    view = breakfast.view()
    assert dict(view.context) == {"phase": "after_meal", "guests": 2}
    with pytest.raises(TypeError):
        view.context["phase"] = "x"  # type: ignore[index]


def test_combined_line_applies_everything(patrol: SceneGraph) -> None:
    feed(patrol, {"t": 5.0,
                  "pose": {"tv_1": {"position": [5.0, 1.0, 1.0]}},
                  "agents": {"robot": {"position": [3.0, 1.5, 0.0]}},
                  "state": {"front_door": {"open": True}},
                  "context": {"phase": "morning"},
                  "seen": ["tv_stand"]})
    assert patrol.time == 5.0
    assert patrol.entity("tv_1").pose.position.tolist() == [5.0, 1.0, 1.0]
    assert patrol.agent("robot").position.tolist() == [3.0, 1.5, 0.0]
    assert patrol.entity("front_door").state["open"] is True
    assert patrol.context["phase"] == "morning"
    assert patrol.age("tv_stand") == 0.0 and patrol.age("tv_1") == 0.0
    assert patrol.age("front_door") == 5.0


# -- the change log ------------------------------------------------------------------------


@pytest.mark.parametrize("event,keys", [
    ({"t": 1.0, "pose": {"jam_1": {"position": [0.5, 1.0, 0.805]}}}, {"pose:jam_1"}),
    ({"t": 1.0, "state": {"table_1": {"clean": True}}}, {"state:table_1"}),
    ({"t": 1.0, "agents": {"robot": {"position": [1.0, 1.0, 0.0]}}}, {"agent:robot"}),
    ({"t": 1.0, "context": {"phase": "lunch", "guests": 3}}, {"context:phase", "context:guests"}),
    ({"t": 1.0, "remove": ["jam_1"]}, {"structure"}),
    ({"t": 1.0, "add": [{"id": "cup_2", "type": "Cup", "pose": {"position": [1, 1, 0.8]},
                         "mass": 0.1}]}, {"structure", "pose:cup_2", "state:cup_2"}),
])
def test_changes_since_reports_keys(breakfast: SceneGraph, event: dict[str, Any],
                                    keys: set[str]) -> None:
    rev = breakfast.revision
    feed(breakfast, event)
    changed = breakfast.changes_since(rev)
    assert keys <= changed, changed
    # nothing else of the monitor's keys changed: no other pose, state, agent or context
    watched = {k for k in changed if k.split(":")[0] in ("pose", "state", "agent", "context")
               or k == "structure"}
    assert watched == keys
    assert breakfast.changes_since(breakfast.revision) == set()


def test_changes_since_accumulate(breakfast: SceneGraph) -> None:
    rev0 = breakfast.revision
    feed(breakfast, {"t": 1.0, "pose": {"jam_1": {"position": [0.5, 1.0, 0.805]}}})
    rev1 = breakfast.revision
    feed(breakfast, {"t": 2.0, "context": {"phase": "lunch"}})
    assert {"pose:jam_1", "context:phase"} <= breakfast.changes_since(rev0)
    assert "pose:jam_1" not in breakfast.changes_since(rev1)
    assert "context:phase" in breakfast.changes_since(rev1)
    assert rev0 < rev1 < breakfast.revision


def test_seeing_is_not_a_pose_change(breakfast: SceneGraph) -> None:
    rev = breakfast.revision
    feed(breakfast, {"t": 1.0, "seen": ["jam_1"]})
    changed = breakfast.changes_since(rev)
    assert "pose:jam_1" not in changed and "structure" not in changed


def test_moved_pose_updates_and_unattended_is_noted(breakfast: SceneGraph) -> None:
    feed(breakfast, {"t": 3.0, "pose": {"jam_1": {"position": [0.55, 1.3, 0.04],
                                                  "orientation": [0.7071, 0, 0, 0.7071]}}})
    jam = breakfast.entity("jam_1")
    assert jam.pose.position.tolist() == [0.55, 1.3, 0.04]
    q = jam.pose.orientation
    assert math.isclose(float(np.linalg.norm(q)), 1.0)
    # the robot (no person) was 1.3 m away: the move is unattended, the anchor stays
    assert jam.moved_unattended_at == 3.0
    assert jam.anchor is not None and jam.anchor.position.tolist() == [0.9, 1.15, 0.805]
    assert jam.reference is not None and jam.reference.position.tolist() == [0.9, 1.15, 0.805]


def test_error_is_a_kb_expect_error(breakfast: SceneGraph) -> None:
    with pytest.raises(KbExpectError):
        parse_event('{"t": 1.0, "seen": ["ghost"]}', breakfast)
