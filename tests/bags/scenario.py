"""The home bag of the tests: what it holds, message by message, and the events it must give.

Frames: ``map -> odom`` and ``base_link -> camera`` are static (``/tf_static``);
``odom -> base_link`` (the robot's odometry) and ``odom -> cup_1_frame`` come on ``/tf``.
The expected poses are composed here with :class:`kb_expect.scene.transforms.Pose` (numpy
matrices), an implementation independent of the converter's plain-float one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kb_expect.scene.transforms import Pose, quaternion_conjugate, quaternion_to_matrix

from .writing import SEC, T0, Messages, Record, axis_angle, yaw

MAP2ODOM = Pose(np.array([1.0, 0.0, 0.0]), np.array(yaw(math.pi / 2)))
BASE2CAMERA = Pose(np.array([0.1, 0.0, 1.2]), np.array(axis_angle((0.0, 1.0, 0.0), 0.3)))
ODOM2BASE_0 = Pose(np.zeros(3))  # until t = 1.5
ODOM2BASE_1 = Pose(np.array([0.5, 0.2, 0.0]), np.array(yaw(0.3)))  # from t = 1.5
CUP_START = Pose(np.array([1.0, 1.0, 0.8]))  # where the world has the cup
CUP_FLOOR = Pose(np.array([2.0, 0.5, 0.05]), np.array(yaw(0.2)))  # where the detection puts it
CUP_LOCAL = Pose(np.array([0.7, -0.1, -0.9]), np.array(axis_angle((1.0, 2.0, 0.5), 0.4)))
ROBOT_IN_ODOM = Pose(np.array([0.5, 0.2, 0.0]), np.array(yaw(0.3)))
PEOPLE = [(3.2, 2.1, 0.0), (3.6, 1.9, 0.0)]
PLAN = [(1.5, 0.2, 0.0), (3.0, 1.0, 0.0), (5.0, 1.5, 0.0)]

TOPICS: dict[str, Any] = {
    "format": "kb-expect/topics@1",
    "world_frame": "map",
    "topics": {
        "/tf": {"type": "tf2_msgs/msg/TFMessage", "entities": {"cup_1": "cup_1_frame"}},
        "/tf_static": {"type": "tf2_msgs/msg/TFMessage"},
        "/detections": {"type": "vision_msgs/msg/Detection3DArray", "ids": {"cup": "cup_1"}},
        "/seen": {"type": "vision_msgs/msg/Detection3DArray", "poses": False,
                  "ids": {"table": "table_1", "door_7": "front_door"}},
        "/robot_pose": {"type": "geometry_msgs/msg/PoseStamped", "agent": "robot"},
        "/people": {"type": "geometry_msgs/msg/PoseArray", "agents": ["person_1", "person_2"]},
        "/plan": {"type": "nav_msgs/msg/Path", "agent": "robot", "goal": "hallway"},
        "/nav_done": {"type": "std_msgs/msg/Bool", "ends_navigation": "robot"},
        "/door_locked": {"type": "std_msgs/msg/Bool",
                         "state": {"entity": "front_door", "key": "locked"}},
        "/phase": {"type": "std_msgs/msg/String", "context": "phase"},
        "/tick": {"type": "std_msgs/msg/Empty", "validate": True},
    },
}


def inverse(p: Pose) -> Pose:
    q = quaternion_conjugate(p.orientation)
    return Pose(-(quaternion_to_matrix(q) @ p.position), q)


def camera2world(odom2base: Pose) -> Pose:
    return MAP2ODOM.compose(odom2base).compose(BASE2CAMERA)


def cup_detection_local() -> Pose:
    """The cup in the camera frame at t = 1.0 (before the robot moves) that puts it at
    :data:`CUP_FLOOR`."""
    return inverse(camera2world(ODOM2BASE_0)).compose(CUP_FLOOR)


def records(ros1: bool = False) -> list[Record]:
    """The home bag's messages, in the order they are recorded (receive time)."""
    m = Messages(ros1)
    s = SEC
    tf, det = "tf2_msgs/msg/TFMessage", "vision_msgs/msg/Detection3DArray"

    def tfm(ns: int, parent: str, child: str, p: Pose) -> Any:
        return m.transform(ns, parent, child, p.position.tolist(), p.orientation.tolist())

    odom2cup = inverse(MAP2ODOM).compose(CUP_START)
    local = cup_detection_local()
    return [
        Record("/tf_static", tf, T0, m.tf(tfm(0, "map", "odom", MAP2ODOM),
                                          tfm(0, "base_link", "camera", BASE2CAMERA))),
        Record("/tf", tf, T0, m.tf(tfm(T0, "odom", "base_link", ODOM2BASE_0),
                                   tfm(T0, "odom", "cup_1_frame", odom2cup))),
        Record("/seen", det, T0 + s // 2, m.detections(T0 + s // 2, "camera", [
            ("t1", "table", (1.0, 0.0, 0.0), (0, 0, 0, 1)),
            ("door_7", "door", (3.0, 0.0, 0.0), (0, 0, 0, 1)),
            ("x", "unknown", (2.0, 0.0, 0.0), (0, 0, 0, 1))])),
        Record("/tf", tf, T0 + 3 * s // 2, m.tf(tfm(T0 + 3 * s // 2, "odom", "base_link",
                                                   ODOM2BASE_1))),
        # stamped at 1.0 s, recorded at 1.6 s: after the transform of 1.5 s
        Record("/detections", det, T0 + 16 * s // 10, m.detections(T0 + s, "camera", [
            ("", "cup", local.position.tolist(), local.orientation.tolist())])),
        Record("/robot_pose", "geometry_msgs/msg/PoseStamped", T0 + 2 * s,
               m.pose_stamped(T0 + 2 * s, "odom", ROBOT_IN_ODOM.position.tolist(),
                              ROBOT_IN_ODOM.orientation.tolist())),
        Record("/people", "geometry_msgs/msg/PoseArray", T0 + 2 * s,
               m.pose_array(T0 + 2 * s, "map", PEOPLE)),
        Record("/plan", "nav_msgs/msg/Path", T0 + 3 * s, m.path(T0 + 3 * s, "map", PLAN)),
        Record("/nav_done", "std_msgs/msg/Bool", T0 + 4 * s, m.bool(False)),
        Record("/door_locked", "std_msgs/msg/Bool", T0 + 5 * s, m.bool(False)),
        Record("/phase", "std_msgs/msg/String", T0 + 5 * s, m.string("evening")),
        Record("/nav_done", "std_msgs/msg/Bool", T0 + 6 * s, m.bool(True)),
        Record("/tick", "std_msgs/msg/Empty", T0 + 7 * s, m.empty()),
    ]


def pose_dict(p: Pose) -> dict[str, list[float]]:
    q = p.orientation.tolist()
    if q == [0.0, 0.0, 0.0, 1.0]:
        return {"position": p.position.tolist()}
    return {"position": p.position.tolist(), "orientation": q}


def expected_events() -> list[dict[str, Any]]:
    """The events the home bag gives with header stamps (the default)."""
    robot = MAP2ODOM.compose(ROBOT_IN_ODOM)
    return [
        {"t": 0.0, "pose": {"cup_1": pose_dict(MAP2ODOM.compose(
            inverse(MAP2ODOM).compose(CUP_START)))}},
        {"t": 0.5, "seen": ["table_1", "front_door"]},
        {"t": 1.0, "pose": {"cup_1": pose_dict(CUP_FLOOR)}, "seen": ["cup_1"]},
        {"t": 2.0, "agents": {"robot": pose_dict(robot),
                              "person_1": {"position": list(PEOPLE[0])},
                              "person_2": {"position": list(PEOPLE[1])}}},
        {"t": 3.0, "agents": {"robot": {"navigation": {
            "goal": "hallway", "path": [[x, y] for x, y, _ in PLAN]}}}},
        {"t": 5.0, "state": {"front_door": {"locked": False}}, "context": {"phase": "evening"}},
        {"t": 6.0, "agents": {"robot": {"navigation": None}}},
        {"t": 7.0},
    ]
