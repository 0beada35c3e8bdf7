"""The topic map's message types read straight from their bytes, for :mod:`kb_expect.io.bag`.

A bag stores each message serialized: a ROS 2 bag (sqlite3 or MCAP) in CDR, a ROS 1 bag in
ROS 1's own format. ``rosbags`` deserializes a message into nested message objects (a
``TransformStamped`` is six of them), which the bag reader then takes apart into one flat
tuple, its :data:`~kb_expect.io.bag.Item`. For the types a topic map reads
(:data:`FAST_TYPES`), this module goes from the bytes to that same tuple directly: a few
:class:`struct.Struct` reads a message and no objects in between, about 2.0-2.3 µs a
message against 6.8-7.5 µs for ``rosbags``' deserialization and the taking apart of its
objects (``bench/bags.py``'s 50,000 messages held in memory). With it, the whole
conversion of ``bench/bags.py``'s bag takes 1.02-1.09 times as long as ``rosbags`` reading
and deserializing the bag alone (20,000 messages) and 1.16-1.23 times (200,000), where it
took 1.3-2.0 times as long before.

It is the fast path, not a second authority: ``rosbags`` stays the reference.

* :func:`raw_extractor` makes a reader only for the pairs of :data:`FAST_TYPES`, and the
  bag reader uses it only when the bag's own definition of the type, nested types
  included, is the standard one (:func:`standard_definition`: the same RIHS01 hash, or for
  ROS 1 the same MD5 sum, as :func:`kb_expect.io.bag.bag_typestore`'s, the ROS 2 Humble or
  ROS 1 Noetic messages with :data:`kb_expect.io.bag.VISION_MSGS`). A bag recorded with
  another ``vision_msgs`` (a ROS 1 hypothesis with ``id`` and ``score``) or any changed
  type is read through ``rosbags``.
* A ROS 2 message that is not little-endian CDR (``00 01`` encapsulation) goes to
  ``rosbags`` (the ``fallback``).
* It refuses what ``rosbags`` refuses: a message cut short, a string whose length runs
  past the end (or, in CDR, lacks its terminating NUL), text that is not UTF-8, and bytes
  left over after the message (CDR: more than three, ``rosbags``' size check; ROS 1: any).
  Each is a :class:`WireError` or :class:`struct.error`, which the bag reader turns into
  a refusal naming the topic and the message index. ``tests/bags/test_wire.py`` checks
  that both readers give the same tuples for generated messages, and refuse the same cut
  and changed bytes.

The two formats, as far as these types need them:

* **CDR** (ROS 2, XCDR1): after the 4-byte encapsulation header, every value is aligned to
  its own size relative to the start of the payload (a ``float64`` to 8, a ``uint32``
  length or ``int32`` to 4); a string is its ``uint32`` length (NUL included), its bytes
  and the NUL; a sequence is its ``uint32`` count and then its elements.
* **ROS 1**: no header and no padding; a string is its ``uint32`` length and its bytes; a
  ``std_msgs/Header`` starts with a ``uint32 seq``.

>>> from kb_expect.io.bag import bag_typestore
>>> from kb_expect.io.topics import parse_topic_map
>>> store = bag_typestore()
>>> T = store.types
>>> msg = T["geometry_msgs/msg/PoseStamped"](
...     header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
...         sec=3, nanosec=5), frame_id="odom"),
...     pose=T["geometry_msgs/msg/Pose"](
...         position=T["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=0.0),
...         orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
>>> raw = store.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped")
>>> topic = parse_topic_map({"topics": {"/robot_pose": {
...     "type": "geometry_msgs/msg/PoseStamped", "agent": "robot"}}}).topics["/robot_pose"]
>>> items = []
>>> read = raw_extractor(topic, True, items.append, fallback=None, static_time=-1)
>>> read(raw, 0, 0, 0, 0), items
(1, [(3000000005, 0, 0, 0, 'pose', 'odom', 1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0)])
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from struct import Struct
from typing import Any

from kb_expect.errors import KbExpectError
from kb_expect.io.topics import Topic

__all__ = ["WireError", "RawExtractor", "raw_extractor", "standard_definition", "FAST_TYPES"]

RawExtractor = Callable[[bytes, int, int, int, int], int]
"""``(the message's bytes, CDR or ROS 1, receive ns, topic number, index, sequence)``:
appends the message's item(s) and returns the next sequence number, as
:data:`kb_expect.io.bag.Extractor` does for a deserialized message."""

FAST_TYPES: Mapping[str, frozenset[str]] = {
    "tf2_msgs/msg/TFMessage": frozenset({"tf"}),
    "vision_msgs/msg/Detection3DArray": frozenset({"detections"}),
    "geometry_msgs/msg/PoseStamped": frozenset({"pose"}),
    "geometry_msgs/msg/PoseArray": frozenset({"poses"}),
    "nav_msgs/msg/Path": frozenset({"path"}),
    "std_msgs/msg/Bool": frozenset({"ends_navigation", "state", "context"}),
    "std_msgs/msg/String": frozenset({"state", "context"}),
}
"""The (type, role) pairs read from the bytes; every other pair goes through ``rosbags``."""

_LITTLE = b"\x00\x01"  # the CDR little-endian encapsulation
_U32 = Struct("<I").unpack_from
_TIME = Struct("<iI").unpack_from  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_F64 = Struct("<d").unpack_from
_POSE = Struct("<7d").unpack_from  # Point + Quaternion, or Vector3 + Quaternion
_BOOL = Struct("?").unpack_from
_POSE_SIZE = 56
_COVARIANCE_SIZE = 36 * 8
_SIZE3 = 24  # a Vector3
_POSE_NONE = (None,) * 7


class WireError(KbExpectError, ValueError):
    """Bytes that are not a message of the type they are read as."""


def standard_definition(store: Any, reference: Any, typename: str, *, ros1: bool = False
                        ) -> bool:
    """Whether ``store`` (a ``rosbags`` type store, as a bag reader filled it from the
    bag) defines ``typename``, nested types included, as ``reference`` does: the same
    RIHS01 hash (the hash ROS 2 gives a type's full definition), or with ``ros1`` the same
    MD5 sum (ROS 1's). Any failure to tell is ``False`` (read through ``rosbags``)."""
    try:
        if ros1:
            return bool(store.generate_msgdef(typename)[1]
                        == reference.generate_msgdef(typename)[1])
        return bool(store.hash_rihs01(typename) == reference.hash_rihs01(typename))
    except Exception:  # noqa: BLE001 - a type either store lacks, or cannot hash
        return False


def _string(raw: bytes, pos: int) -> tuple[str, int]:
    """The CDR string whose length is at ``pos`` (aligned to 4 by the caller), and the
    position after it; refused as ``rosbags`` refuses it."""
    size = _U32(raw, pos)[0]
    end = pos + 4 + size
    if size < 1 or end > len(raw):
        raise WireError(f"invalid string length {size} at byte {pos}")
    if raw[end - 1] != 0:
        raise WireError(f"missing string terminator at byte {end - 1}")
    return str(raw[pos + 4:end - 1], "utf-8"), end  # bytes or a memoryview alike


def _string1(raw: bytes, pos: int) -> tuple[str, int]:
    """The ROS 1 string at ``pos`` (its length, then its bytes, no terminator)."""
    size = _U32(raw, pos)[0]
    end = pos + 4 + size
    if end > len(raw):
        raise WireError(f"invalid string length {size} at byte {pos}")
    return str(raw[pos + 4:end], "utf-8"), end


def _to4(pos: int) -> int:
    return pos + (-pos & 3)  # the payload starts at 4: aligned alike


def _to8(pos: int) -> int:
    return pos + ((4 - pos) & 7)  # 8, relative to the payload's start at 4


def _unaligned(pos: int) -> int:
    return pos  # ROS 1: no padding


def _header(raw: bytes, pos: int) -> tuple[int, int, str, int]:
    """A CDR ``std_msgs/Header`` at ``pos`` (aligned to 4): sec, nanosec, frame, the end."""
    sec, nanosec = _TIME(raw, pos)
    frame, pos = _string(raw, pos + 8)
    return sec, nanosec, frame, pos


def _header1(raw: bytes, pos: int) -> tuple[int, int, str, int]:
    """A ROS 1 ``std_msgs/Header`` (``uint32 seq`` first, then the stamp and frame)."""
    sec, nanosec = _TIME(raw, pos + 4)
    frame, pos = _string1(raw, pos + 12)
    return sec, nanosec, frame, pos


def _end(raw: bytes, pos: int) -> None:
    """``rosbags``' CDR size check: at most 3 bytes of padding after the message."""
    if pos + 3 < len(raw):
        raise WireError(f"{len(raw) - pos} bytes left after the message")


def _end1(raw: bytes, pos: int) -> None:
    """``rosbags``' ROS 1 size check: the message is all the bytes."""
    if pos != len(raw):
        raise WireError(f"the message ends at {pos} of {len(raw)} bytes")


def raw_extractor(topic: Topic, use_header: bool, append: Callable[[tuple[Any, ...]], None],
                  *, fallback: RawExtractor | None, static_time: int, ros1: bool = False
                  ) -> RawExtractor:
    """The reader of ``topic``'s messages from their bytes (see the module docstring):
    the items it appends are those :func:`kb_expect.io.bag._extractor` appends for the
    deserialized message. ``fallback`` reads a message that is not little-endian CDR
    (``None``: refuse it); ``static_time`` is the time of a static transform; ``ros1``:
    the bytes are ROS 1's serialization (no encapsulation header, no padding, a header's
    ``seq``, strings without their NUL). Only for a (type, role) pair of
    :data:`FAST_TYPES` (else ``KeyError``)."""
    role = topic.role
    if role not in FAST_TYPES[topic.type]:
        raise KeyError(f"{topic.type} as {role} is read through rosbags")

    if ros1:
        first, to4, to8, header, string, end = 0, _unaligned, _unaligned, _header1, \
            _string1, _end1
    else:
        first, to4, to8, header, string, end = 4, _to4, _to8, _header, _string, _end
    cdr = not ros1

    def sequence(raw: bytes, pos: int) -> tuple[int, int]:
        """A sequence's count at ``pos`` (aligned), and where its elements start."""
        pos = to4(pos)
        return _U32(raw, pos)[0], pos + 4

    def other(raw: bytes, receive: int, ti: int, index: int, seq: int) -> int:
        if fallback is None:
            raise WireError("not little-endian CDR")
        return fallback(raw, receive, ti, index, seq)

    def stamp(sec: int, nanosec: int, receive: int) -> int:
        if use_header:
            ns = sec * 1_000_000_000 + nanosec
            if ns:
                return ns
        return receive

    kind = topic.type
    if kind == "tf2_msgs/msg/TFMessage":
        static = topic.static

        def tf(raw: bytes, receive: int, ti: int, index: int, seq: int) -> int:
            if cdr and raw[:2] != _LITTLE:
                return other(raw, receive, ti, index, seq)
            count, pos = sequence(raw, first)
            for _ in range(count):
                sec, nanosec, frame, pos = header(raw, to4(pos))
                child, pos = string(raw, to4(pos))
                pos = to8(pos)
                append((static_time if static else stamp(sec, nanosec, receive), seq, ti,
                        index, role, child, frame, *_POSE(raw, pos)))
                pos += _POSE_SIZE
                seq += 1
            end(raw, pos)
            return seq
        return tf
    if kind == "vision_msgs/msg/Detection3DArray":
        ids, poses = topic.entities, topic.poses

        def detections(raw: bytes, receive: int, ti: int, index: int, seq: int) -> int:
            if cdr and raw[:2] != _LITTLE:
                return other(raw, receive, ti, index, seq)
            sec, nanosec, frame, pos = header(raw, first)
            flat: list[Any] = [stamp(sec, nanosec, receive), seq, ti, index, role]
            count, pos = sequence(raw, pos)
            for _ in range(count):
                _, _, det_frame, pos = header(raw, to4(pos))
                results, pos = sequence(raw, pos)
                best_class: str | None = None
                best_score = 0.0
                best_pose: tuple[float, ...] = ()
                for _ in range(results):
                    class_id, pos = string(raw, to4(pos))
                    pos = to8(pos)
                    score = _F64(raw, pos)[0]
                    if best_class is None or score > best_score:
                        best_class, best_score = class_id, score
                        best_pose = _POSE(raw, pos + 8)
                    else:
                        _POSE(raw, pos + 8)  # cut short is refused, taken or not
                    pos += 8 + _POSE_SIZE + _COVARIANCE_SIZE
                    if pos > len(raw):
                        raise WireError(f"a covariance runs past the end, to byte {pos}")
                center = _POSE(raw, to8(pos))
                pos = to8(pos) + _POSE_SIZE + _SIZE3
                if pos > len(raw):
                    raise WireError(f"a bounding box runs past the end, to byte {pos}")
                det_id, pos = string(raw, to4(pos))
                entity = ids.get(det_id) if det_id else None
                if entity is None and best_class is not None:
                    entity = ids.get(best_class)
                if entity is not None:
                    flat.append(entity)
                    flat.append(det_frame or frame)
                    if poses:
                        flat.extend(best_pose if best_class is not None else center)
                    else:
                        flat.extend(_POSE_NONE)
            end(raw, pos)
            append(tuple(flat))
            return seq + 1
        return detections
    if kind == "geometry_msgs/msg/PoseStamped":
        def pose(raw: bytes, receive: int, ti: int, index: int, seq: int) -> int:
            if cdr and raw[:2] != _LITTLE:
                return other(raw, receive, ti, index, seq)
            sec, nanosec, frame, pos = header(raw, first)
            pos = to8(pos)
            values = _POSE(raw, pos)
            end(raw, pos + _POSE_SIZE)
            append((stamp(sec, nanosec, receive), seq, ti, index, role, frame, *values))
            return seq + 1
        return pose
    if kind in ("geometry_msgs/msg/PoseArray", "nav_msgs/msg/Path"):
        stamped = kind == "nav_msgs/msg/Path"  # a Path's poses are PoseStamped

        def pose_list(raw: bytes, receive: int, ti: int, index: int, seq: int) -> int:
            if cdr and raw[:2] != _LITTLE:
                return other(raw, receive, ti, index, seq)
            sec, nanosec, frame, pos = header(raw, first)
            count, pos = sequence(raw, pos)
            flat: list[Any] = [stamp(sec, nanosec, receive), seq, ti, index, role, frame]
            for _ in range(count):
                if stamped:
                    _, _, pose_frame, pos = header(raw, to4(pos))
                    flat.append(pose_frame)
                pos = to8(pos)
                flat.extend(_POSE(raw, pos))
                pos += _POSE_SIZE
            end(raw, pos)
            append(tuple(flat))
            return seq + 1
        return pose_list
    if kind == "std_msgs/msg/Bool":
        def boolean(raw: bytes, receive: int, ti: int, index: int, seq: int) -> int:
            if cdr and raw[:2] != _LITTLE:
                return other(raw, receive, ti, index, seq)
            value = _BOOL(raw, first)[0]
            end(raw, first + 1)
            append((receive, seq, ti, index, role, value))
            return seq + 1
        return boolean

    def text(raw: bytes, receive: int, ti: int, index: int, seq: int) -> int:
        if cdr and raw[:2] != _LITTLE:
            return other(raw, receive, ti, index, seq)
        value, pos = string(raw, first)
        end(raw, pos)
        append((receive, seq, ti, index, role, value))
        return seq + 1
    return text
