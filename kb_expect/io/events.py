"""The event stream (SPEC §3): JSON Lines of perception frames, checked, then applied.

An event comes as one JSON line (:func:`parse_event`, what ``kb-expect replay`` reads) or as
the same object already in Python (:func:`event_from_dict`, what
:meth:`kb_expect.runtime.session.Session.feed` takes): both go through one checker, so they
are refused for the same reasons, with an error naming the field. Each event is checked
completely against the scene *before* anything is applied, so a rejected one changes
nothing. Within a line, changes apply in this order: ``add``,
``remove``, ``pose``, ``agents`` (positions, then navigations), ``state``, ``context``,
``seen``. An entity given a pose
counts as seen. A line with only ``t`` changes nothing and asks for validation.

**Navigation** (SPEC §3). A robot's ``agents`` entry may carry ``navigation``: an object
``{"goal": ..., "path": [[x, y], ...]}`` when a navigation started or was replanned, or
``null`` when it ended. It is checked in full, each problem naming its field
(``agents.robot.navigation.path[2]``):

* only an agent whose type is a ``Robot`` navigates; any other is refused;
* ``goal`` is the id of a region of the scene, or a point ``[x, y]``;
* ``path`` is a list of 1 to ``path_points`` (10,000) points ``[x, y]`` of finite numbers
  within the ``coordinate`` limit, from the robot to the goal (one point: the robot is at
  the goal already);
* no other key, and both keys are required.

The entry may give ``navigation`` without ``position`` or ``pose`` (the robot reports a
new plan between position samples): its position is then unchanged. The navigation is
applied after the positions of the line (:meth:`~kb_expect.scene.graph.SceneGraph.
set_navigation`: a navigation toward the goal in progress is a replan and keeps its start
time; ``null`` while none is in progress changes nothing).

Examples
--------
>>> from kb_expect.scene.graph import SceneGraph
>>> scene = SceneGraph()
>>> ev = parse_event('{"t": 1.5, "context": {"phase": "night"}}', scene)
>>> apply_event(scene, ev); scene.context["phase"], scene.time
('night', 1.5)
>>> ev = event_from_dict({"t": 2.0, "context": {"phase": "day"}}, scene)
>>> apply_event(scene, ev); scene.context["phase"], scene.time
('day', 2.0)
>>> event_from_dict({"t": 1.0}, scene)
Traceback (most recent call last):
...
kb_expect.errors.InputError: t: must not decrease: 1 after 2
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any, BinaryIO, NamedTuple, TextIO

import numpy as np

from kb_expect.base.checks import (
    check_document,
    check_finite_tree,
    check_limit,
    reject_json_constant,
    shown,
    too_deep,
    unique_pairs,
)
from kb_expect.base.files import os_problem
from kb_expect.base.limits import Limits, change_hint, limits
from kb_expect.base.records import slot_setters
from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.errors import InputError
from kb_expect.io.world import parse_agent, parse_entity
from kb_expect.scene.graph import FLOOR_ID, Agent, Entity, Navigation, SceneGraph
from kb_expect.scene.transforms import (
    IDENTITY_QUATERNION,
    Array,
    Pose,
    check_quaternion,
    check_vector,
)

__all__ = ["Event", "parse_event", "event_from_dict", "apply_event", "read_events"]

_KEYS = {"t", "pose", "agents", "state", "context", "add", "remove", "seen"}
_FRAME_KEYS = {"t", "pose", "seen"}
_AGENT_KEYS = {"position", "orientation", "pose", "navigation"}
_NAVIGATION_KEYS = {"goal", "path"}


_NO_CONTEXT: Mapping[str, Any] = MappingProxyType({})


class Event(NamedTuple):
    """One checked line of the event stream (immutable; a named tuple, so the perception
    frames that are most of a stream are made at the cost of a tuple)."""

    t: float
    poses: tuple[tuple[str, Pose], ...] = ()
    agents: tuple[tuple[str, Array, Array | None], ...] = ()
    state: tuple[tuple[str, dict[str, Any]], ...] = ()
    context: Mapping[str, Any] = _NO_CONTEXT
    add: tuple[Entity | Agent, ...] = ()
    remove: tuple[str, ...] = ()
    seen: tuple[str, ...] = ()
    navigation: tuple[tuple[str, Navigation | None], ...] = ()
    """Each robot's navigation reported in the line: a :class:`~kb_expect.scene.graph.
    Navigation` planned at ``t`` (started, or replanned), or ``None`` (it ended)."""

    @property
    def only_time(self) -> bool:
        """True for a line with only ``t``: a request for validation."""
        return not (self.poses or self.agents or self.state or self.context or self.add
                    or self.remove or self.seen or self.navigation)


_DECODER = json.JSONDecoder(parse_constant=reject_json_constant, object_pairs_hook=unique_pairs)


def _fast_pose_frame(obj: dict[str, Any], t: float, scene: SceneGraph, bound: float
                     ) -> Event | None:
    """The common perception frame ``{t, pose, seen}`` of known movable entities, checked
    quickly (every coordinate within ``bound``); ``None`` sends anything else (or anything
    wrong) to the full check, which names the problem."""
    poses_in = obj.get("pose", {})
    seen = obj.get("seen", [])
    if type(poses_in) is not dict or type(seen) is not list:
        return None
    attrs = scene._attrs
    poses = []
    for id, p in poses_in.items():
        a = attrs.get(id)
        if a is None or a["kind"] != "entity" or id == FLOOR_ID or type(p) is not dict:
            return None
        pos = p.get("position")
        if len(p) != 1 or type(pos) is not list or len(pos) != 3:
            return None
        x, y, z = pos
        tx, ty, tz = type(x), type(y), type(z)
        if not ((tx is float or tx is int) and (ty is float or ty is int)
                and (tz is float or tz is int)
                and -bound <= x <= bound and -bound <= y <= bound and -bound <= z <= bound):
            return None  # a bool, a string, NaN or too far: the full check names it
        arr = np.array(pos, dtype=float)
        arr.setflags(write=False)  # read-only, as check_vector makes it
        poses.append((id, Pose.at(arr)))
    for id in seen:
        if type(id) is not str or id not in attrs:
            return None
    return _frame_event(t, tuple(poses), tuple(seen))


def _frame_event(t: float, poses: tuple[tuple[str, Pose], ...], seen: tuple[str, ...]
                 ) -> Event:
    """``Event(t, poses=poses, seen=seen)``, made without the named tuple's ``__new__``."""
    return _tuple_new(Event, (t, poses, (), (), _NO_CONTEXT, (), (), seen, ()))


_tuple_new = tuple.__new__


def _dict(value: Any, field: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InputError(f"must be an object, got {type(value).__name__}", field=field)
    return value


def _ids(value: Any, field: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError(f"must be a list of ids, got {shown(value)}", field=field)
    return value


def _finite_facts(facts: dict[str, Any], field: str) -> dict[str, Any]:
    return check_finite_tree(facts, field)  # type: ignore[no-any-return]


def parse_event(line: str, scene: SceneGraph, *, last_t: float | None = None,
                bounds: Limits | None = None) -> Event:
    """Parse and check one line against ``scene`` (nothing is applied).

    Raises :class:`~kb_expect.errors.InputError` naming the field: invalid JSON, NaN or
    infinite numbers, a key given twice, unknown keys, a decreasing ``t`` (below the scene's
    time or ``last_t``), an unknown id, a bad pose, a number beyond the limits of
    :mod:`kb_expect.base.limits`, nesting deeper than the ``depth`` limit (``bounds``: the
    limits to apply, default those in force). The checks of the values an event shares with
    a world file (an added entity, free facts, positions) are the world file's own.
    """
    try:
        raw = _DECODER.decode(line)
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON: {exc.msg} (column {exc.colno})") from None
    except RecursionError:
        raise InputError(f"invalid JSON: {too_deep(limits().depth)}") from None
    except ValueError as exc:  # NaN or Infinity, a key given twice
        raise InputError(f"invalid JSON: {exc}") from None
    return _checked(raw, scene, last_t, limits() if bounds is None else bounds)


def event_from_dict(event: Mapping[str, Any], scene: SceneGraph, *,
                    last_t: float | None = None, bounds: Limits | None = None) -> Event:
    """Check one event given as a Python mapping (the object of a SPEC §3 line) against
    ``scene``; nothing is applied.

    The mapping is checked exactly as :func:`parse_event` checks a line, after what the
    JSON reader guarantees of a line is checked here: it nests at most ``depth`` levels,
    its keys are strings, and its values are JSON data (mappings, lists, strings, numbers,
    booleans, ``None``). Tuples count as lists, and numpy arrays and numpy scalars as the
    lists and numbers they hold (``"position": cup2world[:3, 3]``). The event keeps a
    copy of what it needs, never a reference into ``event``. A NaN or infinite number,
    which no JSON line can hold, is refused by the check of its field, which names it.

    >>> from kb_expect.scene.graph import SceneGraph
    >>> event_from_dict({"t": 1.0, "context": {"phase": ("a", "b")}}, SceneGraph()).context
    {'phase': ['a', 'b']}
    >>> event_from_dict({"t": float("nan")}, SceneGraph())
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: t: must be a finite number, got nan
    >>> event_from_dict({"t": 1.0, "context": {"at": object()}}, SceneGraph())
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: context.at: must be JSON data (a mapping, a list, a string, \
a number, a boolean or None), got object
    """
    if bounds is None:
        bounds = limits()
    return _from_dict(event, scene, last_t, bounds, bounds.coordinate)


def _from_dict(event: Mapping[str, Any], scene: SceneGraph, last_t: float | None,
               bounds: Limits, pose_bound: float) -> Event:
    """:func:`event_from_dict` with the limits given, for a loop over many events (a
    bag's, :mod:`kb_expect.io.bag`) that asks for them once: ``bounds``, and
    ``pose_bound`` the bound of an entity's position, the ``coordinate`` of the limits in
    force (which :meth:`~kb_expect.scene.transforms.Pose.parse` applies)."""
    if type(event) is dict and event.keys() <= _FAST_KEYS:
        fast = _fast_event(event, scene, last_t, bounds, pose_bound)
        if fast is not None:
            return fast
    if not isinstance(event, Mapping):
        raise InputError(f"must be an object, got {type(event).__name__}", field="event")
    check_document(event, "event", bounds.depth)  # bounds the recursion of _plain below
    return _checked(_plain(event, ""), scene, last_t, bounds)


_FRAME_DEPTH = 4
"""How deep a plain frame nests: the event, ``pose``, an entity's pose, its ``position``
(whose numbers are one level further down, which :func:`check_document` does not count)."""


def _plain_frame(event: dict[str, Any], scene: SceneGraph, last_t: float | None,
                 bounds: Limits, pose_bound: float | None = None) -> Event | None:
    """A plain perception frame (``{t, pose, seen}`` of known movable entities, built of
    exact dicts, lists, strings and floats or ints, as a JSON reader makes them) checked
    without the walks of :func:`check_document` and :func:`_plain`: :func:`_fast_event`
    for an event of those keys alone (``None`` for any other). ``None`` for anything
    else or anything wrong: the full check then refuses it, naming the field.
    """
    if not event.keys() <= _FRAME_KEYS:
        return None
    return _fast_event(event, scene, last_t, bounds,
                       bounds.coordinate if pose_bound is None else pose_bound)


_FAST_KEYS = frozenset({"t", "pose", "agents", "state", "context", "seen"})
"""The keys of an event :func:`_fast_event` may decide: all but ``add`` and ``remove``
(which change what the other keys may name)."""

_BIG_INT = 10**300  # an int a float can hold: what check_finite_tree lets through
_set_pose_position, _set_pose_orientation = slot_setters(Pose)
_new_object = object.__new__
_QUATERNION_NORM_MIN = DEFAULT_TOLERANCES.quaternion_norm_min


def _fast_event(event: dict[str, Any], scene: SceneGraph, last_t: float | None,
                bounds: Limits, pose_bound: float) -> Event | None:
    """An event of known ids (``pose``, ``agents`` with a position and perhaps an
    orientation, ``state`` and ``context`` of plain values, ``seen``), built of exact
    dicts, lists, strings and numbers as a JSON reader makes them, checked without the
    walks of :func:`check_document` and :func:`_plain` and without numpy's small-array
    overheads; what a bag's messages give (:mod:`kb_expect.io.bag`). ``None`` for
    anything else or anything wrong (an unknown id, a NaN, a number beyond a limit, a
    navigation, a nested fact, a string that is not ASCII, a type that is a subclass):
    the full check (:func:`_checked`) then decides, naming the field.

    What it returns is what the full check returns for the same event, value for value:
    fresh read-only arrays, fresh dicts of the facts, a fresh tuple of ``seen``; an
    orientation normalised as :func:`~kb_expect.scene.transforms.check_quaternion` does
    it, to the last bit (the same divisions, and numpy's own dot product for the norm).
    The nesting it accepts is at most :data:`_FRAME_DEPTH` levels, which is checked
    against the ``depth`` limit.
    """
    t = event.get("t")
    if type(t) is not float or not -bounds.time <= t <= bounds.time \
            or bounds.depth < _FRAME_DEPTH:
        return None
    if t < scene.time or (last_t is not None and t < last_t):  # must not decrease
        return None
    attrs = scene._attrs
    poses: tuple[tuple[str, Pose], ...] = ()
    agents: tuple[tuple[str, Array, Array | None], ...] = ()
    state: tuple[tuple[str, dict[str, Any]], ...] = ()
    # the full check's empty context, or a frame's shared one (as _fast_pose_frame has it)
    context: Mapping[str, Any] = {} if "agents" in event or "state" in event \
        else _NO_CONTEXT
    seen: tuple[str, ...] = ()
    if "pose" in event:
        given = event["pose"]
        if type(given) is not dict:
            return None
        out_poses = []
        for id, p in given.items():
            a = attrs.get(id)
            if type(id) is not str or a is None or a["kind"] != "entity" or id == FLOOR_ID \
                    or type(p) is not dict:
                return None
            position = _fast_position(p.get("position"), pose_bound)
            if position is None:
                return None
            q: Array | None = IDENTITY_QUATERNION if len(p) == 1 else \
                _fast_quaternion(p["orientation"]) if len(p) == 2 and "orientation" in p \
                else None
            if q is None:
                return None
            pose = _new_object(Pose)  # Pose(position, q), as Pose.at makes it
            _set_pose_position(pose, position)
            _set_pose_orientation(pose, q)
            out_poses.append((id, pose))
        poses = tuple(out_poses)
    if "agents" in event:
        given = event["agents"]
        if type(given) is not dict:
            return None
        out_agents: list[tuple[str, Array, Array | None]] = []
        for id, spec in given.items():
            a = attrs.get(id)
            if type(id) is not str or a is None or a["kind"] != "agent" \
                    or type(spec) is not dict:
                return None
            position = _fast_position(spec.get("position"), bounds.coordinate)
            if position is None:
                return None
            if len(spec) == 1:
                out_agents.append((id, position, None))
                continue
            if len(spec) != 2 or "orientation" not in spec:
                return None  # a navigation, a pose, an unknown key: the full check
            turn = _fast_quaternion(spec["orientation"])
            if turn is None:
                return None
            out_agents.append((id, position, turn))
        agents = tuple(out_agents)
    if "state" in event:
        given = event["state"]
        if type(given) is not dict:
            return None
        out_state = []
        for id, facts in given.items():
            a = attrs.get(id)
            if type(id) is not str or a is None or a["kind"] != "entity" or id == FLOOR_ID:
                return None
            copied = _fast_facts(facts)
            if copied is None:
                return None
            out_state.append((id, copied))
        state = tuple(out_state)
    if "context" in event:
        copied = _fast_facts(event["context"])
        if copied is None:
            return None
        context = copied
    if "seen" in event:
        ids = event["seen"]
        if type(ids) is not list:
            return None
        for id in ids:
            if type(id) is not str or id not in attrs:
                return None
        seen = tuple(ids)
    return _tuple_new(Event, (t, poses, agents, state, context, (), (), seen, ()))


def _fast_position(value: Any, bound: float) -> Array | None:
    """``value`` as :func:`~kb_expect.scene.transforms.check_vector` makes a position of
    it (a read-only float array), if it is a list of three floats or ints within
    ``bound``; else ``None``."""
    if type(value) is not list or len(value) != 3:
        return None
    x, y, z = value
    tx, ty, tz = type(x), type(y), type(z)
    if tx is float and ty is float and tz is float:  # a message's: float64 by themselves
        if not (-bound <= x <= bound and -bound <= y <= bound and -bound <= z <= bound):
            return None  # NaN or too far: the full check names it
        arr = np.array(value)
    elif ((tx is float or tx is int) and (ty is float or ty is int)
            and (tz is float or tz is int)
            and -bound <= x <= bound and -bound <= y <= bound and -bound <= z <= bound):
        arr = np.array(value, dtype=float)
    else:
        return None  # a bool, a string, NaN or too far: the full check names it
    arr.setflags(write=False)
    return arr


def _fast_quaternion(value: Any) -> Array | None:
    """``value`` as :func:`~kb_expect.scene.transforms.check_quaternion` makes it (the
    same steps on the same floats: scaled by its largest magnitude when that is above
    1, divided by its norm, the sign that makes ``w`` positive, the shared identity for
    ``w == 1``), if it is a list of four finite floats of a norm it can normalise; else
    ``None``."""
    if type(value) is not list or len(value) != 4:
        return None
    x, y, z, w = value
    if not (type(x) is float and type(y) is float and type(z) is float and type(w) is float
            and x - x == 0.0 and y - y == 0.0 and z - z == 0.0 and w - w == 0.0):
        return None  # ints (an int array there), NaN, infinities: the full check
    big = max(abs(x), abs(y), abs(z), abs(w))
    if big > 1.0:
        x, y, z, w = x / big, y / big, z / big, w / big
    arr = np.array((x, y, z, w))
    norm = math.sqrt(arr.dot(arr))  # numpy.linalg.norm's own sum, to the bit
    if norm < _QUATERNION_NORM_MIN:
        return None
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    if w == 1.0:
        return IDENTITY_QUATERNION
    arr = np.array((x, y, z, w))
    arr.flags.writeable = False
    return arr


def _fast_facts(value: Any) -> dict[str, Any] | None:
    """A fresh copy of ``value`` if it is a dict of plain facts (ASCII string keys; values
    ``None``, booleans, ASCII strings, finite floats, ints a float can hold), which
    :func:`_finite_facts` and :func:`check_document` accept as they are; else ``None``
    (a nested value, a NaN, a subclass: the full check)."""
    if type(value) is not dict:
        return None
    for key, v in value.items():
        if type(key) is not str or not key.isascii():
            return None
        tv = type(v)
        if tv is bool or v is None:
            continue
        if tv is str:
            if not v.isascii():
                return None
        elif tv is float:
            if v - v != 0.0:
                return None
        elif tv is not int or not -_BIG_INT < v < _BIG_INT:
            return None
    return dict(value)


_SCALARS = frozenset({str, int, float, bool, type(None)})


def _plain(value: Any, field: str) -> Any:
    """``value`` as the data a JSON reader would have made of it: a fresh dict for a
    mapping, a list for a list or tuple (or a numpy array), the plain number of a numpy
    scalar (or of a subclass of ``int``, ``float``, ``str``); anything else is refused,
    naming ``field``. The caller has bounded the nesting."""
    if type(value) in _SCALARS:
        return value
    if isinstance(value, np.ndarray | np.generic):
        return _plain(value.tolist(), field)
    for plain in (bool, int, float, str):  # an IntEnum, a str subclass: the plain value
        if isinstance(value, plain):
            return plain(value)
    if isinstance(value, Mapping):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise InputError(f"keys must be strings, got {shown(key)}",
                                 field=field or "event")
            out[key] = _plain(item, f"{field}.{key}" if field else key)
        return out
    if isinstance(value, list | tuple):
        return [_plain(item, f"{field}[{i}]") for i, item in enumerate(value)]
    raise InputError(f"must be JSON data (a mapping, a list, a string, a number, a boolean "
                     f"or None), got {type(value).__name__}", field=field or "event")


def _checked(raw: Any, scene: SceneGraph, last_t: float | None, bounds: Limits) -> Event:
    """The one checker of an event's object, however it came (see :func:`parse_event`)."""
    obj = _dict(raw, "event")
    frame = obj.keys() <= _FRAME_KEYS  # only t, pose and seen: perhaps a plain frame
    if not frame:
        extra = set(obj) - _KEYS
        if extra:
            raise InputError(f"unknown key {sorted(extra)[0]!r}; expected {sorted(_KEYS)}",
                             field=sorted(extra)[0])
    if "t" not in obj:
        raise InputError("is missing", field="t")
    t = obj["t"]
    if not (type(t) is float and -bounds.time <= t <= bounds.time):  # else: check, name it
        t = check_limit(t, "t", "time", unit=" s")
    floor_t = scene.time if last_t is None else max(scene.time, last_t)
    if t < floor_t:
        raise InputError(f"must not decrease: {t:g} after {floor_t:g}", field="t")
    if frame:
        fast = _fast_pose_frame(obj, t, scene, bounds.coordinate)
        if fast is not None:
            return fast
    check_document(obj, "event", bounds.depth)

    check_type = scene.meta.get("check_type") or (lambda ty, f: ty)

    def is_robot(type_: str) -> bool:
        return bool(scene.is_a(type_, "Robot"))

    base, allowed = scene.meta.get("base"), scene.meta.get("allowed", ())
    added: list[Entity | Agent] = []
    if "add" in obj and not isinstance(obj["add"], list):
        raise InputError("must be a list of entities", field="add")
    for i, item in enumerate(obj.get("add") or []):
        f = f"add[{i}]"
        spec = _dict(item, f)
        ty = spec.get("type")
        is_agent = isinstance(ty, str) and scene.ontology is not None and \
            scene.ontology.known(ty) and scene.is_a(ty, "Agent")
        node: Entity | Agent = parse_agent(spec, f, check_type, t, is_robot=is_robot) \
            if is_agent else \
            parse_entity(spec, f, check_type, base, allowed, t, scene.has_floor)
        if node.id in scene or any(a.id == node.id for a in added):
            raise InputError(f"duplicate id {node.id!r}", field=f"{f}.id")
        added.append(node)
    if "add" in obj and not isinstance(obj["add"], list):
        raise InputError("must be a list of entities", field="add")
    removed = _ids(obj.get("remove", []), "remove")
    if len(set(removed)) != len(removed):
        twice = next(r for r in removed if removed.count(r) > 1)
        raise InputError(f"{twice!r} is listed twice", field="remove")
    new_ids = {a.id for a in added}
    for i, id in enumerate(removed):
        if id not in scene and id not in new_ids:
            raise InputError(f"unknown id {id!r}", field=f"remove[{i}]")
        if id == FLOOR_ID or (id in scene and scene.kind(id) == "region"):
            raise InputError(f"{id!r} cannot be removed", field=f"remove[{i}]")

    gone = set(removed)

    def entity_id(id: str, f: str) -> str:
        if id in gone:
            raise InputError(f"{id!r} is removed in the same line", field=f)
        if id in new_ids:
            if not any(isinstance(a, Entity) and a.id == id for a in added):
                raise InputError(f"{id!r} is not an entity", field=f)
            return id
        if id not in scene:
            raise InputError(f"unknown entity {id!r}", field=f)
        if scene.kind(id) != "entity" or id == FLOOR_ID:
            raise InputError(f"{id!r} is a {scene.kind(id)}, not a movable entity", field=f)
        return id

    poses = tuple((entity_id(id, f"pose.{id}"), Pose.parse(p, f"pose.{id}"))
                  for id, p in _dict(obj.get("pose", {}), "pose").items())
    agents: list[tuple[str, Array, Array | None]] = []
    navigation: list[tuple[str, Navigation | None]] = []
    for id, spec in _dict(obj.get("agents", {}), "agents").items():
        f = f"agents.{id}"
        if id in gone or (id not in scene and id not in new_ids) or (
                id in scene and scene.kind(id) != "agent") or (
                id in new_ids and not any(isinstance(a, Agent) and a.id == id for a in added)):
            raise InputError(f"unknown agent {id!r}", field=f)
        spec = _dict(spec, f)
        pose = spec.get("pose")
        if set(spec) - _AGENT_KEYS:
            raise InputError("expected position (and orientation) or pose, and for a robot "
                             "navigation", field=f)
        if "navigation" in spec:
            type_ = next((a.type for a in added if a.id == id), None) or scene.agent(id).type
            if not is_robot(type_):
                raise InputError(f"only a robot navigates; {id!r} is a {type_}",
                                 field=f"{f}.navigation")
            navigation.append((id, _navigation(spec["navigation"], f"{f}.navigation", scene,
                                               t, bounds)))
            if spec.keys() == {"navigation"}:
                continue  # a new plan alone: the position stays
        if pose is not None:
            p = Pose.parse(pose, f"{f}.pose")
            agents.append((id, p.position, p.orientation))
        else:
            ori = check_quaternion(spec["orientation"], f"{f}.orientation") \
                if "orientation" in spec else None
            agents.append((id, check_vector(spec.get("position"), f"{f}.position",
                                            bound=bounds.coordinate), ori))
    state = tuple((entity_id(id, f"state.{id}"), _finite_facts(_dict(s, f"state.{id}"),
                                                                f"state.{id}"))
                  for id, s in _dict(obj.get("state", {}), "state").items())
    context = _finite_facts(_dict(obj.get("context", {}), "context"), "context")
    seen = _ids(obj.get("seen", []), "seen")
    for i, id in enumerate(seen):
        if id in gone or (id not in scene and id not in new_ids):
            raise InputError(f"unknown id {id!r}", field=f"seen[{i}]")
    return Event(t, poses, tuple(agents), state, context, tuple(added), tuple(removed),
                 tuple(seen), tuple(navigation))


def _navigation(value: Any, field: str, scene: SceneGraph, t: float, bounds: Limits
                ) -> Navigation | None:
    """An ``agents`` entry's ``navigation`` checked (see the module docstring): the
    navigation planned at ``t``, or ``None`` for ``null``."""
    if value is None:
        return None
    spec = _dict(value, field)
    extra = sorted(set(spec) - _NAVIGATION_KEYS)
    if extra:
        raise InputError(f"unknown key {extra[0]!r}; expected goal and path",
                         field=f"{field}.{extra[0]}")
    for key in ("goal", "path"):
        if key not in spec:
            raise InputError("is missing", field=f"{field}.{key}")
    goal: str | tuple[float, float]
    raw_goal = spec["goal"]
    if isinstance(raw_goal, str):
        if raw_goal not in scene or scene.kind(raw_goal) != "region":
            raise InputError(f"{shown(raw_goal)} is not a region of the scene; a goal is a "
                             "region id or a point [x, y]", field=f"{field}.goal")
        goal = raw_goal
    elif isinstance(raw_goal, list):
        gx, gy = check_vector(raw_goal, f"{field}.goal", n=2, bound=bounds.coordinate).tolist()
        goal = (gx, gy)
    else:
        raise InputError(f"must be a region id or a point [x, y], got {shown(raw_goal)}",
                         field=f"{field}.goal")
    path = spec["path"]
    if not isinstance(path, list) or not path:
        raise InputError(f"must be a non-empty list of points [x, y], got {shown(path)}",
                         field=f"{field}.path")
    if len(path) > bounds.path_points:
        raise InputError(f"has {len(path):,} points, more than the limit of "
                         f"{bounds.path_points:,} {change_hint('path_points')}",
                         field=f"{field}.path")
    coordinate = bounds.coordinate
    points = [check_vector(p, f"{field}.path[{i}]", n=2, bound=coordinate).tolist()
              for i, p in enumerate(path)]
    return Navigation.plan(goal, points, t)


def apply_event(scene: SceneGraph, event: Event) -> None:
    """Apply a checked event to the scene (see the module docstring for the order)."""
    scene.set_time(event.t)
    for node in event.add:
        if isinstance(node, Agent):
            scene.add_agent(node)
        else:
            scene.add_entity(node)
    for id in event.remove:
        scene.remove(id)
    for id, pose in event.poses:
        scene.set_pose(id, pose, event.t)
    for id, position, orientation in event.agents:
        scene.set_agent(id, position, event.t, orientation)
    for id, navigation in event.navigation:
        scene.set_navigation(id, navigation)
    for id, facts in event.state:
        scene.set_state(id, facts)
    if event.context:
        scene.set_context(event.context)
    if event.seen:
        posed = {id for id, _ in event.poses}
        for id in event.seen:
            if id not in posed:  # a pose observation already counts as a sighting
                scene.see(id, event.t)


def read_events(stream: TextIO | BinaryIO, scene: SceneGraph, *,
                file: str | Path | None = None) -> Iterator[Event]:
    """Parse each non-blank line of ``stream`` in turn; nothing is applied.

    Each line is checked against ``scene`` as it is when the line is read, so the caller
    applies (or feeds to a monitor, :meth:`kb_expect.runtime.monitor.Monitor.feed`) each
    event before it asks for the next: a line may move an entity that the line before
    added. ``t`` must not decrease from one line to the next even when nothing is applied.

    ``stream`` is text, or bytes (a file opened with ``"rb"``: then each line is decoded
    here, so invalid UTF-8 is an error naming its line, not a failure of the reader). A
    line longer than the ``event_line_bytes`` limit is refused before it is parsed. Errors
    carry the file and the line number.
    """
    last: float | None = None
    where = str(file) if file is not None else None
    bounds = limits()
    longest = bounds.event_line_bytes
    for number, raw in enumerate(_lines(stream, longest, where), 1):
        try:
            line = _text_line(raw, longest)
        except InputError as exc:
            raise exc.located(file=where, line=number) from None
        if not line.strip():
            continue
        try:
            event = parse_event(line, scene, last_t=last, bounds=bounds)
        except InputError as exc:
            raise exc.located(file=where, line=number) from None
        last = event.t
        yield event


def _lines(stream: TextIO | BinaryIO, longest: int, file: str | None) -> Iterator[str | bytes]:
    """The lines of ``stream``; one longer than ``longest`` is cut there (and refused by
    :func:`_text_line`), so a stream without line breaks is never read whole. A read that
    fails (an I/O error, a file gone) is an :class:`InputError` naming ``file``."""

    def readline(size: int) -> str | bytes:
        try:
            return stream.readline(size)
        except OSError as exc:
            raise InputError(f"cannot be read: {os_problem(exc)}", file=file) from None

    while True:
        raw = readline(longest + 1)
        if not raw:
            return
        if len(raw) > longest and raw[-1:] not in ("\n", b"\n"):
            skip = raw
            while skip and skip[-1:] not in ("\n", b"\n"):  # the rest of the long line
                skip = readline(1 << 16)
        yield raw


def _text_line(raw: str | bytes, longest: int) -> str:
    """One line as text: decoded from UTF-8 if it is bytes, refused if too long."""
    if len(raw) > longest and raw[-1:] not in ("\n", b"\n"):
        raise InputError(f"the line is longer than the limit of {longest:,} bytes "
                         f"{change_hint('event_line_bytes')}")
    if isinstance(raw, bytes):
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(f"invalid UTF-8 (byte {raw[exc.start]:#04x} at column "
                             f"{exc.start + 1})") from None
    return raw
