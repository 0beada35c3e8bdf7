"""Bags and topic maps the conversion refuses: exit status 2 and one line naming the bag (or
the map), the topic and the message index."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("rosbags", reason="the bag input needs the bags extra (rosbags)")

from kb_expect.cli.main import main  # noqa: E402

from .scenario import TOPICS, records  # noqa: E402
from .writing import T0, Messages, Record, bag_path, write_bag  # noqa: E402

WORLD = Path(__file__).parent / "home.yaml"


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("refusals")


@pytest.fixture(scope="module")
def bags(folder: Path) -> dict[str, Path]:
    return {s: write_bag(bag_path(folder, "home", s), records(s == "ros1"), s)
            for s in ("sqlite3", "mcap", "ros1")}


def write_map(folder: Path, name: str, doc: dict[str, Any]) -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def refused(capsys: pytest.CaptureFixture[str], bag: Path, topics: Path,
            command: str = "convert-bag") -> str:
    args = ["convert-bag", str(bag), "--world", str(WORLD), "--topics", str(topics)] \
        if command == "convert-bag" else \
        ["replay", str(WORLD), str(bag), "--topics", str(topics), "--source", "geometry"]
    assert main(args) == 2
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    return lines[0]


def test_a_truncated_ros1_bag(bags: dict[str, Path], folder: Path,
                              capsys: pytest.CaptureFixture[str]) -> None:
    cut = folder / "cut.bag"
    data = bags["ros1"].read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    line = refused(capsys, cut, write_map(folder, "home", TOPICS))
    assert line.startswith(f"error: {cut}: cannot be opened as a bag: Bag index looks damaged")


def test_a_corrupted_db3(bags: dict[str, Path], folder: Path,
                         capsys: pytest.CaptureFixture[str]) -> None:
    broken = folder / "broken_sqlite3"
    shutil.copytree(bags["sqlite3"], broken)
    (db,) = broken.glob("*.db3")
    data = bytearray(db.read_bytes())
    data[100:len(data)] = b"\xff" * (len(data) - 100)  # the header survives, the pages do not
    db.write_bytes(bytes(data))
    line = refused(capsys, broken, write_map(folder, "home", TOPICS))
    assert line.startswith(f"error: {broken}: cannot be opened as a bag: ")
    assert line.endswith("database disk image is malformed")


def test_a_truncated_mcap(bags: dict[str, Path], folder: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    (mcap,) = bags["mcap"].glob("*.mcap")
    cut = folder / "cut.mcap"
    data = mcap.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    line = refused(capsys, cut, write_map(folder, "home", TOPICS))
    assert line == f"error: {cut}: cannot be opened as a bag: File end magic is invalid."


def test_a_message_that_cannot_be_decoded(folder: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """The bag's third /phase message is a String's bytes cut short: the line names the
    topic and the message."""
    from rosbags.rosbag2 import Writer

    m = Messages()
    bag = folder / "bad_message"
    with Writer(bag, version=9) as w:
        c = w.add_connection("/phase", "std_msgs/msg/String", typestore=m.store)
        for i, text in enumerate(["day", "evening", "night"]):
            data = bytes(m.store.serialize_cdr(m.string(text), "std_msgs/msg/String"))
            w.write(c, T0 + i, data[:6] if i == 2 else data)
    topics = write_map(folder, "phase", {"topics": {"/phase": {
        "type": "std_msgs/msg/String", "context": "phase"}}})
    line = refused(capsys, bag, topics)
    assert line.startswith(f"error: {bag}: /phase message 2: cannot be decoded as "
                           "std_msgs/msg/String")


def test_an_unknown_type_in_the_map(bags: dict[str, Path], folder: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    doc = {"topics": {**TOPICS["topics"], "/camera": {"type": "sensor_msgs/msg/Image"}}}
    topics = write_map(folder, "image", doc)
    line = refused(capsys, bags["mcap"], topics)
    assert line.startswith(f"error: {topics}:")
    assert "topics./camera.type: unsupported message type 'sensor_msgs/msg/Image'" in line


def test_a_topic_missing_from_the_bag(bags: dict[str, Path], folder: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    doc = {"topics": {**TOPICS["topics"],
                      "/door_open": {"type": "std_msgs/msg/Bool",
                                     "state": {"entity": "front_door", "key": "open"}}}}
    line = refused(capsys, bags["ros1"], write_map(folder, "missing", doc))
    assert line.startswith(f"error: {bags['ros1']}: /door_open: not in the bag (its topics: ")


def test_a_topic_of_another_type(bags: dict[str, Path], folder: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    doc = {"topics": {"/phase": {"type": "std_msgs/msg/Bool", "context": "phase"}}}
    line = refused(capsys, bags["sqlite3"], write_map(folder, "other_type", doc))
    assert line == (f"error: {bags['sqlite3']}: /phase: is std_msgs/msg/String in the bag; "
                    "the topic map says std_msgs/msg/Bool")


@pytest.mark.parametrize(("change", "message"), [
    ({"stamp": "arrival"}, "stamp: must be one of header, receive, got 'arrival'"),
    ({"group": -1}, "group: must be at least 0, got -1"),
    ({"frame": "map"}, "frame: unknown field 'frame'"),
    ({"topics": {"/phase": {"type": "std_msgs/msg/String", "context": "phase",
                            "agent": "robot"}}},
     "topics./phase.agent: unknown field 'agent'"),
    ({"topics": {"/tf": {"type": "tf2_msgs/msg/TFMessage", "entities": {"cup_9": "f"}}}},
     "topics./tf.entities.cup_9: unknown entity 'cup_9': not in the world"),
    ({"topics": {"/people": {"type": "geometry_msgs/msg/PoseArray", "agents": ["cup_1"]}}},
     "topics./people.agents[0]: 'cup_1' is an entity, not an agent"),
])
def test_a_bad_map_field(bags: dict[str, Path], folder: Path, change: dict[str, Any],
                         message: str, capsys: pytest.CaptureFixture[str]) -> None:
    topics = write_map(folder, "bad_field", {**TOPICS, **change})
    line = refused(capsys, bags["mcap"], topics)
    assert line.startswith(f"error: {topics}:")
    assert message in line


def test_a_frame_that_never_connects(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """odom -> base_link arrives, map -> odom never does: the detections in base_link are
    skipped while waiting, and the end names the first message that needed the frame."""
    m = Messages()
    det = "vision_msgs/msg/Detection3DArray"
    bag = write_bag(folder / "no_map_odom", [
        Record("/tf", "tf2_msgs/msg/TFMessage", T0,
               m.tf(m.transform(T0, "odom", "base_link", (0.0, 0.0, 0.0)))),
        Record("/detections", det, T0 + 1, m.detections(T0 + 1, "base_link", [
            ("", "cup", (1.0, 0.0, 0.8), (0, 0, 0, 1))])),
        Record("/detections", det, T0 + 2, m.detections(T0 + 2, "base_link", [
            ("", "cup", (1.0, 0.0, 0.8), (0, 0, 0, 1))])),
    ], "sqlite3")
    topics = write_map(folder, "no_map_odom", {"topics": {
        "/tf": {"type": "tf2_msgs/msg/TFMessage"},
        "/detections": {"type": det, "ids": {"cup": "cup_1"}}}})
    line = refused(capsys, bag, topics, command="replay")
    assert line == (f"error: {bag}: /detections message 0: frame 'base_link' does not "
                    "connect to 'map': base_link -> odom, and no transform has 'odom' as "
                    "its child")


def test_a_mapped_frame_that_never_appears(bags: dict[str, Path], folder: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    doc = {"topics": {"/tf": {"type": "tf2_msgs/msg/TFMessage",
                              "entities": {"cup_1": "cup_frame_typo"}}}}
    line = refused(capsys, bags["mcap"], write_map(folder, "typo", doc))
    assert line.startswith(f"error: {bags['mcap']}: /tf: frame 'cup_frame_typo' of entity "
                           "'cup_1' never appears in a transform (the frames the bag's TF "
                           "topics name: base_link, ")


def test_a_bag_with_no_topic_map_or_an_events_file_with_one(
        bags: dict[str, Path], folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(WORLD), str(bags["mcap"]), "--source", "geometry"]) == 2
    assert capsys.readouterr().err.startswith(f"error: --topics: {bags['mcap']} is a bag: ")
    events = folder / "events.jsonl"
    events.write_text('{"t": 0.0}\n', encoding="utf-8")
    assert main(["replay", str(WORLD), str(events), "--topics",
                 str(write_map(folder, "home", TOPICS)), "--source", "geometry"]) == 2
    assert "error: --topics: a topic map is for a bag input" in capsys.readouterr().err
