"""World files (SPEC §2): read, check everything, and build the scene graph.

YAML or JSON. Every problem raises :class:`~kb_expect.errors.InputError` with the file, the
line where it is known, the field's path and what was wrong; nothing is half-built.

A world may add two optional fields beside SPEC §2:

``types``
    user classes not in the ontology, each with its superclasses:
    ``types: {Toaster: [Appliance, KitchenItem]}``. Any other unknown type is an error.
``floor: none``
    no implicit floor.

A robot agent may have ``speed`` (SPEC §3): its average navigation speed in m/s, a
number from :data:`MIN_SPEED` (0.001 m/s) to the ``speed`` limit (10 m/s); the navigation
source uses 0.3 m/s when it is left out. Only a robot (a type that is a ``Robot`` in the
ontology) navigates, so ``speed`` on any other agent (a Person) is an error naming the
field: a person's walking speed is not what the navigation source would take it for.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from kb_expect.base.checks import (
    check_document,
    check_finite_tree,
    check_keys,
    check_limit,
    check_mapping,
    check_number,
    line_of,
    reject_json_constant,
    shown,
    too_deep,
    unique_pairs,
)
from kb_expect.base.files import check_folder, read_bytes
from kb_expect.base.limits import change_hint, limits
from kb_expect.errors import InputError
from kb_expect.io.bundled import bundled_folder
from kb_expect.scene.graph import FLOOR_ID, Agent, Entity, Region, SceneGraph
from kb_expect.scene.shapes import Compound, Shape, parse_shape
from kb_expect.scene.transforms import Pose, check_vector

__all__ = ["load_world", "parse_world", "read_document", "parse_entity", "parse_agent",
           "WORLD_FORMAT"]

WORLD_FORMAT = "kb-expect/world@1"

MIN_SPEED = 1e-3
"""The slowest navigation speed a robot agent may have (1 mm/s): a slower one would make
an expected travel time beyond any log's length."""

_TOP = {"format", "name", "time", "context", "regions", "entities", "agents", "floor", "types"}
_REGION = {"id", "type", "box"}
_ENTITY = {"id", "type", "pose", "shape", "parts", "mass", "friction", "state"}
_AGENT = {"id", "type", "position", "pose", "speed"}


class _Lines(dict):  # type: ignore[type-arg]
    """A mapping that remembers the line of each key (YAML only)."""

    lines: dict[str, int]


class _LineList(list):  # type: ignore[type-arg]
    """A list that remembers the line of each item (YAML only)."""

    lines: list[int]


class _LineLoader(yaml.SafeLoader):
    """PyYAML's safe loader, bounded and line-keeping.

    It records the line of every mapping key and list item, and while it composes the
    document it counts nesting depth and nodes, with every alias counted as the size of
    what it stands for. A document deeper than the ``depth`` limit, or larger than
    ``yaml_nodes`` once expanded (a "billion laughs" of anchors and aliases), is refused
    before anything is built from it; so is an alias that refers to its own anchor.
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        bounds = limits()
        self._max_depth, self._max_nodes = bounds.depth, bounds.yaml_nodes
        self._depth = self._nodes = 0
        self._sizes: dict[int, int] = {}  # id of a composed node -> its expanded size

    def compose_node(self, parent: Any, index: Any) -> Any:  # noqa: D102 - PyYAML's hook
        event = self.peek_event()
        line = event.start_mark.line + 1
        if isinstance(event, yaml.AliasEvent):
            node = self.anchors.get(event.anchor)  # type: ignore[arg-type]
            if node is not None:
                size = self._sizes.get(id(node))
                if size is None:
                    raise InputError(f"the alias *{event.anchor} refers to its own anchor",
                                     line=line)
                self._count(size, line)
            return super().compose_node(parent, index)
        self._depth += 1
        if self._depth > self._max_depth:
            raise InputError(too_deep(self._max_depth), line=line)
        start = self._nodes
        self._count(1, line)
        node = super().compose_node(parent, index)
        self._depth -= 1
        self._sizes[id(node)] = self._nodes - start
        return node

    def _count(self, n: int, line: int) -> None:
        self._nodes += n
        if self._nodes > self._max_nodes:
            raise InputError(f"has more than {self._max_nodes:,} nodes once its aliases are "
                             f"expanded {change_hint('yaml_nodes')}", line=line)


def _construct_mapping(loader: _LineLoader, node: yaml.MappingNode) -> _Lines:
    loader.flatten_mapping(node)
    out = _Lines()
    out.lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, str):
            if isinstance(key_node, yaml.ScalarNode):
                key = key_node.value  # as written: YAML 1.1 reads a key `on` as True
            else:
                raise InputError("a key must be a plain name, got a "
                                 f"{'list' if isinstance(key, list) else 'mapping'}",
                                 line=key_node.start_mark.line + 1)
        if key in out:
            raise InputError(f"key {shown(key)} appears twice",
                             line=key_node.start_mark.line + 1)
        out[key] = loader.construct_object(value_node, deep=True)
        out.lines[key] = key_node.start_mark.line + 1
    return out


def _construct_sequence(loader: _LineLoader, node: yaml.SequenceNode) -> _LineList:
    out = _LineList(loader.construct_object(child, deep=True) for child in node.value)
    out.lines = [child.start_mark.line + 1 for child in node.value]
    return out


# YAML 1.1 (PyYAML) reads 1e-3 as a string: its floats need a dot. Read floats as YAML 1.2
# and JSON do, so that 1e-3 and 1e308 are numbers (then checked against the limits).
_LineLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))
_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                            _construct_mapping)  # type: ignore[arg-type]
_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG,
                            _construct_sequence)  # type: ignore[arg-type]


def _decode(data: bytes, file: str) -> str:
    """``data`` as UTF-8 text; invalid bytes are an error naming their line."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(f"invalid UTF-8 (byte {data[exc.start]:#04x} at offset {exc.start})",
                         file=file, line=line) from None


def read_document(path: Path) -> Any:
    """Parse a YAML or JSON file, within the limits of :mod:`kb_expect.base.limits` (file size,
    nesting depth, YAML nodes after alias expansion); errors carry the file and line."""
    file = str(path)
    try:
        data = read_bytes(path, limit=limits().world_bytes, field="", what="file",
                          limit_name="world_bytes", quote=False)
    except InputError as exc:
        raise exc.located(file=file) from None
    text = _decode(data, file)
    if path.suffix.lower() == ".json":
        try:
            doc = json.loads(text, parse_constant=reject_json_constant,
                             object_pairs_hook=unique_pairs)
        except json.JSONDecodeError as exc:
            raise InputError(f"invalid JSON: {exc.msg}", file=file, line=exc.lineno) from None
        except RecursionError:
            raise InputError(f"invalid JSON: {too_deep(limits().depth)}", file=file) from None
        except ValueError as exc:
            raise InputError(f"invalid JSON: {exc}", file=file) from None
        try:
            return check_document(doc, "world")
        except InputError as exc:
            raise exc.located(file=file) from None
    try:
        return yaml.load(text, Loader=_LineLoader)  # noqa: S506 - a SafeLoader subclass
    except InputError as exc:
        raise exc.located(file=file) from None
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow (NUL, ...)
        line = text.count("\n", 0, exc.position) + 1
        char = exc.character if isinstance(exc.character, str) else chr(exc.character)
        raise InputError(f"invalid YAML: the character U+{ord(char):04X} is not allowed",
                         file=file, line=line) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        raise InputError(f"invalid YAML: {problem}", file=file,
                         line=mark.line + 1 if mark is not None else None) from None
    except RecursionError:  # not expected within the depth limit; never a traceback
        raise InputError("invalid YAML: nested too deeply", file=file) from None


def line_at(doc: Any, field: str | None) -> int | None:
    """The line of the deepest part of ``field`` (``entities[2].pose.orientation``) that
    the YAML reader recorded in ``doc``, or ``None`` (a JSON world records none).

    >>> doc = yaml.load("a:\\n  - x\\n  - {b: 1}\\n", Loader=_LineLoader)
    >>> line_at(doc, "a[1].b"), line_at(doc, "a[0]"), line_at(doc, "nosuch")
    (3, 2, None)
    """
    if not field:
        return None
    line: int | None = None
    node = doc
    for key, index in _FIELD_PART.findall(field):
        lines = getattr(node, "lines", None)
        if key and isinstance(node, Mapping) and key in node:
            line = lines.get(key, line) if isinstance(lines, dict) else line
            node = node[key]
        elif index and isinstance(node, list) and int(index) < len(node):
            if isinstance(lines, list):
                line = lines[int(index)]
            node = node[int(index)]
        else:
            return None  # the field is not a path into the document ("entities.id")
    return line


_FIELD_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def _facts(value: Any, field: str) -> dict[str, Any]:
    """Free facts (``context``, ``state``): a mapping checked as events check theirs."""
    return dict(check_finite_tree(check_mapping(value, field), field))


class _Types:
    """Checks types against the ontology plus the world's own declared types."""

    def __init__(self, ontology: Any, declared: Mapping[str, Any]) -> None:
        self.ontology = ontology
        if declared:
            decl = {}
            for name, supers in declared.items():
                if not isinstance(supers, list) or not all(isinstance(s, str) for s in supers):
                    raise InputError(f"must be a list of superclass names, got {shown(supers)}",
                                     field=f"types.{name}")
                decl[str(name)] = supers
            self.ontology = ontology.with_classes(decl) if ontology is not None else None

    def check(self, type: Any, field: str) -> str:
        """``type`` if it names a class (of the ontology, or declared), else InputError."""
        if not isinstance(type, str) or not type:
            raise InputError(f"must be a class name, got {shown(type)}", field=field)
        if self.ontology is not None and not self.ontology.known(type):
            raise InputError(f"unknown type {shown(type)}: not a class of the ontology; "
                             "declare it under 'types' with its superclasses", field=field)
        return type

    def check_agent(self, type: Any, field: str) -> str:
        """``type`` if it names a kind of ``Agent`` (a Person, a Robot), else InputError: an
        agent of type ``Cup`` would be reasoned about as a cup and as a person at once."""
        self.check(type, field)
        if self.ontology is not None and not self.ontology.is_a(type, "Agent"):
            raise InputError(f"{type!r} is not a kind of Agent (a Person or a Robot); "
                             "bodies belong under 'entities'", field=field)
        return type


def _entity_shape(obj: Mapping[str, Any], field: str, base: Path | None,
                  allowed: Sequence[Path]) -> Shape | None:
    if "shape" in obj and "parts" in obj:
        raise InputError("give either shape or parts, not both", field=field)
    if "shape" in obj:
        return parse_shape(obj["shape"], f"{field}.shape", base=base, allowed=allowed)
    if "parts" in obj:
        parts_val = obj["parts"]
        if not isinstance(parts_val, list) or not parts_val:
            raise InputError("must be a non-empty list of {shape, pose}", field=f"{field}.parts")
        parts = []
        for j, part in enumerate(parts_val):
            pf = f"{field}.parts[{j}]"
            part = check_mapping(part, pf)
            check_keys(part, {"shape", "pose"}, pf)
            if "shape" not in part:
                raise InputError("is missing 'shape'", field=pf)
            shape = parse_shape(part["shape"], f"{pf}.shape", base=base, allowed=allowed)
            pose = Pose.parse(part["pose"], f"{pf}.pose") if "pose" in part else \
                Pose(_ORIGIN)
            parts.append((shape, pose))
        return Compound(tuple(parts))
    return None


def parse_world(doc: Any, *, file: Path | None = None, ontology: Any = None,
                mesh_roots: Sequence[Path] = ()) -> SceneGraph:
    """Build the scene graph from a parsed world document.

    ``ontology`` checks the types (``None`` skips the check). Mesh files may come from the
    world file's folder tree, the bundled worlds' folder (inside the installed package:
    :func:`kb_expect.io.bundled.bundled_folder`) and the ``mesh_roots``; never from a folder
    found relative to a source checkout, so a wheel installed anywhere reads what the
    checkout reads.
    """
    fname = str(file) if file is not None else None
    try:
        check_document(doc, "world")  # a document built in Python may nest without bound too
        return _parse(doc, file, ontology, mesh_roots)
    except InputError as exc:
        line = exc.line if exc.line is not None else line_at(doc, exc.field)
        raise exc.located(file=fname, line=line) from None


def _parse(doc: Any, file: Path | None, ontology: Any, mesh_roots: Sequence[Path]) -> SceneGraph:
    root = check_mapping(doc, "world")
    check_keys(root, _TOP, "world")
    fmt = root.get("format")
    if fmt != WORLD_FORMAT:
        raise InputError(f"must be {WORLD_FORMAT!r}, got {shown(fmt)}", field="format",
                         line=line_of(root, "format"))
    name = root.get("name", file.stem if file is not None else "world")
    if not isinstance(name, str) or not name:
        raise InputError(f"must be a non-empty string, got {shown(name)}", field="name")
    floor = root.get("floor", "default")
    if floor not in ("default", "none", None):
        raise InputError(f"must be 'none' or left out, got {shown(floor)}", field="floor")
    types = _Types(ontology, check_mapping(root.get("types", {}), "types"))
    scene = SceneGraph(name, time=check_limit(root.get("time", 0.0), "time", "time", unit=" s"),
                       context=_facts(root.get("context", {}), "context"),
                       ontology=types.ontology, floor=floor != "none" and floor is not None)
    base = file.resolve().parent if file is not None else None
    allowed = [*([base] if base else []), bundled_folder(), *mesh_roots]
    t0 = scene.time

    for i, item in enumerate(_list(root, "regions")):
        f = f"regions[{i}]"
        try:
            reg = check_mapping(item, f)
            check_keys(reg, _REGION, f)
            box = check_mapping(reg.get("box"), f"{f}.box")
            check_keys(box, {"center", "size", "yaw"}, f"{f}.box")
            size = check_vector(box.get("size"), f"{f}.box.size")
            if np.any(size <= 0):
                raise InputError(f"sizes must be positive, got {list(size)}", field=f"{f}.box.size")
            for x in size:
                check_limit(float(x), f"{f}.box.size", "size_max", unit=" m",
                            low=limits().size_min, low_limit="size_min")
            scene.add_region(Region(
                _id(reg, f), types.check(reg.get("type"), f"{f}.type"),
                check_vector(box.get("center"), f"{f}.box.center", bound=limits().coordinate),
                size, check_limit(box.get("yaw", 0.0), f"{f}.box.yaw", "angle", unit=" rad")))
        except InputError as exc:
            raise exc.located(line=_item_line(item) or line_at(root, exc.field)) from None

    for i, item in enumerate(_list(root, "entities")):
        try:
            scene.add_entity(parse_entity(item, f"entities[{i}]", types.check, base, allowed,
                                          t0, scene.has_floor))
        except InputError as exc:
            raise exc.located(line=_item_line(item) or line_at(root, exc.field)) from None

    for i, item in enumerate(_list(root, "agents")):
        try:
            scene.add_agent(parse_agent(item, f"agents[{i}]", types.check_agent, t0,
                                        is_robot=lambda ty: scene.is_a(ty, "Robot")))
        except InputError as exc:
            raise exc.located(line=_item_line(item) or line_at(root, exc.field)) from None
    scene.meta.update(file=file, base=base, allowed=tuple(allowed), check_type=types.check)
    return scene


TypeCheck = Callable[[Any, str], str]


def parse_entity(item: Any, f: str, check_type: TypeCheck, base: Path | None,
                 allowed: Sequence[Path], t0: float, has_floor: bool = True) -> Entity:
    """One SPEC §2 entity mapping, checked (also used for the events' ``add``)."""
    ent = check_mapping(item, f)
    check_keys(ent, _ENTITY, f)
    eid = _id(ent, f)
    if eid == FLOOR_ID and has_floor:
        raise InputError("the id 'floor' is the implicit floor's; use floor: none to "
                         "define your own", field=f"{f}.id")
    if "pose" not in ent:
        raise InputError("is missing 'pose'", field=f)
    pose = Pose.parse(ent["pose"], f"{f}.pose")
    shape = _entity_shape(ent, f, base, allowed)
    if "mass" not in ent:
        raise InputError("is missing 'mass' (0 for a fixed body)", field=f)
    mass = check_number(ent["mass"], f"{f}.mass")
    if mass < 0:
        raise InputError(f"must not be negative, got {ent['mass']!r}", field=f"{f}.mass")
    check_limit(mass, f"{f}.mass", "mass", unit=" kg")
    friction = check_limit(ent["friction"], f"{f}.friction", "friction", low=0.0) \
        if "friction" in ent else None
    return Entity(eid, check_type(ent.get("type"), f"{f}.type"), pose, shape, mass, friction,
                  _facts(ent.get("state", {}), f"{f}.state"), last_seen=t0)


def parse_agent(item: Any, f: str, check_type: TypeCheck, t0: float, *,
                is_robot: Callable[[str], bool] | None = None) -> Agent:
    """One SPEC §2 agent mapping, checked (also used for the events' ``add``).

    ``is_robot`` tells whether a type is a robot's: ``speed`` is refused for any other
    agent (``None``: every agent may have one).

    >>> from kb_expect.scene.graph import Agent
    >>> a = parse_agent({"id": "robot", "type": "Robot", "position": [0, 0, 0], "speed": 0.5},
    ...                 "agents[0]", lambda ty, f: ty, 0.0, is_robot=lambda ty: ty == "Robot")
    >>> a.speed
    0.5
    >>> parse_agent({"id": "p", "type": "Person", "position": [0, 0, 0], "speed": 1},
    ...             "agents[1]", lambda ty, f: ty, 0.0, is_robot=lambda ty: ty == "Robot")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: agents[1].speed: only a robot has a navigation speed; \
'Person' is not a Robot
    """
    ag = check_mapping(item, f)
    check_keys(ag, _AGENT, f)
    if ("position" in ag) == ("pose" in ag):
        raise InputError("give exactly one of position or pose", field=f)
    if "pose" in ag:
        p = Pose.parse(ag["pose"], f"{f}.pose")
        position, orientation = p.position, p.orientation
    else:
        position = check_vector(ag["position"], f"{f}.position", bound=limits().coordinate)
        orientation = None
    type_ = check_type(ag.get("type"), f"{f}.type")
    speed = None
    if "speed" in ag:
        if is_robot is not None and not is_robot(type_):
            raise InputError(f"only a robot has a navigation speed; {type_!r} is not a Robot",
                             field=f"{f}.speed")
        speed = check_number(ag["speed"], f"{f}.speed", positive=True)
        check_limit(speed, f"{f}.speed", "speed", unit=" m/s", low=MIN_SPEED)
    return Agent(_id(ag, f), type_, position, orientation, last_seen=t0, speed=speed)


_ORIGIN = np.zeros(3)
_ORIGIN.flags.writeable = False


def _item_line(item: Any) -> int | None:
    """The first line of a region, entity or agent mapping (``None`` for anything else: a
    list or a string there is located through its place in the document)."""
    lines = getattr(item, "lines", None)
    return min(lines.values()) if isinstance(lines, dict) and lines else None


def _list(root: Mapping[str, Any], key: str) -> list[Any]:
    value = root.get(key, [])
    if value is None:
        return []
    if not isinstance(value, list):
        raise InputError(f"must be a list, got {type(value).__name__}", field=key,
                         line=line_of(root, key))
    return value


def _id(obj: Mapping[str, Any], field: str) -> str:
    value = obj.get("id")
    if not isinstance(value, str) or not value or any(c.isspace() for c in value):
        raise InputError(f"must be a non-empty string without spaces, got {shown(value)}",
                         field=f"{field}.id")
    return value


def load_world(path: str | Path, *, ontology: Any = "default",
               mesh_roots: Sequence[Path] = ()) -> SceneGraph:
    """Read and check a world file and build its scene graph.

    ``ontology="default"`` checks types against the project's household ontology (needs the
    ``ontology`` extra); ``None`` skips the type check.
    """
    path = Path(path)
    for root in mesh_roots:
        check_folder(root, "--mesh-root")
    doc = read_document(path)
    if ontology == "default":
        from kb_expect.ontology.hierarchy import default_ontology
        ontology = default_ontology()
    return parse_world(doc, file=path, ontology=ontology, mesh_roots=mesh_roots)

