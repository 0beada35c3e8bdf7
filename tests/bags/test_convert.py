"""Real bags (ROS 2 sqlite3, ROS 2 MCAP, ROS 1) written with the rosbags writers, converted
into SPEC §3 events: poses composed through the TF tree, header stamps, the order across
topics, the seen lists, navigation, states, context; and the tree after a replay."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("rosbags", reason="the bag input needs the bags extra (rosbags)")

from kb_expect.cli.main import main  # noqa: E402
from kb_expect.io.bag import bag_events, convert, events_of, is_bag  # noqa: E402
from kb_expect.io.events import apply_event  # noqa: E402
from kb_expect.io.topics import parse_topic_map  # noqa: E402
from kb_expect.io.world import load_world  # noqa: E402

from .scenario import (  # noqa: E402
    BASE2CAMERA,
    MAP2ODOM,
    ODOM2BASE_1,
    TOPICS,
    cup_detection_local,
    expected_events,
    records,
)
from .writing import STORAGES, bag_path, write_bag  # noqa: E402

HERE = Path(__file__).parent
WORLD = HERE / "home.yaml"


def same_pose(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Two SPEC poses equal within 1e-9 (a left-out orientation is the identity; q and -q
    are one rotation)."""
    if set(a) - {"position", "orientation"} or set(b) - {"position", "orientation"}:
        return a == b
    qa = a.get("orientation", [0.0, 0.0, 0.0, 1.0])
    qb = b.get("orientation", [0.0, 0.0, 0.0, 1.0])
    dot = abs(sum(x * y for x, y in zip(qa, qb)))
    return math.dist(a["position"], b["position"]) < 1e-9 and abs(dot - 1.0) < 1e-9


def same_event(got: dict[str, Any], want: dict[str, Any]) -> bool:
    if got.keys() != want.keys() or got["t"] != pytest.approx(want["t"], abs=1e-9):
        return False
    for key in ("pose", "agents"):
        g, w = got.get(key, {}), want.get(key, {})
        if g.keys() != w.keys():
            return False
        for id in g:
            gp = {k: v for k, v in g[id].items() if k != "navigation"}
            wp = {k: v for k, v in w[id].items() if k != "navigation"}
            if (gp or wp) and not same_pose(gp, wp):
                return False
            if g[id].get("navigation", "-") != w[id].get("navigation", "-"):
                nav_g, nav_w = g[id].get("navigation"), w[id].get("navigation")
                if nav_g is None or nav_w is None or nav_g["goal"] != nav_w["goal"] or \
                        not all(math.dist(p, q) < 1e-9 for p, q in
                                zip(nav_g["path"], nav_w["path"], strict=True)):
                    return False
    rest = ("state", "context", "seen", "add")
    return all(got.get(k) == want.get(k) for k in rest)


def assert_events(got: list[dict[str, Any]], want: list[dict[str, Any]]) -> None:
    assert [e["t"] for e in got] == pytest.approx([e["t"] for e in want], abs=1e-9)
    for g, w in zip(got, want, strict=True):
        assert same_event(g, w), f"\n got {g}\nwant {w}"


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("bags")
    return {s: write_bag(bag_path(folder, "home", s), records(s == "ros1"), s)
            for s in STORAGES}


@pytest.fixture(scope="module")
def topic_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("maps") / "topics.yaml"
    path.write_text(yaml.safe_dump(TOPICS), encoding="utf-8")
    return path


def converted(bag: Path, topics: dict[str, Any] = TOPICS) -> list[dict[str, Any]]:
    return list(convert(bag, load_world(WORLD), parse_topic_map(topics)))


@pytest.mark.parametrize("storage", STORAGES)
def test_each_storage_gives_the_expected_events(bags: dict[str, Path], storage: str) -> None:
    assert is_bag(bags[storage])
    assert_events(converted(bags[storage]), expected_events())


def test_the_three_storages_give_the_same_bytes(bags: dict[str, Path]) -> None:
    lines = {s: [json.dumps(e) for e in converted(b)] for s, b in bags.items()}
    assert lines["sqlite3"] == lines["mcap"] == lines["ros1"]


def test_a_detection_is_placed_with_the_transforms_of_its_own_stamp(
        bags: dict[str, Path]) -> None:
    # stamped 1.0 s, recorded 1.6 s, after the odometry of 1.5 s: with header stamps it
    # comes first and is placed with the odometry of 0 s (the floor pose); with receive
    # times it comes after, at 1.6 s, and the moved robot's camera places it elsewhere
    events = converted(bags["sqlite3"], {**TOPICS, "stamp": "receive"})
    assert [e["t"] for e in events][:4] == pytest.approx([0.0, 0.5, 1.6, 2.0])
    moved = MAP2ODOM.compose(ODOM2BASE_1).compose(BASE2CAMERA).compose(cup_detection_local())
    cup = events[2]["pose"]["cup_1"]
    assert same_pose(cup, {"position": moved.position.tolist(),
                           "orientation": moved.orientation.tolist()})
    assert math.dist(cup["position"], [2.0, 0.5, 0.05]) > 0.1


def test_absolute_time_and_grouping(bags: dict[str, Path]) -> None:
    absolute = converted(bags["mcap"], {**TOPICS, "time": "absolute"})
    assert absolute[0]["t"] == 1_700_000_000.0 and absolute[2]["t"] == 1_700_000_001.0
    grouped = converted(bags["mcap"], {**TOPICS, "group": 0.6})
    # 0 and 0.5 make one event; 1.0 alone (1.5 gives nothing); 2.0; 3.0; 5.0; 6.0; 7.0
    assert [e["t"] for e in grouped] == [0.0, 1.0, 2.0, 3.0, 5.0, 6.0, 7.0]
    assert grouped[0]["seen"] == ["table_1", "front_door"] and "cup_1" in grouped[0]["pose"]


def test_bag_events_are_checked_events_and_need_applying(bags: dict[str, Path]) -> None:
    scene = load_world(WORLD)
    t = []
    for event in bag_events(bags["ros1"], scene, parse_topic_map(TOPICS)):
        apply_event(scene, event)
        t.append(event.t)
    assert t == [0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 6.0, 7.0]
    assert scene.entity("front_door").state == {"open": False, "locked": False}
    assert scene.context["phase"] == "evening"
    assert scene.entity("cup_1").pose.position.tolist() == pytest.approx([2.0, 0.5, 0.05],
                                                                          abs=1e-9)
    assert scene.agent("person_2").position.tolist() == [3.6, 1.9, 0.0]
    assert scene.agent("robot").navigation is None  # ended at 6.0


def test_a_navigation_in_progress_is_in_the_scene(bags: dict[str, Path]) -> None:
    scene = load_world(WORLD)
    for event in bag_events(bags["mcap"], scene, parse_topic_map(TOPICS)):
        apply_event(scene, event)
        if event.t == 3.0:
            nav = scene.agent("robot").navigation
            assert nav is not None and nav.goal == "hallway" and nav.started == 3.0
            assert nav.path == ((1.5, 0.2), (3.0, 1.0), (5.0, 1.5))


def test_convert_bag_command_writes_the_events_file(bags: dict[str, Path], topic_file: Path,
                                                    tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "events.jsonl"
    assert main(["convert-bag", str(bags["mcap"]), "--world", str(WORLD), "--topics",
                 str(topic_file), "--out", str(out), "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary == {"bag": str(bags["mcap"]), "out": str(out), "events": 8}
    lines = out.read_text(encoding="utf-8").splitlines()
    assert lines == [json.dumps(e) for e in converted(bags["mcap"])]
    assert list(tmp_path.iterdir()) == [out]  # no temporary file left
    # the written file replays as an events file, and gives the bag's own events
    scene = load_world(WORLD)
    from_file = [e.t for e in events_of(out, scene)]
    assert from_file == [0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 6.0, 7.0]


def test_convert_bag_to_standard_output(bags: dict[str, Path], topic_file: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["convert-bag", str(bags["ros1"]), "--world", str(WORLD), "--topics",
                 str(topic_file)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [json.loads(x)["t"] for x in lines] == [0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 6.0, 7.0]


def replay_lines(args: list[str], capsys: pytest.CaptureFixture[str]) -> list[dict[str, Any]]:
    assert main(["replay", *args, "--format", "json", "--source", "geometry"]) == 0
    return [json.loads(x) for x in capsys.readouterr().out.splitlines()]


def test_replay_of_a_bag_equals_replay_of_its_events_file(
        bags: dict[str, Path], topic_file: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    from_bag = replay_lines([str(WORLD), str(bags["sqlite3"]), "--topics", str(topic_file)],
                            capsys)
    events = tmp_path / "home.jsonl"
    assert main(["convert-bag", str(bags["sqlite3"]), "--world", str(WORLD), "--topics",
                 str(topic_file), "--out", str(events)]) == 0
    capsys.readouterr()
    assert replay_lines([str(WORLD), str(events)], capsys) == from_bag
    # the tree: all normal until the detection puts the cup on the floor at t = 1.0
    by_t = {line["t"]: line for line in from_bag}
    assert by_t[0.0]["normality"] == 1.0 and by_t[0.5]["violations"] == []
    assert "geometry:not_on_floor(cup_1)" in by_t[1.0]["violations"]
    assert "geometry:not_on_floor(cup_1)" in by_t[7.0]["violations"]
    assert by_t[1.0]["normality"] < 1.0
    assert len(from_bag) == 8
