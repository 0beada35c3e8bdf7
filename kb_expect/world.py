"""World files (SPEC §2): read, check everything, and build the scene graph.

YAML or JSON. Every problem raises :class:`~kb_expect.errors.InputError` with the file, the
line where it is known, the field's path and what was wrong; nothing is half-built.

A world may add two optional fields beside SPEC §2:

``types``
    user classes not in the ontology, each with its superclasses:
    ``types: {Toaster: [Appliance, KitchenItem]}``. Any other unknown type is an error.
``floor: none``
    no implicit floor.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .checks import (
    check_finite_tree,
    check_keys,
    check_mapping,
    check_number,
    line_of,
    reject_json_constant,
)
from .errors import InputError
from .scene import FLOOR_ID, Agent, Entity, Region, SceneGraph
from .shapes import Compound, Shape, parse_shape
from .transforms import Pose, check_vector

__all__ = ["load_world", "parse_world", "read_document", "parse_entity", "parse_agent",
           "WORLD_FORMAT", "PROJECT_WORLDS"]

WORLD_FORMAT = "kb-expect/world@1"
PROJECT_WORLDS = Path(__file__).resolve().parents[1] / "worlds"
"""The project's ``worlds/`` folder: mesh files may also come from here."""

_TOP = {"format", "name", "time", "context", "regions", "entities", "agents", "floor", "types"}
_REGION = {"id", "type", "box"}
_ENTITY = {"id", "type", "pose", "shape", "parts", "mass", "friction", "state"}
_AGENT = {"id", "type", "position", "pose"}


class _Lines(dict):  # type: ignore[type-arg]
    """A mapping that remembers the line of each key (YAML only)."""

    lines: dict[str, int]


class _LineLoader(yaml.SafeLoader):
    pass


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
                raise InputError(f"a key must be a plain name, got {key!r}",
                                 line=key_node.start_mark.line + 1)
        if key in out:
            raise InputError(f"key {key!r} appears twice", line=key_node.start_mark.line + 1)
        out[key] = loader.construct_object(value_node, deep=True)
        out.lines[key] = key_node.start_mark.line + 1
    return out


_LineLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                            _construct_mapping)  # type: ignore[arg-type]


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"key {key!r} appears twice")
        out[key] = value
    return out


def read_document(path: Path) -> Any:
    """Parse a YAML or JSON file; errors carry the file and line."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no such file", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot be read: {exc}", file=str(path)) from None
    if path.suffix.lower() == ".json":
        try:
            return json.loads(text, parse_constant=reject_json_constant,
                              object_pairs_hook=_unique_pairs)
        except json.JSONDecodeError as exc:
            raise InputError(f"invalid JSON: {exc.msg}", file=str(path), line=exc.lineno) from None
        except ValueError as exc:
            raise InputError(f"invalid JSON: {exc}", file=str(path)) from None
    try:
        return yaml.load(text, Loader=_LineLoader)  # noqa: S506 - a SafeLoader subclass
    except InputError as exc:
        raise exc.located(file=str(path)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        raise InputError(f"invalid YAML: {problem}", file=str(path),
                         line=mark.line + 1 if mark is not None else None) from None


def _number(value: Any, field: str, *, minimum: float | None = None) -> float:
    return check_number(value, field, minimum=minimum)


def _facts(value: Any, field: str) -> dict[str, Any]:
    facts = dict(check_mapping(value, field))
    for k, v in facts.items():
        if not isinstance(k, str):
            raise InputError(f"keys must be strings, got {k!r}", field=field)
        check_finite_tree(v, f"{field}.{k}")
    return facts


class _Types:
    """Checks types against the ontology plus the world's own declared types."""

    def __init__(self, ontology: Any, declared: Mapping[str, Any]) -> None:
        self.ontology = ontology
        if declared:
            decl = {}
            for name, supers in declared.items():
                if not isinstance(supers, list) or not all(isinstance(s, str) for s in supers):
                    raise InputError(f"must be a list of superclass names, got {supers!r}",
                                     field=f"types.{name}")
                decl[str(name)] = supers
            self.ontology = ontology.with_classes(decl) if ontology is not None else None

    def check(self, type: Any, field: str) -> str:
        if not isinstance(type, str) or not type:
            raise InputError(f"must be a class name, got {type!r}", field=field)
        if self.ontology is not None and not self.ontology.known(type):
            raise InputError(f"unknown type {type!r}: not a class of the ontology; declare it "
                             "under 'types' with its superclasses", field=field)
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
                Pose(np.zeros(3))
            parts.append((shape, pose))
        return Compound(tuple(parts))
    return None


def parse_world(doc: Any, *, file: Path | None = None, ontology: Any = None,
                mesh_roots: Sequence[Path] = ()) -> SceneGraph:
    """Build the scene graph from a parsed world document.

    ``ontology`` checks the types (``None`` skips the check); mesh files may come from the
    world file's folder tree, the project's ``worlds/`` folder and ``mesh_roots``.
    """
    fname = str(file) if file is not None else None
    try:
        return _parse(doc, file, ontology, mesh_roots)
    except InputError as exc:
        raise exc.located(file=fname) from None


def _parse(doc: Any, file: Path | None, ontology: Any, mesh_roots: Sequence[Path]) -> SceneGraph:
    root = check_mapping(doc, "world")
    check_keys(root, _TOP, "world")
    fmt = root.get("format")
    if fmt != WORLD_FORMAT:
        raise InputError(f"must be {WORLD_FORMAT!r}, got {fmt!r}", field="format",
                         line=line_of(root, "format"))
    name = root.get("name", file.stem if file is not None else "world")
    if not isinstance(name, str) or not name:
        raise InputError(f"must be a non-empty string, got {name!r}", field="name")
    floor = root.get("floor", "default")
    if floor not in ("default", "none", None):
        raise InputError(f"must be 'none' or left out, got {floor!r}", field="floor")
    types = _Types(ontology, check_mapping(root.get("types", {}), "types"))
    scene = SceneGraph(name, time=_number(root.get("time", 0.0), "time"),
                       context=_facts(root.get("context", {}), "context"),
                       ontology=types.ontology, floor=floor != "none" and floor is not None)
    base = file.resolve().parent if file is not None else None
    allowed = [p for p in ([base] if base else []) + [PROJECT_WORLDS] + list(mesh_roots)]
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
            scene.add_region(Region(
                _id(reg, f), types.check(reg.get("type"), f"{f}.type"),
                check_vector(box.get("center"), f"{f}.box.center"), size,
                _number(box.get("yaw", 0.0), f"{f}.box.yaw")))
        except InputError as exc:
            raise exc.located(line=_item_line(item)) from None

    for i, item in enumerate(_list(root, "entities")):
        try:
            scene.add_entity(parse_entity(item, f"entities[{i}]", types.check, base, allowed,
                                          t0, scene.has_floor))
        except InputError as exc:
            raise exc.located(line=_item_line(item)) from None

    for i, item in enumerate(_list(root, "agents")):
        try:
            scene.add_agent(parse_agent(item, f"agents[{i}]", types.check, t0))
        except InputError as exc:
            raise exc.located(line=_item_line(item)) from None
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
    mass = _number(ent["mass"], f"{f}.mass")
    if mass < 0:
        raise InputError(f"must not be negative, got {ent['mass']!r}", field=f"{f}.mass")
    friction = _number(ent["friction"], f"{f}.friction", minimum=0.0) \
        if "friction" in ent else None
    return Entity(eid, check_type(ent.get("type"), f"{f}.type"), pose, shape, mass, friction,
                  _facts(ent.get("state", {}), f"{f}.state"), last_seen=t0)


def parse_agent(item: Any, f: str, check_type: TypeCheck, t0: float) -> Agent:
    """One SPEC §2 agent mapping, checked."""
    ag = check_mapping(item, f)
    check_keys(ag, _AGENT, f)
    if ("position" in ag) == ("pose" in ag):
        raise InputError("give exactly one of position or pose", field=f)
    if "pose" in ag:
        p = Pose.parse(ag["pose"], f"{f}.pose")
        position, orientation = p.position, p.orientation
    else:
        position, orientation = check_vector(ag["position"], f"{f}.position"), None
    return Agent(_id(ag, f), check_type(ag.get("type"), f"{f}.type"), position, orientation,
                 last_seen=t0)


def _item_line(item: Any) -> int | None:
    lines = getattr(item, "lines", None)
    return min(lines.values()) if lines else None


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
        raise InputError(f"must be a non-empty string without spaces, got {value!r}",
                         field=f"{field}.id")
    return value


def load_world(path: str | Path, *, ontology: Any = "default",
               mesh_roots: Sequence[Path] = ()) -> SceneGraph:
    """Read and check a world file and build its scene graph.

    ``ontology="default"`` checks types against the project's household ontology (needs the
    ``ontology`` extra); ``None`` skips the type check.
    """
    path = Path(path)
    doc = read_document(path)
    if ontology == "default":
        from .ontology import default_ontology
        ontology = default_ontology()
    return parse_world(doc, file=path, ontology=ontology, mesh_roots=mesh_roots)

