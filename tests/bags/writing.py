"""Writing real bags for the tests, with the ``rosbags`` writers: ROS 2 (sqlite3 or MCAP)
and ROS 1, from a list of messages built with :class:`Messages`."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from kb_expect.io.bag import bag_typestore

STORAGES = ("sqlite3", "mcap", "ros1")
T0 = 1_700_000_000 * 10**9  # the bags' clock starts at a real epoch time, in ns
SEC = 10**9

Vec = Sequence[float]


def yaw(angle: float) -> tuple[float, float, float, float]:
    """The quaternion (x, y, z, w) of a rotation by ``angle`` about z."""
    return (0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2))


def axis_angle(axis: Vec, angle: float) -> tuple[float, float, float, float]:
    n = math.sqrt(sum(a * a for a in axis))
    s = math.sin(angle / 2) / n
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2))


@dataclass
class Record:
    """One message to write: its topic, type, receive time (ns) and message object."""

    topic: str
    type: str
    receive: int
    msg: Any


class Messages:
    """Builders of the message objects of one type store (ROS 2, or ROS 1 with ``ros1``)."""

    def __init__(self, ros1: bool = False) -> None:
        self.ros1 = ros1
        self.store = bag_typestore(ros1)
        self.T = self.store.types

    def time(self, ns: int) -> Any:
        return self.T["builtin_interfaces/msg/Time"](sec=ns // SEC, nanosec=ns % SEC)

    def header(self, ns: int, frame: str) -> Any:
        if self.ros1:
            return self.T["std_msgs/msg/Header"](seq=0, stamp=self.time(ns), frame_id=frame)
        return self.T["std_msgs/msg/Header"](stamp=self.time(ns), frame_id=frame)

    def pose(self, xyz: Vec, q: Vec = (0.0, 0.0, 0.0, 1.0)) -> Any:
        return self.T["geometry_msgs/msg/Pose"](
            position=self.T["geometry_msgs/msg/Point"](x=xyz[0], y=xyz[1], z=xyz[2]),
            orientation=self.T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))

    def transform(self, ns: int, parent: str, child: str, xyz: Vec,
                  q: Vec = (0.0, 0.0, 0.0, 1.0)) -> Any:
        tf = self.T["geometry_msgs/msg/Transform"](
            translation=self.T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
            rotation=self.T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))
        return self.T["geometry_msgs/msg/TransformStamped"](
            header=self.header(ns, parent), child_frame_id=child, transform=tf)

    def tf(self, *transforms: Any) -> Any:
        return self.T["tf2_msgs/msg/TFMessage"](transforms=list(transforms))

    def pose_stamped(self, ns: int, frame: str, xyz: Vec, q: Vec = (0, 0, 0, 1)) -> Any:
        return self.T["geometry_msgs/msg/PoseStamped"](header=self.header(ns, frame),
                                                       pose=self.pose(xyz, q))

    def pose_array(self, ns: int, frame: str, points: Iterable[Vec]) -> Any:
        return self.T["geometry_msgs/msg/PoseArray"](
            header=self.header(ns, frame), poses=[self.pose(p) for p in points])

    def path(self, ns: int, frame: str, points: Iterable[Vec]) -> Any:
        return self.T["nav_msgs/msg/Path"](
            header=self.header(ns, frame),
            poses=[self.pose_stamped(ns, frame, p) for p in points])

    def detections(self, ns: int, frame: str,
                   found: Iterable[tuple[str, str, Vec, Vec]]) -> Any:
        """``found``: (detection id, class id, position, orientation) in ``frame``."""
        dets = []
        for det_id, cls, xyz, q in found:
            pwc = self.T["geometry_msgs/msg/PoseWithCovariance"](
                pose=self.pose(xyz, q), covariance=np.zeros(36))
            hyp = self.T["vision_msgs/msg/ObjectHypothesisWithPose"](
                hypothesis=self.T["vision_msgs/msg/ObjectHypothesis"](class_id=cls, score=0.9),
                pose=pwc)
            box = self.T["vision_msgs/msg/BoundingBox3D"](
                center=self.pose(xyz, q),
                size=self.T["geometry_msgs/msg/Vector3"](x=0.1, y=0.1, z=0.1))
            dets.append(self.T["vision_msgs/msg/Detection3D"](
                header=self.header(ns, frame), results=[hyp], bbox=box, id=det_id))
        return self.T["vision_msgs/msg/Detection3DArray"](header=self.header(ns, frame),
                                                          detections=dets)

    def bool(self, value: bool) -> Any:
        return self.T["std_msgs/msg/Bool"](data=value)

    def string(self, value: str) -> Any:
        return self.T["std_msgs/msg/String"](data=value)

    def empty(self) -> Any:
        return self.T["std_msgs/msg/Empty"]()


def write_bag(path: Path, records: Sequence[Record], storage: str) -> Path:
    """Write ``records`` (in their order) as a bag at ``path``: a ROS 2 folder (``sqlite3``
    or ``mcap``) or a ROS 1 file (``ros1``: give ``path`` a ``.bag`` suffix)."""
    store = Messages(ros1=storage == "ros1").store
    return write_raw_bag(path, storage, [(r, store, None) for r in records])


def write_raw_bag(path: Path, storage: str,
                  rows: Sequence[tuple[Record, Any, bytes | None]]) -> Path:
    """A bag of ``rows`` (as :func:`write_bag`), each ``(record, store, data)``: the
    record's connection defined by ``store``, its data the given bytes (``None``: the
    record's message serialized in the bag's format)."""
    ros1 = storage == "ros1"
    if ros1:
        writer: Any = Writer1(path)
    else:
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        conns: dict[str, Any] = {}
        for record, store, data in rows:
            if record.topic not in conns:
                conns[record.topic] = writer.add_connection(record.topic, record.type,
                                                            typestore=store)
            if data is None:
                data = bytes(store.serialize_ros1(record.msg, record.type) if ros1 else
                             store.serialize_cdr(record.msg, record.type))
            writer.write(conns[record.topic], record.receive, data)
    return path


def bag_path(folder: Path, name: str, storage: str) -> Path:
    """Where a bag named ``name`` of ``storage`` goes in ``folder``."""
    return folder / (f"{name}.bag" if storage == "ros1" else f"{name}_{storage}")
