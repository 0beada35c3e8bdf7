"""The hot path's direct constructors make the same records as the dataclasses' own."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from kb_expect import LogicalExpectation
from kb_expect.io.events import Event, _frame_event
from kb_expect.scene.graph import Entity
from kb_expect.scene.shapes import Box
from kb_expect.scene.transforms import Pose
from kb_expect.tree.nodes import NormalityNode, _node, leaf_node


def _same(a: Any, b: Any) -> None:
    assert type(a) is type(b)
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert x is y or x == y, f.name


def test_frame_event_equals_the_named_tuple() -> None:
    poses = (("cup", Pose(np.array([1.0, 2.0, 3.0]))),)
    fast, slow = _frame_event(1.5, poses, ("cup",)), Event(1.5, poses=poses, seen=("cup",))
    assert type(fast) is Event
    assert fast._asdict() == slow._asdict()
    assert _frame_event(0.0, (), ()).context == {}


def test_pose_at_equals_the_dataclass() -> None:
    p = np.array([1.0, 2.0, 3.0])
    _same(Pose.at(p), Pose(p))


def test_observed_equals_the_dataclass() -> None:
    pose, anchor = Pose(np.zeros(3)), Pose(np.ones(3))
    e = Entity("cup", "Cup", pose, Box((0.1, 0.1, 0.1)), 0.2, 0.5, {"full": True}, 1.0,
               pose, pose, None)
    new = Pose(np.array([0.0, 0.0, 1.0]))
    _same(e.observed(new, 2.0, anchor, 1.5),
          Entity("cup", "Cup", new, e.shape, 0.2, 0.5, e.state, 2.0, pose, anchor, 1.5))


def test_seen_at_equals_replace_and_keeps_what_the_pose_gave() -> None:
    from dataclasses import replace

    pose, anchor = Pose(np.array([1.0, 0.0, 0.5])), Pose(np.ones(3))
    e = Entity("cup", "Cup", pose, Box((0.1, 0.1, 0.1)), 0.2, 0.5, {"full": True}, 1.0,
               pose, anchor, 0.5)
    box, offset = e.bounds(), e.offset_from_anchor()
    seen, slow = e.seen_at(3.0), replace(e, last_seen=3.0)
    for f in [f for f in fields(Entity) if f.init]:  # the derived ones are kept
        assert getattr(seen, f.name) is getattr(slow, f.name) or f.name == "last_seen", f.name
    assert seen.last_seen == 3.0 and type(seen) is Entity
    assert seen.bounds() is box and seen.offset_from_anchor() is offset  # not made again
    assert e.last_seen == 1.0  # the record seen is not changed


def test_node_and_leaf_node_equal_the_dataclass() -> None:
    e = LogicalExpectation("p:x", "x holds", holds=False, critical=0.5)
    v = e.validate(None, 0.0)
    args = ("x", "expectation", "p:x", 0.0, ("p",), (), None, (), (), e, v, 1, 0.0, None)
    _same(_node(*args), NormalityNode(*args))
    leaf = leaf_node(e, v)
    assert leaf.alarms == (leaf,) and leaf.violated == 1 and leaf.validation is v


def test_the_one_encoder_of_display_dumps_equals_json_dumps() -> None:
    import json

    import pytest

    from kb_expect.tree.display import dumps

    line = {"t": 2.5, "normality": None, "violations": ["geometry:in_region(tasse_é)", "x"],
            "alerts": [{"t": 1e-7, "normality": 0.1 + 0.2, "node": "a/b"}]}
    assert dumps(line) == json.dumps(line, ensure_ascii=False, allow_nan=False,
                                     separators=(", ", ": "))
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ValueError):
            json.dumps({"normality": bad}, allow_nan=False)
        with pytest.raises(ValueError):
            dumps({"normality": bad})


def test_bottom_equals_the_lower_z_of_the_bounds() -> None:
    from kb_expect.scene.shapes import Cylinder
    from kb_expect.scene.transforms import yaw_quaternion
    turned = np.array([0.3826834, 0.0, 0.0, 0.9238795])  # 45° about x
    for shape in (Box((0.2, 0.4, 0.6)), Cylinder(0.03, 0.1), None):
        for q in (None, yaw_quaternion(0.7), turned):
            pose = Pose(np.array([1.0, 2.0, 0.5])) if q is None else \
                Pose(np.array([1.0, 2.0, 0.5]), q)
            e = Entity("b", "Box", pose, shape, 1.0)
            assert e.bottom() == float(e.bounds()[0][2])
            fresh = Entity("b", "Box", pose, shape, 1.0)  # before its bounds are made
            assert fresh.bottom() == e.bottom()
