"""The fast path of :mod:`kb_expect.io.wire` against ``rosbags``, the reference, in both
formats it reads: ROS 2's CDR and ROS 1's serialization (each test that applies to both is
parametrized by :class:`Format`, or by the bag storage ``sqlite3``, ``mcap`` or ``ros1``).

For every (type, role) pair of :data:`~kb_expect.io.wire.FAST_TYPES`, a message read straight
from its bytes (:func:`~kb_expect.io.wire.raw_extractor`, with ``ros1`` for ROS 1) must give
the items that ``rosbags``' deserialization (``deserialize_cdr`` or ``deserialize_ros1``)
taken apart by :func:`kb_expect.io.bag._extractor` gives, bit for bit (NaN, infinities and
-0.0 included), and the same sequence number:

* for messages generated with ``hypothesis`` (strings empty, unicode and long; any floats;
  sequences of 0 to 4 elements; stamps unset, negative or any; in ROS 1, any header
  ``seq``), header stamps or receive times, static transforms or not, detections with
  poses or only seen;
* for cut, lengthened and changed bytes of fixed messages: both refuse, or both read the
  same items (in ROS 1, any byte appended is refused);
* for big-endian CDR, which goes to the ``rosbags`` fallback (ROS 1 has no other byte
  order: its fast reader never falls back).

:func:`~kb_expect.io.wire.standard_definition` (RIHS01 hashes, or ROS 1 MD5 sums) tells the
standard definitions from a ROS 1 hypothesis and from a missing type; and real bags
(sqlite3, MCAP and ROS 1) convert to the same events with the fast path on and off, the fast
path chosen for every pair of the map (for a ROS 1 bag, as ROS 1) and not for a bag whose
``vision_msgs`` hypothesis is the ROS 1 one, and a corrupt message read by it is refused
naming its topic and index.
"""

from __future__ import annotations

import json
import math
import random
import struct
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rosbags", reason="the bag input needs the bags extra (rosbags)")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from kb_expect.errors import BagError  # noqa: E402
from kb_expect.io import wire  # noqa: E402
from kb_expect.io.bag import (  # noqa: E402
    _STATIC,
    _TF_MSG,
    VISION_MSGS,
    _extractor,
    bag_typestore,
    convert,
)
from kb_expect.io.topics import Topic, parse_topic_map  # noqa: E402
from kb_expect.io.wire import FAST_TYPES, WireError, raw_extractor, standard_definition  # noqa: E402
from kb_expect.io.world import load_world  # noqa: E402

from .scenario import TOPICS, records  # noqa: E402
from .writing import SEC, T0, Messages, Record, bag_path, write_bag, write_raw_bag  # noqa: E402

WORLD = Path(__file__).parent / "home.yaml"
TF, DET = "tf2_msgs/msg/TFMessage", "vision_msgs/msg/Detection3DArray"
POSE, POSES, PATH = ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/PoseArray",
                     "nav_msgs/msg/Path")
BOOL, STRING = "std_msgs/msg/Bool", "std_msgs/msg/String"
HYPOTHESIS = "vision_msgs/msg/ObjectHypothesisWithPose"
ROS1_HYPOTHESIS = "string id\nfloat64 score\ngeometry_msgs/PoseWithCovariance pose\n"
IDS = {"cup": "cup_1", "door_7": "front_door", "table": "table_1"}
PAIRS = sorted((t, r) for t, roles in FAST_TYPES.items() for r in roles)

Items = list[tuple[Any, ...]]
Outcome = tuple[Any, ...]


# -- the two formats, the two readers, and what they give ------------------------------


class Format:
    """One serialization the fast path reads: ROS 2's CDR, or ROS 1's (``ros1``), with the
    type store of :func:`bag_typestore` that builds, serializes and deserializes its
    messages (a ROS 1 ``std_msgs/msg/Header`` has a ``seq``, a ROS 2 one none)."""

    def __init__(self, ros1: bool) -> None:
        self.ros1 = ros1
        self.name = "ros1" if ros1 else "cdr"
        self.store = bag_typestore(ros1)
        self.T = self.store.types
        header_fields = [name for name, _ in self.store.fielddefs["std_msgs/msg/Header"][1]]
        assert header_fields == (["seq", "stamp", "frame_id"] if ros1 else
                                 ["stamp", "frame_id"])

    def __repr__(self) -> str:
        return self.name

    def serialize(self, msg: Any, typename: str) -> memoryview:
        if self.ros1:
            return self.store.serialize_ros1(msg, typename)
        return self.store.serialize_cdr(msg, typename)

    def deserialize(self, raw: bytes | memoryview, typename: str) -> Any:
        if self.ros1:
            return self.store.deserialize_ros1(raw, typename)
        return self.store.deserialize_cdr(raw, typename)


CDR, ROS1 = Format(ros1=False), Format(ros1=True)
FORMATS = [CDR, ROS1]


def topic_for(typename: str, role: str, *, static: bool = False, poses: bool = True
              ) -> Topic:
    """A topic of the map of ``typename`` in ``role``, as :func:`parse_topic_map` makes it."""
    entry: dict[str, Any] = {
        "tf": {"entities": {"cup_1": "cup_1_frame"}, "static": static},
        "detections": {"ids": IDS, "poses": poses},
        "pose": {"agent": "robot"},
        "poses": {"agents": ["person_1", "person_2"]},
        "path": {"agent": "robot"},
        "ends_navigation": {"ends_navigation": "robot"},
        "state": {"state": {"entity": "front_door", "key": "locked"}},
        "context": {"context": "phase"},
    }[role]
    topic = parse_topic_map({"topics": {"/x": {"type": typename, **entry}}}).topics["/x"]
    assert (topic.type, topic.role, topic.static, topic.poses) == (typename, role, static,
                                                                    poses)
    return topic


def variants(typename: str, role: str) -> list[Topic]:
    """The topics a pair is read as: a TF topic static or not, detections with poses or
    only seen."""
    if role == "tf":
        return [topic_for(typename, role, static=s) for s in (False, True)]
    if role == "detections":
        return [topic_for(typename, role, poses=p) for p in (True, False)]
    return [topic_for(typename, role)]


def through_rosbags(f: Format, topic: Topic, use_header: bool,
                    append: Callable[[tuple[Any, ...]], None]) -> wire.RawExtractor:
    """The reference: ``rosbags`` deserializes (``f``'s format), :func:`_extractor` takes
    the message apart."""
    extract = _extractor(topic, use_header, append)
    typename = topic.type

    def read(raw: bytes, receive: int, ti: int, index: int, seq: int) -> int:
        return extract(f.deserialize(raw, typename), receive, ti, index, seq)
    return read


def canon(items: Items) -> list[tuple[tuple[str, Any], ...]]:
    """``items`` comparable bit for bit: a float as its 8 bytes (NaN equals itself, -0.0 is
    not 0.0), every value with its type (``True`` is not ``1``)."""
    return [tuple(("float", struct.pack("<d", v)) if type(v) is float else (type(v).__name__, v)
                  for v in item) for item in items]


def reference(f: Format, topic: Topic, use_header: bool, raw: bytes | memoryview,
              args: tuple[int, int, int, int]) -> Outcome:
    """What the ``rosbags`` path gives: ``("read", seq, items)`` or ``("refused",)``."""
    items: Items = []
    try:
        seq = through_rosbags(f, topic, use_header, items.append)(raw, *args)
    except Exception:  # noqa: BLE001 - any refusal: the bag reader wraps it
        return ("refused",)
    return ("read", seq, canon(items))


def fast(f: Format, topic: Topic, use_header: bool, raw: bytes | memoryview,
         args: tuple[int, int, int, int], fallbacks: list[bytes] | None = None) -> Outcome:
    """What the fast reader gives: for CDR, as the bag reader makes it, with the
    ``rosbags`` path as its fallback (each message it hands to it goes into ``fallbacks``);
    for ROS 1 with ``ros1`` and no fallback at all (ROS 1 has no encapsulation to tell
    another form by: the bag reader's fallback is never called for it)."""
    items: Items = []
    rosbags_path = through_rosbags(f, topic, use_header, items.append)

    def fallback(raw: bytes, receive: int, ti: int, index: int, seq: int) -> int:
        if fallbacks is not None:
            fallbacks.append(bytes(raw))
        return rosbags_path(raw, receive, ti, index, seq)

    read = raw_extractor(topic, use_header, items.append,
                         fallback=None if f.ros1 else fallback, static_time=_STATIC,
                         ros1=f.ros1)
    try:
        seq = read(raw, *args)
    except Exception:  # noqa: BLE001 - any refusal: the bag reader wraps it
        return ("refused",)
    return ("read", seq, canon(items))


# -- generated messages ----------------------------------------------------------------

CHARS = st.characters(exclude_categories=("Cs",))  # what UTF-8 encodes
TEXTS = st.one_of(
    st.just(""),
    st.sampled_from(["map", "camera", "odom", "cup", "door_7", "table", "x", "é", "カメラ",
                     "\x00", "a\x00b", "🤖"]),
    st.text(CHARS, max_size=12),
    st.builds(lambda c, n: c * n, st.text(CHARS, min_size=1, max_size=3),
              st.integers(100, 1500)),  # long ones, cheaply
)
FLOATS = st.one_of(
    st.sampled_from([math.nan, -math.nan, math.inf, -math.inf, -0.0, 0.0, 1.0, 1e308, -1e308,
                     5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308]),
    st.floats(),
)
STAMPS = st.one_of(
    st.just((0, 0)),  # unset: the receive time
    st.just((-1, SEC)),  # zero by another way: unset too
    st.tuples(st.integers(-2**31, -1), st.integers(0, 2**32 - 1)),
    st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1)),
)
SEQS = st.one_of(st.sampled_from([0, 1, 2**31, 2**32 - 1]), st.integers(0, 2**32 - 1))
"""A ROS 1 header's ``seq`` (a ``uint32``, read by neither path into an item)."""
SCORES = st.one_of(st.sampled_from([0.5, 0.9, 0.0, -0.0, 1.0, math.nan]), FLOATS)


def header(f: Format, stamp: tuple[int, int], frame: str, seq: int = 0) -> Any:
    """A ``std_msgs/msg/Header`` of ``f``'s store (``seq`` only in ROS 1's)."""
    time = f.T["builtin_interfaces/msg/Time"](sec=stamp[0], nanosec=stamp[1])
    if f.ros1:
        return f.T["std_msgs/msg/Header"](seq=seq, stamp=time, frame_id=frame)
    return f.T["std_msgs/msg/Header"](stamp=time, frame_id=frame)


def pose(f: Format, v: list[float]) -> Any:
    return f.T["geometry_msgs/msg/Pose"](
        position=f.T["geometry_msgs/msg/Point"](x=v[0], y=v[1], z=v[2]),
        orientation=f.T["geometry_msgs/msg/Quaternion"](x=v[3], y=v[4], z=v[5], w=v[6]))


def transform(f: Format, h: Any, child: str, v: list[float]) -> Any:
    tf = f.T["geometry_msgs/msg/Transform"](
        translation=f.T["geometry_msgs/msg/Vector3"](x=v[0], y=v[1], z=v[2]),
        rotation=f.T["geometry_msgs/msg/Quaternion"](x=v[3], y=v[4], z=v[5], w=v[6]))
    return f.T["geometry_msgs/msg/TransformStamped"](header=h, child_frame_id=child,
                                                     transform=tf)


def hypothesis_(f: Format, class_id: str, score: float, v: list[float], cov: float) -> Any:
    return f.T[HYPOTHESIS](
        hypothesis=f.T["vision_msgs/msg/ObjectHypothesis"](class_id=class_id, score=score),
        pose=f.T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(f, v),
                                                         covariance=np.full(36, cov)))


def detection(f: Format, h: Any, results: list[Any], center: list[float], size: list[float],
              det_id: str) -> Any:
    box = f.T["vision_msgs/msg/BoundingBox3D"](
        center=pose(f, center), size=f.T["geometry_msgs/msg/Vector3"](x=size[0], y=size[1],
                                                                     z=size[2]))
    return f.T["vision_msgs/msg/Detection3D"](header=h, results=results, bbox=box, id=det_id)


def message_strategies(f: Format) -> dict[str, st.SearchStrategy[Any]]:
    """The generated messages of every fast type, built with ``f``'s store (in ROS 1, each
    header with any ``seq``)."""
    T = f.T
    headers = st.builds(partial(header, f), STAMPS, TEXTS, SEQS if f.ros1 else st.just(0))
    seven = st.lists(FLOATS, min_size=7, max_size=7)
    hypotheses = st.builds(partial(hypothesis_, f),
                           st.one_of(st.sampled_from(sorted(IDS)), TEXTS), SCORES, seven,
                           FLOATS)
    detections = st.builds(partial(detection, f), headers, st.lists(hypotheses, max_size=3),
                           seven, st.lists(FLOATS, min_size=3, max_size=3),
                           st.one_of(st.just(""), st.sampled_from(sorted(IDS) + ["t1"]),
                                     TEXTS))
    return {
        TF: st.builds(lambda ts: T[TF](transforms=ts),
                      st.lists(st.builds(partial(transform, f), headers, TEXTS, seven),
                               max_size=4)),
        DET: st.builds(lambda h, ds: T[DET](header=h, detections=ds), headers,
                       st.lists(detections, max_size=4)),
        POSE: st.builds(lambda h, v: T[POSE](header=h, pose=pose(f, v)), headers, seven),
        POSES: st.builds(lambda h, vs: T[POSES](header=h, poses=[pose(f, v) for v in vs]),
                         headers, st.lists(seven, max_size=4)),
        PATH: st.builds(lambda h, ps: T[PATH](header=h, poses=ps), headers,
                        st.lists(st.builds(lambda h, v: T[POSE](header=h, pose=pose(f, v)),
                                           headers, seven), max_size=4)),
        BOOL: st.builds(lambda b: T[BOOL](data=b), st.booleans()),
        STRING: st.builds(lambda s: T[STRING](data=s), TEXTS),
    }


MESSAGES = {f.name: message_strategies(f) for f in FORMATS}
ARGS = st.tuples(st.integers(0, 2**63 - 1), st.integers(0, 40), st.integers(0, 10**6),
                 st.integers(0, 10**6))  # receive ns, topic number, index, sequence


@pytest.mark.parametrize("f", FORMATS, ids=str)
def test_every_fast_type_has_generated_messages(f: Format) -> None:
    """The generated messages cover every type of FAST_TYPES (a type added there and not
    here fails)."""
    assert set(MESSAGES[f.name]) == set(FAST_TYPES)
    assert {r for _, r in PAIRS} >= {"tf", "detections", "pose", "poses", "path",
                                     "ends_navigation", "state", "context"}


@pytest.mark.parametrize("f", FORMATS, ids=str)
@pytest.mark.parametrize(("typename", "role"), PAIRS)
@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_the_fast_reader_gives_the_items_rosbags_gives(f: Format, typename: str, role: str,
                                                       data: st.DataObject) -> None:
    """A generated message: the same items and next sequence number as rosbags, with
    header stamps and receive times, static or not, with poses or only seen; read from a
    memoryview (as serialize_cdr and serialize_ros1 give it) and from bytes; the fallback
    never used."""
    msg = data.draw(MESSAGES[f.name][typename], label="message")
    args = data.draw(ARGS, label="receive, ti, index, seq")
    raw = f.serialize(msg, typename)
    for topic in variants(typename, role):
        for use_header in (True, False):
            want = reference(f, topic, use_header, raw, args)
            assert want[0] == "read"
            for given_raw in (raw, bytes(raw)):
                fallbacks: list[bytes] = []
                assert fast(f, topic, use_header, given_raw, args, fallbacks) == want, \
                    (topic, use_header)
                assert fallbacks == []


# -- refusals: cut, lengthened and changed bytes ---------------------------------------


def representatives(f: Format, typename: str) -> list[Any]:
    """A few fixed messages of ``typename`` in ``f``'s store (floats from a fixed seed):
    one with empty sequences and strings, and fuller ones (in ROS 1, headers' ``seq`` of
    0, a few and all ones)."""
    rng = random.Random(20240611)
    T = f.T

    def seven() -> list[float]:
        return [rng.uniform(-10.0, 10.0) for _ in range(7)]

    def h(stamp: tuple[int, int], frame: str, seq: int = 0) -> Any:
        return header(f, stamp, frame, seq)

    def tr(hd: Any, child: str, v: list[float]) -> Any:
        return transform(f, hd, child, v)

    def hyp(class_id: str, score: float, v: list[float], cov: float) -> Any:
        return hypothesis_(f, class_id, score, v, cov)

    def det(hd: Any, results: list[Any], center: list[float], size: list[float],
            det_id: str) -> Any:
        return detection(f, hd, results, center, size, det_id)

    stamp = (1_700_000_000, 250_000_000)
    top = 2**32 - 1
    if typename == TF:
        return [T[TF](transforms=[]),
                T[TF](transforms=[tr(h(stamp, "odom", 7), "base_link", seven()),
                                  tr(h((0, 0), ""), "cup_1_frame", seven()),
                                  tr(h((-3, 7), "carte", top), "tasse", seven())])]
    if typename == DET:
        full = [
            det(h(stamp, "camera", 3),
                [hyp("cup", 0.9, seven(), 0.01), hyp("table", 0.9, seven(), 0.02)], seven(),
                [0.1, 0.1, 0.1], ""),
            det(h((0, 0), ""), [], seven(), [0.2, 0.3, 0.4], "door_7"),
            det(h(stamp, "kamera", top), [hyp("x", 0.4, seven(), 0.0)], seven(),
                [1.0, 1.0, 1.0], "t1"),
        ]
        return [T[DET](header=h((0, 0), ""), detections=[]),
                T[DET](header=h(stamp, "camera", 12), detections=full)]
    if typename == POSE:
        return [T[POSE](header=h((0, 0), ""), pose=pose(f, seven())),
                T[POSE](header=h(stamp, "odom", top), pose=pose(f, seven()))]
    if typename == POSES:
        return [T[POSES](header=h(stamp, "map", 5), poses=[]),
                T[POSES](header=h(stamp, "map", 6), poses=[pose(f, seven()),
                                                           pose(f, seven())])]
    if typename == PATH:
        return [T[PATH](header=h(stamp, "map"), poses=[]),
                T[PATH](header=h(stamp, "map", 9),
                        poses=[T[POSE](header=h(stamp, fr, s), pose=pose(f, seven()))
                               for fr, s in (("map", 1), ("", 0), ("odom", top))])]
    if typename == BOOL:
        return [T[BOOL](data=False), T[BOOL](data=True)]
    assert typename == STRING
    return [T[STRING](data=""), T[STRING](data="evening"), T[STRING](data="soirée 夜")]


def changed_bytes(raw: bytes) -> Iterator[tuple[str, bytes]]:
    """Every cut of ``raw``, 1 to 8 bytes appended, every byte set to 0xFF and to 0x00."""
    for k in range(len(raw)):
        yield f"cut to {k} bytes", raw[:k]
    for n in range(1, 9):
        yield f"{n} bytes appended", raw + bytes(range(1, n + 1))
    for value in (0xFF, 0x00):
        for k in range(len(raw)):
            if raw[k] != value:
                yield f"byte {k} set to {value:#04x}", raw[:k] + bytes([value]) + raw[k + 1:]


@pytest.mark.parametrize("f", FORMATS, ids=str)
@pytest.mark.parametrize("typename", sorted(FAST_TYPES))
def test_cut_and_changed_bytes_are_refused_alike(f: Format, typename: str) -> None:
    """Each cut, lengthened or changed form of a few fixed messages: both readers refuse
    it, or both read the same items (in CDR, a changed encapsulation header goes to
    rosbags; in ROS 1, which has no padding, both refuse every byte appended)."""
    role = sorted(FAST_TYPES[typename])[0]
    args = (T0 + 5, 2, 3, 11)
    differ: list[str] = []
    refusals = reads = 0
    for n, msg in enumerate(representatives(f, typename)):
        raw = bytes(f.serialize(msg, typename))
        for topic in variants(typename, role):
            for what, changed in changed_bytes(raw):
                want = reference(f, topic, True, changed, args)
                got = fast(f, topic, True, changed, args)
                if got != want or (f.ros1 and "appended" in what and want[0] != "refused"):
                    differ.append(f"message {n} ({len(raw)} bytes), {what}: fast "
                                  f"{got[0]}, rosbags {want[0]}")
                refusals += want[0] == "refused"
                reads += want[0] == "read"
    assert not differ, "\n".join(differ[:20])
    assert refusals > 0 and reads > 0  # both outcomes were compared


# -- big-endian CDR --------------------------------------------------------------------


@pytest.mark.parametrize(("typename", "role"), PAIRS)
def test_big_endian_messages_go_to_rosbags(typename: str, role: str) -> None:
    """A big-endian message (encapsulation 00 00): the fast reader hands it to its
    fallback and gives rosbags' items; without a fallback it refuses it. (CDR only: ROS 1
    is little-endian, with no header to tell another order.)"""
    args = (T0, 1, 2, 3)
    for msg in representatives(CDR, typename):
        raw = bytes(CDR.store.serialize_cdr(msg, typename, little_endian=False))
        assert raw[:2] == b"\x00\x00"
        little = bytes(CDR.serialize(msg, typename))
        for topic in variants(typename, role):
            for use_header in (True, False):
                want = reference(CDR, topic, use_header, raw, args)
                assert want[0] == "read"
                assert want == reference(CDR, topic, use_header, little, args)
                fallbacks: list[bytes] = []
                assert fast(CDR, topic, use_header, raw, args, fallbacks) == want
                assert fallbacks == [raw]
                read = raw_extractor(topic, use_header, [].append, fallback=None,
                                     static_time=_STATIC)
                with pytest.raises(WireError, match="not little-endian CDR"):
                    read(raw, *args)


# -- definitions -----------------------------------------------------------------------


def plain_store(ros1: bool) -> Any:
    """``rosbags``' own store, ROS 2 Humble or ROS 1 Noetic: without ``vision_msgs``."""
    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def ros1_hypothesis_store(ros1: bool = False) -> Any:
    """A store as :func:`bag_typestore` (``ros1``: ROS 1 Noetic's) makes it, but whose
    ``ObjectHypothesisWithPose`` is the ROS 1 form (``id``, ``score``, ``pose``): what a bag
    recorded with an older ``vision_msgs`` defines."""
    store = plain_store(ros1)
    types: dict[str, Any] = {}
    for name, text in {**(_TF_MSG if ros1 else {}), **VISION_MSGS,
                       HYPOTHESIS: ROS1_HYPOTHESIS}.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def digest(store: Any, typename: str, ros1: bool) -> str:
    """What :func:`standard_definition` compares: the RIHS01 hash, or ROS 1's MD5 sum."""
    return str(store.generate_msgdef(typename)[1] if ros1 else store.hash_rihs01(typename))


@pytest.mark.parametrize("f", FORMATS, ids=str)
@pytest.mark.parametrize("typename", sorted(FAST_TYPES))
def test_the_standard_definitions_are_standard(f: Format, typename: str) -> None:
    """Every fast type of bag_typestore(ros1) is standard against a fresh one."""
    assert standard_definition(bag_typestore(f.ros1), bag_typestore(f.ros1), typename,
                               ros1=f.ros1)


@pytest.mark.parametrize("f", FORMATS, ids=str)
def test_a_ros1_hypothesis_or_a_missing_type_is_not_standard(f: Format) -> None:
    """A Detection3DArray with the ROS 1 hypothesis is not the standard one (its hash or
    MD5 sum differs, not a failure to compute it), its other types still are; a type either
    store lacks is not."""
    ros1 = f.ros1
    reference_store = bag_typestore(ros1)
    old = ros1_hypothesis_store(ros1)
    fields = {n for n in old.types[HYPOTHESIS].__dataclass_fields__ if not n.startswith("__")}
    assert fields == {"id", "score", "pose"}
    for typename in (DET, "vision_msgs/msg/Detection3D", HYPOTHESIS):
        assert digest(old, typename, ros1) != digest(reference_store, typename, ros1)
        assert not standard_definition(old, reference_store, typename, ros1=ros1)
    for typename in (POSE, TF, "vision_msgs/msg/BoundingBox3D"):
        assert standard_definition(old, reference_store, typename, ros1=ros1)
    plain = plain_store(ros1)  # without vision_msgs
    assert DET not in plain.types
    assert not standard_definition(plain, reference_store, DET, ros1=ros1)
    assert not standard_definition(reference_store, plain, DET, ros1=ros1)
    assert standard_definition(plain, reference_store, POSE, ros1=ros1)
    assert not standard_definition(reference_store, reference_store, "foo_msgs/msg/Bar",
                                   ros1=ros1)


# -- real bags, end to end -------------------------------------------------------------

STORAGES = ["sqlite3", "mcap", "ros1"]
EXTRA_TOPICS: dict[str, Any] = {  # the pairs the home bag lacks: a Bool context, a String state
    "/lights_on": {"type": BOOL, "context": "lights_on"},
    "/door_mode": {"type": STRING, "state": {"entity": "front_door", "key": "mode"}},
}
ALL_TOPICS: dict[str, Any] = {**TOPICS, "topics": {**TOPICS["topics"], **EXTRA_TOPICS}}


def format_of(storage: str) -> Format:
    return ROS1 if storage == "ros1" else CDR


def all_records(ros1: bool = False) -> list[Record]:
    """The home bag's messages, and messages of the pairs it lacks (of ROS 1's store with
    ``ros1``)."""
    m = Messages(ros1)
    return [*records(ros1),
            Record("/lights_on", BOOL, T0 + 5 * SEC, m.bool(True)),
            Record("/door_mode", STRING, T0 + 6 * SEC, m.string("automatique")),
            Record("/lights_on", BOOL, T0 + 7 * SEC, m.bool(False))]


class Spy:
    """``wire.raw_extractor`` wrapped: the messages each topic's fast reader read, those it
    handed to its fallback, and whether it was made for ROS 1."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.read: Counter[str] = Counter()
        self.fallbacks: Counter[str] = Counter()
        self.made: list[str] = []
        self.ros1: dict[str, bool] = {}
        original = wire.raw_extractor

        def spy(topic: Topic, use_header: bool, append: Callable[[tuple[Any, ...]], None], *,
                fallback: wire.RawExtractor | None, static_time: int, **options: Any
                ) -> wire.RawExtractor:
            assert fallback is not None and static_time == _STATIC
            assert set(options) <= {"ros1"}
            name = topic.name
            self.made.append(name)
            self.ros1[name] = options.get("ros1", False)
            inner = fallback

            def counted_fallback(raw: bytes, *args: int) -> int:
                self.fallbacks[name] += 1
                return inner(raw, *args)

            read = original(topic, use_header, append, fallback=counted_fallback,
                            static_time=static_time, **options)

            def counted(raw: bytes, *args: int) -> int:
                self.read[name] += 1
                return read(raw, *args)
            return counted

        monkeypatch.setattr(wire, "raw_extractor", spy)


def lines(bag: Path, topics: dict[str, Any]) -> list[str]:
    """The events of ``bag`` as their JSON lines (-0.0 and 0.0 differ)."""
    return [json.dumps(e) for e in convert(bag, load_world(WORLD), parse_topic_map(topics))]


def both_ways(bag: Path, topics: dict[str, Any], monkeypatch: pytest.MonkeyPatch
              ) -> tuple[list[str], list[str], Spy]:
    """The events with the fast path on (and what it read), and with it off."""
    spy = Spy(monkeypatch)
    on = lines(bag, topics)
    with monkeypatch.context() as m:
        m.setattr(wire, "FAST_TYPES", {})
        off_spy = Spy(m)
        off = lines(bag, topics)
        assert off_spy.made == []  # off is off: FAST_TYPES is read at call time
    return on, off, spy


@pytest.mark.parametrize("storage", STORAGES)
def test_a_real_bag_converts_the_same_with_the_fast_path_on_and_off(
        tmp_path: Path, storage: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every FAST_TYPES pair in one bag: the same events either way, and with it on, the
    fast reader (made for ROS 1 exactly for the ROS 1 bag) read every message of those
    topics itself."""
    recs = all_records(storage == "ros1")
    bag = write_bag(bag_path(tmp_path, "home", storage), recs, storage)
    on, off, spy = both_ways(bag, ALL_TOPICS, monkeypatch)
    assert on == off and len(on) >= 8
    topics = parse_topic_map(ALL_TOPICS).topics
    fast_topics = {n for n, t in topics.items() if t.role in FAST_TYPES.get(t.type, ())}
    assert {(topics[n].type, topics[n].role) for n in fast_topics} == set(PAIRS)
    assert sorted(spy.made) == sorted(fast_topics)
    assert spy.ros1 == dict.fromkeys(fast_topics, storage == "ros1")
    assert spy.read == Counter(r.topic for r in recs if r.topic in fast_topics)
    assert spy.fallbacks == Counter()


def to_ros1_hypothesis(msg: Any, store: Any) -> Any:
    """A standard Detection3DArray as the ROS 1 hypothesis form of ``store`` (its
    hypotheses' class and score become ``id`` and ``score``)."""
    S = store.types
    dets = [S["vision_msgs/msg/Detection3D"](
        header=d.header, bbox=d.bbox, id=d.id,
        results=[S[HYPOTHESIS](id=r.hypothesis.class_id, score=r.hypothesis.score, pose=r.pose)
                 for r in d.results]) for d in msg.detections]
    return S[DET](header=msg.header, detections=dets)


@pytest.mark.parametrize("storage", STORAGES)
def test_a_bag_with_the_ros1_hypothesis_is_read_through_rosbags(
        tmp_path: Path, storage: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The home bag with its detections in the ROS 1 hypothesis form: the same events as
    the standard bag, fast path on or off; the fast reader chosen for every other topic,
    not for the detections."""
    f = format_of(storage)
    old = ros1_hypothesis_store(f.ros1)
    recs = all_records(f.ros1)
    rows = [(replace(r, msg=to_ros1_hypothesis(r.msg, old)), old, None) if r.type == DET
            else (r, f.store, None) for r in recs]
    bag = write_raw_bag(bag_path(tmp_path, "old_vision", storage), storage, rows)
    standard = lines(write_bag(bag_path(tmp_path, "home", storage), recs, storage),
                     ALL_TOPICS)
    on, off, spy = both_ways(bag, ALL_TOPICS, monkeypatch)
    assert on == off == standard
    assert any('"seen"' in line for line in on)  # the detections were read
    detections = {n for n, t in ALL_TOPICS["topics"].items() if t["type"] == DET}
    assert detections == {"/detections", "/seen"}
    assert not detections & set(spy.made) and not detections & set(spy.read)
    assert set(spy.made) == {"/tf", "/tf_static", "/robot_pose", "/people", "/plan",
                             "/nav_done", "/door_locked", "/phase", "/lights_on",
                             "/door_mode"}
    assert set(spy.ros1.values()) == {f.ros1}


@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize(("corruption", "change"), [
    ("cut short", lambda raw, ros1: raw[:-9]),
    # CDR allows 3 bytes of padding after a message, ROS 1 none
    ("bytes too many", lambda raw, ros1: raw + bytes(1 if ros1 else 4)),
    ("a frame that is not UTF-8", lambda raw, ros1: raw[:16] + b"\xff" + raw[17:]),
])
def test_a_corrupt_message_read_by_the_fast_path_is_refused(
        tmp_path: Path, storage: str, corruption: str, change: Callable[[bytes, bool], bytes],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The second /robot_pose message's bytes corrupted: a BagError naming the topic and
    the message index, read by the fast reader, with the same words as through rosbags
    up to what each says is wrong."""
    f = format_of(storage)
    m = Messages(f.ros1)
    recs = [Record("/robot_pose", POSE, T0 + i * SEC,
                   m.pose_stamped(T0 + i * SEC, "odom", (0.5 + i, 0.2, 0.0))) for i in range(3)]
    good = bytes(f.serialize(recs[1].msg, POSE))
    # the frame's length at 12 (after CDR's encapsulation or ROS 1's seq, and the stamp),
    # counting CDR's NUL; then its text at 16
    assert good[12:17] == (b"\x04" if f.ros1 else b"\x05") + b"\x00\x00\x00o"
    rows = [(r, f.store, change(good, f.ros1) if i == 1 else None)
            for i, r in enumerate(recs)]
    bag = write_raw_bag(bag_path(tmp_path, "bad_pose", storage), storage, rows)
    topics = parse_topic_map({"topics": {"/robot_pose": {"type": POSE, "agent": "robot"}}})
    prefix = f"{bag}: /robot_pose message 1: cannot be decoded as {POSE}: "

    def refusal() -> str:
        with pytest.raises(BagError) as info:
            list(convert(bag, load_world(WORLD), topics))
        assert info.value.topic == "/robot_pose" and info.value.index == 1
        return str(info.value)

    spy = Spy(monkeypatch)
    on = refusal()
    assert on.startswith(prefix), on
    assert spy.made == ["/robot_pose"] and spy.read["/robot_pose"] == 2
    assert spy.ros1 == {"/robot_pose": f.ros1}
    assert spy.fallbacks == Counter()
    with monkeypatch.context() as mp:
        mp.setattr(wire, "FAST_TYPES", {})
        off = refusal()
    assert off.startswith(prefix), off
