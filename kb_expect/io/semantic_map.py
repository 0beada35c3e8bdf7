"""Import a KnowRob/SOMA semantic map (OWL) as a kb-expect world: ``kb-expect import-map``.

A KnowRob semantic map, such as the IAI kitchen (``iai_room_v1.owl``), describes each part
of a room as an OWL individual with a SOMA type (``SOMA:Drawer``, ``SOMA:Refrigerator``,
``SOMA:Countertop``, ...), a box shape and a pose::

    map:drawer_sinkblock_upper  a SOMA:Drawer ;
        SOMA:hasShape [ dul:hasRegion [ a SOMA:BoxShape ;
            SOMA:hasWidth 0.8 ; SOMA:hasDepth 0.5 ; SOMA:hasHeight 0.14 ] ] ;
        SOMA:hasLocalization [ SOMA:hasSpaceRegion [ a SOMA:6DPose ;
            knowrob:translation "1.4 0.9 0.75" ; knowrob:quaternion "0.0 0.0 0.0 1.0" ] ] .

Conventions, worked out from the IAI kitchen's own data:

- **Translation** is the box centre in the map frame (metres): the sink-block drawers stack
  without gaps (centres 0.24 / 0.53 / 0.75 m with heights 0.29 / 0.29 / 0.14), and the
  counter top's centre is at the carcass's top, 0.85 m.
- **Quaternion** is ``x y z w``, as in ROS and SPEC §1: the walls ``kitchen_wall_east_*``
  carry ``0 0 0.7071 0.7071``, a quarter turn about z, which stands them across the
  kitchen's other walls; read as ``w x y z`` it would be a half turn about a slanted axis.
- **Box dimensions:** ``depth`` runs along the part's local x, ``width`` along y,
  ``height`` along z: the sink-block drawers sit side by side along y at 0.8 m spacing
  (their width) with their handles 0.28 m in front along x (half the 0.5 m depth plus 3 cm).
- The map frame is the world frame, z up, floor at z = 0 (the carcasses start at z = 0).

What the world gets:

- Every part with a pose and a box shape becomes a **fixed entity** (mass 0) with the map's
  name as id and a household class as type (:data:`SOMA_TYPES`; an unlisted SOMA type is
  declared under ``types`` as a Fixture).
- A **storage place** (a class below ``StoragePlace``: Refrigerator, Drawer, Cupboard,
  Dishwasher) is a hollow box, six walls of 2 cm (less for thin boxes), so objects can be
  inside it and stand on its bottom, and gets a **region** ``<id>_inside`` of the same
  class: the space within its walls. The region turns with the part's yaw; a part turned
  about another axis gets the axis-aligned bounds of its inside.
- **Surfaces to stand on** (counter tops) and everything else are solid boxes.
- A region ``kitchen`` (type Kitchen) spans the parts' bounds from the floor to 2.5 m or
  the highest part.
- An individual without an IRI (the IAI map has one: the handle of
  ``drawer_island_left_upper`` lost its ``rdf:about``) is named after its shape region's IRI
  without ``_shape_region<N>``, or else ``<type>_<k>`` in order of position.

The output is deterministic: the same map gives byte-for-byte the same file. Parsing is
bounded like every ontology file (:func:`kb_expect.ontology.hierarchy.read_graph`).

Examples
--------
>>> import math
>>> _yaw((0.0, 0.0, math.sin(0.25), math.cos(0.25)))
0.5
>>> _yaw((1.0, 0.0, 0.0, 0.0)) is None
True
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kb_expect.base.files import os_problem, output_file, show_path
from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.errors import InputError
from kb_expect.ontology.hierarchy import KNOWROB_NS
from kb_expect.scene.shapes import Box, aabb
from kb_expect.scene.transforms import Pose, check_quaternion

__all__ = ["MapPart", "MapImport", "DEFAULT_MAP_IMPORT", "SOMA_TYPES", "read_map",
           "map_to_world", "world_yaml", "import_map", "summary"]

SOMA_NS = "http://www.ease-crc.org/ont/SOMA.owl#"
DUL_NS = "http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#"

SOMA_TYPES: Mapping[str, str] = {
    "Drawer": "Drawer", "Refrigerator": "Refrigerator", "Dishwasher": "Dishwasher",
    "Cupboard": "Cupboard", "Countertop": "Counter", "Stove": "Stove", "Oven": "Oven",
    "Door": "Door", "Sink": "Sink", "Table": "Table", "Shelf": "Shelf",
    "DesignedHandle": "Handle", "Wall": "Wall",
}
"""SOMA type (local name) → household class. Classes the household ontology lacks
(Handle, Wall, and any SOMA type not listed, under its own name) are declared in the
world's ``types`` as Fixtures."""



@dataclass(frozen=True, slots=True)
class MapImport:
    """The numbers by which a semantic map becomes a world (see the module docstring).

    The yaw read from a quaternion is rounded to
    :attr:`~kb_expect.base.tolerances.Tolerances.ndigits` decimals, so the output does not
    depend on the rounding of ``atan2`` (a quarter turn is ``1.570796326795``).

    Attributes
    ----------
    wall:
        Wall thickness of a hollow storage place, in metres (0.02); a box thinner than
        four walls gets walls a quarter of its smallest side.
    tilt:
        A quaternion whose ``x`` and ``y`` are both at most this (absolute, a component
        of a unit quaternion: about 2e-9 rad) turns about z alone (1e-9), so its storage
        region keeps a yaw; more, and the region gets the axis-aligned bounds of its
        inside.
    room_height:
        The ``kitchen`` region reaches at least this high, in metres (2.5), or to the
        highest part's top.
    """

    wall: float = 0.02
    tilt: float = 1e-9
    room_height: float = 2.5


DEFAULT_MAP_IMPORT = MapImport()
"""The numbers :func:`map_to_world` uses unless it is given others."""

_NAME = re.compile(r"^[A-Za-z_][\w.\-]*$")


@dataclass(frozen=True, slots=True)
class MapPart:
    """One part of the map: name, SOMA type, box centre, quaternion (x, y, z, w) and size
    (x = depth, y = width, z = height)."""

    name: str
    soma_type: str
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    size: tuple[float, float, float]


def _numbers(text: Any, count: int, what: str, file: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in str(text).split())
    except ValueError:
        raise InputError(f"{what}: expected {count} numbers, got {str(text)!r}",
                         file=file) from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise InputError(f"{what}: expected {count} finite numbers, got {str(text)!r}",
                         file=file)
    return values


def read_map(path: Path | str, *, max_bytes: int = 50_000_000) -> list[MapPart]:
    """The parts of a semantic map that have a pose and a box shape, sorted by name.

    Raises
    ------
    InputError
        When the file cannot be read or parsed, a pose or size is malformed, a quaternion
        is zero, or the map has no such parts.
    """
    from kb_expect.ontology.hierarchy import local_name, read_graph

    file = str(path)
    graph = read_graph(path, max_bytes=max_bytes)  # names the extra if rdflib is missing
    from rdflib import RDF, BNode, Namespace, URIRef
    soma, dul, knowrob = Namespace(SOMA_NS), Namespace(DUL_NS), Namespace(KNOWROB_NS)
    found: list[tuple[Any, str, tuple[float, ...], tuple[float, ...], tuple[float, ...]]] = []
    for ind in sorted(set(graph.subjects(soma.hasLocalization, None)), key=str):
        types = sorted(local_name(str(t)) for t in graph.objects(ind, RDF.type)
                       if str(t).startswith(SOMA_NS))
        label = local_name(str(ind)) if isinstance(ind, URIRef) else "an unnamed individual"
        region = graph.value(graph.value(ind, soma.hasLocalization), soma.hasSpaceRegion)
        box = None
        for shape in graph.objects(ind, soma.hasShape):
            for r in graph.objects(shape, dul.hasRegion):
                if (r, RDF.type, soma.BoxShape) in graph:
                    box = r
        if region is None or box is None or not types:
            continue
        translation = graph.value(region, knowrob.translation)
        quaternion = graph.value(region, knowrob.quaternion)
        if translation is None or quaternion is None:
            continue
        position = _numbers(translation, 3, f"{label}: knowrob:translation", file)
        q = _numbers(quaternion, 4, f"{label}: knowrob:quaternion (x y z w)", file)
        if not any(q):
            raise InputError(f"{label}: knowrob:quaternion is zero", file=file)
        try:
            q = tuple(check_quaternion(list(q)).tolist())  # unit, w >= 0
        except InputError as exc:
            raise InputError(f"{label}: knowrob:quaternion: {exc.message}", file=file) from None
        dims = []
        for prop in ("hasDepth", "hasWidth", "hasHeight"):
            value = graph.value(box, soma[prop])
            if value is None:
                raise InputError(f"{label}: its BoxShape has no SOMA:{prop}", file=file)
            (d,) = _numbers(value, 1, f"{label}: SOMA:{prop}", file)
            if d <= 0:
                raise InputError(f"{label}: SOMA:{prop} must be positive, got {d:g}",
                                 file=file)
            dims.append(d)
        name = local_name(str(ind)) if isinstance(ind, URIRef) else None
        if isinstance(ind, BNode) and isinstance(box, URIRef):
            name = re.sub(r"_shape_region\d*$", "", local_name(str(box))) or None
        found.append((name, types[0], position, q, tuple(dims)))
    if not found:
        raise InputError("no parts with a SOMA:hasLocalization pose and a SOMA:BoxShape: "
                         "not a KnowRob semantic map", file=file)
    taken = {f[0] for f in found if f[0] is not None}
    counters: dict[str, int] = {}
    parts: list[MapPart] = []
    for name, soma_type, at, quat, box_size in sorted(found, key=lambda f: (f[2], f[1])):
        if name is None or name in [p.name for p in parts]:
            while True:
                counters[soma_type] = counters.get(soma_type, 0) + 1
                name = f"{soma_type.lower()}_{counters[soma_type]}"
                if name not in taken:
                    break
        if not _NAME.match(name):
            raise InputError(f"part name {name!r} cannot be a world id", file=file)
        parts.append(MapPart(name, soma_type, (at[0], at[1], at[2]),
                             (quat[0], quat[1], quat[2], quat[3]),
                             (box_size[0], box_size[1], box_size[2])))
    return sorted(parts, key=lambda p: p.name)


def _yaw(q: Sequence[float], settings: MapImport = DEFAULT_MAP_IMPORT) -> float | None:
    """The turn about z of quaternion ``q`` (x, y, z, w), or ``None`` if it turns about
    another axis (more than ``settings.tilt``)."""
    x, y, z, w = q
    if abs(x) > settings.tilt or abs(y) > settings.tilt:
        return None
    return round(2.0 * math.atan2(z, w), DEFAULT_TOLERANCES.ndigits)


def _bounds(part: MapPart, size: Sequence[float] | None = None) -> tuple[list[float],
                                                                         list[float]]:
    """The world bounds of the part's box (or of a box of ``size`` at its pose)."""
    sx, sy, sz = size or part.size
    lo, hi = aabb(Box((sx, sy, sz)),
                  Pose(np.array(part.position), check_quaternion(list(part.orientation))))
    return lo.tolist(), hi.tolist()


def _hollow(size: Sequence[float], settings: MapImport = DEFAULT_MAP_IMPORT
            ) -> tuple[float, list[tuple[list[float], list[float]]]]:
    """The wall thickness and six walls (size, centre in the part's frame) of a box."""
    sx, sy, sz = size
    t = min(settings.wall, min(size) / 4)
    walls = [([sx, sy, t], [0.0, 0.0, -(sz - t) / 2]), ([sx, sy, t], [0.0, 0.0, (sz - t) / 2]),
             ([t, sy, sz - 2 * t], [-(sx - t) / 2, 0.0, 0.0]),
             ([t, sy, sz - 2 * t], [(sx - t) / 2, 0.0, 0.0]),
             ([sx - 2 * t, t, sz - 2 * t], [0.0, -(sy - t) / 2, 0.0]),
             ([sx - 2 * t, t, sz - 2 * t], [0.0, (sy - t) / 2, 0.0])]
    return t, walls


def map_to_world(parts: Sequence[MapPart], name: str, *,
                 settings: MapImport = DEFAULT_MAP_IMPORT) -> dict[str, Any]:
    """The world document (SPEC §2) for the map's parts (see the module docstring), with
    the wall thickness, tilt and room height of ``settings``."""
    from kb_expect.ontology.hierarchy import default_ontology

    onto = default_ontology()
    declared: dict[str, list[str]] = {}
    entities: list[dict[str, Any]] = []
    regions: list[dict[str, Any]] = []
    lo_all, hi_all = [math.inf] * 3, [-math.inf] * 3
    for part in parts:
        cls = SOMA_TYPES.get(part.soma_type, part.soma_type)
        if not onto.known(cls):
            declared[cls] = ["Fixture"]
        pose: dict[str, Any] = {"position": list(part.position)}
        if part.orientation != (0.0, 0.0, 0.0, 1.0):
            pose["orientation"] = list(part.orientation)
        entity: dict[str, Any] = {"id": part.name, "type": cls, "pose": pose}
        if onto.is_a(cls, "StoragePlace"):
            t, walls = _hollow(part.size, settings)
            entity["parts"] = [{"shape": {"box": {"size": s}}, "pose": {"position": c}}
                               for s, c in walls]
            inner = [s - 2 * t for s in part.size]
            yaw = _yaw(part.orientation, settings)
            if yaw is not None:
                box: dict[str, Any] = {"center": list(part.position), "size": inner}
                if yaw:
                    box["yaw"] = yaw
            else:
                lo, hi = _bounds(part, inner)
                box = {"center": [(a + b) / 2 for a, b in zip(lo, hi)],
                       "size": [b - a for a, b in zip(lo, hi)]}
            regions.append({"id": f"{part.name}_inside", "type": cls, "box": box})
        else:
            entity["shape"] = {"box": {"size": list(part.size)}}
        entity["mass"] = 0
        entities.append(entity)
        lo, hi = _bounds(part)
        lo_all = [min(a, b) for a, b in zip(lo_all, lo)]
        hi_all = [max(a, b) for a, b in zip(hi_all, hi)]
    top = max(settings.room_height, hi_all[2])
    kitchen = {"id": "kitchen", "type": "Kitchen",
               "box": {"center": [(lo_all[0] + hi_all[0]) / 2, (lo_all[1] + hi_all[1]) / 2,
                                  top / 2],
                       "size": [hi_all[0] - lo_all[0], hi_all[1] - lo_all[1], top]}}
    doc: dict[str, Any] = {"format": "kb-expect/world@1", "name": name}
    if declared:
        doc["types"] = dict(sorted(declared.items()))
    doc["regions"] = [kitchen, *sorted(regions, key=lambda r: r["id"])]
    doc["entities"] = entities
    return doc


def _num(x: float) -> str:
    value = round(float(x), 6)
    if value == 0:
        value = 0.0
    return repr(value)


def _flow(value: Any) -> str:
    """``value`` in YAML flow style, numbers rounded to 6 decimals."""
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return _num(value)
    return str(value)


def world_yaml(doc: Mapping[str, Any], source: str) -> str:
    """The world document as YAML text, one region or entity a block, with a header."""
    lines = [f"# Imported from {source} by `kb-expect import-map`:",
             "# regenerate it rather than editing by hand.",
             "# See kb_expect/io/semantic_map.py for the conventions: translation = box centre,",
             "# quaternion x y z w, box depth/width/height along local x/y/z; storage places",
             "# are hollow boxes with a region <id>_inside.",
             f"format: {doc['format']}", f"name: {doc['name']}"]
    if "types" in doc:
        lines.append("types:")
        lines += [f"  {k}: {_flow(v)}" for k, v in doc["types"].items()]
    lines.append("regions:")
    for r in doc["regions"]:
        lines += [f"  - id: {r['id']}", f"    type: {r['type']}", f"    box: {_flow(r['box'])}"]
    lines.append("entities:")
    for e in doc["entities"]:
        lines += [f"  - id: {e['id']}", f"    type: {e['type']}", f"    pose: {_flow(e['pose'])}"]
        if "shape" in e:
            lines.append(f"    shape: {_flow(e['shape'])}")
        else:
            lines.append("    parts:")
            lines += [f"      - {_flow(p)}" for p in e["parts"]]
        lines.append(f"    mass: {e['mass']}")
    return "\n".join(lines) + "\n"


def summary(text: str) -> dict[str, Any]:
    """What a world made by :func:`import_map` holds: its name and how many entities,
    regions and storage regions (``<id>_inside``)."""
    import yaml

    doc = yaml.safe_load(text)
    regions = doc.get("regions", [])
    return {"world": doc["name"], "entities": len(doc.get("entities", [])),
            "regions": len(regions),
            "storage_regions": sum(r["id"].endswith("_inside") for r in regions)}


def import_map(owl: Path | str, out: Path | str | None = None, *, name: str | None = None,
               source_label: str | None = None) -> str:
    """Convert the map ``owl`` to world YAML; write it to ``out`` if given; return it.

    ``source_label`` is how the header names the map (default: its file name, so the
    output does not depend on the working directory).
    The result is checked by loading it with :func:`kb_expect.io.world.parse_world`.
    """
    import yaml

    from kb_expect.io.world import parse_world
    from kb_expect.ontology.hierarchy import default_ontology

    owl = Path(owl)
    parts = read_map(owl)
    doc = map_to_world(parts, name or (Path(out).stem if out is not None else owl.stem))
    text = world_yaml(doc, source_label or owl.name)
    parse_world(yaml.safe_load(text), ontology=default_ontology())  # the world is valid
    if out is not None:
        target = output_file(out, "--out")
        try:
            target.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise InputError(f"{show_path(target)}: cannot be written: {os_problem(exc)}",
                             field="--out") from None
    return text
