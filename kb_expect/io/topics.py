"""The topic map: which ROS topics of a bag carry what, for :mod:`kb_expect.io.bag`.

A bag holds messages by topic; SPEC §3 events hold poses, agents, states and context by id.
The topic map (a YAML or JSON file, ``format: kb-expect/topics@1``) says, for each topic the
conversion reads, its message type and what its messages mean in the world. Topics of the
bag that the map does not name are ignored; every topic the map names must be in the bag,
with that type.

A complete example, for a world with a cup, a front door, a robot and two people:

.. code-block:: yaml

    format: kb-expect/topics@1
    world_frame: map          # the frame of the world file's coordinates (default: map)
    stamp: header             # header: a message's time is its header stamp (default);
                              # receive: the time the bag recorded it
    time: relative            # relative: t = world time + (stamp - the first stamp) (default);
                              # absolute: t = the stamp in seconds
    group: 0.0                # messages within this many seconds of a group's first message
                              # make one event (default 0: those of the same stamp)
    new_agents: {intruder: Person}   # agents the bag may bring that the world lacks
    topics:
      /tf:                    # entity (and agent) poses by TF frame, resolved to map
        type: tf2_msgs/msg/TFMessage
        entities: {cup_1: cup_1_frame}   # or a list [cup_1]: the frame is the entity's id
        agents: {robot: base_link}       # optional
      /tf_static: {type: tf2_msgs/msg/TFMessage}   # static: true by its name
      /detections:            # poses (in the header's frame) and the seen list
        type: vision_msgs/msg/Detection3DArray
        ids: {cup: cup_1, door: front_door}   # detection id or class id -> entity
        poses: true                           # false: the seen list only
      /robot_pose: {type: geometry_msgs/msg/PoseStamped, agent: robot}
      /people: {type: geometry_msgs/msg/PoseArray, agents: [person_1, intruder]}
      /plan: {type: nav_msgs/msg/Path, agent: robot, goal: bedroom}  # goal: default the end
      /nav_done: {type: std_msgs/msg/Bool, ends_navigation: robot}   # true ends it
      /door_locked: {type: std_msgs/msg/Bool, state: {entity: front_door, key: locked}}
      /phase: {type: std_msgs/msg/String, context: phase}
      /tick: {type: std_msgs/msg/Empty, validate: true}   # each message asks to validate

What each type may carry (one role a topic; every key is checked and a wrong one is
refused, naming it: ``topics./tf.entities.cup_1: must be a frame name``):

======================================  ==================================================
type                                    keys
======================================  ==================================================
``tf2_msgs/msg/TFMessage``              ``entities`` (id → frame, or a list of ids),
                                        ``agents`` (id → frame), ``static`` (bool; default
                                        true for a topic named ``.../tf_static``)
``vision_msgs/msg/Detection3DArray``    ``ids`` (detection id or class id → entity),
                                        ``poses`` (bool, default true)
``geometry_msgs/msg/PoseStamped``       ``agent`` or ``entity``
``geometry_msgs/msg/PoseArray``         ``agents`` (the ids of the poses, in order)
``nav_msgs/msg/Path``                   ``agent`` (a robot), ``goal`` (a region id or
                                        ``[x, y]``; default the path's last point)
``std_msgs/msg/Bool``                   ``ends_navigation`` (a robot), ``state``
                                        (``{entity, key}``), ``context`` (a key) or
                                        ``validate: true``
``std_msgs/msg/String``                 ``state``, ``context`` or ``validate: true``
``std_msgs/msg/Empty``                  ``validate: true``
======================================  ==================================================

A type may be written the ROS 1 way (``tf2_msgs/TFMessage``): it means the same.
:func:`read_topic_map` reads a file, :func:`parse_topic_map` a parsed document; both check
the schema alone. Which ids the world holds is checked when a bag is converted
(:func:`kb_expect.io.bag.convert`), against the world's scene.

>>> m = parse_topic_map({"topics": {"/phase": {"type": "std_msgs/String", "context": "phase"}}})
>>> m.world_frame, m.stamp, m.topics["/phase"].type, m.topics["/phase"].role
('map', 'header', 'std_msgs/msg/String', 'context')
>>> parse_topic_map({"topics": {"/x": {"type": "sensor_msgs/msg/Image"}}})
Traceback (most recent call last):
...
kb_expect.errors.InputError: topics./x.type: unsupported message type \
'sensor_msgs/msg/Image'; expected one of geometry_msgs/msg/PoseArray, \
geometry_msgs/msg/PoseStamped, nav_msgs/msg/Path, std_msgs/msg/Bool, std_msgs/msg/Empty, \
std_msgs/msg/String, tf2_msgs/msg/TFMessage, vision_msgs/msg/Detection3DArray
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kb_expect.base.checks import check_keys, check_mapping, check_number, kind_of, shown
from kb_expect.base.files import check_path_text
from kb_expect.errors import InputError

__all__ = ["FORMAT", "TopicMap", "Topic", "TYPES", "read_topic_map", "parse_topic_map",
           "ros2_type"]

FORMAT = "kb-expect/topics@1"
"""The ``format`` of a topic map (optional in the file; anything else is refused)."""

TF = "tf2_msgs/msg/TFMessage"
DETECTIONS = "vision_msgs/msg/Detection3DArray"
POSE = "geometry_msgs/msg/PoseStamped"
POSES = "geometry_msgs/msg/PoseArray"
PATH = "nav_msgs/msg/Path"
BOOL = "std_msgs/msg/Bool"
STRING = "std_msgs/msg/String"
EMPTY = "std_msgs/msg/Empty"

TYPES: Mapping[str, frozenset[str]] = {
    TF: frozenset({"entities", "agents", "static"}),
    DETECTIONS: frozenset({"ids", "poses"}),
    POSE: frozenset({"agent", "entity"}),
    POSES: frozenset({"agents"}),
    PATH: frozenset({"agent", "goal"}),
    BOOL: frozenset({"ends_navigation", "state", "context", "validate"}),
    STRING: frozenset({"state", "context", "validate"}),
    EMPTY: frozenset({"validate"}),
}
"""The message types a topic map may name, each with the keys its entry may have (besides
``type``)."""

_ROLE = {TF: "tf", DETECTIONS: "detections", POSE: "pose", POSES: "poses", PATH: "path"}
_VALUE_ROLES = ("ends_navigation", "state", "context", "validate")
_TOP = {"format", "world_frame", "stamp", "time", "group", "new_agents", "topics"}


def ros2_type(name: str) -> str:
    """A message type's ROS 2 name: ``pkg/Name`` (ROS 1) becomes ``pkg/msg/Name``.

    >>> ros2_type("tf2_msgs/TFMessage"), ros2_type("std_msgs/msg/Bool")
    ('tf2_msgs/msg/TFMessage', 'std_msgs/msg/Bool')
    """
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


@dataclass(frozen=True)
class Topic:
    """One topic of the map: its name, its message type (ROS 2 form) and its role.

    ``role`` is ``tf``, ``detections``, ``pose``, ``poses``, ``path`` (by the type), or for
    a ``Bool``, ``String`` or ``Empty`` one of ``ends_navigation``, ``state``, ``context``
    and ``validate`` (the key the entry gives). The other fields hold the entry's keys;
    those its role does not use keep their defaults.
    """

    name: str
    type: str
    role: str
    entities: Mapping[str, str] = field(default_factory=dict)
    """``tf``: entity id → frame. ``detections``: detection or class id → entity id."""
    agents: Mapping[str, str] = field(default_factory=dict)
    """``tf``: agent id → frame."""
    agent_list: tuple[str, ...] = ()
    """``poses``: the agent of each pose of the array, in order."""
    static: bool = False
    """``tf``: transforms that hold for the whole bag (``/tf_static``)."""
    poses: bool = True
    """``detections``: give the detected entities' poses (else only ``seen``)."""
    target: str | None = None
    """``pose``/``path``: the agent or entity; ``ends_navigation``: the robot;
    ``context``: the key; ``state``: the entity."""
    target_kind: str = "agent"
    """``pose``: whether ``target`` is an ``agent`` or an ``entity``."""
    key: str | None = None
    """``state``: the state key the value goes under."""
    goal: str | tuple[float, float] | None = None
    """``path``: the goal given in the map (``None``: the path's last point)."""


@dataclass(frozen=True)
class TopicMap:
    """A checked topic map (see the module docstring for each field's meaning)."""

    topics: Mapping[str, Topic]
    world_frame: str = "map"
    stamp: str = "header"
    time: str = "relative"
    group: float = 0.0
    new_agents: Mapping[str, str] = field(default_factory=dict)
    file: str | None = None
    """The file the map was read from, for errors about its fields."""


def read_topic_map(path: str | os.PathLike[str]) -> TopicMap:
    """Read and check a topic map file (YAML or JSON); errors name the file, the line and
    the field (``--topics`` when the file cannot be read)."""
    from kb_expect.io.world import line_at, read_document

    p = check_path_text(path, "--topics")
    if p.is_dir():
        raise InputError("is a folder, not a topic map file", file=str(p))
    if not p.exists():
        raise InputError("no such file", file=str(p))
    doc = read_document(Path(p))
    try:
        return parse_topic_map(doc, file=str(p))
    except InputError as exc:
        raise exc.located(file=str(p), line=line_at(doc, exc.field)) from None


def _name(value: Any, field: str, what: str = "an id") -> str:
    if not isinstance(value, str) or not value:
        raise InputError(f"must be {what} (a non-empty string), got {shown(value)}", field=field)
    return value


def _bool(value: Any, field: str) -> bool:
    if not isinstance(value, bool):
        raise InputError(f"must be true or false, got {shown(value)}", field=field)
    return value


def _choice(doc: Mapping[str, Any], key: str, choices: tuple[str, ...]) -> str:
    value = doc.get(key, choices[0])
    if value not in choices:
        raise InputError(f"must be one of {', '.join(choices)}, got {shown(value)}", field=key)
    return str(value)


def _frames(value: Any, field: str) -> dict[str, str]:
    """``entities``/``agents`` of a TF topic: id → frame, or a list of ids (frame = id)."""
    if isinstance(value, list):
        return {_name(v, f"{field}[{i}]"): v for i, v in enumerate(value)}
    value = check_mapping(value, field)
    return {_name(k, field): _name(v, f"{field}.{k}", "a frame name") for k, v in value.items()}


def _topic(name: str, spec: Any) -> Topic:
    f = f"topics.{name}"
    spec = check_mapping(spec, f)
    if "type" not in spec:
        raise InputError("is missing; the message type, e.g. tf2_msgs/msg/TFMessage",
                         field=f"{f}.type")
    type_ = ros2_type(_name(spec["type"], f"{f}.type", "a message type"))
    if type_ not in TYPES:
        raise InputError(f"unsupported message type {type_!r}; expected one of "
                         f"{', '.join(sorted(TYPES))}", field=f"{f}.type")
    allowed = TYPES[type_]
    check_keys(spec, set(allowed) | {"type"}, f)
    if type_ == TF:
        static = _bool(spec.get("static", name.rsplit("/", 1)[-1] == "tf_static"),
                       f"{f}.static")
        return Topic(name, type_, "tf", entities=_frames(spec.get("entities", {}),
                                                            f"{f}.entities"),
                     agents=_frames(spec.get("agents", {}), f"{f}.agents"), static=static)
    if type_ == DETECTIONS:
        if "ids" not in spec:
            raise InputError("is missing: detection or class id -> entity id", field=f"{f}.ids")
        ids = check_mapping(spec["ids"], f"{f}.ids")
        return Topic(name, type_, "detections",
                     entities={str(_name(k, f"{f}.ids")): _name(v, f"{f}.ids.{k}")
                               for k, v in ids.items()},
                     poses=_bool(spec.get("poses", True), f"{f}.poses"))
    if type_ == POSE:
        given = [k for k in ("agent", "entity") if k in spec]
        if len(given) != 1:
            raise InputError("give either agent or entity: whose pose the topic carries",
                             field=f"{f}.agent")
        return Topic(name, type_, "pose", target=_name(spec[given[0]], f"{f}.{given[0]}"),
                     target_kind=given[0])
    if type_ == POSES:
        agents = spec.get("agents")
        if not isinstance(agents, list) or not agents:
            raise InputError(f"must be a non-empty list of agent ids (one a pose, in order), "
                             f"got {kind_of(agents)}", field=f"{f}.agents")
        order = tuple(_name(a, f"{f}.agents[{i}]") for i, a in enumerate(agents))
        if len(set(order)) != len(order):
            raise InputError("lists an agent twice", field=f"{f}.agents")
        return Topic(name, type_, "poses", agent_list=order)
    if type_ == PATH:
        if "agent" not in spec:
            raise InputError("is missing: the robot whose plan the topic carries",
                             field=f"{f}.agent")
        goal: str | tuple[float, float] | None = None
        if "goal" in spec:
            g = spec["goal"]
            if isinstance(g, list) and len(g) == 2:
                goal = (check_number(g[0], f"{f}.goal[0]"), check_number(g[1], f"{f}.goal[1]"))
            else:
                goal = _name(g, f"{f}.goal", "a region id or a point [x, y]")
        return Topic(name, type_, "path", target=_name(spec["agent"], f"{f}.agent"), goal=goal)
    roles = [k for k in _VALUE_ROLES if k in spec]
    if len(roles) != 1:
        raise InputError(f"give one of {', '.join(sorted(allowed))}: what the topic's "
                         "values are", field=f)
    role = roles[0]
    value = spec[role]
    if role == "validate":
        if value is not True:
            raise InputError(f"must be true, got {shown(value)}", field=f"{f}.validate")
        return Topic(name, type_, role)
    if role == "state":
        st = check_mapping(value, f"{f}.state")
        check_keys(st, {"entity", "key"}, f"{f}.state")
        for k in ("entity", "key"):
            if k not in st:
                raise InputError("is missing", field=f"{f}.state.{k}")
        return Topic(name, type_, role, target=_name(st["entity"], f"{f}.state.entity"),
                     key=_name(st["key"], f"{f}.state.key", "a key"))
    return Topic(name, type_, role, target=_name(value, f"{f}.{role}",
                                                 "a key" if role == "context" else "an id"))


def parse_topic_map(doc: Any, *, file: str | None = None) -> TopicMap:
    """Check a parsed topic map document (a mapping, as YAML or JSON gives it)."""
    doc = check_mapping(doc, "topic map")
    check_keys(doc, _TOP, "")
    if "format" in doc and doc["format"] != FORMAT:
        raise InputError(f"must be {FORMAT}, got {shown(doc['format'])}", field="format")
    world_frame = _name(doc.get("world_frame", "map"), "world_frame", "a frame name")
    stamp = _choice(doc, "stamp", ("header", "receive"))
    time = _choice(doc, "time", ("relative", "absolute"))
    group = check_number(doc.get("group", 0.0), "group", minimum=0.0)
    new = check_mapping(doc.get("new_agents", {}), "new_agents")
    new_agents = {_name(k, "new_agents"): _name(v, f"new_agents.{k}", "a type")
                  for k, v in new.items()}
    if "topics" not in doc:
        raise InputError("is missing: which topics to read, and what each carries",
                         field="topics")
    topics = check_mapping(doc["topics"], "topics")
    if not topics:
        raise InputError("names no topic", field="topics")
    return TopicMap({_name(k, "topics", "a topic name"): _topic(k, v)
                     for k, v in topics.items()},
                    world_frame, stamp, time, group, new_agents, file)
