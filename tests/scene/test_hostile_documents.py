"""Hostile and careless world documents and event lines: each is refused where it enters,
with one line that names the file, the line, the field and the bound, or accepted with a
documented meaning. In-process and real (PyYAML, json, the household ontology); the
command-line side is in tests/fuzz.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import pytest

from kb_expect.base.limits import DEFAULT_LIMITS, Limits, use_limits
from kb_expect.errors import InputError
from kb_expect.io.events import apply_event, parse_event, read_events
from kb_expect.io.world import load_world

BASE = """\
format: kb-expect/world@1
name: hostile
entities:
  - id: table_1
    type: Table
    pose: {position: [1.0, 1.0, 0.725]}
    shape: {box: {size: [1.2, 0.8, 0.05]}}
    mass: 0
  - id: cup_1
    type: Cup
    pose: {position: [1.0, 1.0, 0.80]}
    shape: {cylinder: {radius: 0.04, height: 0.10}}
    mass: 0.2
agents:
  - id: person_1
    type: Person
    position: [0.5, 0.5, 0.0]
"""
END = len(BASE.splitlines()) + 1  # the line of a key appended to BASE


def write(tmp_path: Path, text: str | bytes, name: str = "w.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def refused(path: Path, **kwargs: object) -> InputError:
    with pytest.raises(InputError) as info:
        load_world(path, **kwargs)  # type: ignore[arg-type]
    err = info.value
    assert "\n" not in err.render() and err.file == str(path)
    return err


# --- numbers: plausible ranges ----

@pytest.mark.parametrize(("old", "new", "field", "limit"), [
    ("[1.0, 1.0, 0.80]", "[1.0, 1.0, 1e308]", "entities[1].pose.position", "coordinate"),
    ("[1.0, 1.0, 0.80]", "[1.0, -20000, 0.8]", "entities[1].pose.position", "coordinate"),
    ("mass: 0.2", "mass: 1.0e12", "entities[1].mass", "mass"),
    ("mass: 0.2", "mass: 0.2\n    friction: 1e9", "entities[1].friction", "friction"),
    ("position: [0.5, 0.5, 0.0]", "position: [0.5, 1e200, 0.0]", "agents[0].position",
     "coordinate"),
    ("name: hostile", "name: hostile\ntime: 1e300", "time", "time"),
])
def test_numbers_beyond_the_limits_name_field_value_and_bound(
        tmp_path: Path, old: str, new: str, field: str, limit: str) -> None:
    err = refused(write(tmp_path, BASE.replace(old, new)))
    assert err.field == field and err.line is not None
    assert f"limit of {getattr(DEFAULT_LIMITS, limit):g}" in err.message
    assert f'KB_EXPECT_LIMITS="{limit}=..."' in err.message


def test_yaml_exponents_without_a_dot_are_numbers(tmp_path: Path) -> None:
    # YAML 1.1 reads 1e-3 as a string; the world file reads it as JSON and YAML 1.2 do
    scene = load_world(write(tmp_path, BASE.replace("mass: 0.2", "mass: 2e-1")))
    assert scene.entity("cup_1").mass == 0.2


def test_limits_can_be_raised_in_process(tmp_path: Path) -> None:
    path = write(tmp_path, BASE.replace("[1.0, 1.0, 0.80]", "[1.0, 1.0, 20000.0]"))
    refused(path)
    try:
        use_limits(Limits(coordinate=1e5))
        assert load_world(path).entity("cup_1").pose.position[2] == 20000.0
    finally:
        use_limits(None)


@pytest.mark.parametrize(("text", "message"), [
    ("depht=3", "unknown limit 'depht'"),
    ("depth=-1", "depth must be a positive whole number"),
    ("coordinate=inf", "coordinate must be a positive finite number"),
    ("coordinate", "coordinate must be a positive finite number"),
])
def test_a_bad_limits_variable_is_an_error_naming_it(text: str, message: str) -> None:
    with pytest.raises(InputError, match=message) as info:
        Limits.parse(text)
    assert info.value.field == "KB_EXPECT_LIMITS"


# --- bounded parsing ----------------------------------------------------------------------------

def laughs(levels: int) -> str:
    lines = ["format: kb-expect/world@1", "name: lol", "a0: &a0 [lol, lol, lol, lol, lol, lol]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines) + f"\ncontext: {{v: *a{levels - 1}}}\n"


def test_a_billion_laughs_is_refused_before_it_is_expanded(tmp_path: Path) -> None:
    start = time.perf_counter()
    err = refused(write(tmp_path, laughs(10)))
    assert time.perf_counter() - start < 5  # a bound on the test, not a benchmark
    assert "once its aliases are expanded" in err.message and err.line is not None


def test_a_few_aliases_are_fine(tmp_path: Path) -> None:
    text = BASE.replace("shape: {box: {size: [1.2, 0.8, 0.05]}}", "shape: &top {box: {size: "
                        "[1.2, 0.8, 0.05]}}").replace(
        "mass: 0\n", "mass: 0\n  - id: table_2\n    type: Table\n    pose: {position: "
                     "[3.0, 1.0, 0.725]}\n    shape: *top\n    mass: 0\n", 1)
    assert load_world(write(tmp_path, text)).entity("table_2").shape.size == (1.2, 0.8, 0.05)


def test_an_alias_of_its_own_anchor_is_refused(tmp_path: Path) -> None:
    err = refused(write(tmp_path, BASE + "context: &c {x: *c}\n"))
    assert "refers to its own anchor" in err.message and err.line == END


@pytest.mark.parametrize("depth", [40, 5000])
def test_deep_yaml_is_refused_with_its_line(tmp_path: Path, depth: int) -> None:
    err = refused(write(tmp_path, BASE + "context: {x: " + "[" * depth + "]" * depth + "}\n"))
    assert "nested deeper than 32 levels" in err.message and err.line == END


@pytest.mark.parametrize("depth", [40, 100_000])
def test_deep_json_is_refused(tmp_path: Path, depth: int) -> None:
    doc = '{"format": "kb-expect/world@1", "context": {"x": ' + "[" * depth + "]" * depth + "}}"
    err = refused(write(tmp_path, doc, "w.json"))
    assert "nested deeper than 32 levels" in err.message


def test_a_world_file_over_the_size_limit_is_refused_unread(tmp_path: Path) -> None:
    path = write(tmp_path, BASE + "#" * 2000 + "\n")
    try:
        use_limits(Limits(world_bytes=1000))
        err = refused(path)
    finally:
        use_limits(None)
    assert "more than the limit of 1000" in err.message and "world_bytes" in err.message


def test_invalid_utf8_in_a_world_names_its_line(tmp_path: Path) -> None:
    err = refused(write(tmp_path, BASE.encode().replace(b"name: hostile", b"name: h\xff")))
    assert err.line == 2 and "invalid UTF-8" in err.message


def test_a_nul_character_in_yaml_is_one_line_with_its_line(tmp_path: Path) -> None:
    err = refused(write(tmp_path, BASE.replace("type: Cup", "type: Cup\x00")))
    assert err.line == 10 and err.message == "invalid YAML: the character U+0000 is not allowed"


# --- line numbers of every field error ----

@pytest.mark.parametrize(("extra", "field"), [
    ("time: .nan", "time"), ("time: noon", "time"), ("context: {x: .nan}", "context.x"),
    ("context: [a, b]", "context"), ("floor: maybe", "floor"),
    ("types: {Toaster: [Aplliance]}", "types.Toaster"),
])
def test_top_level_field_errors_give_their_line(tmp_path: Path, extra: str, field: str) -> None:
    err = refused(write(tmp_path, BASE + extra + "\n"))
    assert (err.field, err.line) == (field, END)


def test_a_name_that_is_a_list_gives_its_line(tmp_path: Path) -> None:
    err = refused(write(tmp_path, BASE.replace("name: hostile", "name: [a, b]")))
    assert (err.field, err.line) == ("name", 2)
    assert "a list" not in err.message or "got ['a', 'b']" in err.message


def test_an_entity_that_is_a_plain_string_gives_its_line(tmp_path: Path) -> None:
    err = refused(write(tmp_path, BASE.replace("entities:\n", "entities:\n  - just_a_cup\n")))
    assert (err.field, err.line) == ("entities[0]", 4)
    assert err.message == "must be a mapping, got a string"


# --- types and agents -----------------------------------------------------------------------------

@pytest.mark.parametrize(("types", "message"), [
    ("{Cup: [Floor]}", "'Cup' is already a class of the ontology"),
    ("{A1: [B1], B1: [A1]}", "form a cycle: A1 ⊑ B1 ⊑ A1"),
    ("{Zed: [Zed]}", "form a cycle: Zed ⊑ Zed"),
])
def test_types_may_not_redefine_or_loop(tmp_path: Path, types: str, message: str) -> None:
    err = refused(write(tmp_path, BASE + f"types: {types}\n"))
    assert message in err.message and err.line == END


def test_an_agent_must_be_a_kind_of_agent(tmp_path: Path) -> None:
    err = refused(write(tmp_path, BASE.replace("type: Person", "type: Cup")))
    assert err.field == "agents[0].type" and "not a kind of Agent" in err.message
    assert err.line == 15  # the agent's first line, as for every error inside an item


def test_a_missing_mesh_root_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such folder") as info:
        load_world(write(tmp_path, BASE), mesh_roots=[tmp_path / "nosuch"])
    assert info.value.field == "--mesh-root" and info.value.render().count("--mesh-root") == 1


# --- events: the same checks as world files ----

@pytest.fixture
def scene(tmp_path: Path):  # type: ignore[no-untyped-def]
    return load_world(write(tmp_path, BASE))


@pytest.mark.parametrize(("line", "field", "message"), [
    ('{"t": 1, "pose": {"cup_1": {"position": [1e200, 0, 0.8]}}}', "pose.cup_1.position",
     "1e+200 is more than the limit of 10000 m"),
    ('{"t": 1, "add": [{"id": "c2", "type": "Cup", "pose": {"position": [1e200, 0, 0]}, '
     '"shape": {"sphere": {"radius": 0.03}}, "mass": 0.1}]}', "add[0].pose.position",
     "more than the limit of 10000 m"),
    ('{"t": 1, "agents": {"person_1": {"position": [0, 1e9, 0]}}}',
     "agents.person_1.position", "more than the limit"),
    ('{"t": 1e300}', "t", "more than the limit of 1e+10 s"),
    ('{"t": 1, "context": {"x": ' + "9" * 400 + "}}", "context.x", "integer of 400 digits"),
    ('{"t": 1, "context": {"x": ' + "[" * 40 + "]" * 40 + "}}", "event", "nested deeper"),
    ('{"t": 1, "state": {"cup_1": {"a": {"b": 1e999}}}}', "state.cup_1.a.b",
     "must be finite, got inf"),  # json reads 1e999 as inf
])
def test_events_get_the_world_files_checks(scene, line: str, field: str | None,  # type: ignore[no-untyped-def]
                                           message: str) -> None:
    with pytest.raises(InputError, match=re.escape(message)) as info:
        parse_event(line, scene)
    assert info.value.field == field


@pytest.mark.parametrize("line", ['{"t": 2, "t": 0}',
                                  '{"t": 1, "pose": {"cup_1": {"position": [1, 1, 1], '
                                  '"position": [1e200, 0, 0]}}}'])
def test_a_key_given_twice_in_an_event_is_refused(scene, line: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="appears twice"):
        parse_event(line, scene)


def test_a_deep_event_line_is_refused_without_recursion(scene) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="nested deeper than 32 levels"):
        parse_event('{"t": 1, "context": {"x": ' + "[" * 100_000 + "]" * 100_000 + "}}", scene)


def test_an_events_file_with_invalid_utf8_names_the_line(tmp_path: Path, scene) -> None:  # type: ignore[no-untyped-def]
    path = write(tmp_path, b'{"t": 0.5}\n\n{"t": 1, "context": {"x": "\xff"}}\n', "e.jsonl")
    with path.open("rb") as stream, pytest.raises(InputError) as info:
        for event in read_events(stream, scene, file=path):
            apply_event(scene, event)
    assert info.value.line == 3 and "invalid UTF-8" in info.value.message
    assert scene.time == 0.5  # the good line before it was applied, the bad one not


def test_an_over_long_event_line_is_refused_and_the_next_line_read(tmp_path: Path, scene  # type: ignore[no-untyped-def]
                                                                  ) -> None:
    long = json.dumps({"t": 1, "context": {"x": "a" * 5000}})
    path = write(tmp_path, f'{{"t": 0.5}}\n{long}\n{{"t": 2}}\n', "e.jsonl")
    try:
        use_limits(Limits(event_line_bytes=1000))
        with path.open("rb") as stream:
            events = read_events(stream, scene, file=path)
            assert next(events).t == 0.5
            with pytest.raises(InputError, match="longer than the limit of 1,000") as info:
                next(events)
    finally:
        use_limits(None)
    assert info.value.line == 2


@pytest.mark.parametrize(("old", "new", "field", "line"), [
    ("agents:\n  - id: person_1\n    type: Person\n    position: [0.5, 0.5, 0.0]\n",
     "agents:\n  - [a, b]\n", "agents[0]", 15),
    ("entities:\n", "regions:\n  - [a, b]\nentities:\n", "regions[0]", 4),
])
def test_a_region_or_agent_that_is_a_list_is_refused_with_its_line(  # found by tests/fuzz
        tmp_path: Path, old: str, new: str, field: str, line: int) -> None:
    err = refused(write(tmp_path, BASE.replace(old, new)))
    assert (err.field, err.line, err.message) == (field, line, "must be a mapping, got a list")


def test_a_lone_surrogate_in_a_world_is_refused(tmp_path: Path) -> None:  # found by tests/fuzz
    # YAML's "\ud800" escape makes a string that no UTF-8 output can hold
    err = refused(write(tmp_path, BASE.replace("name: hostile", 'name: "a\\ud800"')))
    assert "lone surrogate (U+D800)" in err.message


@pytest.mark.parametrize("line", ['{"t": 1, "context": {"x": "a\\ud800"}}',
                                  '{"t": 1, "context": {"\\udfff": 1}}'])
def test_a_lone_surrogate_in_an_event_is_refused(scene, line: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="lone surrogate"):
        parse_event(line, scene)
