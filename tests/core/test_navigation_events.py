"""Navigation in the input (SPEC §3): a robot agent's ``speed`` in the world file and the
``navigation`` of an ``agents`` entry, each bad field refused with its name (in Python and
through ``kb-expect replay``: exit 2, one line), and what a navigation does to the scene."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from kb_expect.base.limits import Limits, use_limits
from kb_expect.errors import InputError
from kb_expect.io.events import apply_event, event_from_dict, parse_event
from kb_expect.io.world import parse_world
from kb_expect.ontology.hierarchy import default_ontology
from kb_expect.scene.graph import SceneGraph

WP = {"id": "wp_2", "type": "Hallway", "box": {"center": [3.0, 5.0, 1.0],
                                                "size": [0.6, 0.6, 2.0]}}
PATH = [[1.0, 2.0], [3.0, 2.0], [3.0, 5.0]]


def _world(robot: dict[str, Any] | None = None, person: dict[str, Any] | None = None
           ) -> dict[str, Any]:
    return {"format": "kb-expect/world@1", "name": "hallway", "regions": [dict(WP)],
            "agents": [{"id": "robot", "type": "Robot", "position": [1.0, 2.0, 0.0],
                        **(robot or {})},
                       {"id": "person_1", "type": "Person", "position": [0.0, 0.0, 0.0],
                        **(person or {})}],
            "entities": [{"id": "cup_1", "type": "Cup", "pose": {"position": [0, 0, 0.05]},
                          "shape": {"sphere": {"radius": 0.05}}, "mass": 0.1}]}


def _scene(**robot: Any) -> SceneGraph:
    return parse_world(_world(robot), ontology=default_ontology())


def _nav(value: Any, agent: str = "robot", **extra: Any) -> dict[str, Any]:
    return {"t": 10.0, "agents": {agent: {"navigation": value, **extra}}}


# -- the world file's speed -------------------------------------------------------------------
def test_a_robot_may_have_a_speed_and_its_default_is_none() -> None:
    assert _scene(speed=0.5).agent("robot").speed == 0.5
    assert _scene().agent("robot").speed is None
    assert _scene().agent("person_1").speed is None


@pytest.mark.parametrize(("speed", "message"), [
    (0, "must be a positive number, got 0"),
    (-0.3, "must be a positive number, got -0.3"),
    ("fast", "must be a finite number, got 'fast'"),
    (True, "must be a finite number, got True"),
    (float("inf"), "must be a finite number, got inf"),
    (11.0, "11 is more than the limit of 10 m/s (speed;"),
    (1e-9, "must be at least 0.001 m/s, got 1e-09"),
])
def test_a_bad_speed_is_refused_naming_the_field(speed: Any, message: str) -> None:
    with pytest.raises(InputError) as info:
        _scene(speed=speed)
    assert info.value.field == "agents[0].speed"
    assert message in info.value.message


def test_a_person_has_no_navigation_speed() -> None:
    with pytest.raises(InputError) as info:
        parse_world(_world(person={"speed": 1.2}), ontology=default_ontology())
    assert info.value.field == "agents[1].speed"
    assert "only a robot has a navigation speed; 'Person' is not a Robot" in info.value.message


def test_a_robot_added_by_an_event_may_have_a_speed_and_a_person_not() -> None:
    scene = _scene()
    ev = event_from_dict({"t": 1.0, "add": [{"id": "robot_2", "type": "Robot",
                                             "position": [0, 0, 0], "speed": 0.8}]}, scene)
    apply_event(scene, ev)
    assert scene.agent("robot_2").speed == 0.8
    with pytest.raises(InputError) as info:
        event_from_dict({"t": 1.0, "add": [{"id": "p_2", "type": "Person",
                                            "position": [0, 0, 0], "speed": 1.0}]}, scene)
    assert info.value.field == "add[0].speed"


# -- navigation events ------------------------------------------------------------------------
def test_a_navigation_starts_is_replanned_and_ends() -> None:
    scene = _scene()
    rev = scene.revision
    apply_event(scene, event_from_dict({"t": 10.0, "agents": {"robot": {
        "position": [1.0, 2.0, 0.0], "navigation": {"goal": "wp_2", "path": PATH}}}}, scene))
    nav = scene.agent("robot").navigation
    assert nav is not None and nav.goal == "wp_2" and nav.path == ((1.0, 2.0), (3.0, 2.0),
                                                                   (3.0, 5.0))
    assert (nav.length, nav.started, nav.planned) == (5.0, 10.0, 10.0)
    assert {"navigation:robot", "agent:robot"} <= scene.changes_since(rev)
    # a replan toward the same goal, without a position: the start stays, the position too
    rev = scene.revision
    apply_event(scene, event_from_dict(_nav({"goal": "wp_2", "path": [[3.0, 3.0],
                                                                       [3.0, 5.0]]}), scene))
    nav = scene.agent("robot").navigation
    assert nav is not None and (nav.length, nav.started, nav.planned) == (2.0, 10.0, 10.0)
    assert scene.changes_since(rev) == {"navigation:robot"}
    assert scene.agent("robot").position.tolist() == [1.0, 2.0, 0.0]
    # another goal: a new navigation, started now
    apply_event(scene, event_from_dict({"t": 12.0, "agents": {"robot": {"navigation": {
        "goal": [0.0, 0.0], "path": [[3.0, 3.0], [0.0, 3.0], [0.0, 0.0]]}}}}, scene))
    nav = scene.agent("robot").navigation
    assert nav is not None and nav.goal == (0.0, 0.0) and nav.started == 12.0
    # the end
    rev = scene.revision
    apply_event(scene, event_from_dict({"t": 20.0, "agents": {"robot": {
        "position": [0.0, 0.0, 0.0], "navigation": None}}}, scene))
    assert scene.agent("robot").navigation is None
    assert "navigation:robot" in scene.changes_since(rev)
    # null again while none is in progress: no change is logged
    rev = scene.revision
    apply_event(scene, event_from_dict(_nav(None) | {"t": 21.0}, scene))
    assert scene.changes_since(rev) == set()


def test_the_replan_keeps_the_start_through_a_line_too() -> None:
    scene = _scene()
    for line in ('{"t": 1.0, "agents": {"robot": {"navigation": {"goal": "wp_2", '
                 '"path": [[1, 2], [3, 2], [3, 5]]}}}}',
                 '{"t": 4.0, "agents": {"robot": {"navigation": {"goal": "wp_2", '
                 '"path": [[3, 2], [3, 5]]}}}}'):
        apply_event(scene, parse_event(line, scene))
    nav = scene.agent("robot").navigation
    assert nav is not None and (nav.started, nav.planned, nav.length) == (1.0, 4.0, 3.0)


def test_an_event_with_only_a_navigation_is_not_only_time() -> None:
    scene = _scene()
    assert not event_from_dict(_nav(None), scene).only_time
    assert event_from_dict({"t": 10.0}, scene).only_time


BAD: list[tuple[dict[str, Any], str, str]] = [
    (_nav(3), "agents.robot.navigation", "must be an object, got int"),
    (_nav({"path": PATH}), "agents.robot.navigation.goal", "is missing"),
    (_nav({"goal": "wp_2"}), "agents.robot.navigation.path", "is missing"),
    (_nav({"goal": "wp_2", "path": PATH, "speed": 1}), "agents.robot.navigation.speed",
     "unknown key 'speed'"),
    (_nav({"goal": "kitchen", "path": PATH}), "agents.robot.navigation.goal",
     "'kitchen' is not a region of the scene; a goal is a region id or a point [x, y]"),
    (_nav({"goal": "cup_1", "path": PATH}), "agents.robot.navigation.goal",
     "'cup_1' is not a region of the scene"),
    (_nav({"goal": [1.0], "path": PATH}), "agents.robot.navigation.goal",
     "must be a list of 2 numbers"),
    (_nav({"goal": [1.0, 1e9], "path": PATH}), "agents.robot.navigation.goal",
     "more than the limit"),
    (_nav({"goal": 7, "path": PATH}), "agents.robot.navigation.goal",
     "must be a region id or a point [x, y], got 7"),
    (_nav({"goal": "wp_2", "path": []}), "agents.robot.navigation.path",
     "must be a non-empty list of points [x, y], got []"),
    (_nav({"goal": "wp_2", "path": "wp_2"}), "agents.robot.navigation.path",
     "must be a non-empty list of points [x, y]"),
    (_nav({"goal": "wp_2", "path": [[1.0, 2.0], [3.0, 2.0], [3.0, 5.0, 0.0]]}),
     "agents.robot.navigation.path[2]", "must be a list of 2 numbers"),
    (_nav({"goal": "wp_2", "path": [[1.0, 2.0], [3.0, "x"]]}),
     "agents.robot.navigation.path[1]", "must be a finite number, got 'x'"),
    (_nav({"goal": "wp_2", "path": [[1.0, 2.0], [3.0, 2e4]]}),
     "agents.robot.navigation.path[1]", "more than the limit"),
    (_nav(None, agent="person_1"), "agents.person_1.navigation",
     "only a robot navigates; 'person_1' is a Person"),
    (_nav(None, agent="ghost"), "agents.ghost", "unknown agent 'ghost'"),
    (_nav(None, orientation=[0, 0, 0, 1]), "agents.robot.position", "must be a list of 3"),
    ({"t": 10.0, "agents": {"robot": {"speed": 1.0}}}, "agents.robot",
     "expected position (and orientation) or pose, and for a robot navigation"),
]


@pytest.mark.parametrize(("event", "field", "message"), BAD,
                         ids=[f"{f}:{m[:24]}" for _, f, m in BAD])
def test_a_bad_navigation_is_refused_naming_the_field(event: dict[str, Any], field: str,
                                                      message: str) -> None:
    scene = _scene()
    before = scene.revision
    with pytest.raises(InputError) as info:
        event_from_dict(event, scene)
    assert info.value.field == field
    assert message in info.value.message
    with pytest.raises(InputError) as again:  # a line is refused for the same reason
        parse_event(json.dumps(event), scene)
    assert (again.value.field, again.value.message) == (field, info.value.message)
    assert scene.revision == before


def test_the_path_points_limit() -> None:
    scene = _scene()
    path = [[0.1 * i, 0.0] for i in range(12)]
    use_limits(Limits(path_points=10))
    try:
        with pytest.raises(InputError) as info:
            event_from_dict(_nav({"goal": "wp_2", "path": path}), scene)
    finally:
        use_limits(None)
    assert info.value.field == "agents.robot.navigation.path"
    assert info.value.message.startswith("has 12 points, more than the limit of 10 "
                                         '(path_points; KB_EXPECT_LIMITS="path_points=..."')
    nav = event_from_dict(_nav({"goal": "wp_2", "path": path}), scene).navigation
    assert nav[0][1] is not None and len(nav[0][1].path) == 12  # the default allows it


def test_a_robot_added_in_the_same_line_may_navigate() -> None:
    scene = _scene()
    ev = event_from_dict({"t": 1.0, "add": [{"id": "robot_2", "type": "Robot",
                                             "position": [0, 0, 0]}],
                          "agents": {"robot_2": {"navigation": {"goal": "wp_2",
                                                                "path": PATH}}}}, scene)
    apply_event(scene, ev)
    nav = scene.agent("robot_2").navigation
    assert nav is not None and nav.started == 1.0
    with pytest.raises(InputError) as info:
        event_from_dict({"t": 1.0, "add": [{"id": "p_2", "type": "Person",
                                            "position": [0, 0, 0]}],
                         "agents": {"p_2": {"navigation": None}}}, scene)
    assert info.value.field == "agents.p_2.navigation"


# -- through the command line ----------------------------------------------------------------
def _replay(tmp_path: Path, world: dict[str, Any], lines: list[dict[str, Any]]
            ) -> subprocess.CompletedProcess[str]:
    (tmp_path / "world.json").write_text(json.dumps(world))
    (tmp_path / "events.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    env = {**os.environ, "KB_EXPECT_CACHE": str(tmp_path / "cache")}
    return subprocess.run([sys.executable, "-m", "kb_expect", "replay", "world.json",
                           "events.jsonl", "--source", "navigation", "--format", "json"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(("world", "line", "expected"), [
    (_world(), _nav({"goal": "wp_2", "path": [[1, 2], [3, 2], [3, None]]}),
     "error: events.jsonl:2: agents.robot.navigation.path[2]: must be a finite number, "
     "got None"),
    (_world(), _nav(None, agent="person_1"),
     "error: events.jsonl:2: agents.person_1.navigation: only a robot navigates; "
     "'person_1' is a Person"),
    (_world(), _nav({"goal": "nowhere", "path": PATH}),
     "error: events.jsonl:2: agents.robot.navigation.goal: 'nowhere' is not a region of "
     "the scene; a goal is a region id or a point [x, y]"),
    (_world(person={"speed": 1.0}), {"t": 10.0},
     "error: world.json: agents[1].speed: only a robot has a navigation speed; 'Person' is "
     "not a Robot"),
])
def test_replay_refuses_bad_navigation_input_in_one_line(
        tmp_path: Path, world: dict[str, Any], line: dict[str, Any], expected: str) -> None:
    res = _replay(tmp_path, world, [{"t": 0.0}, line])
    assert res.returncode == 2, res.stderr
    assert res.stderr.splitlines() == [expected]
