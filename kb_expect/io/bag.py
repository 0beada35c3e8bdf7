"""ROS bags as SPEC §3 events: ROS 2 (sqlite3 or MCAP) and ROS 1, read with ``rosbags``.

A robot running ROS records what it perceived as a bag; :func:`bag_events` turns one into
the event stream that ``kb-expect replay`` feeds the monitor, as if it had been written as an
events file. A :mod:`topic map <kb_expect.io.topics>` says which topic carries what. The
``rosbags`` library (pure Python; the extra ``bags``: ``pip install 'kb-expect[bags]'``)
reads the bag, with the message definitions the bag holds. The map's types are decoded
from their bytes by :mod:`kb_expect.io.wire` where the bag defines them in the standard
way (the same values as ``rosbags``' objects, without building them); anything else is
deserialized by ``rosbags``.

What a bag is: a ROS 2 bag folder (with its ``metadata.yaml``), a lone ``.db3`` or ``.mcap``
file, or a ROS 1 ``.bag`` file (:func:`is_bag`).

How messages become events
--------------------------
1. **Time.** Every message the map reads gets a time: its header stamp (``stamp: header``,
   the default, as ROS's own tools use it; a transform's own stamp for TF), or the time the
   bag recorded it (``stamp: receive``, and always for headerless ``std_msgs``). A header
   stamp of zero means "unset" in ROS and falls back to the receive time. The messages are
   then put in time order across all topics (stable: equal times keep the bag's order).
   They are read once and kept in a compact form (a few hundred bytes a message) for the
   sort.
2. **Events.** Messages whose times lie within ``group`` seconds of a group's first
   message make one event (``group: 0``, the default: those of the same stamp, as one
   perception frame). The event's ``t`` is ``world time + (its first stamp - the bag's
   first stamp)`` in seconds (``time: relative``, the default, so a bag recorded at any
   hour plays against a world whose ``time`` is 0), or the stamp itself
   (``time: absolute``). A group that gives nothing (only transforms of frames the map
   does not use, say) makes no event; ``validate: true`` topics make an event of ``t``
   alone, a request for validation.
3. **TF.** Every ``tf2_msgs/msg/TFMessage`` topic feeds one transform buffer: for each
   child frame, its parent and the latest transform (a static topic's, ``/tf_static``,
   hold from the start, whatever their stamps). A frame is resolved to the world frame
   by composing the transforms up its chain, as ``lookupTransform(world, frame,
   Time(0))`` would: the latest of each, no interpolation. Within a group the transforms
   apply first, so a detection is placed with the transforms of its own stamp. An
   entity mapped on a TF topic gets a pose whenever a transform of its chain changes.
4. **Missing transforms** are what ROS users know from ``tf2``: a message in a frame not
   (yet) connected to the world frame is skipped (a pose it would give is left out; a
   detection still counts as seen), and the conversion goes on, as a ROS node would wait
   for the transform. A frame that **never** connects during the whole bag is a mistake in
   the map or the recording: at the end, a :class:`~kb_expect.errors.BagError` names the
   topic, the first message that needed it and where its chain stops (``frame 'camera'
   does not connect to 'map': camera -> base_link -> odom, and no transform has 'odom' as
   its child``). Such an error comes after the events before it have been given out.
5. **Checking.** Each event is checked by :func:`kb_expect.io.events.event_from_dict`
   against the scene, exactly as a line of an events file is; a refusal is a
   :class:`~kb_expect.errors.BagError` naming the topic and the message index that gave
   the field.

Refusals (each a :class:`~kb_expect.errors.BagError`, exit status 2 on the command line,
one line ``error: <bag>: <topic> message <i>: ...``; the index is 0-based, counted within
the topic in the bag's order): a bag that cannot be opened (corrupt, truncated, not a
bag), a message that cannot be read or decoded, a topic of the map missing from the bag or
of another type there. Problems of the map itself are :class:`~kb_expect.errors.InputError`
naming its file and field.

Examples
--------
Write a ROS 2 bag with one ``String`` message, and read it back as an event:

>>> import tempfile, pathlib
>>> from rosbags.rosbag2 import Writer
>>> from kb_expect.io.topics import parse_topic_map
>>> from kb_expect.scene.graph import SceneGraph
>>> store = bag_typestore()
>>> folder = pathlib.Path(tempfile.mkdtemp()) / "night"
>>> with Writer(folder, version=9) as w:
...     c = w.add_connection("/phase", "std_msgs/msg/String", typestore=store)
...     msg = store.types["std_msgs/msg/String"](data="night")
...     w.write(c, 5_000_000_000, store.serialize_cdr(msg, "std_msgs/msg/String"))
>>> topics = parse_topic_map({"topics": {"/phase": {"type": "std_msgs/msg/String",
...                                                  "context": "phase"}}})
>>> [(e.t, dict(e.context)) for e in bag_events(folder, SceneGraph(), topics)]
[(0.0, {'phase': 'night'})]
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from kb_expect.base.extras import require
from kb_expect.base.files import check_path_text, os_problem
from kb_expect.base.limits import limits
from kb_expect.errors import BagError, InputError
from kb_expect.io import wire
from kb_expect.io.events import Event, apply_event, event_from_dict, read_events
from kb_expect.io.topics import Topic, TopicMap, read_topic_map, ros2_type
from kb_expect.io.wire import RawExtractor
from kb_expect.scene.graph import FLOOR_ID, SceneGraph

__all__ = ["BAG_SUFFIXES", "is_bag", "check_bag", "bag_typestore", "bag_events",
           "convert", "events_of", "VISION_MSGS"]

BAG_SUFFIXES = (".bag", ".db3", ".mcap")
"""The file suffixes of a bag: ROS 1, a ROS 2 sqlite3 store, a ROS 2 MCAP store."""

VISION_MSGS: Mapping[str, str] = {
    "vision_msgs/msg/ObjectHypothesis": "string class_id\nfloat64 score\n",
    "vision_msgs/msg/ObjectHypothesisWithPose":
        "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n",
    "vision_msgs/msg/BoundingBox3D": "geometry_msgs/Pose center\ngeometry_msgs/Vector3 size\n",
    "vision_msgs/msg/Detection3D":
        "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n"
        "vision_msgs/BoundingBox3D bbox\nstring id\n",
    "vision_msgs/msg/Detection3DArray":
        "std_msgs/Header header\nvision_msgs/Detection3D[] detections\n",
}
"""The ``vision_msgs`` definitions (ROS 2 Humble and later) that :func:`bag_typestore` adds:
``rosbags``' own type stores do not hold them. Reading needs none of this (a bag carries
its definitions); the reader also accepts a ROS 1 hypothesis (``id``, ``score``, ``pose``)."""

_TF_MSG = {"tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n"}

# A transform or pose as plain floats: (x, y, z, qx, qy, qz, qw).
Tf = tuple[float, float, float, float, float, float, float]
_IDENTITY: Tf = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
_CHAIN_MAX = 256  # frames up a chain: deeper is a loop in the TF tree


def is_bag(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is, by its form, a bag: a folder holding ``metadata.yaml``, or a file
    named ``*.bag``, ``*.db3`` or ``*.mcap`` (it need not exist yet). An events file is
    anything else.

    >>> is_bag("run.bag"), is_bag("run.mcap"), is_bag("events.jsonl")
    (True, True, False)
    """
    p = Path(os.fspath(path))
    try:
        if p.is_dir():
            return (p / "metadata.yaml").is_file()
    except (OSError, ValueError):
        return False
    return p.suffix.lower() in BAG_SUFFIXES


def check_bag(text: str | os.PathLike[str], field: str = "BAG") -> Path:
    """The bag ``text`` names, checked to exist in a bag's form (see :func:`is_bag`);
    anything else is an :class:`~kb_expect.errors.InputError` naming it."""
    path = check_path_text(text, field)
    try:
        if path.is_dir():
            if not (path / "metadata.yaml").is_file():
                raise InputError("is a folder without metadata.yaml: not a ROS 2 bag",
                                 file=str(path))
            return path
        if not path.exists():
            raise InputError("no such bag", file=str(path))
        if not path.is_file():
            raise InputError("is not a regular file", file=str(path))
    except InputError:
        raise
    except (OSError, ValueError) as exc:
        raise InputError(os_problem(exc), file=str(path)) from None
    if path.suffix.lower() not in BAG_SUFFIXES:
        raise InputError(f"is not a bag: expected a ROS 2 bag folder or a file ending "
                         f"{', '.join(BAG_SUFFIXES)}", file=str(path))
    return path


def bag_typestore(ros1: bool = False) -> Any:
    """A ``rosbags`` type store with the standard messages (ROS 2 Humble, or ROS 1 Noetic
    with ``ros1``) and those the topic map may name that it lacks (:data:`VISION_MSGS`,
    and for ROS 1 ``tf2_msgs/msg/TFMessage``): to write bags, and to read a ROS 2 bag that
    carries no definitions."""
    typesys = require("rosbags.typesys", "bags")
    store = typesys.get_typestore(  # type: ignore[attr-defined]
        typesys.Stores.ROS1_NOETIC if ros1 else typesys.Stores.ROS2_HUMBLE)  # type: ignore[attr-defined]
    types: dict[str, Any] = {}
    for name, text in {**(_TF_MSG if ros1 else {}), **VISION_MSGS}.items():
        types.update(typesys.get_types_from_msg(text, name))  # type: ignore[attr-defined]
    store.register(types)
    return store


# -- transforms as plain floats --------------------------------------------------------


def _compose(a: Tf, b: Tf) -> Tf:
    """``a ∘ b``: the pose ``b``, given in the frame that ``a`` places, in ``a``'s parent."""
    x, y, z, qx, qy, qz, qw = a
    bx, by, bz, bqx, bqy, bqz, bqw = b
    # rotate (bx, by, bz) by q: v + 2 w (u × v) + 2 u × (u × v)
    cx, cy, cz = qy * bz - qz * by, qz * bx - qx * bz, qx * by - qy * bx
    cx, cy, cz = cx + cx, cy + cy, cz + cz
    rx = bx + qw * cx + (qy * cz - qz * cy)
    ry = by + qw * cy + (qz * cx - qx * cz)
    rz = bz + qw * cz + (qx * cy - qy * cx)
    return (x + rx, y + ry, z + rz,
            qw * bqx + qx * bqw + qy * bqz - qz * bqy,
            qw * bqy - qx * bqz + qy * bqw + qz * bqx,
            qw * bqz + qx * bqy - qy * bqx + qz * bqw,
            qw * bqw - qx * bqx - qy * bqy - qz * bqz)


def _pose_entry(tf: Tf) -> dict[str, list[float]]:
    """A SPEC §1 pose of ``tf``; the orientation is left out when it is the identity."""
    x, y, z, qx, qy, qz, qw = tf
    if qx == 0.0 and qy == 0.0 and qz == 0.0 and qw == 1.0:
        return {"position": [x, y, z]}
    return {"position": [x, y, z], "orientation": [qx, qy, qz, qw]}


class _Buffer:
    """The TF buffer: each child frame's parent and latest transform (child in parent)."""

    def __init__(self, world: str) -> None:
        self.world = world
        self.edges: dict[str, tuple[str, Tf]] = {}

    def set(self, child: str, parent: str, tf: Tf) -> None:
        self.edges[child] = (parent, tf)

    def chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors, up to the world frame or the last known one."""
        out = [frame]
        edges, world = self.edges, self.world
        while frame != world and frame in edges and len(out) <= _CHAIN_MAX:
            frame = edges[frame][0]
            out.append(frame)
        return out

    def resolve(self, frame: str) -> Tf | None:
        """``frame`` to the world frame (``None``: not connected to it)."""
        if frame == self.world:
            return _IDENTITY
        edges, world = self.edges, self.world
        tf: Tf | None = None
        steps = 0
        while frame != world:
            edge = edges.get(frame)
            if edge is None or steps > _CHAIN_MAX:
                return None
            parent, local = edge
            tf = local if tf is None else _compose(local, tf)
            frame = parent
            steps += 1
        return tf

    def why(self, frame: str) -> str:
        """Why ``frame`` does not resolve, in tf2's words."""
        chain = self.chain(frame)
        if len(chain) > _CHAIN_MAX:
            return f"frame {frame!r} is in a loop of the TF tree"
        path = " -> ".join(chain)
        if len(chain) == 1:
            return (f"frame {frame!r} does not connect to {self.world!r}: no transform has "
                    f"{frame!r} as its child")
        return (f"frame {frame!r} does not connect to {self.world!r}: {path}, and no "
                f"transform has {chain[-1]!r} as its child")


# -- reading the messages --------------------------------------------------------------

_STATIC = -1  # the time of a static transform: before every other message


def _pose_tf(p: Any) -> Tf:
    q, o = p.position, p.orientation
    return (q.x, q.y, q.z, o.x, o.y, o.z, o.w)


def _detection_key(det: Any, ids: Mapping[str, str]) -> tuple[str | None, Any]:
    """The entity a detection is of (its ``id``, else its best hypothesis's class), and the
    pose it gives (the best hypothesis's, else the box's centre)."""
    best = None
    for r in det.results:
        if best is None or _score(r) > _score(best):
            best = r
    entity = ids.get(det.id) if getattr(det, "id", "") else None
    if entity is None and best is not None:
        hyp = getattr(best, "hypothesis", None)
        key = hyp.class_id if hyp is not None else str(best.id)  # ROS 2, else ROS 1
        entity = ids.get(key)
    pose = best.pose.pose if best is not None else det.bbox.center
    return entity, pose


def _score(result: Any) -> float:
    hyp = getattr(result, "hypothesis", None)
    return float(hyp.score if hyp is not None else result.score)


Item = tuple[Any, ...]
"""A message read, as one flat tuple of numbers and strings: (time ns, sequence, topic
number, index in its topic, role, then the payload's fields, flat; :func:`_payload`
gives them back as the payload). Flat, because a tuple of such plain values leaves the
garbage collector's watch at its first pass, while a tuple of tuples is watched (and
walked by every full collection) for several: a bag's 200,000 messages, kept for the
sort, would otherwise cost a third as much again as reading them."""

_POSE_NONE = (None,) * 7  # a detection's missing pose (``poses: false``), flat


def _payload(item: Item) -> Any:
    """The payload of an :data:`Item`: ``tf``: (child, parent, :data:`Tf`);
    ``detections``: ((entity, frame, :data:`Tf` or None), ...); ``pose``: (frame,
    :data:`Tf`); ``poses``: (frame, (:data:`Tf`, ...)); ``path``: (frame, ((frame,
    :data:`Tf`), ...)); ``validate``: None; the others: the message's value."""
    role = item[4]
    if role == "tf":
        return item[5], item[6], item[7:14]
    if role == "pose":
        return item[5], item[6:13]
    if role == "detections":
        return tuple([(item[k], item[k + 1],
                       item[k + 2:k + 9] if item[k + 2] is not None else None)
                      for k in range(5, len(item), 9)])
    if role == "poses":
        return item[5], tuple([item[k:k + 7] for k in range(6, len(item), 7)])
    if role == "path":
        return item[5], tuple([(item[k], item[k + 1:k + 8]) for k in range(6, len(item), 8)])
    if role == "validate":
        return None
    return item[5]


Extractor = Callable[[Any, int, int, int, int], int]
"""What :func:`_extractor` makes: ``(message, receive ns, topic number, index, sequence)``
appends the message's :data:`Item` (a transform message, one a transform) to the list
it was made for and returns the next sequence number."""


def _extractor(topic: Topic, use_header: bool, append: Callable[[Item], None]
               ) -> Extractor:
    """What a message of ``topic`` carries, compactly (see :data:`Extractor`): a
    function made once a topic, so a message costs only its own fields."""
    role = topic.role

    def stamp(header: Any, receive: int) -> int:
        if use_header:
            s = header.stamp
            ns = s.sec * 1_000_000_000 + s.nanosec
            if ns:
                return int(ns)
        return receive

    if role == "tf":
        static = topic.static

        def tf(msg: Any, receive: int, ti: int, index: int, seq: int) -> int:
            for t in msg.transforms:
                header = t.header
                v, r = t.transform.translation, t.transform.rotation
                append((_STATIC if static else stamp(header, receive), seq, ti, index, role,
                        t.child_frame_id, header.frame_id,
                        v.x, v.y, v.z, r.x, r.y, r.z, r.w))
                seq += 1
            return seq
        return tf
    if role == "detections":
        ids, poses = topic.entities, topic.poses

        def detections(msg: Any, receive: int, ti: int, index: int, seq: int) -> int:
            header = msg.header
            frame = header.frame_id
            flat: list[Any] = [stamp(header, receive), seq, ti, index, role]
            for det in msg.detections:
                entity, pose = _detection_key(det, ids)
                if entity is not None:
                    flat.append(entity)
                    flat.append(det.header.frame_id or frame)
                    flat.extend(_pose_tf(pose) if poses else _POSE_NONE)
            append(tuple(flat))
            return seq + 1
        return detections
    if role == "pose":
        def pose(msg: Any, receive: int, ti: int, index: int, seq: int) -> int:
            header = msg.header
            q, o = msg.pose.position, msg.pose.orientation
            append((stamp(header, receive), seq, ti, index, role,
                    header.frame_id, q.x, q.y, q.z, o.x, o.y, o.z, o.w))
            return seq + 1
        return pose
    if role == "poses":
        def poses_(msg: Any, receive: int, ti: int, index: int, seq: int) -> int:
            header = msg.header
            flat: list[Any] = [stamp(header, receive), seq, ti, index, role, header.frame_id]
            for p in msg.poses:
                flat.extend(_pose_tf(p))
            append(tuple(flat))
            return seq + 1
        return poses_
    if role == "path":
        def path(msg: Any, receive: int, ti: int, index: int, seq: int) -> int:
            header = msg.header
            flat: list[Any] = [stamp(header, receive), seq, ti, index, role, header.frame_id]
            for p in msg.poses:
                flat.append(p.header.frame_id)
                flat.extend(_pose_tf(p.pose))
            append(tuple(flat))
            return seq + 1
        return path
    if role == "validate":
        def validate(msg: Any, receive: int, ti: int, index: int, seq: int) -> int:
            append((receive, seq, ti, index, role))
            return seq + 1
        return validate

    def value(msg: Any, receive: int, ti: int, index: int, seq: int) -> int:
        # Bool, String: a value; no header, so the receive time
        append((receive, seq, ti, index, role, msg.data))
        return seq + 1
    return value


class _Reader:
    """The bag opened, its topics checked against the map, its messages read and sorted."""

    def __init__(self, path: Path, topics: TopicMap) -> None:
        self.path = path
        self.file = str(path)
        self.map = topics
        self.names = list(topics.topics)

    def error(self, message: str, topic: str | None = None, index: int | None = None
              ) -> BagError:
        return BagError(message, file=self.file, topic=topic, index=index)

    def items(self) -> list[Item]:
        """Every message of the map's topics, as :data:`Item`, sorted by time."""
        highlevel = require("rosbags.highlevel", "bags")
        any_reader = highlevel.AnyReader  # type: ignore[attr-defined]
        ros1 = self.path.suffix.lower() == ".bag"
        try:
            reader = any_reader([self.path], default_typestore=bag_typestore(ros1))
            reader.open()
        except Exception as exc:  # rosbags' errors, sqlite3's, struct's, OS errors ...
            raise self.error(f"cannot be opened as a bag: {_problem(exc)}") from None
        try:
            return self._read(reader)
        finally:
            try:
                reader.close()
            except Exception:  # noqa: S110 - closing a bag that failed to read
                pass

    def _read(self, reader: Any) -> list[Item]:
        bag_topics = reader.topics
        wanted = []
        for name, topic in self.map.topics.items():
            info = bag_topics.get(name)
            if info is None:
                raise self.error(f"not in the bag (its topics: "
                                 f"{', '.join(sorted(bag_topics)) or 'none'})", topic=name)
            types = {ros2_type(c.msgtype) for c in info.connections}
            if types != {topic.type}:
                raise self.error(f"is {', '.join(sorted(types))} in the bag; the topic map "
                                 f"says {topic.type}", topic=name)
            wanted.extend(info.connections)
        number = {name: i for i, name in enumerate(self.names)}
        specs = [self.map.topics[n] for n in self.names]
        counts = [0] * len(self.names)
        use_header = self.map.stamp == "header"
        items: list[Item] = []
        seq = 0
        by_connection = {c.id: number[c.topic] for c in wanted}
        read = {c.id: self._message_reader(reader, c, specs[number[c.topic]], use_header,
                                           items.append) for c in wanted}
        decoding = False
        ti = index = -1
        try:
            for conn, receive, raw in reader.messages(connections=wanted):
                ti = by_connection[conn.id]
                index = counts[ti]
                counts[ti] = index + 1
                decoding = True
                seq = read[conn.id](raw, receive, ti, index, seq)
                decoding = False
        except Exception as exc:
            if decoding:
                topic = specs[ti]
                raise self.error(f"cannot be decoded as {topic.type}: {_problem(exc)}",
                                 topic=topic.name, index=index) from None
            total = sum(counts)
            raise self.error(f"cannot be read (after {total} messages of the map's "
                             f"topics): {_problem(exc)}", index=total) from None
        items.sort()  # by time, then by sequence (unique: the payloads are never compared)
        return items

    @staticmethod
    def _message_reader(reader: Any, connection: Any, topic: Topic, use_header: bool,
                        append: Callable[[Item], None]) -> RawExtractor:
        """What reads a message of ``connection`` from its bytes: the topic's
        :data:`Extractor` on what ``rosbags`` deserialized (with the type store the reader
        filled with the bag's definitions, as ``AnyReader.deserialize`` does, less its two
        calls a message), or, for a type of :data:`kb_expect.io.wire.FAST_TYPES` that the
        bag defines in the standard way, :func:`kb_expect.io.wire.raw_extractor` (the same
        items, without the message objects)."""
        store = reader.typestore
        deserialize = store.deserialize_cdr if reader.is2 else store.deserialize_ros1
        extract = _extractor(topic, use_header, append)
        msgtype = connection.msgtype

        def through_rosbags(raw: bytes, receive: int, ti: int, index: int, seq: int) -> int:
            return extract(deserialize(raw, msgtype), receive, ti, index, seq)

        ros1 = not reader.is2
        if (topic.role in wire.FAST_TYPES.get(topic.type, ())
                and wire.standard_definition(store, _reference_store(ros1), msgtype,
                                            ros1=ros1)):
            return wire.raw_extractor(topic, use_header, append, fallback=through_rosbags,
                                     static_time=_STATIC, ros1=ros1)
        return through_rosbags


@functools.cache
def _reference_store(ros1: bool) -> Any:
    """The type store of :func:`bag_typestore` (ROS 1's with ``ros1``), made once: the
    standard definitions a bag's own are compared with."""
    return bag_typestore(ros1)


def _problem(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, OSError):
        return os_problem(exc)
    return text if len(text) <= 200 else text[:200] + " ..."


# -- from messages to events -----------------------------------------------------------


class _Keys(dict[str, str]):
    """The fields ``<prefix><id>`` of an event (``pose.cup_1``), each made once: where a
    field came from is recorded for every event, and read only when one is refused."""

    def __init__(self, prefix: str) -> None:
        super().__init__()
        self.prefix = prefix

    def __missing__(self, id: str) -> str:
        key = self[id] = self.prefix + id
        return key


class _Converter:
    """Turns the sorted messages into SPEC §3 event dicts (see the module docstring)."""

    SINGLE_ROLES = frozenset({"detections", "pose", "poses", "state", "context"})
    """The roles whose message, alone in its group and with no transform changed, makes
    its event by :meth:`_single` (the same event :meth:`_event` makes, made directly);
    ``pose`` and ``poses`` not when the map has ``new_agents``."""

    SINGLE_TF = True
    """Whether a transform alone in its group makes its event by :meth:`_single_tf` (not
    when the map has ``new_agents``); the tests turn it off to compare."""

    def __init__(self, reader: _Reader, scene: SceneGraph) -> None:
        self.reader = reader
        self.map = reader.map
        self.specs = [reader.map.topics[n] for n in reader.names]
        self.buffer = _Buffer(reader.map.world_frame)
        self.world_time = scene.time
        self.added: set[str] = set()
        self.new_agents = dict(reader.map.new_agents)
        # frames a message needed while unresolved: frame -> (topic, index); and resolved
        self.needed: dict[str, tuple[str, int]] = {}
        self.resolved: set[str] = set()
        self.tf_targets: list[tuple[str, str, str, str]] = []  # (kind, id, frame, topic)
        for spec in self.specs:
            if spec.role == "tf":
                self.tf_targets += [("entity", e, f, spec.name) for e, f in spec.entities.items()]
                self.tf_targets += [("agent", a, f, spec.name) for a, f in spec.agents.items()]
        self.touched: dict[str, tuple[str, int]] = {}  # TF-mapped frame -> first message
        self.edge_source: dict[str, tuple[str, int]] = {}  # child frame -> its last message
        self.pose_key, self.agent_key = _Keys("pose."), _Keys("agents.")
        self.seen_key, self.state_key = _Keys("seen."), _Keys("state.")
        self.context_key = _Keys("context.")
        self.single_roles = self.SINGLE_ROLES - ({"pose", "poses"} if self.new_agents
                                                 else set())

    def resolve(self, frame: str, topic: str, index: int) -> Tf | None:
        return self._resolved(self.buffer.resolve(frame), frame, (topic, index))

    def events(self, items: list[Item]) -> Iterator[tuple[dict[str, Any], dict[str, Any]]]:
        """(event dict, where each field came from) for each group of messages."""
        n = len(items)
        i = 0
        changed: set[str] = set()
        while i < n and items[i][0] == _STATIC:  # static transforms hold from the start
            changed.add(self._transform(items[i]))
            i += 1
        if i == n:
            return
        first = items[i][0]
        window = round(self.map.group * 1e9)
        relative = self.map.time == "relative"
        single, make_single = self.single_roles, self._single
        single_tf = self.SINGLE_TF and not self.new_agents
        world_time = self.world_time
        while i < n:
            item = items[i]
            start = item[0]
            j = i + 1
            while j < n and items[j][0] - start <= window:
                j += 1
            t = (world_time + (start - first) / 1e9) if relative else start / 1e9
            if j == i + 1 and not changed and item[4] in single:  # most groups
                i = j
                event, origin = make_single(t, item)
            elif j == i + 1 and not changed and item[4] == "tf" and single_tf:
                i = j
                event, origin = self._single_tf(t, item)
            else:
                group = items[i:j]
                i = j
                for member in group:
                    if member[4] == "tf":
                        changed.add(self._transform(member))
                event, origin = self._event(t, group, changed)
                if changed:
                    changed = set()
            if event is not None:
                yield event, origin

    def _transform(self, item: Item) -> str:
        """Apply a transform to the buffer; its child frame."""
        child, parent, tf = item[5], item[6], item[7:14]
        self.buffer.set(child, parent, tf)
        self.edge_source[child] = (self.specs[item[2]].name, item[3])
        return str(child)

    def _event(self, t: float, group: list[Item], changed: set[str]
               ) -> tuple[dict[str, Any] | None, dict[str, Any]]:
        pose: dict[str, Any] = {}
        agents: dict[str, dict[str, Any]] = {}
        state: dict[str, dict[str, Any]] = {}
        context: dict[str, Any] = {}
        add: list[dict[str, Any]] = []
        seen: dict[str, None] = {}
        origin: dict[str, tuple[str, int]] = {}
        validate = False
        specs = self.specs
        pose_key, agent_key = self.pose_key, self.agent_key
        resolve = self.resolve

        if changed:  # entities and agents on TF frames whose chain changed
            sources = self.edge_source
            chain_of = self.buffer.chain
            for kind, id, frame, _ in self.tf_targets:
                for moved in chain_of(frame):
                    if moved in changed:
                        break
                else:
                    continue
                where = sources[moved]
                self.touched.setdefault(frame, where)
                tf = resolve(frame, *where)
                if tf is None:
                    continue
                if kind == "entity":
                    pose[id] = _pose_entry(tf)
                    origin[pose_key[id]] = where
                else:
                    self._agent_pose(id, tf, where, agents, add, origin)
        for item in group:
            ti, index, role = item[2], item[3], item[4]
            if role == "tf":
                continue
            payload = _payload(item)
            spec = specs[ti]
            where = (spec.name, index)
            if role == "detections":
                seen_key = self.seen_key
                for entity, frame, local in payload:
                    seen[entity] = None
                    origin[seen_key[entity]] = where
                    if local is not None:
                        base = resolve(frame, *where)
                        if base is not None:
                            pose[entity] = _pose_entry(_compose(base, local))
                            origin[pose_key[entity]] = where
            elif role == "pose":
                frame, local = payload
                base = resolve(frame, *where)
                if base is not None:
                    tf = _compose(base, local)
                    target = str(spec.target)
                    if spec.target_kind == "entity":
                        pose[target] = _pose_entry(tf)
                        origin[pose_key[target]] = where
                    else:
                        self._agent_pose(target, tf, where, agents, add, origin)
            elif role == "poses":
                frame, locals_ = payload
                base = resolve(frame, *where)
                if base is not None:
                    for id, local in zip(spec.agent_list, locals_):
                        self._agent_pose(id, _compose(base, local), where, agents, add,
                                         origin)
            elif role == "path":
                navigation = self._navigation(spec, payload, where)
                if navigation is not False:
                    agents.setdefault(str(spec.target), {})["navigation"] = navigation
                    origin[agent_key[str(spec.target)]] = where
            elif role == "ends_navigation":
                if payload:
                    agents.setdefault(str(spec.target), {})["navigation"] = None
                    origin[agent_key[str(spec.target)]] = where
            elif role == "state":
                state.setdefault(str(spec.target), {})[str(spec.key)] = payload
                origin[self.state_key[str(spec.target)]] = where
            elif role == "context":
                context[str(spec.target)] = payload
                origin[self.context_key[str(spec.target)]] = where
            else:  # validate
                validate = True
        event: dict[str, Any] = {"t": t}
        if add:
            event["add"] = add
        if pose:
            event["pose"] = pose
        if agents:
            event["agents"] = agents
        if state:
            event["state"] = state
        if context:
            event["context"] = context
        if seen:
            event["seen"] = list(seen)
        first = group[0]
        origin["t"] = (specs[first[2]].name, first[3])
        if len(event) == 1 and not validate:
            return None, origin
        return event, origin

    def _single(self, t: float, item: Item
                ) -> tuple[dict[str, Any] | None, dict[str, Any]]:
        """The event of one message of a role of :data:`SINGLE_ROLES`, alone in its group,
        no transform changed: what :meth:`_event` makes of it, field for field and in the
        same order, without its many containers. Every field comes from that message, so
        its origin is ``{"t": message}`` alone (:func:`_source_of` falls back on ``t``)."""
        spec = self.specs[item[2]]
        role = item[4]
        where = (spec.name, item[3])
        origin = {"t": where}
        if role == "state":
            return {"t": t, "state": {str(spec.target): {str(spec.key): item[5]}}}, origin
        if role == "context":
            return {"t": t, "context": {str(spec.target): item[5]}}, origin
        buffer = self.buffer
        if role == "detections":  # (entity, frame, 7 numbers or 7 None) each, flat
            pose: dict[str, Any] = {}
            seen: dict[str, None] = {}
            for k in range(5, len(item), 9):
                entity = item[k]
                seen[entity] = None
                if item[k + 2] is not None:
                    base = self._resolved(buffer.resolve(item[k + 1]), item[k + 1], where)
                    if base is not None:
                        pose[entity] = _pose_entry(_compose(base, item[k + 2:k + 9]))
            if not seen:
                return None, origin
            event: dict[str, Any] = {"t": t, "pose": pose} if pose else {"t": t}
            event["seen"] = list(seen)
            return event, origin
        base = self._resolved(buffer.resolve(item[5]), item[5], where)  # pose, poses
        if base is None:
            return None, origin
        if role == "pose":  # (no new_agents for pose and poses here)
            entry = _pose_entry(_compose(base, item[6:13]))
            return {"t": t, "pose" if spec.target_kind == "entity" else "agents":
                    {str(spec.target): entry}}, origin
        agents = {id: _pose_entry(_compose(base, item[k:k + 7]))
                  for id, k in zip(spec.agent_list, range(6, len(item), 7))}
        return ({"t": t, "agents": agents} if agents else None), origin

    def _single_tf(self, t: float, item: Item
                   ) -> tuple[dict[str, Any] | None, dict[str, Any]]:
        """The event of one transform alone in its group, after the first group (no
        transform changed before it), and no ``new_agents``: what :meth:`_event` makes of
        it, the entities and agents whose frame's chain holds the transform's child; all
        its fields come from that message (origin ``{"t": message}``)."""
        child = self._transform(item)
        spec = self.specs[item[2]]
        where = (spec.name, item[3])
        origin = {"t": where}
        pose: dict[str, Any] = {}
        agents: dict[str, dict[str, Any]] = {}
        buffer = self.buffer
        for kind, id, frame, _ in self.tf_targets:
            if child not in buffer.chain(frame):
                continue
            self.touched.setdefault(frame, where)
            tf = self._resolved(buffer.resolve(frame), frame, where)
            if tf is None:
                continue
            entry = _pose_entry(tf)
            if kind == "entity":
                pose[id] = entry
            elif id in agents:  # an agent on two TF topics: merged, as _agent_pose does
                agents[id].update(entry)
            else:
                agents[id] = entry
        if not pose and not agents:
            return None, origin
        event: dict[str, Any] = {"t": t, "pose": pose} if pose else {"t": t}
        if agents:
            event["agents"] = agents
        return event, origin

    def _resolved(self, tf: Tf | None, frame: str, where: tuple[str, int]) -> Tf | None:
        """:meth:`resolve`'s bookkeeping of ``frame`` resolved to ``tf`` (or not, ``None``)
        for the message ``where``; ``tf``."""
        if tf is None:
            self.needed.setdefault(frame, where)
        else:
            self.resolved.add(frame)
        return tf

    def _agent_pose(self, id: str, tf: Tf, where: tuple[str, int],
                    agents: dict[str, dict[str, Any]], add: list[dict[str, Any]],
                    origin: dict[str, tuple[str, int]]) -> None:
        """An agent's pose into the event being made: under ``agents``, or, the first time
        an agent of ``new_agents`` appears, as an ``add`` of it."""
        entry = _pose_entry(tf)
        if id in self.new_agents and id not in self.added:
            self.added.add(id)
            spec: dict[str, Any] = {"id": id, "type": self.new_agents[id]}
            spec.update(entry if "orientation" not in entry else {"pose": entry})
            origin[f"add[{len(add)}]"] = where
            add.append(spec)
            return
        entries = agents.get(id)
        if entries is None:
            agents[id] = entry
        else:
            entries.update(entry)
        origin[self.agent_key[id]] = where

    def _navigation(self, spec: Topic, payload: Any, where: tuple[str, int]) -> Any:
        """A ``Path`` as a navigation: ``{goal, path}``, ``None`` for an empty path (the
        planner gave up), or ``False`` when a point's frame does not resolve yet."""
        frame, poses = payload
        if not poses:
            return None
        points = []
        for own, local in poses:
            base = self.resolve(own or frame, *where)
            if base is None:
                return False
            x, y = _compose(base, local)[:2]
            points.append([x, y])
        goal = spec.goal if spec.goal is not None else points[-1]
        return {"goal": list(goal) if isinstance(goal, tuple) else goal, "path": points}

    def finish(self) -> None:
        """The error for a frame that never connected to the world frame (see the module
        docstring), if any."""
        for kind, id, frame, topic in self.tf_targets:
            if frame not in self.touched:
                known = sorted(set(self.buffer.edges) | {p for p, _ in
                                                         self.buffer.edges.values()})
                shown = ", ".join(known[:12]) + (" ..." if len(known) > 12 else "")
                raise self.reader.error(
                    f"frame {frame!r} of {kind} {id!r} never appears in a transform "
                    f"(the frames the bag's TF topics name: {shown or 'none'})", topic=topic)
        for frame, (topic, index) in self.needed.items():
            if frame not in self.resolved:
                raise self.reader.error(self.buffer.why(frame), topic=topic, index=index)


def _check_map(topics: TopicMap, scene: SceneGraph) -> None:
    """The ids the map names, against the world (errors name the map's file and field)."""
    def need(id: str, kind: str, field: str) -> None:
        if kind == "agent" and id in topics.new_agents:
            return
        if id not in scene:
            raise InputError(f"unknown {kind} {id!r}: not in the world"
                             + (" (an agent the bag brings goes under new_agents)"
                                if kind == "agent" else ""), field=field, file=topics.file)
        actual = scene.kind(id)
        if actual != kind or (kind == "entity" and id == FLOOR_ID):
            raise InputError(f"{id!r} is {_a(actual)}, not {_a(kind)}", field=field,
                             file=topics.file)

    for id in topics.new_agents:
        if id in scene:
            raise InputError(f"{id!r} is in the world already", field=f"new_agents.{id}",
                             file=topics.file)
    for name, t in topics.topics.items():
        f = f"topics.{name}"
        if t.role == "tf":
            for e in t.entities:
                need(e, "entity", f"{f}.entities.{e}")
            for a in t.agents:
                need(a, "agent", f"{f}.agents.{a}")
        elif t.role == "detections":
            for k, e in t.entities.items():
                need(e, "entity", f"{f}.ids.{k}")
        elif t.role == "pose":
            need(str(t.target), t.target_kind, f"{f}.{t.target_kind}")
        elif t.role == "poses":
            for i, a in enumerate(t.agent_list):
                need(a, "agent", f"{f}.agents[{i}]")
        elif t.role in ("path", "ends_navigation"):
            need(str(t.target), "agent", f"{f}.{'agent' if t.role == 'path' else t.role}")
            if isinstance(t.goal, str) and (t.goal not in scene
                                            or scene.kind(t.goal) != "region"):
                raise InputError(f"{t.goal!r} is not a region of the world", field=f"{f}.goal",
                                 file=topics.file)
        elif t.role == "state":
            need(str(t.target), "entity", f"{f}.state.entity")


def _a(word: str) -> str:
    """``word`` with its article: ``an entity``, ``a region``."""
    return f"{'an' if word[0] in 'aeiou' else 'a'} {word}"


def _source_of(field: str | None, origin: Mapping[str, tuple[str, int]]) -> tuple[str, int]:
    """The message that gave an event's ``field`` (``pose.cup_1.position``)."""
    if field:
        parts = field.replace("[", ".[").split(".")
        for n in (2, 1):
            key = ".".join(parts[:n]).replace(".[", "[")
            if key in origin:
                return origin[key]
    return origin["t"]


def _checked_events(bag: Path, scene: SceneGraph, topics: TopicMap, *, apply: bool
                    ) -> Iterator[tuple[dict[str, Any], Event]]:
    _check_map(topics, scene)
    reader = _Reader(bag, topics)
    converter = _Converter(reader, scene)
    last: float | None = None
    bounds = limits()  # asked once, as read_events does for a file's lines
    for event, origin in converter.events(reader.items()):
        try:
            checked = event_from_dict(event, scene, last_t=last, bounds=bounds)
        except InputError as exc:
            topic, index = _source_of(exc.field, origin)
            raise reader.error(f"gives an event that is refused: {exc.render()}",
                               topic=topic, index=index) from None
        last = checked.t
        if apply and (checked.add or checked.remove):
            apply_event(scene, checked)
        yield event, checked
    converter.finish()


def bag_events(bag: str | os.PathLike[str], scene: SceneGraph, topics: TopicMap
               ) -> Iterator[Event]:
    """The checked events of ``bag`` under the topic map ``topics`` (see the module
    docstring), each checked against ``scene`` as it is when the event is made: as with
    :func:`kb_expect.io.events.read_events`, the caller applies (or feeds) each event
    before asking for the next. Nothing is read before the first event is asked for."""
    path = check_bag(bag)
    for _, event in _checked_events(path, scene, topics, apply=False):
        yield event


def convert(bag: str | os.PathLike[str], scene: SceneGraph, topics: TopicMap
            ) -> Iterator[dict[str, Any]]:
    """The events of ``bag`` as SPEC §3 event objects (what ``kb-expect convert-bag``
    writes, one JSON line each), each checked against ``scene`` as
    :func:`bag_events` checks them. What the check of a later event depends on (which ids
    exist) changes only with an event that adds an agent (``new_agents``): such an event
    is applied to ``scene``, the others are not (so give it a scene of its own: the world
    loaded for the conversion)."""
    path = check_bag(bag)
    for event, _ in _checked_events(path, scene, topics, apply=True):
        yield event


def events_of(path: str | os.PathLike[str], scene: SceneGraph,
              topics: TopicMap | str | os.PathLike[str] | None = None) -> Iterator[Event]:
    """The checked events of an events file or of a bag alike (a bag by its form,
    :func:`is_bag`; it needs ``topics``, a :class:`~kb_expect.io.topics.TopicMap` or its
    file). As :func:`kb_expect.io.events.read_events`: the caller applies each event before
    asking for the next. What ``kb-expect replay`` and ``batch replay`` read."""
    if is_bag(path):
        if topics is None:
            raise InputError("a bag needs a topic map (--topics MAP.yaml): which topic "
                             "carries what", field="--topics")
        topic_map = topics if isinstance(topics, TopicMap) else read_topic_map(topics)
        yield from bag_events(path, scene, topic_map)
        return
    if topics is not None:
        raise InputError(f"a topic map is for a bag; {os.fspath(path)!r} is an events file",
                         field="--topics")
    with Path(os.fspath(path)).open("rb") as lines:
        yield from read_events(lines, scene, file=os.fspath(path))

