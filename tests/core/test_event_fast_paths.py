"""The wider quick path of :func:`kb_expect.io.events.event_from_dict` (``_fast_event``:
``pose`` with orientations, ``agents``, ``state``, ``context``, ``seen``) gives what the full
check gives, value for value, and steps aside for everything it must not decide.

A bag's conversion (:mod:`kb_expect.io.bag`) makes one event a message: robots and people
(``agents``), door states (``state``), phases (``context``), detections with orientations.
``event_from_dict`` takes those made of exact dicts, lists, strings and numbers past the
document walks. These tests draw events at random, valid and broken, and compare what
``event_from_dict`` gives (result or error) with the full check's (``_checked(_plain(...))``
after ``check_document``, the path the quick path skips), field by field and bit by bit;
and they show that the quick path is taken for the valid ones, so the comparison compares
something.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kb_expect.base.checks import check_document
from kb_expect.base.limits import Limits, limits
from kb_expect.errors import InputError
from kb_expect.io.bundled import resolve_world
from kb_expect.io.events import (
    Event,
    _checked,
    _fast_event,
    _fast_quaternion,
    _plain,
    event_from_dict,
)
from kb_expect.io.world import load_world
from kb_expect.scene.graph import SceneGraph
from kb_expect.scene.transforms import IDENTITY_QUATERNION, check_quaternion

SCENE = load_world(resolve_world("patrol"))
ENTITIES = sorted(e.id for e in SCENE.entities() if e.id != "floor")
AGENTS = sorted(a.id for a in SCENE.agents())
NUMBERS = st.one_of(st.floats(-20, 20), st.integers(-20, 20))
BROKEN_NUMBERS = st.one_of(st.just(float("nan")), st.just(float("inf")), st.just(1e12),
                           st.booleans(), st.text(max_size=3), st.none())
UNIT = st.floats(-1.0, 1.0)
FACTS = st.one_of(st.none(), st.booleans(), st.text(alphabet="abc", max_size=3),
                  st.floats(-1e6, 1e6), st.integers(-10**6, 10**6))
BROKEN_FACTS = st.one_of(st.just(float("nan")), st.just(float("-inf")), st.just(10**400),
                         st.just("é"), st.just("a\ud800"), st.just([1, 2]),
                         st.just({"x": 1}), st.just((1,)), st.just(np.float64(1.0)))
IDS = st.sampled_from(["ghost_1", "floor", *ENTITIES, *AGENTS])


def full(event: dict[str, Any], scene: SceneGraph) -> Event | InputError:
    """The full check alone: the path every event took before the quick path."""
    try:
        check_document(event, "event", limits().depth)
        return _checked(_plain(event, ""), scene, None, limits())
    except InputError as exc:
        return exc


def quick(event: dict[str, Any], scene: SceneGraph) -> Event | InputError:
    try:
        return event_from_dict(event, scene)
    except InputError as exc:
        return exc


def bits(a: np.ndarray | None) -> Any:
    """An array's values as their exact bits (``-0.0`` differs from ``0.0``)."""
    return None if a is None else [float(x).hex() for x in a]


def same(a: Event | InputError, b: Event | InputError) -> None:
    if isinstance(a, InputError) or isinstance(b, InputError):
        assert isinstance(a, InputError) and isinstance(b, InputError), (a, b)
        assert str(a) == str(b)
        return
    assert a.t == b.t and a.seen == b.seen
    # a frame of positions alone has the shared empty context (``_plain_frame``)
    assert dict(a.context) == dict(b.context)
    assert [type(v) for v in a.context.values()] == [type(v) for v in b.context.values()]
    assert [id for id, _ in a.poses] == [id for id, _ in b.poses]
    for (_, p), (_, q) in zip(a.poses, b.poses, strict=True):
        assert bits(p.position) == bits(q.position)
        assert bits(p.orientation) == bits(q.orientation)
        assert (p.orientation is IDENTITY_QUATERNION) == (q.orientation is IDENTITY_QUATERNION)
        assert not p.position.flags.writeable and not p.orientation.flags.writeable
        assert not q.position.flags.writeable
    assert [id for id, _, _ in a.agents] == [id for id, _, _ in b.agents]
    for (_, pa, oa), (_, pb, ob) in zip(a.agents, b.agents, strict=True):
        assert bits(pa) == bits(pb) and bits(oa) == bits(ob)
        assert not pa.flags.writeable
    assert a.state == b.state
    assert [type(v) for _, facts in a.state for v in facts.values()] == \
        [type(v) for _, facts in b.state for v in facts.values()]
    assert (a.add, a.remove, a.navigation) == (b.add, b.remove, b.navigation)


@st.composite
def orientations(draw: st.DrawFn, broken: bool) -> Any:
    q = [draw(UNIT), draw(UNIT), draw(UNIT), draw(UNIT)]
    if draw(st.booleans()):
        q = [x * draw(st.sampled_from([1e-9, 1e-3, 3.0, 1e200])) for x in q]
    if draw(st.integers(0, 5)) == 0:
        q = draw(st.sampled_from([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -1.0],
                                  [0.0, 0.0, 0.0, 0.0], [1e-320, 0.0, 0.0, 0.0]]))
    if broken and draw(st.booleans()):
        q[draw(st.integers(0, 3))] = draw(st.one_of(BROKEN_NUMBERS, st.integers(-2, 2)))
        if draw(st.booleans()):
            return draw(st.sampled_from([q[:3], tuple(q), {"x": 1.0}]))
    return q


@st.composite
def events(draw: st.DrawFn, broken: bool) -> dict[str, Any]:
    number = st.one_of(NUMBERS, BROKEN_NUMBERS) if broken else NUMBERS
    facts = st.one_of(FACTS, BROKEN_FACTS) if broken else FACTS
    entity = IDS if broken else st.sampled_from(ENTITIES)
    agent = IDS if broken else st.sampled_from(AGENTS)
    event: dict[str, Any] = {"t": draw(st.floats(0.0, 100.0) if not broken
                                       else st.one_of(st.floats(-5.0, 100.0), st.integers(),
                                                      st.text(max_size=2)))}

    def place(key_name: str = "position") -> dict[str, Any]:
        spec: dict[str, Any] = {key_name: [draw(number), draw(number), draw(number)]}
        if draw(st.booleans()):
            spec["orientation"] = draw(orientations(broken))
        return spec

    if draw(st.booleans()):
        event["pose"] = {draw(entity): place() for _ in range(draw(st.integers(0, 2)))}
    if draw(st.booleans()):
        event["agents"] = {draw(agent): place() for _ in range(draw(st.integers(0, 2)))}
        if broken and event["agents"] and draw(st.booleans()):
            first = next(iter(event["agents"]))
            event["agents"][first] = draw(st.sampled_from([
                {"position": [0.0, 0.0, 0.0], "navigation": None},
                {"navigation": None}, {"pose": {"position": [0.0, 0.0, 0.0]}},
                {"position": [0.0, 0.0, 0.0], "speed": 1.0}, {}, [0.0, 0.0, 0.0]]))
    if draw(st.booleans()):
        event["state"] = {draw(entity): {draw(st.text(alphabet="ab", max_size=2)): draw(facts)
                                         for _ in range(draw(st.integers(0, 2)))}
                          for _ in range(draw(st.integers(0, 2)))}
    if draw(st.booleans()):
        event["context"] = {draw(st.sampled_from(["phase", "é", "a\ud800", ""])
                                 if broken else st.just("phase")): draw(facts)}
    if draw(st.booleans()):
        event["seen"] = draw(st.lists(IDS if broken else st.sampled_from(ENTITIES + AGENTS),
                                      max_size=3))
    if broken and draw(st.integers(0, 3)) == 0:
        key = draw(st.sampled_from(["pose", "agents", "state", "context", "seen"]))
        event[key] = draw(st.sampled_from([None, [], "x", 1.0, ()]))
    return event


@settings(max_examples=400, deadline=None)
@given(events(broken=False))
def test_a_valid_event_gives_what_the_full_check_gives(event: dict[str, Any]) -> None:
    expected = full(event, SCENE)
    same(quick(event, SCENE), expected)
    if isinstance(expected, Event):  # and the quick path decided it, unless it must not
        taken = _fast_event(event, SCENE, None, limits(), limits().coordinate)
        if taken is not None:
            same(taken, expected)


@settings(max_examples=600, deadline=None)
@given(events(broken=True))
def test_a_broken_event_gets_the_full_checks_error(event: dict[str, Any]) -> None:
    expected = full(event, SCENE)
    same(quick(event, SCENE), expected)
    taken = _fast_event(event, SCENE, None, limits(), limits().coordinate)
    if taken is not None:  # what the quick path accepts, the full check accepts
        same(taken, expected)


def test_the_quick_path_is_taken_for_what_a_bag_gives() -> None:
    """The events of a bag's messages (a robot, a person, a door, a phase, a detection
    with its orientation) are decided by the quick path, as the full check decides them."""
    made = [
        {"t": 1.0, "agents": {"robot": {"position": [0.5, 0.5, 0.0]}}},
        {"t": 1.0, "agents": {"robot": {"position": [0.5, 0.5, 0.0],
                                        "orientation": [0.0, 0.0, 0.0499, 0.9987]}}},
        {"t": 1.0, "agents": {"resident": {"position": [3, 2, 0]}}},
        {"t": 1.0, "state": {"front_door": {"open": True, "angle": 0.5, "label": "x"}}},
        {"t": 1.0, "context": {"phase": "night", "n": 3, "unset": None}},
        {"t": 1.0, "pose": {"tv_1": {"position": [1.0, 2.0, 0.5],
                                     "orientation": [0.0, 0.0, -0.0499, -0.9987]}},
         "seen": ["tv_1"]},
        {"t": 1.0, "pose": {"tv_1": {"position": [1.0, 2.0, 0.5],
                                     "orientation": [0.0, 0.0, 0.0, 2.0]}}},
    ]
    for event in made:
        taken = _fast_event(event, SCENE, None, limits(), limits().coordinate)
        assert taken is not None, event
        same(taken, full(event, SCENE))
    identity = _fast_event(made[-1], SCENE, None, limits(), limits().coordinate)
    assert identity is not None and identity.poses[0][1].orientation is IDENTITY_QUATERNION


@pytest.mark.parametrize("event", [
    {"t": 1.0, "agents": {"robot": {"position": [0.0, 0.0, 0.0], "navigation": None}}},
    {"t": 1.0, "agents": {"tv_1": {"position": [0.0, 0.0, 0.0]}}},
    {"t": 1.0, "agents": {"robot": {"position": [0.0, 0.0, float("nan")]}}},
    {"t": 1.0, "agents": {"robot": {"position": [0, 0, 0], "orientation": [0, 0, 0, 1]}}},
    {"t": 1.0, "agents": {"robot": {"position": [0.0, 0.0, 0.0],
                                    "orientation": [0.0, 0.0, 0.0, 0.0]}}},
    {"t": 1.0, "state": {"robot": {"open": True}}},
    {"t": 1.0, "state": {"floor": {"open": True}}},
    {"t": 1.0, "state": {"front_door": {"open": [True]}}},
    {"t": 1.0, "state": {"front_door": None}},
    {"t": 1.0, "context": {"phase": float("inf")}},
    {"t": 1.0, "context": {"phase": "a\udc80"}},
    {"t": 1.0, "context": None},
    {"t": 1.0, "pose": None},
    {"t": 1.0, "seen": ["ghost_1"]},
    {"t": 1.0, "seen": ("tv_1",)},
    {"t": -1.0, "context": {"phase": "day"}},
    {"t": 1, "context": {"phase": "day"}},
])
def test_what_the_quick_path_must_not_decide_is_decided_by_the_full_check(
        event: dict[str, Any]) -> None:
    assert _fast_event(event, SCENE, None, limits(), limits().coordinate) is None
    same(quick(event, SCENE), full(event, SCENE))


def test_an_event_as_deep_as_the_depth_limit_allows_is_left_to_the_full_check() -> None:
    event = {"t": 1.0, "context": {"phase": "day"}}
    assert _fast_event(event, SCENE, None, Limits(depth=3), limits().coordinate) is None
    assert event_from_dict(event, SCENE, bounds=Limits(depth=3)).context == {"phase": "day"}


def test_the_event_keeps_copies_not_the_callers_dicts() -> None:
    facts = {"open": True}
    context = {"phase": "day"}
    seen = ["tv_1"]
    event = event_from_dict({"t": 1.0, "state": {"front_door": facts}, "context": context,
                             "seen": seen}, SCENE)
    facts["open"], context["phase"] = False, "night"
    seen.append("robot")
    assert event.state == (("front_door", {"open": True}),)
    assert event.context == {"phase": "day"} and event.seen == ("tv_1",)


@settings(max_examples=500, deadline=None)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=4, max_size=4))
def test_an_orientation_is_normalised_to_the_bit_as_check_quaternion_does(q: list[float]
                                                                         ) -> None:
    try:
        expected = check_quaternion(q)
    except InputError:
        assert _fast_quaternion(q) is None
        return
    got = _fast_quaternion(q)
    assert got is not None
    assert bits(got) == bits(expected) and (got is IDENTITY_QUATERNION) == (
        expected is IDENTITY_QUATERNION)
    assert not got.flags.writeable and math.isclose(float(np.linalg.norm(got)), 1.0)


# -- plain perception frames on the breakfast table (the first quick path, _plain_frame) -------
BREAKFAST = load_world(resolve_world("breakfast"))
BREAKFAST_IDS = sorted(e.id for e in BREAKFAST.entities() if e.id != "floor")


@st.composite
def frames(draw: st.DrawFn, broken: bool) -> dict[str, Any]:
    """``{t, pose, seen}`` frames of positions alone, valid or broken."""
    ids = draw(st.lists(st.sampled_from(BREAKFAST_IDS), max_size=4, unique=True))
    number = st.one_of(NUMBERS, BROKEN_NUMBERS) if broken else NUMBERS
    pose = {id: {"position": [draw(number), draw(number), draw(number)]} for id in ids}
    event: dict[str, Any] = {"t": draw(st.floats(0.0, 100.0) if not broken
                                       else st.one_of(st.floats(-5.0, 100.0), st.integers(),
                                                      st.text(max_size=2)))}
    if pose or draw(st.booleans()):
        event["pose"] = pose
    if draw(st.booleans()):
        event["seen"] = draw(st.lists(st.sampled_from([*BREAKFAST_IDS, "ghost_1", "floor"])
                                      if broken else st.sampled_from(BREAKFAST_IDS), max_size=3))
    if broken and draw(st.booleans()) and ids:
        event["pose"][ids[0]] = draw(st.sampled_from([{"position": [1, 2]}, [1, 2, 3],
                                                      {"position": [0, 0, 0], "x": 1}]))
    return event


@settings(max_examples=300, deadline=None)
@given(frames(broken=False))
def test_a_valid_frame_gives_what_the_full_check_gives(event: dict[str, Any]) -> None:
    same(quick(event, BREAKFAST), full(event, BREAKFAST))


@settings(max_examples=300, deadline=None)
@given(frames(broken=True))
def test_a_broken_frame_gets_the_full_checks_error(event: dict[str, Any]) -> None:
    same(quick(event, BREAKFAST), full(event, BREAKFAST))


@pytest.mark.parametrize("event", [
    {"t": 1.0, "pose": {"floor": {"position": [0.0, 0.0, 0.0]}}},
    {"t": 1.0, "pose": {"ghost_1": {"position": [0.0, 0.0, 0.0]}}},
    {"t": 1.0, "pose": {"fork_1": {"position": [0.0, 0.0, float("nan")]}}},
    {"t": 1.0, "pose": {"fork_1": {"position": (0.0, 0.0, 0.0)}}},
    {"t": True, "pose": {}},
])
def test_what_a_frame_s_quick_path_must_not_decide_is_decided_by_the_full_check(
        event: dict[str, Any]) -> None:
    same(quick(event, BREAKFAST), full(event, BREAKFAST))


def test_the_quick_path_is_taken_for_a_plain_frame() -> None:
    from kb_expect.io.events import _plain_frame

    frame = {"t": 2.0, "pose": {"fork_1": {"position": [0.5, 0.3, 0.76]}}, "seen": ["fork_1"]}
    taken = _plain_frame(frame, BREAKFAST, None, limits())
    assert taken is not None  # the tests above compare something real
    same(taken, full(frame, BREAKFAST))
    assert _plain_frame({"t": 2.0, "pose": {"ghost_1": {"position": [0, 0, 0]}}}, BREAKFAST,
                        None, limits()) is None

