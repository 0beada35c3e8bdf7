"""The patrol scenario recorded as a ROS 2 bag: the bundled ``patrol_burglar.jsonl`` written
as the topics a robot would record (the TV's pose on ``/tf``, the robot on a
``PoseStamped``, the intruder on a ``PoseArray``, the door on ``Bool`` topics, what is in
view as detections, the end as a validation tick), converted back and replayed: the lines
are those of replaying the events file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("rosbags", reason="the bag input needs the bags extra (rosbags)")

from kb_expect.cli.main import main  # noqa: E402
from kb_expect.io.bundled import bundled_file  # noqa: E402

from .writing import SEC, T0, Messages, Record, write_bag  # noqa: E402

EVENTS = bundled_file("patrol_burglar.jsonl")
WORLD = bundled_file("patrol.yaml")
DET = "vision_msgs/msg/Detection3DArray"

TOPICS = {
    "format": "kb-expect/topics@1",
    "new_agents": {"intruder": "Person"},
    "topics": {
        "/tf": {"type": "tf2_msgs/msg/TFMessage", "entities": ["tv_1"]},
        "/seen": {"type": DET, "poses": False,
                  "ids": {"door": "front_door", "tv": "tv_1", "tv_stand": "tv_stand"}},
        "/robot_pose": {"type": "geometry_msgs/msg/PoseStamped", "agent": "robot"},
        "/people": {"type": "geometry_msgs/msg/PoseArray", "agents": ["intruder"]},
        "/front_door/open": {"type": "std_msgs/msg/Bool",
                             "state": {"entity": "front_door", "key": "open"}},
        "/front_door/locked": {"type": "std_msgs/msg/Bool",
                               "state": {"entity": "front_door", "key": "locked"}},
        "/tick": {"type": "std_msgs/msg/Empty", "validate": True},
    },
}
CLASSES = {v: k for k, v in TOPICS["topics"]["/seen"]["ids"].items()}  # type: ignore[index]


def patrol_records() -> list[Record]:
    """The events file, line by line, as the messages that would have carried it."""
    m = Messages()
    out: list[Record] = []
    for raw in EVENTS.read_text(encoding="utf-8").splitlines():
        event: dict[str, Any] = json.loads(raw)
        ns = T0 + round(event["t"] * SEC)
        keys = set(event) - {"t"}
        for id, pose in event.get("pose", {}).items():
            out.append(Record("/tf", "tf2_msgs/msg/TFMessage", ns,
                              m.tf(m.transform(ns, "map", id, pose["position"]))))
        people = [a["position"] for a in event.get("add", [])]
        for id, agent in event.get("agents", {}).items():
            if id == "robot":
                out.append(Record("/robot_pose", "geometry_msgs/msg/PoseStamped", ns,
                                  m.pose_stamped(ns, "map", agent["position"])))
            else:
                people.append(agent["position"])
        if people:
            out.append(Record("/people", "geometry_msgs/msg/PoseArray", ns,
                              m.pose_array(ns, "map", people)))
        for key, value in event.get("state", {}).get("front_door", {}).items():
            out.append(Record(f"/front_door/{key}", "std_msgs/msg/Bool", ns, m.bool(value)))
        if event.get("seen"):
            out.append(Record("/seen", DET, ns, m.detections(ns, "map", [
                (id, CLASSES[id], (0.0, 0.0, 0.0), (0, 0, 0, 1)) for id in event["seen"]])))
        if not keys:
            out.append(Record("/tick", "std_msgs/msg/Empty", ns, m.empty()))
    return out


@pytest.fixture(scope="module")
def patrol_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("patrol")
    topics = folder / "patrol_topics.yaml"
    topics.write_text(yaml.safe_dump(TOPICS), encoding="utf-8")
    return write_bag(folder / "patrol_burglar", patrol_records(), "sqlite3"), topics


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> list[str]:
    assert main(args) == 0, capsys.readouterr().err
    return capsys.readouterr().out.splitlines()


def test_the_bag_converts_back_to_the_events(patrol_bag: tuple[Path, Path], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    bag, topics = patrol_bag
    lines = run(["convert-bag", str(bag), "--world", str(WORLD), "--topics", str(topics)],
                capsys)
    got = [json.loads(x) for x in lines]
    want = [json.loads(x) for x in EVENTS.read_text(encoding="utf-8").splitlines()]
    for g, w in zip(got, want, strict=True):  # the same lines, up to the order of keys
        assert g == w


def test_replaying_the_bag_gives_the_lines_of_the_events_file(
        patrol_bag: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    bag, topics = patrol_bag
    from_file = run(["replay", str(WORLD), str(EVENTS), "--format", "json"], capsys)
    from_bag = run(["replay", str(WORLD), str(bag), "--topics", str(topics), "--format",
                    "json"], capsys)
    assert from_bag == from_file
    assert len(from_bag) == 9
    last = json.loads(from_bag[-1])
    assert "geometry:person_allowed(intruder)" in last["violations"]
    assert "geometry:door_state(front_door)" in last["violations"]
