"""Bad input on the command line (SPEC §4): exit status 2, one line ``error: <file>[:<line>]:``.

Every case is a real file in a temporary folder and a real ``python -m kb_expect`` process.
The processes of all cases are started together (a few at a time) by one module fixture, so
the whole file costs a few seconds; each case is still its own test.

A line number is *required* where the loader can know it (YAML keeps the line of every key;
an event stream is read line by line), *forbidden* where there is none (a missing file), and
*optional* where the parser does not give it (a non-finite constant inside a JSON world).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from kb_expect.testing import shared_data

ROOT = Path(__file__).resolve().parents[2]
WORLDS = ROOT / "worlds"

REQUIRED = "required"
OPTIONAL = "optional"
NONE = "none"

# A small good world. Its line numbers matter to the tests below:
#   entity table_1 spans lines 8-12, entity cup_1 spans lines 13-17.
BASE = """\
format: kb-expect/world@1
name: bad
regions:
  - id: kitchen
    type: Kitchen
    box: {center: [2.0, 1.5, 1.25], size: [4.0, 3.0, 2.5]}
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
"""
CUP_LINES = (13, 17)
assert BASE.splitlines()[CUP_LINES[0] - 1].strip() == "- id: cup_1"
assert BASE.splitlines()[CUP_LINES[1] - 1].strip() == "mass: 0.2"


def _base_with(old: str, new: str) -> str:
    assert BASE.count(old) == 1, old
    return BASE.replace(old, new)


def _json_world(position: str) -> str:
    """A JSON world whose only entity has the position text given (may be non-JSON)."""
    return ('{"format": "kb-expect/world@1",\n'
            ' "name": "j",\n'
            ' "entities": [\n'
            '  {"id": "cup_1", "type": "Cup",\n'
            '   "pose": {"position": ' + position + '},\n'
            '   "shape": {"sphere": {"radius": 0.03}}, "mass": 0.1}\n'
            ' ]}\n')


GOOD_EVENTS_HEAD = '{"t": 0.0, "seen": ["cup_1", "table_1"]}\n'


@dataclass
class Case:
    name: str
    files: dict[str, str]
    args: list[str]
    blame: str | None            # the file the error line must name (None: no file)
    line: str | int | tuple[int, int] = REQUIRED
    mentions: tuple[str, ...] = ()  # words (case-insensitive) the message must contain
    accept_success: bool = False  # exit 0 is a correct answer too (see the case)
    extra: dict[str, object] = field(default_factory=dict)


def _world_case(name: str, text: str, *, line: object = REQUIRED, mentions: tuple[str, ...] = (),
                suffix: str = ".yaml", command: str = "check") -> Case:
    fname = f"{name}{suffix}"
    return Case(name, {fname: text}, [command, fname, "--format", "json"], fname, line, mentions)


def _events_case(name: str, events: str, *, line: object, mentions: tuple[str, ...] = (),
                 accept_success: bool = False) -> Case:
    world, stream = f"{name}.yaml", f"{name}.jsonl"
    return Case(name, {world: BASE, stream: events},
                ["replay", world, stream, "--format", "json"], stream, line, mentions,
                accept_success)


CASES: list[Case] = [
    # -- the world file ---------------------------------------------------------------------
    Case("missing_world", {}, ["check", "no_such_world.yaml", "--format", "json"],
         "no_such_world.yaml", NONE),
    _world_case("invalid_yaml",
                "format: kb-expect/world@1\nname: x\ncontext: phase: breakfast\n",
                line=3),  # 'a: b: c' on line 3: a mapping value where none is allowed
    _world_case("invalid_json",
                '{"format": "kb-expect/world@1",\n "entities": [\n}\n',
                line=3, suffix=".json", mentions=("json",)),  # '}' on line 3, a value expected
    _world_case("unknown_shape",
                _base_with("{cylinder: {radius: 0.04, height: 0.10}}", "{cone: {radius: 0.04}}"),
                line=CUP_LINES, mentions=("cone",)),
    _world_case("unknown_entity_field",
                _base_with("    mass: 0.2\n", "    mass: 0.2\n    colour: red\n"),
                line=(CUP_LINES[0], CUP_LINES[1] + 1), mentions=("colour",)),
    _world_case("nan_yaml", _base_with("[1.0, 1.0, 0.80]", "[1.0, .nan, 0.80]"),
                line=CUP_LINES, mentions=("nan",)),
    _world_case("nan_json", _json_world("[1.0, NaN, 0.8]"), line=OPTIONAL, suffix=".json",
                mentions=("nan",)),
    _world_case("inf_yaml", _base_with("[1.0, 1.0, 0.80]", "[1.0, .inf, 0.80]"),
                line=CUP_LINES, mentions=("inf",)),
    _world_case("inf_json_literal", _json_world("[1.0, Infinity, 0.8]"), line=OPTIONAL,
                suffix=".json", mentions=("inf",)),
    _world_case("inf_json_overflow", _json_world("[1.0, 1e999, 0.8]"), line=OPTIONAL,
                suffix=".json", mentions=("inf",)),
    _world_case("zero_quaternion",
                _base_with("{position: [1.0, 1.0, 0.80]}",
                           "{position: [1.0, 1.0, 0.80], orientation: [0, 0, 0, 0]}"),
                line=CUP_LINES, mentions=("orientation",)),
    _world_case("negative_mass", _base_with("mass: 0.2", "mass: -0.2"), line=CUP_LINES,
                mentions=("mass",)),
    _world_case("duplicate_entity_id", _base_with("- id: table_1", "- id: cup_1"),
                line=CUP_LINES, mentions=("cup_1",)),  # the second cup_1 is the duplicate
    _world_case("duplicate_region_entity_id", _base_with("- id: cup_1", "- id: kitchen"),
                line=CUP_LINES, mentions=("kitchen",)),
    _world_case("unknown_type", _base_with("type: Cup", "type: Spaceship"), line=CUP_LINES,
                mentions=("Spaceship",)),
    _world_case("mesh_outside",
                _base_with("{cylinder: {radius: 0.04, height: 0.10}}",
                           "{mesh: {file: ../../etc/passwd.obj}}"),
                line=CUP_LINES, mentions=("mesh",)),
    _world_case("world_error_in_expectations", _base_with("mass: 0.2", "mass: -0.2"),
                line=CUP_LINES, mentions=("mass",), command="expectations"),
    # -- the event stream -------------------------------------------------------------------
    _events_case("decreasing_t", GOOD_EVENTS_HEAD + '{"t": 2.0}\n{"t": 1.5}\n', line=3,
                 mentions=("1.5",)),
    _events_case("unknown_entity",
                 GOOD_EVENTS_HEAD + '{"t": 1.0, "pose": {"ghost_1": {"position": [0, 0, 1]}}}\n',
                 line=2, mentions=("ghost_1",)),
    _events_case("event_nan",
                 GOOD_EVENTS_HEAD + '{"t": 1.0}\n'
                 '{"t": 2.0, "pose": {"cup_1": {"position": [1.0, NaN, 0.8]}}}\n',
                 line=3, mentions=("nan",)),
    # a blank line 2: line numbers are the file's, blank lines included
    _events_case("event_invalid_json", GOOD_EVENTS_HEAD + '\n{"t": 2.0, "pose": {\n', line=3,
                 mentions=("json",)),
    _events_case("event_unknown_key", GOOD_EVENTS_HEAD + '{"t": 1.0, "colour": "red"}\n',
                 line=2, mentions=("colour",)),
]

# Bad inputs beyond the list of SPEC §4 that the loaders must refuse just as cleanly.
FOUND_CASES: list[Case] = [
    # an integer literal too big for a float: a non-finite number in disguise
    _world_case("huge_int_mass", _base_with("mass: 0.2", "mass: 1" + "0" * 400),
                line=CUP_LINES, mentions=("mass",)),
    _world_case("huge_int_position",
                _base_with("[1.0, 1.0, 0.80]", "[1" + "0" * 400 + ", 1.0, 0.8]"),
                line=CUP_LINES, mentions=("position",)),
    _events_case("event_huge_int_t", GOOD_EVENTS_HEAD + '{"t": 1' + "0" * 400 + '}\n', line=2),
    _events_case("event_huge_int_position",
                 GOOD_EVENTS_HEAD + '{"t": 1.0, "pose": {"cup_1": {"position": [1'
                 + "0" * 400 + ', 0, 0]}}}\n', line=2, mentions=("position",)),
    # 'add' must be a list; a number is not even iterable
    _events_case("event_add_not_list", GOOD_EVENTS_HEAD + '{"t": 1.0, "add": 5}\n', line=2,
                 mentions=("add",)),
    # an entity added in a line is not an agent: moving it under 'agents' is an error of
    # that line, to be reported with the events file and the line like any other
    _events_case("event_added_entity_as_agent",
                 GOOD_EVENTS_HEAD + '{"t": 1.0, "add": [{"id": "box_9", "type": "Cup", '
                 '"pose": {"position": [0, 0, 1]}, "mass": 1}], '
                 '"agents": {"box_9": {"position": [0, 0, 0]}}}\n', line=2, mentions=("box_9",)),
    # removing the same id twice in one line: either refuse the line (located, as any bad
    # line) or treat it as one removal; never an unlocated error after half-applying it
    _events_case("event_remove_twice",
                 GOOD_EVENTS_HEAD + '{"t": 1.0, "remove": ["cup_1", "cup_1"]}\n', line=2,
                 mentions=("cup_1",), accept_success=True),
    # a YAML mapping key that is itself a list (valid YAML, not a valid world)
    _world_case("yaml_unhashable_key", "format: kb-expect/world@1\n? [a, b]\n: c\n",
                line=OPTIONAL),
]

ALL_CASES = CASES + FOUND_CASES

GOOD_RUNS = {
    "check_breakfast_geometry": ["check", str(WORLDS / "breakfast.yaml"), "--format", "json",
                                 "--source", "geometry"],
    "check_breakfast": ["check", str(WORLDS / "breakfast.yaml"), "--format", "json"],
    "check_patrol": ["check", str(WORLDS / "patrol.yaml"), "--format", "json"],
    "expectations_breakfast": ["expectations", str(WORLDS / "breakfast.yaml"), "--format",
                               "json"],
    "check_declared_type": ["check", "declared_type.yaml", "--format", "json"],
    "unknown_source_check": ["check", str(WORLDS / "breakfast.yaml"), "--format", "json",
                             "--source", "nosuch"],
    "unknown_source_replay": ["replay", str(WORLDS / "breakfast.yaml"),
                              str(WORLDS / "breakfast_bump.jsonl"), "--format", "json",
                              "--source", "nosuch"],
}

DECLARED_TYPE = _base_with("type: Cup", "type: Spaceship") + "types: {Spaceship: [Furniture]}\n"

SHARED_MESHES = shared_data("meshes")
MILK = (SHARED_MESHES / "robosuite" / "meshes" / "milk.obj").resolve()
SHARED_MESH_WORLD = _base_with("{cylinder: {radius: 0.04, height: 0.10}}",
                               "{mesh: {file: " + json.dumps(str(MILK)) + ", scale: 0.9}}")
GOOD_RUNS["mesh_root_missing"] = ["check", "shared_mesh.yaml", "--format", "json"]
GOOD_RUNS["mesh_root_given"] = ["check", "shared_mesh.yaml", "--format", "json",
                                "--mesh-root", str(SHARED_MESHES)]


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([sys.executable, "-m", "kb_expect", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory
            ) -> dict[str, tuple[Path, subprocess.CompletedProcess[str]]]:
    jobs: dict[str, tuple[Path, list[str]]] = {}
    for case in ALL_CASES:
        # each case gets a folder two levels down, so ../../etc/passwd.obj leaves it
        d = tmp_path_factory.mktemp("bad") / "a" / "b"
        d.mkdir(parents=True)
        for name, text in case.files.items():
            (d / name).write_text(text, encoding="utf-8")
        jobs[case.name] = (d, case.args)
    good = tmp_path_factory.mktemp("good")
    (good / "declared_type.yaml").write_text(DECLARED_TYPE, encoding="utf-8")
    (good / "shared_mesh.yaml").write_text(SHARED_MESH_WORLD, encoding="utf-8")
    for name, args in GOOD_RUNS.items():
        jobs[name] = (good, args)
    with ThreadPoolExecutor(max_workers=max(2, min(6, (os.cpu_count() or 2) * 2))) as pool:
        futures = {name: pool.submit(_run, args, cwd) for name, (cwd, args) in jobs.items()}
        return {name: (jobs[name][0], f.result()) for name, f in futures.items()}


def _check_error_line(case: Case, cwd: Path, res: subprocess.CompletedProcess[str]) -> None:
    assert "Traceback" not in res.stderr, res.stderr
    assert res.returncode == 2, f"status {res.returncode}, stderr:\n{res.stderr}"
    lines = res.stderr.splitlines()
    assert len(lines) == 1, f"expected one stderr line, got:\n{res.stderr}"
    msg = lines[0]
    assert case.blame is not None
    forms = [case.blame, str(cwd / case.blame), str((cwd / case.blame).resolve())]
    prefix = next((f"error: {f}" for f in forms if msg.startswith(f"error: {f}:")), None)
    assert prefix is not None, f"{msg!r} does not start with 'error: {case.blame}:'"
    m = re.match(r"(?::(\d+))?: (.+)", msg[len(prefix):])
    assert m is not None, f"{msg!r} is not 'error: <file>[:<line>]: <what>'"
    got = None if m.group(1) is None else int(m.group(1))
    if case.line == NONE:
        assert got is None, msg
    elif case.line == REQUIRED:
        assert got is not None, msg
    elif isinstance(case.line, int):
        assert got == case.line, msg
    elif isinstance(case.line, tuple):
        assert got is not None and case.line[0] <= got <= case.line[1], \
            f"line {got} outside {case.line}: {msg}"
    else:
        assert case.line == OPTIONAL
    for word in case.mentions:
        assert word.lower() in m.group(2).lower(), f"{msg!r} does not mention {word!r}"


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_spec_bad_input_exits_2_with_one_located_line(case: Case, results) -> None:
    cwd, res = results[case.name]
    _check_error_line(case, cwd, res)


@pytest.mark.parametrize("case", FOUND_CASES, ids=[c.name for c in FOUND_CASES])
def test_more_bad_input_exits_2_with_one_located_line(case: Case, results) -> None:
    cwd, res = results[case.name]
    if case.accept_success and res.returncode == 0:
        assert res.stderr == "" and "Traceback" not in res.stderr
        return
    _check_error_line(case, cwd, res)


def test_missing_world_says_so_without_traceback(results) -> None:
    _, res = results["missing_world"]
    assert "no_such_world.yaml" in res.stderr
    assert res.stdout == ""


def test_declared_type_loads(results) -> None:
    """``type: Spaceship`` is refused (above), but the same world declaring
    ``types: {Spaceship: [Furniture]}`` loads and checks."""
    _, res = results["check_declared_type"]
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["world"] == "bad"
    ids = {leaf["id"] for leaf in _leaves(report["tree"])}
    # cup_1 (now a Spaceship, a kind of Furniture and no kitchen item) is still an entity
    # with expectations, but no longer one that must stay off the floor
    assert any("cup_1" in leaf_id for leaf_id in ids)
    assert "geometry:not_on_floor(cup_1)" not in ids


@pytest.mark.parametrize("run", ["unknown_source_check", "unknown_source_replay"])
def test_unknown_source_exits_2(run: str, results) -> None:
    _, res = results[run]
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert "unknown source" in lines[0] and "nosuch" in lines[0]
    assert res.stdout == ""


# -- good worlds: status 0 and the SPEC §4 check JSON -----------------------------------------

def _leaves(node: dict) -> list[dict]:
    if node["kind"] == "expectation":
        return [node]
    return [leaf for c in node["children"] for leaf in _leaves(c)]


def _check_normality(value: object) -> None:
    assert value is None or (isinstance(value, float | int) and not isinstance(value, bool)
                             and 0.0 <= value <= 1.0), value


def _check_node(node: dict, path: tuple[str, ...]) -> None:
    assert isinstance(node["name"], str) and node["name"]
    assert node["kind"] in ("category", "expectation")
    _check_normality(node["normality"])
    if node["kind"] == "category":
        assert isinstance(node["combiner"], str)
        assert isinstance(node["sources"], list)
        assert node["sources"] == sorted(node["sources"])
        below = {leaf["source"] for leaf in _leaves(node)}
        assert set(node["sources"]) == below
        for child in node["children"]:
            _check_node(child, path + (node["name"],))
    else:
        assert isinstance(node["id"], str)
        assert node["id"].startswith(node["source"] + ":"), node["id"]
        assert isinstance(node["type"], str) and node["type"]
        assert isinstance(node["subjects"], list) and node["subjects"]
        assert all(isinstance(s, str) for s in node["subjects"])
        assert isinstance(node["statement"], str) and node["statement"]
        assert isinstance(node["evidence"], str)


def _check_report(report: dict, world: str) -> None:
    assert report["world"] == world
    assert report["time"] == 0.0
    _check_normality(report["normality"])
    tree = report["tree"]
    assert tree["name"] == "situation" and tree["kind"] == "category"
    assert tree["normality"] == report["normality"]
    _check_node(tree, ())
    leaves = _leaves(tree)
    assert leaves
    ids = [leaf["id"] for leaf in leaves]
    assert len(ids) == len(set(ids)), "expectation ids must be unique"
    by_id = {leaf["id"]: leaf for leaf in leaves}
    violated = {i for i, leaf in by_id.items()
                if leaf["normality"] is not None and leaf["normality"] < 1.0}
    assert {v["id"] for v in report["violations"]} == violated
    for v in report["violations"]:
        assert set(v) >= {"id", "source", "subjects", "statement", "normality", "evidence",
                          "path"}
        assert v["path"][0] == "situation"
        assert v["normality"] < 1.0


@pytest.mark.parametrize("run,world", [("check_breakfast_geometry", "breakfast"),
                                       ("check_breakfast", "breakfast"),
                                       ("check_patrol", "patrol")])
def test_check_good_world(run: str, world: str, results) -> None:
    _, res = results[run]
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    _check_report(json.loads(res.stdout), world)


def test_check_breakfast_geometry_is_fully_normal(results) -> None:
    """The breakfast table as laid out in the world file breaks no placement rule: every
    geometry expectation is met, so the root is 1 and there are no violations."""
    _, res = results["check_breakfast_geometry"]
    report = json.loads(res.stdout)
    assert report["normality"] == 1.0
    assert report["violations"] == []
    assert report["tree"]["sources"] == ["geometry"]
    leaves = _leaves(report["tree"])
    assert all(leaf["type"] == "logical" for leaf in leaves)  # placement rules are facts
    ids = {leaf["id"] for leaf in leaves}
    # the fixed table must stay; the kitchen items must stay off the floor
    assert "geometry:fixed_in_place(table_1)" in ids
    for item in ("plate_1", "bowl_1", "fork_1", "knife_1", "jam_1", "spread_1", "cereals_1"):
        assert f"geometry:not_on_floor({item})" in ids
        assert f"geometry:unmoved_unattended({item})" in ids
    assert all(math.isclose(leaf["normality"], 1.0) for leaf in leaves)


def test_expectations_json(results) -> None:
    _, res = results["expectations_breakfast"]
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["world"] == "breakfast"
    assert out["expectations"]
    for e in out["expectations"]:
        assert set(e) >= {"id", "type", "source", "subjects", "statement"}
        assert "normality" not in e
        assert e["id"].startswith(e["source"] + ":")
    # the same expectations as check validates
    _, check = results["check_breakfast"]
    assert {e["id"] for e in out["expectations"]} == \
        {leaf["id"] for leaf in _leaves(json.loads(check.stdout)["tree"])}


def test_mesh_root_option(results) -> None:
    """A world outside the shared data may use its meshes only with --mesh-root."""
    assert MILK.is_file(), MILK
    cwd, res = results["mesh_root_missing"]
    _check_error_line(Case("mesh_root_missing", {}, [], "shared_mesh.yaml", CUP_LINES,
                           ("mesh",)), cwd, res)
    _, res = results["mesh_root_given"]
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert "geometry:not_on_floor(cup_1)" in {leaf["id"] for leaf in _leaves(report["tree"])}
