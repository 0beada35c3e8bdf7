"""Benchmark of the bag input: messages a second that ``kb-expect convert-bag`` converts,
against ``rosbags`` reading (and deserializing) the same bag alone.

Writes a ROS 2 bag (``--storage sqlite3`` by default, or ``mcap``, or a ROS 1 ``ros1`` bag)
of ``--messages`` messages (200,000 by default; ``--quick``: 20,000) into a temporary
folder, with the ``rosbags`` writer. The bag is a robot's recording at 100 Hz of stamps, one
step of ten messages every 0.1 s: four ``/tf`` messages (the robot's odometry and the
cup's frame, two each), two ``/detections`` of the cup in the camera frame (through
``map -> odom -> base_link -> camera``, the camera's link on ``/tf_static``), two
``/robot_pose`` ``PoseStamped``, one ``/people`` ``PoseArray`` of two people and one
``std_msgs`` value (a ``Bool`` door state and a ``String`` context, in turn). Positions
carry 2 mm of Gaussian noise (``numpy.random.default_rng(--seed)``), so every event is a
valid one and the world stays normal.

Then two timings, each the best of ``--repeat`` runs (default 3), taken in turn (read,
convert, read, ...: on a shared machine, other work then slows both alike), nothing
written to disk:

- ``read``: ``rosbags.highlevel.AnyReader`` opens the bag and deserializes every message
  of those topics: the floor of a converter that deserializes with ``rosbags``;
- ``convert``: :func:`kb_expect.io.bag.convert`, what ``convert-bag`` runs, consumed to the
  end: reading, decoding, sorting by header stamp, the TF buffer, building the events
  and checking each against the world's scene (:func:`kb_expect.io.events.event_from_dict`)
  and applying it, as an events file's lines are. The JSON lines are not written (that is
  ``json.dumps`` and the disk, not the conversion). The decoding is
  :mod:`kb_expect.io.wire`'s: the bench's types are the standard ones, read from their
  bytes into the reader's tuples at about 2.0-2.3 µs a message, against 6.8-7.5 µs for
  ``rosbags``' deserialization and the taking apart of its objects
  (``decode_us_per_message``). That
  saving pays for the sorting, the TF buffer and the checks, which is why ``convert`` comes
  close to ``read``; a bag whose definitions differ from the standard ones (an older
  ``vision_msgs``) is deserialized by ``rosbags``, and its ratio is the 1.6-2.0 of
  ``rosbags``' decoding (measured before the fast path, 2026-12-17).

``ratio`` is ``convert`` time over ``read`` time (target: at most 2).
``decode_us_per_message`` gives the decoding alone, the bag's messages held in memory
(:func:`time_decode`): ``rosbags`` with the reader's taking apart, and ``kb_expect.io.wire``. Run:
``python bench/bags.py [--messages N | --quick] [--storage S] [--seed K]``; prints one JSON
line.

Measured here (2026-12-17, ``kb_expect.io.wire`` in place, load 1.4-1.6): 200,000 messages,
``ratio`` 1.23 in sqlite3 (100,329 messages/s converted against 123,415 read), 1.22 in
MCAP and 1.16 in ROS 1; ``--quick`` (20,000) 1.02-1.09 in all three. The bigger bag's ratio
is higher; why was not measured (the messages kept for the sort grow with the bag, and
their sort is not linear). Before the fast path: 1.62-2.0 (sqlite3), 1.32 (MCAP, quick),
1.59-1.78 (ROS 1, quick).

Where the figure does not hold: the messages are small (a detection of one object, two
people); big detection arrays or long paths cost more in both timings, the conversion more
so, as it checks every pose of an event. The bag is in a temporary folder (the page cache:
the disk is not measured). Two cores shared with other work: ``load_avg_1m`` says how busy
the machine was.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from kb_expect.base.extras import require
from kb_expect.io.bag import bag_typestore, convert
from kb_expect.io.topics import parse_topic_map
from kb_expect.io.world import parse_world
from kb_expect.ontology.hierarchy import default_ontology

SEC = 10**9
T0 = 1_700_000_000 * SEC

WORLD: dict[str, Any] = {
    "format": "kb-expect/world@1", "name": "bench_bags", "context": {"phase": "day"},
    "regions": [{"id": "kitchen", "type": "Kitchen",
                 "box": {"center": [2.0, 1.5, 1.25], "size": [4.0, 3.0, 2.5]}}],
    "entities": [
        {"id": "table_1", "type": "Table", "pose": {"position": [1.0, 1.0, 0.725]},
         "shape": {"box": {"size": [1.2, 0.8, 0.05]}}, "mass": 0},
        {"id": "cup_1", "type": "Cup", "pose": {"position": [1.0, 1.0, 0.8]},
         "shape": {"cylinder": {"radius": 0.04, "height": 0.1}}, "mass": 0.2},
        {"id": "front_door", "type": "Door", "pose": {"position": [4.0, 1.5, 1.0]},
         "shape": {"box": {"size": [0.05, 0.9, 2.0]}}, "mass": 0,
         "state": {"open": False}}],
    "agents": [{"id": "robot", "type": "Robot", "position": [0.5, 0.5, 0.0]},
               {"id": "person_1", "type": "Person", "position": [3.0, 2.0, 0.0]},
               {"id": "person_2", "type": "Person", "position": [3.5, 2.0, 0.0]}],
}

TOPICS: dict[str, Any] = {"topics": {
    "/tf": {"type": "tf2_msgs/msg/TFMessage", "entities": {"cup_1": "cup_1_frame"}},
    "/tf_static": {"type": "tf2_msgs/msg/TFMessage"},
    "/detections": {"type": "vision_msgs/msg/Detection3DArray", "ids": {"cup": "cup_1"}},
    "/robot_pose": {"type": "geometry_msgs/msg/PoseStamped", "agent": "robot"},
    "/people": {"type": "geometry_msgs/msg/PoseArray", "agents": ["person_1", "person_2"]},
    "/door_open": {"type": "std_msgs/msg/Bool", "state": {"entity": "front_door",
                                                          "key": "open"}},
    "/phase": {"type": "std_msgs/msg/String", "context": "phase"},
}}


class _Builder:
    """The message objects of the bench's topics."""

    def __init__(self, ros1: bool) -> None:
        self.ros1 = ros1
        self.store = bag_typestore(ros1)
        self.T = self.store.types

    def header(self, ns: int, frame: str) -> Any:
        stamp = self.T["builtin_interfaces/msg/Time"](sec=ns // SEC, nanosec=ns % SEC)
        if self.ros1:
            return self.T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def pose(self, x: float, y: float, z: float) -> Any:
        return self.T["geometry_msgs/msg/Pose"](
            position=self.T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
            orientation=self.T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))

    def tf(self, ns: int, parent: str, child: str, x: float, y: float, z: float,
           yaw: float = 0.0) -> Any:
        tf = self.T["geometry_msgs/msg/Transform"](
            translation=self.T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
            rotation=self.T["geometry_msgs/msg/Quaternion"](
                x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
        return self.T["tf2_msgs/msg/TFMessage"](transforms=[
            self.T["geometry_msgs/msg/TransformStamped"](
                header=self.header(ns, parent), child_frame_id=child, transform=tf)])

    def detection(self, ns: int, x: float, y: float, z: float) -> Any:
        T = self.T
        pwc = T["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(x, y, z),
                                                        covariance=np.zeros(36))
        hyp = T["vision_msgs/msg/ObjectHypothesisWithPose"](
            hypothesis=T["vision_msgs/msg/ObjectHypothesis"](class_id="cup", score=0.9),
            pose=pwc)
        box = T["vision_msgs/msg/BoundingBox3D"](
            center=self.pose(x, y, z), size=T["geometry_msgs/msg/Vector3"](x=0.1, y=0.1, z=0.1))
        det = T["vision_msgs/msg/Detection3D"](header=self.header(ns, "camera"),
                                               results=[hyp], bbox=box, id="")
        return T["vision_msgs/msg/Detection3DArray"](header=self.header(ns, "camera"),
                                                     detections=[det])


def write_bench_bag(path: Path, messages: int, storage: str, seed: int) -> Path:
    """The bench's bag (see the module docstring)."""
    rosbag1 = require("rosbags.rosbag1", "bags")
    rosbag2 = require("rosbags.rosbag2", "bags")
    b = _Builder(storage == "ros1")
    store = b.store
    rng = np.random.default_rng(seed)
    if storage == "ros1":
        writer: Any = rosbag1.Writer(path)  # type: ignore[attr-defined]
    else:
        plugin = rosbag2.StoragePlugin.MCAP if storage == "mcap" \
            else rosbag2.StoragePlugin.SQLITE3  # type: ignore[attr-defined]
        writer = rosbag2.Writer(path, version=9, storage_plugin=plugin)  # type: ignore[attr-defined]
    ser = store.serialize_ros1 if storage == "ros1" else store.serialize_cdr
    with writer:
        conns: dict[str, Any] = {}

        def put(topic: str, type_: str, ns: int, msg: Any) -> None:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, type_, typestore=store)
            writer.write(conns[topic], ns, ser(msg, type_))

        tf = "tf2_msgs/msg/TFMessage"
        put("/tf_static", tf, T0, b.tf(0, "map", "odom", 0.0, 0.0, 0.0))
        put("/tf_static", tf, T0, b.tf(0, "base_link", "camera", 0.1, 0.0, 1.0))
        written = 2
        step = 0
        while written < messages:
            base = T0 + step * SEC // 10
            n = rng.normal(0.0, 0.002, size=12).tolist()
            ns = [base + k * SEC // 100 for k in range(10)]
            rx, ry = 0.5 + 0.1 * math.sin(step / 50), 0.5
            batch = [
                ("/tf", tf, ns[0], b.tf(ns[0], "odom", "base_link", rx, ry, 0.0, 0.1)),
                ("/tf", tf, ns[1], b.tf(ns[1], "odom", "cup_1_frame", 1.0 + n[0],
                                        1.0 + n[1], 0.8)),
                ("/detections", "vision_msgs/msg/Detection3DArray", ns[2],
                 b.detection(ns[2], 0.4 + n[2], 0.5 + n[3], -0.2)),
                ("/robot_pose", "geometry_msgs/msg/PoseStamped", ns[3],
                 _robot_pose(b, ns[3], rx + n[4], ry + n[5])),
                ("/people", "geometry_msgs/msg/PoseArray", ns[4], b.T[
                    "geometry_msgs/msg/PoseArray"](header=b.header(ns[4], "map"), poses=[
                        b.pose(3.0 + n[6], 2.0 + n[7], 0.0),
                        b.pose(3.5 + n[8], 2.0 + n[9], 0.0)])),
                ("/tf", tf, ns[5], b.tf(ns[5], "odom", "base_link", rx, ry, 0.0, 0.1)),
                ("/tf", tf, ns[6], b.tf(ns[6], "odom", "cup_1_frame", 1.0 + n[10],
                                        1.0 + n[11], 0.8)),
                ("/detections", "vision_msgs/msg/Detection3DArray", ns[7],
                 b.detection(ns[7], 0.4 + n[3], 0.5 + n[2], -0.2)),
                ("/robot_pose", "geometry_msgs/msg/PoseStamped", ns[8],
                 _robot_pose(b, ns[8], rx + n[5], ry + n[4])),
                ("/door_open", "std_msgs/msg/Bool", ns[9], b.T["std_msgs/msg/Bool"](
                    data=bool(step % 2))) if step % 2 == 0 else
                ("/phase", "std_msgs/msg/String", ns[9], b.T["std_msgs/msg/String"](
                    data="day" if step % 4 == 1 else "evening")),
            ]
            take = batch[: messages - written]
            for item in take:
                put(*item)
            written += len(take)
            step += 1
    return path


def _robot_pose(b: _Builder, ns: int, x: float, y: float) -> Any:
    """The robot's ``PoseStamped`` in ``odom``."""
    return b.T["geometry_msgs/msg/PoseStamped"](header=b.header(ns, "odom"),
                                                pose=b.pose(x, y, 0.0))


def time_read(path: Path) -> tuple[float, int]:
    """rosbags alone: open, and deserialize every message of the map's topics."""
    highlevel = require("rosbags.highlevel", "bags")
    start = time.perf_counter()
    count = 0
    ros1 = path.suffix == ".bag"
    with highlevel.AnyReader([path], default_typestore=bag_typestore(ros1)) as reader:  # type: ignore[attr-defined]
        conns = [c for c in reader.connections if c.topic in TOPICS["topics"]]
        deserialize = reader.deserialize
        for conn, _, raw in reader.messages(connections=conns):
            deserialize(raw, conn.msgtype)
            count += 1
    return time.perf_counter() - start, count


def time_convert(path: Path) -> tuple[float, int]:
    """The conversion of ``convert-bag``, consumed to the end (events not written)."""
    topics = parse_topic_map(TOPICS)
    scene = parse_world(WORLD, ontology=default_ontology())  # outside the clock
    start = time.perf_counter()
    events = sum(1 for _ in convert(path, scene, topics))
    return time.perf_counter() - start, events


def time_decode(path: Path, repeat: int) -> dict[str, float]:
    """Microseconds a message, best of ``repeat``, to decode the bag's messages (read into
    memory first) into the reader's items: ``rosbags`` deserializing and
    :func:`kb_expect.io.bag._extractor` taking the objects apart, against
    :func:`kb_expect.io.wire.raw_extractor` reading the bytes."""
    from kb_expect.io.bag import _STATIC, _extractor
    from kb_expect.io.wire import raw_extractor

    highlevel = require("rosbags.highlevel", "bags")
    ros1 = path.suffix == ".bag"
    with highlevel.AnyReader([path], default_typestore=bag_typestore(ros1)) as reader:  # type: ignore[attr-defined]
        conns = [c for c in reader.connections if c.topic in TOPICS["topics"]]
        messages = [(c.topic, c.msgtype, raw) for c, _, raw in reader.messages(connections=conns)]
        store = reader.typestore
    deserialize = store.deserialize_ros1 if ros1 else store.deserialize_cdr
    topics = parse_topic_map(TOPICS).topics
    best: dict[str, float] = {}
    for _ in range(repeat):
        for way in ("rosbags", "wire"):
            items: list[Any] = []
            if way == "rosbags":
                extract = {n: _extractor(t, True, items.append) for n, t in topics.items()}
                start = time.perf_counter()
                for topic, msgtype, raw in messages:
                    extract[topic](deserialize(raw, msgtype), 0, 0, 0, 0)
            else:
                read = {n: raw_extractor(t, True, items.append, fallback=None,
                                         static_time=_STATIC, ros1=ros1)
                        for n, t in topics.items()}
                start = time.perf_counter()
                for topic, _, raw in messages:
                    read[topic](raw, 0, 0, 0, 0)
            seconds = time.perf_counter() - start
            best[way] = min(best.get(way, seconds), seconds)
    return {way: round(s / len(messages) * 1e6, 2) for way, s in best.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=200_000)
    parser.add_argument("--quick", action="store_true", help="20,000 messages")
    parser.add_argument("--storage", choices=("sqlite3", "mcap", "ros1"), default="sqlite3")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    messages = 20_000 if args.quick else args.messages
    with tempfile.TemporaryDirectory() as tmp:
        name = "bench.bag" if args.storage == "ros1" else "bench"
        t = time.perf_counter()
        path = write_bench_bag(Path(tmp) / name, messages, args.storage, args.seed)
        write_s = time.perf_counter() - t
        reads, converts = [], []
        for _ in range(args.repeat):  # in turn, so that other work slows both alike
            reads.append(time_read(path))
            converts.append(time_convert(path))
        decode = time_decode(path, args.repeat)
    read_s = min(r[0] for r in reads)
    convert_s = min(c[0] for c in converts)
    count = reads[0][1]
    print(json.dumps({
        "bench": "bags", "storage": args.storage, "messages": count, "seed": args.seed,
        "events": converts[0][1], "write_s": round(write_s, 2),
        "read_s": round(read_s, 3), "read_messages_per_s": round(count / read_s),
        "convert_s": round(convert_s, 3), "convert_messages_per_s": round(count / convert_s),
        "ratio": round(convert_s / read_s, 3), "target_ratio": 2.0,
        "decode_us_per_message": decode,
        "cpus": os.cpu_count(), "load_avg_1m": round(os.getloadavg()[0], 2),
    }))


if __name__ == "__main__":
    main()
