"""The quick path of :func:`kb_expect.io.events.event_from_dict` for plain perception frames
gives what the full check gives, and steps aside for everything it must not decide.

The service feeds thousands of frames ``{t, pose, seen}`` a second; ``event_from_dict`` takes
those made of exact dicts, lists, strings and numbers past the document walks (which cannot
refuse them). These tests draw frames at random, valid and broken, and compare the quick
path's result or error with the full check's (``_checked(_plain(...))``, the path every other
event takes), field by field.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kb_expect.base.limits import limits
from kb_expect.errors import InputError
from kb_expect.io.bundled import resolve_world
from kb_expect.io.events import Event, _checked, _plain, event_from_dict
from kb_expect.io.world import load_world
from kb_expect.scene.graph import SceneGraph

SCENE = load_world(resolve_world("breakfast"))
IDS = sorted(e.id for e in SCENE.entities() if e.id != "floor")
NUMBERS = st.one_of(st.floats(-20, 20), st.integers(-20, 20))
BROKEN_NUMBERS = st.one_of(st.just(float("nan")), st.just(float("inf")), st.just(1e12),
                           st.booleans(), st.text(max_size=3), st.none())


def full(event: dict[str, Any], scene: SceneGraph) -> Event | InputError:
    try:
        return _checked(_plain(event, ""), scene, None, limits())
    except InputError as exc:
        return exc


def quick(event: dict[str, Any], scene: SceneGraph) -> Event | InputError:
    try:
        return event_from_dict(event, scene)
    except InputError as exc:
        return exc


def same(a: Event | InputError, b: Event | InputError) -> None:
    if isinstance(a, InputError) or isinstance(b, InputError):
        assert isinstance(a, InputError) and isinstance(b, InputError), (a, b)
        assert str(a) == str(b)
        return
    assert a.t == b.t and a.seen == b.seen and a.context == b.context
    assert [id for id, _ in a.poses] == [id for id, _ in b.poses]
    for (_, p), (_, q) in zip(a.poses, b.poses, strict=True):
        assert np.array_equal(p.position, q.position)
        assert np.array_equal(p.orientation, q.orientation)
        assert not p.position.flags.writeable and not q.position.flags.writeable
    assert (a.add, a.remove, a.agents, a.state) == (b.add, b.remove, b.agents, b.state)


@st.composite
def frames(draw: st.DrawFn, broken: bool) -> dict[str, Any]:
    ids = draw(st.lists(st.sampled_from(IDS), max_size=4, unique=True))
    number = st.one_of(NUMBERS, BROKEN_NUMBERS) if broken else NUMBERS
    pose = {id: {"position": [draw(number), draw(number), draw(number)]} for id in ids}
    event: dict[str, Any] = {"t": draw(st.floats(0.0, 100.0) if not broken
                                       else st.one_of(st.floats(-5.0, 100.0), st.integers(),
                                                      st.text(max_size=2)))}
    if pose or draw(st.booleans()):
        event["pose"] = pose
    if draw(st.booleans()):
        event["seen"] = draw(st.lists(st.sampled_from([*IDS, "ghost_1", "floor"])
                                      if broken else st.sampled_from(IDS), max_size=3))
    if broken and draw(st.booleans()) and ids:
        event["pose"][ids[0]] = draw(st.sampled_from([{"position": [1, 2]}, [1, 2, 3],
                                                      {"position": [0, 0, 0], "x": 1}]))
    return event


@settings(max_examples=300, deadline=None)
@given(frames(broken=False))
def test_a_valid_frame_gives_what_the_full_check_gives(event: dict[str, Any]) -> None:
    same(quick(event, SCENE), full(event, SCENE))


@settings(max_examples=300, deadline=None)
@given(frames(broken=True))
def test_a_broken_frame_gets_the_full_checks_error(event: dict[str, Any]) -> None:
    same(quick(event, SCENE), full(event, SCENE))


@pytest.mark.parametrize("event", [
    {"t": 1.0, "pose": {"floor": {"position": [0.0, 0.0, 0.0]}}},
    {"t": 1.0, "pose": {"ghost_1": {"position": [0.0, 0.0, 0.0]}}},
    {"t": 1.0, "pose": {"fork_1": {"position": [0.0, 0.0, float("nan")]}}},
    {"t": 1.0, "pose": {"fork_1": {"position": (0.0, 0.0, 0.0)}}},
    {"t": True, "pose": {}},
])
def test_what_the_quick_path_must_not_decide_is_decided_by_the_full_check(
        event: dict[str, Any]) -> None:
    same(quick(event, SCENE), full(event, SCENE))


def test_the_quick_path_is_taken_for_a_plain_frame() -> None:
    from kb_expect.io.events import _plain_frame

    frame = {"t": 2.0, "pose": {"fork_1": {"position": [0.5, 0.3, 0.76]}}, "seen": ["fork_1"]}
    taken = _plain_frame(frame, SCENE, None, limits())
    assert taken is not None  # the tests above compare something real
    same(taken, full(frame, SCENE))
    assert _plain_frame({"t": 2.0, "pose": {"ghost_1": {"position": [0, 0, 0]}}}, SCENE, None,
                        limits()) is None
