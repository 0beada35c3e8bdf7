"""Hypothesis strategies for hostile and careless input: world documents (SPEC §2) and
event lines (SPEC §3), valid in shape and then mutated.

A generated value is plain data (dicts, lists, strings, numbers) that may hold *markers*:
small objects standing for a value that is cheap to describe but big, deep or unusual to
hold (:class:`Deep` nesting thousands of levels, a YAML alias :class:`Bomb`, a
:class:`Long` string, a :class:`Raw` YAML/JSON token such as ``.nan``, a mapping with a
:class:`DupKeys` repeated key). Markers keep hypothesis' reports short and its shrinking
cheap; three functions turn them into what a loader reads:

* :func:`materialize`: Python objects, for ``parse_world(doc)`` and friends;
* :func:`to_json`: JSON text (``NaN``, huge integers, repeated keys as written);
* :func:`to_yaml`: YAML text (``.nan``, anchors and aliases, escaped NULs), block style
  for the top level and the items of its lists, so errors have lines to name.

Mesh files are named, not generated: :func:`write_meshes` writes the small set of
:data:`MESH_FILES` (a good cube, a cube at 1e150 m, NaN vertices, garbage, a symlink loop,
a folder, ...) into a folder, and the strategies name them relative to the world file.

The hypothesis settings profiles of the fuzz suite are here too (:func:`fuzz_settings`):
``ci`` (deterministic, small) by default, ``long`` when ``KB_EXPECT_FUZZ=long``.
"""

from __future__ import annotations

import copy
import json
import math
import os
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st

__all__ = [
    "PROFILE", "fuzz_settings", "Deep", "Bomb", "Long", "Raw", "DupKeys", "materialize",
    "to_json", "to_yaml", "MESH_FILES", "write_meshes", "worlds", "mutated_worlds", "edge_worlds",
    "event_docs", "mutated_events", "event_lines", "event_streams", "EVENT_WORLD",
    "bad_values", "has_marker",
]

WORLD_FORMAT = "kb-expect/world@1"

# -- settings profiles ------------------------------------------------------------------------

PROFILE = "long" if os.environ.get("KB_EXPECT_FUZZ", "").strip().lower() == "long" else "ci"
"""``ci`` unless the environment says ``KB_EXPECT_FUZZ=long`` (a long hand pass)."""

# ci: deterministic, and no shrinking (a failing example is reported as drawn, so that a
# failure costs no more time than a pass; the long profile shrinks).
settings.register_profile("kb-expect-fuzz-ci", derandomize=True, max_examples=100,
                          deadline=None, database=None, print_blob=True,
                          phases=(Phase.explicit, Phase.reuse, Phase.generate),
                          suppress_health_check=list(HealthCheck))
settings.register_profile("kb-expect-fuzz-long", derandomize=False, max_examples=5000,
                          deadline=None, database=None, print_blob=True,
                          suppress_health_check=list(HealthCheck))


def fuzz_settings(ci: int, long: int) -> settings:
    """The settings of one fuzz test: the active profile with its own number of examples.

    Used as a decorator, so the suite never loads a profile globally (the project's
    ``tests/conftest.py`` owns the global one).
    """
    parent = settings.get_profile(f"kb-expect-fuzz-{PROFILE}")
    return settings(parent, max_examples=ci if PROFILE == "ci" else long)


# -- markers ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Deep:
    """A value nested ``depth`` levels: ``[[[...leaf...]]]`` (``list``), ``{"k": {"k":
    ...}}`` (``dict``) or both in turn (``mixed``)."""

    depth: int
    kind: str = "list"
    leaf: Any = 0


@dataclass(frozen=True)
class Bomb:
    """A YAML "billion laughs": ``levels`` anchored lists, each holding ``width`` aliases of
    the one before; expanded, ``width ** levels`` leaves. As Python objects: the same
    sharing PyYAML makes. In JSON (no aliases): expanded when small, else an empty list."""

    levels: int
    width: int


@dataclass(frozen=True)
class Long:
    """``text`` repeated ``n`` times."""

    text: str
    n: int


@dataclass(frozen=True)
class Raw:
    """A token that only YAML or JSON text can say, by name (see :data:`RAW`)."""

    name: str


@dataclass(frozen=True)
class DupKeys:
    """A mapping whose text repeats a key; as a Python object the last value wins (what
    ``json.loads`` and a plain YAML loader would give)."""

    pairs: tuple[tuple[str, Any], ...]


_NAN, _INF = float("nan"), float("inf")

RAW: dict[str, tuple[str, str, Callable[[], Any]]] = {
    # name: (YAML text, JSON text, the Python value a permissive loader gives)
    "nan": (".nan", "NaN", lambda: _NAN),
    "inf": (".inf", "Infinity", lambda: _INF),
    "-inf": ("-.inf", "-Infinity", lambda: -_INF),
    "overflow": ("1.0e+999", "1e999", lambda: _INF),
    "-overflow": ("-1.0e+999", "-1e999", lambda: -_INF),
    "null": ("~", "null", lambda: None),
    "yes": ("yes", "true", lambda: True),
    "date": ("2001-12-14", '"2001-12-14"', lambda: __import__("datetime").date(2001, 12, 14)),
    "binary": ("!!binary aGVsbG8=", '"aGVsbG8="', lambda: b"hello"),
    "set": ("!!set {a, b}", '["a", "b"]', lambda: {"a", "b"}),
    "hex": ("0x1F", "31", lambda: 31),
    "octal_looking": ("0777", "777", lambda: 511),
    "sexagesimal": ("190:20:30", "685230", lambda: 685230),
    "omap": ("!!omap [a: 1, b: 2]", '[["a", 1], ["b", 2]]', lambda: [("a", 1), ("b", 2)]),
}

MARKERS = (Deep, Bomb, Long, Raw, DupKeys)


def has_marker(value: Any, kinds: tuple[type, ...] = MARKERS) -> bool:
    """Whether ``value`` holds a marker of one of ``kinds``."""
    if isinstance(value, kinds):
        return True
    if isinstance(value, dict):
        return any(has_marker(v, kinds) for v in value.values())
    if isinstance(value, list):
        return any(has_marker(v, kinds) for v in value)
    if isinstance(value, DupKeys):
        return any(has_marker(v, kinds) for _, v in value.pairs)
    return False


def _deep_object(d: Deep) -> Any:
    value = materialize(d.leaf)
    for level in range(d.depth):  # built from the inside out: no recursion
        as_list = d.kind == "list" or (d.kind == "mixed" and level % 2 == 0)
        value = [value] if as_list else {"k": value}
    return value


def _bomb_object(b: Bomb) -> list[Any]:
    level: list[Any] = ["x"] * b.width
    levels = [level]
    for _ in range(b.levels - 1):
        level = [level] * b.width  # the same list object, as an alias is
        levels.append(level)
    return levels


def materialize(value: Any) -> Any:
    """``value`` with its markers turned into the Python objects they stand for."""
    if isinstance(value, dict):
        return {k: materialize(v) for k, v in value.items()}
    if isinstance(value, list):
        return [materialize(v) for v in value]
    if isinstance(value, Deep):
        return _deep_object(value)
    if isinstance(value, Bomb):
        return _bomb_object(value)
    if isinstance(value, Long):
        return value.text * value.n
    if isinstance(value, Raw):
        return RAW[value.name][2]()
    if isinstance(value, DupKeys):
        return {k: materialize(v) for k, v in value.pairs}
    return value


# -- text -------------------------------------------------------------------------------------

def _json_string(s: str, ascii: bool) -> str:
    try:
        text = json.dumps(s, ensure_ascii=ascii)
        text.encode("utf-8")
        return text
    except UnicodeEncodeError:  # a lone surrogate: only an escape can say it
        return json.dumps(s, ensure_ascii=True)


def _json_number(x: float | int) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)  # may be 400 digits: JSON has no limit
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "Infinity" if x > 0 else "-Infinity"
    return repr(x)


def to_json(value: Any, *, ascii: bool = True) -> str:
    """JSON text of ``value`` (markers written as themselves)."""
    out: list[str] = []
    _emit_json(value, out, ascii)
    return "".join(out)


def _emit_json(v: Any, out: list[str], ascii: bool) -> None:
    if isinstance(v, dict) or isinstance(v, DupKeys):
        pairs = v.pairs if isinstance(v, DupKeys) else tuple(v.items())
        out.append("{")
        for i, (k, x) in enumerate(pairs):
            if i:
                out.append(", ")
            out.append(_json_string(str(k), ascii))
            out.append(": ")
            _emit_json(x, out, ascii)
        out.append("}")
    elif isinstance(v, list):
        out.append("[")
        for i, x in enumerate(v):
            if i:
                out.append(", ")
            _emit_json(x, out, ascii)
        out.append("]")
    elif isinstance(v, Deep):
        opens, closes = [], []
        for level in range(v.depth):
            as_list = v.kind == "list" or (v.kind == "mixed" and level % 2 == 0)
            opens.append("[" if as_list else '{"k": ')
            closes.append("]" if as_list else "}")
        out.append("".join(reversed(opens)))
        _emit_json(v.leaf, out, ascii)
        out.append("".join(closes))
    elif isinstance(v, Bomb):
        if v.width ** v.levels <= 20_000:
            out.append(json.dumps(_bomb_object(v)))
        else:
            out.append("[]")
    elif isinstance(v, Long):
        out.append(_json_string(v.text * v.n, ascii))
    elif isinstance(v, Raw):
        out.append(RAW[v.name][1])
    elif isinstance(v, str):
        out.append(_json_string(v, ascii))
    elif v is None:
        out.append("null")
    elif isinstance(v, (int, float)):
        out.append(_json_number(v))
    else:
        raise TypeError(f"cannot write {type(v).__name__} as JSON")


def _yaml_float(x: float) -> str:
    if math.isnan(x):
        return ".nan"
    if math.isinf(x):
        return ".inf" if x > 0 else "-.inf"
    return yaml.safe_dump(x).split("\n", 1)[0]  # PyYAML's own form: 1.0e+200, never 1e200


_YAML_ESCAPES = {"\0": "\\0", "\a": "\\a", "\b": "\\b", "\t": "\\t", "\n": "\\n",
                 "\v": "\\v", "\f": "\\f", "\r": "\\r", "\x1b": "\\e", '"': '\\"',
                 "\\": "\\\\", "\x85": "\\N", "\xa0": "\\_", "\u2028": "\\L",
                 "\u2029": "\\P"}


def _yaml_string(s: str) -> str:
    """``s`` as a YAML double-quoted scalar: printable characters as they are (UTF-8), the
    rest as YAML escapes (``\\0``, ``\\N``, ``\\xXX``, ``\\uXXXX``, ``\\UXXXXXXXX``; a lone
    surrogate as ``\\uD800``, which PyYAML reads back as that surrogate)."""
    out = []
    for ch in s:
        esc = _YAML_ESCAPES.get(ch)
        if esc is not None:
            out.append(esc)
        elif ch.isprintable() and not 0xD800 <= ord(ch) <= 0xDFFF and ch != "\ufeff":
            out.append(ch)
        elif ord(ch) < 0x100:
            out.append(f"\\x{ord(ch):02X}")
        elif ord(ch) < 0x10000:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(f"\\U{ord(ch):08X}")
    return '"' + "".join(out) + '"'


class _YamlWriter:
    def __init__(self) -> None:
        self.anchors = 0

    def flow(self, v: Any, out: list[str]) -> None:
        if isinstance(v, dict) or isinstance(v, DupKeys):
            pairs = v.pairs if isinstance(v, DupKeys) else tuple(v.items())
            out.append("{")
            for i, (k, x) in enumerate(pairs):
                if i:
                    out.append(", ")
                out.append(_yaml_string(str(k)))
                out.append(": ")
                self.flow(x, out)
            out.append("}")
        elif isinstance(v, list):
            out.append("[")
            for i, x in enumerate(v):
                if i:
                    out.append(", ")
                self.flow(x, out)
            out.append("]")
        elif isinstance(v, Deep):
            opens, closes = [], []
            for level in range(v.depth):
                as_list = v.kind == "list" or (v.kind == "mixed" and level % 2 == 0)
                opens.append("[" if as_list else '{"k": ')
                closes.append("]" if as_list else "}")
            out.append("".join(reversed(opens)))
            self.flow(v.leaf, out)
            out.append("".join(closes))
        elif isinstance(v, Bomb):
            self.anchors += 1
            name = f"b{self.anchors}"
            levels = ["&" + name + "_0 [" + ", ".join(["x"] * v.width) + "]"]
            for j in range(1, v.levels):
                levels.append(f"&{name}_{j} [" + ", ".join([f"*{name}_{j - 1}"] * v.width)
                              + "]")
            out.append("[" + ", ".join(levels) + "]")
        elif isinstance(v, Long):
            out.append(_yaml_string(v.text * v.n))
        elif isinstance(v, Raw):
            out.append(RAW[v.name][0])
        elif isinstance(v, str):
            out.append(_yaml_string(v))
        elif v is None:
            out.append("null")
        elif isinstance(v, bool):
            out.append("true" if v else "false")
        elif isinstance(v, int):
            out.append(str(v))
        elif isinstance(v, float):
            out.append(_yaml_float(v))
        else:
            raise TypeError(f"cannot write {type(v).__name__} as YAML")

    def text(self, v: Any) -> str:
        flow = self.flow
        if not (isinstance(v, dict) or isinstance(v, DupKeys)) or not v:
            out: list[str] = []
            flow(v, out)
            return "".join(out) + "\n"
        pairs = v.pairs if isinstance(v, DupKeys) else tuple(v.items())
        lines: list[str] = []
        for k, x in pairs:
            key = _yaml_string(str(k))
            if isinstance(x, list) and x:
                lines.append(f"{key}:")
                for item in x:
                    out = []
                    if isinstance(item, dict) and item:  # one item, one key a line
                        for j, (ik, iv) in enumerate(item.items()):
                            out = []
                            flow(iv, out)
                            lead = "  - " if j == 0 else "    "
                            lines.append(f"{lead}{_yaml_string(str(ik))}: {''.join(out)}")
                    else:
                        flow(item, out)
                        lines.append(f"  - {''.join(out)}")
            else:
                out = []
                flow(x, out)
                lines.append(f"{key}: {''.join(out)}")
        return "\n".join(lines) + "\n"


def to_yaml(value: Any) -> str:
    """YAML text of ``value`` (markers written as themselves)."""
    return _YamlWriter().text(value)


# -- meshes -----------------------------------------------------------------------------------

_CUBE_V = [(x, y, z) for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (-0.05, 0.05)]
_CUBE_F = [(1, 2, 4), (1, 4, 3), (5, 7, 8), (5, 8, 6), (1, 5, 6), (1, 6, 2),
           (3, 4, 8), (3, 8, 7), (1, 3, 7), (1, 7, 5), (2, 6, 8), (2, 8, 4)]


def _obj(vertices: list[Any], faces: list[tuple[int, int, int]]) -> str:
    return "".join(f"v {x} {y} {z}\n" for x, y, z in vertices) + \
        "".join(f"f {a} {b} {c}\n" for a, b, c in faces)


def _stl(vertices: list[tuple[float, float, float]], faces: list[tuple[int, int, int]],
         count: int | None = None) -> bytes:
    body = b"".join(struct.pack("<12fH", 0, 0, 0, *vertices[a - 1], *vertices[b - 1],
                                *vertices[c - 1], 0) for a, b, c in faces)
    return b"kb-expect fuzz".ljust(80, b" ") + struct.pack(
        "<I", len(faces) if count is None else count) + body


MESH_FILES: dict[str, str] = {
    "cube.obj": "a closed 10 cm cube",
    "cube.stl": "the same cube as binary STL",
    "CUBE.OBJ": "the cube, upper-case suffix",
    "huge.obj": "a cube with corners at ±1e150 m",
    "far.obj": "a 10 cm cube 1e6 m from its origin",
    "tiny.obj": "a cube 1e-12 m wide",
    "nanv.obj": "a vertex that is nan",
    "infv.obj": "a vertex that is inf",
    "flat.obj": "four vertices in one plane (no volume)",
    "three.obj": "three vertices, one face",
    "badidx.obj": "a face naming vertex 99 of 8",
    "negidx.obj": "faces with negative (relative) indices",
    "empty.obj": "an empty file",
    "garbage.obj": "text that is no OBJ",
    "garbage.stl": "bytes that are no STL",
    "liar.stl": "a binary STL header claiming 4 billion faces",
    "cube.txt": "a cube with the wrong suffix",
    "folder.obj": "a folder",
    "loop.obj": "a symbolic link to itself",
    "dangling.obj": "a symbolic link to nothing",
    "missing.obj": "no such file",
    "../outside.obj": "a cube outside the world's folder",
    "/etc/passwd": "a system file",
    "sub/../cube.obj": "the cube, through a detour",
    "": "an empty name",
}
GOOD_MESHES = ("cube.obj", "cube.stl", "sub/../cube.obj")


def write_meshes(folder: Path) -> Path:
    """Write :data:`MESH_FILES` into ``folder`` (a world file's folder); return it."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sub").mkdir(exist_ok=True)
    cube = _obj(_CUBE_V, _CUBE_F)
    (folder / "cube.obj").write_text(cube)
    (folder / "CUBE.OBJ").write_text(cube)
    (folder / "cube.txt").write_text(cube)
    (folder / "cube.stl").write_bytes(_stl(_CUBE_V, _CUBE_F))
    (folder / "huge.obj").write_text(_obj([tuple(c * 2e151 for c in v) for v in _CUBE_V],
                                          _CUBE_F))
    (folder / "far.obj").write_text(_obj([(x + 1e6, y, z) for x, y, z in _CUBE_V], _CUBE_F))
    (folder / "tiny.obj").write_text(_obj([tuple(c * 2e-11 for c in v) for v in _CUBE_V],
                                          _CUBE_F))
    (folder / "nanv.obj").write_text(_obj([("nan", 0, 0)] + _CUBE_V[1:], _CUBE_F))
    (folder / "infv.obj").write_text(_obj([("inf", 0, 0)] + _CUBE_V[1:], _CUBE_F))
    (folder / "flat.obj").write_text(_obj([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)],
                                          [(1, 2, 3), (2, 4, 3)]))
    (folder / "three.obj").write_text(_obj([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(1, 2, 3)]))
    (folder / "badidx.obj").write_text(_obj(_CUBE_V, _CUBE_F + [(1, 2, 99)]))
    (folder / "negidx.obj").write_text(_obj(_CUBE_V, [(-1, -2, -3), (-8, -7, -6)]))
    (folder / "empty.obj").write_text("")
    (folder / "garbage.obj").write_text("this is no mesh\nv x y z\nf a b c\n\0\0\n")
    (folder / "garbage.stl").write_bytes(bytes(range(256)) * 3)
    (folder / "liar.stl").write_bytes(_stl(_CUBE_V, _CUBE_F[:2], count=0xFFFFFFFF))
    (folder / "folder.obj").mkdir(exist_ok=True)
    for name, target in (("loop.obj", "loop.obj"), ("dangling.obj", "nothing/here.obj")):
        link = folder / name
        if not link.is_symlink():
            os.symlink(target, link)
    (folder.parent / "outside.obj").write_text(cube)
    return folder


# -- the parts of a world ---------------------------------------------------------------------

ENTITY_TYPES = ("Table", "Cup", "Milk", "Plate", "Bowl", "Door", "Shelf", "Furniture")
REGION_TYPES = ("Kitchen", "Refrigerator", "LivingRoom", "Room")
AGENT_TYPES = ("Person", "Robot")

coord = st.floats(-5.0, 5.0, allow_nan=False)
extent = st.floats(0.01, 2.0, allow_nan=False)


def vec3(elem: st.SearchStrategy[float] = coord) -> st.SearchStrategy[list[float]]:
    return st.lists(elem, min_size=3, max_size=3)


quaternions = st.one_of(
    st.just([0.0, 0.0, 0.0, 1.0]),
    st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=4, max_size=4).filter(
        lambda q: sum(x * x for x in q) > 1e-3),
)


@st.composite
def poses(draw: Any) -> dict[str, Any]:
    pose: dict[str, Any] = {"position": draw(vec3())}
    if draw(st.booleans()):
        pose["orientation"] = draw(quaternions)
    return pose


def simple_shapes() -> st.SearchStrategy[dict[str, Any]]:
    return st.one_of(
        st.builds(lambda s: {"box": {"size": s}}, vec3(extent)),
        st.builds(lambda r, h: {"cylinder": {"radius": r, "height": h}}, extent, extent),
        st.builds(lambda r: {"sphere": {"radius": r}}, extent),
    )


@st.composite
def mesh_shapes(draw: Any) -> dict[str, Any]:
    names = st.sampled_from(sorted(MESH_FILES))
    file = draw(st.one_of(st.sampled_from(GOOD_MESHES), names) if draw(st.booleans())
                else st.sampled_from(GOOD_MESHES))
    mesh: dict[str, Any] = {"file": file}
    if draw(st.booleans()):
        mesh["scale"] = draw(st.floats(0.1, 10.0))
    return {"mesh": mesh}


def shapes(meshes: bool = True) -> st.SearchStrategy[dict[str, Any]]:
    return st.one_of(simple_shapes(), mesh_shapes()) if meshes else simple_shapes()


state_values = st.one_of(st.booleans(), st.integers(-10, 10), st.text(max_size=8),
                         st.floats(-1e3, 1e3))
facts = st.dictionaries(st.text(min_size=1, max_size=8), st.recursive(
    state_values, lambda inner: st.lists(inner, max_size=3)
    | st.dictionaries(st.text(min_size=1, max_size=5), inner, max_size=3), max_leaves=6),
    max_size=4)


@st.composite
def entities(draw: Any, eid: str, meshes: bool = True) -> dict[str, Any]:
    ent: dict[str, Any] = {"id": eid, "type": draw(st.sampled_from(ENTITY_TYPES)),
                           "pose": draw(poses())}
    if draw(st.integers(0, 4)) == 0:
        parts = draw(st.lists(st.builds(lambda s, p: {"shape": s, "pose": p},
                                        shapes(meshes), poses()), min_size=1, max_size=3))
        ent["parts"] = parts
    else:
        ent["shape"] = draw(shapes(meshes))
    ent["mass"] = draw(st.one_of(st.just(0), st.floats(0.01, 50.0)))
    if draw(st.booleans()):
        ent["friction"] = draw(st.floats(0.0, 2.0))
    if draw(st.booleans()):
        ent["state"] = draw(facts)
    return ent


@st.composite
def regions(draw: Any, rid: str) -> dict[str, Any]:
    box: dict[str, Any] = {"center": draw(vec3()), "size": draw(vec3(extent.map(lambda x: 3 * x)))}
    if draw(st.booleans()):
        box["yaw"] = draw(st.floats(-math.pi, math.pi))
    return {"id": rid, "type": draw(st.sampled_from(REGION_TYPES)), "box": box}


@st.composite
def agents(draw: Any, aid: str) -> dict[str, Any]:
    ag: dict[str, Any] = {"id": aid, "type": draw(st.sampled_from(AGENT_TYPES))}
    if draw(st.booleans()):
        ag["position"] = draw(vec3())
    else:
        ag["pose"] = draw(poses())
    return ag


@st.composite
def worlds(draw: Any, meshes: bool = True, max_entities: int = 5) -> dict[str, Any]:
    """A world document of valid shape (SPEC §2): it may still be refused (an entity of a
    mesh that is no mesh file, ...) but only for what the world says."""
    doc: dict[str, Any] = {"format": WORLD_FORMAT}
    if draw(st.booleans()):
        doc["name"] = draw(st.text(alphabet=st.characters(codec="utf-8"), min_size=1,
                                   max_size=12))
    if draw(st.booleans()):
        doc["time"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 10.0), st.floats(0.0, 1e6)))
    if draw(st.booleans()):
        doc["context"] = draw(facts)
    if draw(st.booleans()):
        doc["types"] = draw(st.sampled_from([
            {"FuzzToaster": ["Appliance", "KitchenItem"]}, {"FuzzGadget": []},
            {"FuzzMug": ["Cup"], "FuzzTallMug": ["FuzzMug"]}]))
    if draw(st.booleans()):
        doc["regions"] = [draw(regions(f"r{i}")) for i in range(draw(st.integers(0, 2)))]
    doc["entities"] = [draw(entities(f"e{i}", meshes))
                       for i in range(draw(st.integers(0, max_entities)))]
    if draw(st.booleans()):
        doc["agents"] = [draw(agents(f"a{i}")) for i in range(draw(st.integers(0, 2)))]
    if draw(st.integers(0, 5)) == 0:
        doc["floor"] = "none"
    return doc


# -- bad values -------------------------------------------------------------------------------

extreme_numbers = st.sampled_from([
    1e308, -1e308, 1e200, -1e200, 1e-320, -1e-320, 5e-324, 2.2250738585072014e-308, -0.0,
    1e16, 1e10, -1e10, 10**400, -10**400, 2**53 + 1, 2**63, -(2**63), 2**64, 10**20,
    1.7976931348623157e308,
]) | st.sampled_from([Raw("nan"), Raw("inf"), Raw("-inf"), Raw("overflow"),
                      Raw("-overflow")])

wrong_types: st.SearchStrategy[Any] = st.sampled_from([
    None, True, False, 0, -1, 1.5, "text", "", [], {}, [1, 2], [1, 2, 3, 4], {"a": 1}, [[]],
    [None, None, None], ["1", "2", "3"], [True, False, True],
]) | st.sampled_from([Raw(n) for n in ("null", "yes", "date", "binary", "set", "hex",
                                        "octal_looking", "sexagesimal", "omap")])

odd_strings = st.sampled_from([
    "\0", "a\0b", "cup_1\0", "\ud800", "x\udfffy", "\u202ecup_1", "\u200f", "\ufeffcup_1",
    "\u0085", "\u2028", "a\nb", "a\r\nb", "\t", " ", "cup 1", "\x1b[31mred\x1b[0m", "\x7f",
    "\ufffe", "\U0001f600", "e\u0301", "İ", "floor", "kitchen", "..", "../../etc/passwd",
    "%s%n%x", "{0}", "'\"", "\\", "NaN", "Infinity", "~", "null", "0x10",
]) | st.text(max_size=20) | st.builds(Long, st.sampled_from(["a", "\u00e9", "\0", "\ud800"]),
                                      st.integers(1_000, 200_000))

deep_values = st.builds(Deep, st.one_of(st.integers(20, 100), st.integers(100, 3000),
                                        st.sampled_from([5_000, 100_000])),
                        st.sampled_from(["list", "dict", "mixed"]),
                        st.sampled_from([0, "x", 1.5, None]))

bombs = st.builds(Bomb, st.integers(2, 6), st.integers(2, 8)).filter(
    lambda b: b.width ** b.levels <= 300_000)


def bad_values(*, deep: bool = True) -> st.SearchStrategy[Any]:
    """A value that a careless or hostile input puts where another belongs."""
    parts: list[st.SearchStrategy[Any]] = [wrong_types, extreme_numbers, odd_strings,
             st.lists(extreme_numbers, min_size=1, max_size=4),
             st.lists(extreme_numbers, min_size=3, max_size=3)]
    if deep:
        parts += [deep_values, bombs]
    # a copy each time: sampled_from hands out the same list or dict object, which a later
    # mutation would change (and could put inside itself)
    return st.one_of(*parts).map(copy.deepcopy)


# -- mutation ---------------------------------------------------------------------------------

def _slots(value: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """The paths (keys and indices) of every value below ``value``, markers excluded."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield path + (k,)
            yield from _slots(v, path + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield path + (i,)
            yield from _slots(v, path + (i,))


def _get(doc: Any, path: tuple[Any, ...]) -> Any:
    for k in path:
        doc = doc[k]
    return doc


_OPS = ("replace", "replace", "replace", "delete", "unknown_key", "dup_key", "dup_item",
        "rename_key", "empty")


@st.composite
def mutated(draw: Any, base: st.SearchStrategy[Any], max_mutations: int = 3,
            deep: bool = True) -> Any:
    """A value of ``base`` with 1 to ``max_mutations`` careless or hostile changes: a field
    replaced by a wrong type or an extreme number, odd unicode, deep nesting, an alias bomb,
    a key left out, an unknown key, a repeated key or item, an odd key."""
    doc = copy.deepcopy(draw(base))
    for _ in range(draw(st.integers(1, max_mutations))):
        slots = list(_slots(doc))
        if not slots or draw(st.integers(0, 40)) == 0:  # the whole document
            return draw(bad_values(deep=deep))
        path = draw(st.sampled_from(slots))
        parent, key = _get(doc, path[:-1]), path[-1]
        value = parent[key]
        op = draw(st.sampled_from(_OPS))
        if op == "replace":
            parent[key] = draw(bad_values(deep=deep))
        elif op == "delete":
            del parent[key]
        elif op == "unknown_key" and isinstance(value, dict):
            value[draw(st.sampled_from(["colour", "Format", "id ", "", "__class__"])
                       | odd_strings.filter(lambda s: isinstance(s, str)))] = \
                draw(bad_values(deep=False) | state_values.map(copy.deepcopy))
        elif op == "dup_key" and isinstance(value, dict) and value:
            k = draw(st.sampled_from(sorted(value, key=str)))
            other = draw(bad_values(deep=False) | st.just(copy.deepcopy(value[k])))
            pairs = tuple(value.items())
            parent[key] = DupKeys(pairs + ((k, other),) if draw(st.booleans())
                                  else ((k, other),) + pairs)
        elif op == "dup_item" and isinstance(value, list) and value:
            value.append(copy.deepcopy(draw(st.sampled_from(value))))
        elif op == "rename_key" and isinstance(parent, dict):
            new = draw(odd_strings.filter(lambda s: isinstance(s, str)))
            if new not in parent:
                parent[new] = parent.pop(key)
        elif op == "empty" and isinstance(value, (list, dict)):
            parent[key] = type(value)()
        else:
            parent[key] = draw(bad_values(deep=deep))
    return doc


@st.composite
def world_specials(draw: Any) -> dict[str, Any]:
    """Worlds built around one known weak spot: bad ``types``, agents of object types,
    far or huge bodies, meshes at extreme scales, deep or bomb-shaped context."""
    doc = draw(worlds(max_entities=2))
    kind = draw(st.integers(0, 7))
    if kind == 0:
        doc["types"] = draw(st.sampled_from([
            {"Cup": ["Floor"]}, {"A1": ["B1"], "B1": ["A1"]}, {"Zed": ["Zed"]},
            {"Gadget": ["NoSuchClass"]}, {"Gadget": "Appliance"}, {"": ["Cup"]},
            {"Floor": ["Cup"]}, {"Thing": ["Thing", "Cup"]}, {"Agent": ["Cup"]},
            {"Person": ["Furniture"]}]))
        doc.setdefault("entities", []).append(
            {"id": "t0", "type": draw(st.sampled_from(["Cup", "A1", "Zed", "Gadget", "Thing"])),
             "pose": {"position": [0, 0, 0.5]}, "shape": {"sphere": {"radius": 0.05}},
             "mass": 1})
    elif kind == 1:
        doc["agents"] = [{"id": "ag", "type": draw(st.sampled_from(
            ["Cup", "Table", "Kitchen", "Floor", "Agent", "Thing"])), "position": [0, 0, 0]}]
    elif kind == 2:
        big = draw(st.sampled_from([1e4, 1.0001e4, 1e5, 1e200, 1e308, -1e200]))
        doc["entities"].append({"id": "far", "type": "Cup", "pose": {"position": [big, 0, 0]},
                                "shape": {"box": {"size": [0.1, 0.1, 0.1]}}, "mass": 1})
    elif kind == 3:
        size = draw(st.sampled_from([1e3, 1.001e3, 1e6, 1e200, 1e-6, 1e-7, 1e-300, 5e-324]))
        doc["entities"].append({"id": "odd", "type": "Cup", "pose": {"position": [0, 0, 1]},
                                "shape": draw(st.sampled_from([
                                    {"box": {"size": [size, 0.1, 0.1]}},
                                    {"sphere": {"radius": size}},
                                    {"cylinder": {"radius": 0.1, "height": size}}])),
                                "mass": draw(st.sampled_from([1, 1e5, 1.1e5, 1e300]))})
    elif kind == 4:
        doc["entities"].append({"id": "m", "type": "Cup", "pose": {"position": [0, 0, 1]},
                                "shape": {"mesh": {"file": draw(st.sampled_from(sorted(
                                    MESH_FILES))), "scale": draw(st.sampled_from(
                                        [1.0, 1e-7, 1e-6, 1e3, 1.001e3, 1e200, 5e-324]))}},
                                "mass": 1})
    elif kind == 5:
        doc["context"] = {"deep": draw(deep_values), "bomb": draw(bombs)}
    elif kind == 6:
        doc["time"] = draw(st.sampled_from([1e10, 1.0001e10, -1e10, 1e300, -0.0]))
        doc["regions"] = [{"id": "r", "type": "Kitchen", "box": {
            "center": [0, 0, 0], "size": [1, 1, 1],
            "yaw": draw(st.sampled_from([0.0, 1e3, 1e4, 1e300]))}}]
    else:
        doc["entities"].append({"id": "heavy", "type": "Cup",
                                "pose": {"position": [0, 0, 1],
                                         "orientation": draw(st.sampled_from([
                                             [0, 0, 0, 1e-300], [1e300, 1e300, 0, 0],
                                             [5e-324, 0, 0, 0], [0, 0, 0, -1]]))},
                                "shape": {"sphere": {"radius": 0.1}},
                                "mass": 1, "friction": draw(st.sampled_from(
                                    [0.0, 100.0, 100.1, 1e300]))})
    return doc


_EDGE_COORDS = [0.0, 1e-9, -1e-9, 9999.0, -9999.0, 1e4, -1e4, 5e-324]
_EDGE_SIZES = [1e-6, 1.0000001e-6, 1e-3, 1.0, 999.0, 1e3]
_EDGE_MASSES = [0, 1e-12, 1e-6, 1.0, 1e5]


@st.composite
def edge_worlds(draw: Any) -> dict[str, Any]:
    """Worlds of valid shape whose numbers sit at the limits (``kb_expect.base.limits``): a
    micron or a kilometre wide, 10 km out, 100 t heavy, frictionless or glued, stacked in
    one spot. They are accepted, so they reach FCL and PyBullet: what a native crash needs."""
    edge = st.sampled_from(_EDGE_COORDS)
    size = st.sampled_from(_EDGE_SIZES)
    spot = draw(st.lists(edge, min_size=3, max_size=3))
    ents = []
    for i in range(draw(st.integers(1, 6))):
        shape = draw(st.sampled_from(["box", "cylinder", "sphere", "mesh", "parts"]))
        if shape == "box":
            sh: dict[str, Any] = {"box": {"size": draw(st.lists(size, min_size=3, max_size=3))}}
        elif shape == "cylinder":
            sh = {"cylinder": {"radius": draw(size), "height": draw(size)}}
        elif shape == "sphere":
            sh = {"sphere": {"radius": draw(size)}}
        elif shape == "mesh":
            sh = {"mesh": {"file": "cube.obj", "scale": draw(st.sampled_from(
                [1e-6 / 0.1 * 1.01, 1.0, 1e3 / 0.1 * 0.99, 1e4 * 0.99]))}}
        else:
            sh = {"box": {"size": [1.0, 1.0, 1.0]}}
        pos = spot if draw(st.booleans()) else draw(st.lists(edge, min_size=3, max_size=3))
        ent: dict[str, Any] = {"id": f"x{i}", "type": draw(st.sampled_from(ENTITY_TYPES)),
                               "pose": {"position": list(pos)}}
        if draw(st.booleans()):
            ent["pose"]["orientation"] = draw(st.sampled_from(
                [[0, 0, 0, 1], [1, 0, 0, 0], [0, 0, 1e-300, 1], [0.5, 0.5, 0.5, 0.5],
                 [1e-8, 0, 0, 0], [0, 0, 0, -1]]))
        if shape == "parts":
            ent["parts"] = [{"shape": {"sphere": {"radius": draw(size)}},
                             "pose": {"position": draw(st.lists(edge, min_size=3, max_size=3))}}
                            for _ in range(draw(st.integers(1, 3)))]
        else:
            ent["shape"] = sh
        ent["mass"] = draw(st.sampled_from(_EDGE_MASSES))
        if draw(st.booleans()):
            ent["friction"] = draw(st.sampled_from([0.0, 1e-9, 100.0]))
        ents.append(ent)
    doc: dict[str, Any] = {"format": WORLD_FORMAT, "name": "edge", "entities": ents}
    if draw(st.booleans()):
        doc["regions"] = [{"id": "r0", "type": "Kitchen", "box": {
            "center": list(spot), "size": draw(st.lists(size, min_size=3, max_size=3)),
            "yaw": draw(st.sampled_from([0.0, 1e3, -1e3]))}}]
    if draw(st.booleans()):
        doc["agents"] = [{"id": "p0", "type": "Person", "position": list(spot)}]
    if draw(st.integers(0, 3)) == 0:
        doc["floor"] = "none"
    if draw(st.booleans()):
        doc["time"] = draw(st.sampled_from([0.0, 1e10, 5e-324]))
    return doc


def mutated_worlds(meshes: bool = True, deep: bool = True) -> st.SearchStrategy[Any]:
    """Worlds: valid, mutated, at the limits, or built around a known weak spot."""
    return st.one_of(worlds(meshes), mutated(worlds(meshes), deep=deep), world_specials(),
                     edge_worlds())


# -- events -----------------------------------------------------------------------------------

EVENT_WORLD: dict[str, Any] = {
    "format": WORLD_FORMAT,
    "name": "events",
    "regions": [{"id": "kitchen", "type": "Kitchen",
                 "box": {"center": [2.0, 1.5, 1.25], "size": [4.0, 3.0, 2.5]}}],
    "entities": [
        {"id": "table_1", "type": "Table", "pose": {"position": [1.0, 1.0, 0.725]},
         "shape": {"box": {"size": [1.2, 0.8, 0.05]}}, "mass": 0},
        {"id": "cup_1", "type": "Cup", "pose": {"position": [1.0, 1.0, 0.80]},
         "shape": {"cylinder": {"radius": 0.04, "height": 0.10}}, "mass": 0.2},
        {"id": "door_1", "type": "Door", "pose": {"position": [0.0, 1.5, 1.0]},
         "shape": {"box": {"size": [0.05, 0.9, 2.0]}}, "mass": 0,
         "state": {"open": False}},
    ],
    "agents": [{"id": "person_1", "type": "Person", "position": [0.5, 0.5, 0.0]},
               {"id": "robot", "type": "Robot", "pose": {"position": [2.0, 2.0, 0.0]}}],
}
"""The world the generated events are about."""

_MOVABLE = ("cup_1", "table_1", "door_1")
_IDS = _MOVABLE + ("kitchen", "floor", "person_1", "robot", "ghost")


@st.composite
def _navigation(draw: Any) -> Any:
    if draw(st.booleans()):
        return None
    return {"goal": draw(st.sampled_from(["kitchen", "nowhere"]) | st.lists(coord, min_size=2,
                                                                             max_size=2)),
            "path": draw(st.lists(st.lists(coord, min_size=2, max_size=2), max_size=4))}


@st.composite
def event_docs(draw: Any, tag: str = "", removable: tuple[str, ...] | None = None
               ) -> dict[str, Any]:
    """An event object about :data:`EVENT_WORLD` of valid shape (SPEC §3). ``tag`` makes
    the ids it adds unique in a stream; ``removable`` are the ids it may remove (default:
    ``cup_1``)."""
    ev: dict[str, Any] = {"t": draw(st.floats(0.0, 1e4))}
    keys = draw(st.sets(st.sampled_from(["pose", "seen", "agents", "state", "context", "add",
                                         "remove"]), max_size=4))
    if "pose" in keys:
        ev["pose"] = draw(st.dictionaries(st.sampled_from(_MOVABLE), poses(), max_size=3))
    if "seen" in keys:
        ev["seen"] = draw(st.lists(st.sampled_from(_IDS[:-1]), max_size=4, unique=True))
    if "agents" in keys:
        ag = {}
        for aid in draw(st.sets(st.sampled_from(["person_1", "robot"]), min_size=1)):
            spec: dict[str, Any] = {"position": draw(vec3())} if draw(st.booleans()) else \
                {"pose": draw(poses())}
            if aid == "robot" and draw(st.integers(0, 5)) == 0:
                spec["navigation"] = draw(_navigation())
            ag[aid] = spec
        ev["agents"] = ag
    if "state" in keys:
        ev["state"] = {"door_1": {"open": draw(st.booleans())}}
    if "context" in keys:
        ev["context"] = draw(facts)
    if "add" in keys:
        ev["add"] = [draw(entities(f"new{tag}_{i}", meshes=False))
                     for i in range(draw(st.integers(1, 2)))]
        if draw(st.booleans()):
            ev["add"].append({"id": f"visitor{tag}", "type": "Person",
                              "position": draw(vec3())})
    if "remove" in keys:
        if removable is None:
            if "cup_1" not in ev.get("pose", {}):
                ev["remove"] = ["cup_1"]
        elif removable:
            ev["remove"] = [draw(st.sampled_from(removable))]
    return ev


@st.composite
def event_specials(draw: Any) -> dict[str, Any]:
    """Events built around one known weak spot."""
    kind = draw(st.integers(0, 5))
    far = draw(st.sampled_from([1e4, 1.0001e4, 1e200, 1e308, -1e308]))
    if kind == 0:
        return {"t": 1.0, "pose": {"cup_1": {"position": [far, 0.0, 0.8]}}}
    if kind == 1:
        return {"t": 1.0, "add": [{"id": "far_1", "type": "Cup",
                                   "pose": {"position": [0, far, 0.8]},
                                   "shape": {"sphere": {"radius": 0.03}}, "mass": 0.1}]}
    if kind == 2:
        return {"t": 1.0, "context": {"x": draw(st.sampled_from(
            [10**400, -10**400, Raw("nan"), Deep(5000), Deep(40, "dict"), Bomb(5, 8)]))}}
    if kind == 3:
        return DupKeys((("t", 2), ("t", 0)))  # type: ignore[return-value]
    if kind == 4:
        return {"t": draw(st.sampled_from([1e10, 1.0001e10, 1e300, 10**400, -0.0, 5e-324]))}
    return {"t": 1.0, "agents": {"person_1": {"position": [0, 0, far]}}}


def mutated_events(deep: bool = True) -> st.SearchStrategy[Any]:
    """Event objects: valid, mutated, or built around a known weak spot."""
    return st.one_of(event_docs(), mutated(event_docs(), deep=deep), event_specials())


@st.composite
def event_lines(draw: Any, deep: bool = True) -> str:
    """One line of an event stream: a (mutated) event as JSON, now and then damaged as text
    (cut short, with junk, with a raw newline inside a string)."""
    ev = draw(mutated_events(deep))
    line = to_json(ev, ascii=draw(st.booleans()))
    damage = draw(st.integers(0, 12))
    if damage == 0 and line:
        line = line[:draw(st.integers(1, max(1, len(line) - 1)))]
    elif damage == 1:
        line += draw(st.sampled_from(["}", "]", ",", " x", "\0", "\ufeff", " // c"]))
    elif damage == 2:
        line = draw(st.sampled_from(["\ufeff", "\0", " ", "[", "\x1e"])) + line
    elif damage == 3:
        line = draw(st.text(min_size=1, max_size=40))
    return line.replace("\n", " ")


@st.composite
def event_streams(draw: Any, max_lines: int = 6, deep: bool = False) -> list[str]:
    """The lines of an event stream (without newlines). Half of the streams are events of
    valid shape whose ``t`` increases, so that they reach the monitor; in the others one
    line is mutated, damaged or built around a weak spot (and the lines after it are then
    never read)."""
    n = draw(st.integers(1, max_lines))
    bad_at = draw(st.one_of(st.none(), st.integers(0, n - 1)))
    lines: list[str] = []
    added: list[str] = []
    for i in range(n):
        if i == bad_at:
            kind = draw(st.integers(0, 3))
            if kind == 0:
                lines.append(draw(event_lines(deep)))
                continue
            ev = draw(mutated(event_docs(f"_{i}"), deep=deep) if kind == 1 else
                      event_specials())
        else:
            ev = draw(event_docs(f"_{i}", tuple(added)))
            added = [a for a in added if a not in ev.get("remove", [])] + \
                [a["id"] for a in ev.get("add", [])]
        if isinstance(ev, dict) and isinstance(ev.get("t"), float) \
                and draw(st.integers(0, 9)) < 9:
            ev["t"] = 0.5 * i
        lines.append(to_json(ev, ascii=draw(st.booleans())))
    return lines
