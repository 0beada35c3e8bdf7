"""The public runtime API: a Session made from a path, a bundled name or a dict, with source
names or instances; events fed as dicts (checked as stream lines are, without a JSON round
trip); validate, expectations() and check() equal to what the real command line prints; the
context manager closing every source; the README's ten lines."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import redirect_stdout
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

import kb_expect
from kb_expect import (
    Expectation,
    InputError,
    KnowledgeSource,
    LogicalExpectation,
    Reads,
    Session,
    SourceError,
    UnknownSourceError,
)
from kb_expect.io.events import Event, event_from_dict, parse_event
from kb_expect.runtime.monitor import Monitor, Snapshot
from kb_expect.scene.graph import SceneGraph
from kb_expect.sources.geometry import GeometrySource
from kb_expect.tree.display import dumps

ROOT = Path(__file__).resolve().parents[2]
BREAKFAST = ROOT / "worlds" / "breakfast.yaml"
FORK_DOWN = {"t": 1.0, "pose": {"fork_1": {"position": [0.5, 0.3, 0.0]}}}


class Closing(KnowledgeSource):
    """A real source that writes down when it is closed."""

    name = "closing"
    reads = Reads(context=frozenset({"phase"}))

    def __init__(self, log: list[str]) -> None:
        self.log = log

    def generate(self, scene: Any) -> Iterator[Expectation]:
        yield LogicalExpectation("closing:breakfast", "it is breakfast time",
                                 holds=lambda view, t: view.context.get("phase") == "breakfast")

    def close(self) -> None:
        self.log.append("closed")


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "kb_expect", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd,
                          env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))


def state_of(scene: SceneGraph) -> dict[str, Any]:
    """What an event may change, as plain values."""
    out: dict[str, Any] = {"revision": scene.revision, "time": scene.time,
                           "context": json.dumps(scene.context, sort_keys=True),
                           "ids": sorted(scene.graph.nodes)}
    for e in scene.entities():
        out[e.id] = (e.pose.position.tolist(), e.pose.orientation.tolist(),
                     json.dumps(dict(e.state), sort_keys=True), e.last_seen)
    return out


# -- making a session -----------------------------------------------------------------------


def test_the_runtime_names_are_public_and_imported_only_when_asked_for() -> None:
    assert kb_expect.Session is Session
    assert kb_expect.Monitor is Monitor and kb_expect.Snapshot is Snapshot
    assert kb_expect.event_from_dict is event_from_dict and kb_expect.Event is Event
    from kb_expect.io.world import load_world, parse_world

    assert kb_expect.load_world is load_world and kb_expect.parse_world is parse_world
    assert {"Session", "Monitor", "load_world", "parse_event"} <= set(kb_expect.__all__)
    with pytest.raises(AttributeError, match="no attribute 'Sesion'"):
        kb_expect.Sesion  # noqa: B018
    from kb_expect.testing import modules_loaded

    assert modules_loaded("import kb_expect", ["yaml", "numpy"]) == []
    plain = modules_loaded("import kb_expect", ["kb_expect"])
    assert "kb_expect.tree.pool" in plain
    assert not [m for m in plain if m.startswith(("kb_expect.runtime", "kb_expect.io"))]
    asked = modules_loaded("import kb_expect; kb_expect.Session", ["kb_expect"])
    assert "kb_expect.runtime.session" in asked and "kb_expect.io.world" in asked


def test_a_path_a_bundled_name_and_a_dict_give_the_same_session() -> None:
    world = yaml.safe_load(BREAKFAST.read_text(encoding="utf-8"))
    with Session(BREAKFAST, ["geometry"]) as by_path, \
            Session(str(BREAKFAST), ["geometry"]) as by_text, \
            Session("breakfast", ["geometry"]) as by_name, \
            Session(world, ["geometry"]) as by_dict:
        assert by_path.path == BREAKFAST and by_dict.path is None
        assert by_name.path is not None and by_name.path.name == "breakfast.yaml"
        reports = [s.check() for s in (by_path, by_text, by_name, by_dict)]
        assert reports[0]["world"] == "breakfast" and reports[0]["normality"] == 1.0
        assert all(r == reports[0] for r in reports)
        assert by_dict.expectations() == by_path.expectations()
        assert by_dict.name == "breakfast" and by_dict.scene.time == 0.0


def test_a_bad_world_dict_names_the_field_and_a_missing_file_names_the_file() -> None:
    world = yaml.safe_load(BREAKFAST.read_text(encoding="utf-8"))
    world["entities"][1]["pose"]["orientation"] = [0, 0, 0, 0]
    with pytest.raises(InputError) as info:
        Session(world, [])
    assert info.value.field == "entities[1].pose.orientation" and info.value.file is None
    with pytest.raises(InputError) as info:
        Session("no/such/world.yaml", [])
    assert info.value.render() == "no/such/world.yaml: no such file"
    with pytest.raises(InputError):  # a name no file system takes: still bad input
        Session("x" * 5000, [])
    with pytest.raises(InputError, match="^world: must be a world file"):
        Session(42, [])  # type: ignore[arg-type]
    with pytest.raises(InputError) as info:
        Session(world | {"entities": []}, [], mesh_roots=["/no/such/folder"])
    assert info.value.field == "mesh_roots"


def test_sources_by_name_by_instance_and_by_default() -> None:
    with Session(BREAKFAST, ["geometry"]) as named, \
            Session(BREAKFAST, [GeometrySource()]) as given:
        assert named.check() == given.check()
        assert [s.name for s in named.sources] == ["geometry"]
    log: list[str] = []
    with Session(BREAKFAST, ["geometry", Closing(log), "geometry"]) as mixed:
        assert [s.name for s in mixed.sources] == ["geometry", "closing"]  # the order given
        assert {c["name"] for c in mixed.check()["tree"]["children"]} == {"geometry", "closing"}
    with Session(BREAKFAST) as everything:  # None: every available source
        assert [s.name for s in everything.sources] == kb_expect.SourceRegistry().available()
    with Session(BREAKFAST, []) as nothing:
        assert nothing.sources == [] and nothing.expectations() == []


def test_wrong_sources_are_refused_by_name() -> None:
    with pytest.raises(UnknownSourceError) as info:
        Session(BREAKFAST, ["geometry", "telepathy"])
    assert info.value.field == "source" and "'telepathy'" in info.value.message
    with pytest.raises(InputError, match="source 'geometry' is given twice") as twice:
        Session(BREAKFAST, ["geometry", GeometrySource()])
    assert twice.value.field == "sources"
    with pytest.raises(InputError, match="got int") as odd:
        Session(BREAKFAST, [3])  # type: ignore[list-item]
    assert odd.value.field == "sources"


# -- events in --------------------------------------------------------------------------------


def test_a_dict_event_changes_the_scene_and_the_next_validation() -> None:
    with Session(BREAKFAST, ["geometry"]) as session:
        first = session.validate()
        assert isinstance(first, Snapshot) and first.normality == 1.0 and first.t == 0.0
        session.feed(FORK_DOWN)
        assert session.scene.entity("fork_1").pose.position.tolist() == [0.5, 0.3, 0.0]
        snap = session.validate()
        assert snap.t == 1.0 and snap.normality is not None and snap.normality < 1.0
        fork = snap.tree.find("geometry:not_on_floor(fork_1)")
        assert fork is not None and fork.normality == 0.0
        assert session.validate(t=5.0).t == 5.0  # a later time may be asked for
        assert session.monitor.snapshot is not None and session.monitor.snapshot.t == 5.0


def test_a_dict_event_needs_no_json_round_trip() -> None:
    """Values json.dumps cannot write (numpy arrays and scalars, tuples) are taken as the
    JSON values they stand for; the event holds no reference into the caller's dict."""
    context = {"phase": "lunch", "guests": ("anna", "ben")}
    event = {"t": np.float64(1.5), "pose": {"fork_1": {"position": np.array([0.5, 0.3, 0.76])}},
             "context": context, "seen": ("knife_1",)}
    with pytest.raises(TypeError):
        json.dumps(event)
    with Session(BREAKFAST, ["geometry"]) as session:
        session.feed(event)
        context["guests"] = ("carl",)
        assert session.scene.time == 1.5
        assert session.scene.context["guests"] == ["anna", "ben"]
        assert session.scene.entity("fork_1").pose.position.tolist() == [0.5, 0.3, 0.76]
        assert session.scene.entity("knife_1").last_seen == 1.5


DEEP: Any = 1
for _ in range(33):  # nested deeper than the limit of 32
    DEEP = [DEEP]

BAD_EVENTS: list[tuple[dict[str, Any], str | None]] = [
    ({"t": 1.0, "pose": {"fork_1": {"position": [0.5, 0.3]}}}, "pose.fork_1.position"),
    ({"t": 1.0, "pose": {"ghost": {"position": [0.5, 0.3, 0.0]}}}, "pose.ghost"),
    ({"t": 1.0, "colour": "red"}, "colour"),
    ({"pose": {}}, "t"),
    ({"t": -1.0}, "t"),
    ({"t": 1.0, "remove": ["floor"]}, "remove[0]"),
    ({"t": 1.0, "seen": "fork_1"}, "seen"),
    ({"t": 1.0, "state": {"fork_1": {"hot": 1e400 * 0}}}, "state.fork_1.hot"),
    ({"t": 1.0, "add": [{"id": "fork_1", "type": "Fork", "shape": {"sphere": {"radius": 1}},
                         "pose": {"position": [0, 0, 1]}, "mass": 1}]}, "add[0].id"),
    ({"t": 1.0, "context": {"x": DEEP}}, None),  # where the JSON reader and the dict differ
]


@pytest.mark.parametrize("event,field", BAD_EVENTS, ids=[str(f) for _, f in BAD_EVENTS])
def test_a_refused_dict_event_names_the_field_as_its_line_would_and_changes_nothing(
        event: dict[str, Any], field: str | None) -> None:
    with Session(BREAKFAST, ["geometry"]) as session:
        session.feed({"t": 0.5})
        before, report = state_of(session.scene), session.check()
        with pytest.raises(InputError) as info:
            session.feed(event)
        assert state_of(session.scene) == before
        assert session.check() == report
        if field is None:
            assert "nested deeper than 32 levels" in info.value.message
            return
        assert info.value.field == field, info.value
        with pytest.raises(InputError) as line:
            parse_event(json.dumps(event, allow_nan=True), session.scene)
        if "nan" not in json.dumps(event, allow_nan=True).lower():  # JSON has no NaN: see below
            assert line.value.render() == info.value.render()  # one checker


def test_what_json_cannot_hold_is_refused_naming_its_field() -> None:
    scene = SceneGraph("empty")
    with pytest.raises(InputError) as info:
        event_from_dict({"t": 1.0, "context": {"when": object()}}, scene)
    assert info.value.field == "context.when" and "must be JSON data" in info.value.message
    with pytest.raises(InputError, match="keys must be strings") as keys:
        event_from_dict({"t": 1.0, "context": {1: "one"}}, scene)
    assert keys.value.field == "context"
    with pytest.raises(InputError, match="must be an object, got list") as top:
        event_from_dict([("t", 1.0)], scene)  # type: ignore[arg-type]
    assert top.value.field == "event"
    # NaN cannot come in a JSON line ("invalid JSON"); from a dict its field is named
    with pytest.raises(InputError, match="must be a finite number, got nan") as nan:
        event_from_dict({"t": float("nan")}, scene)
    assert nan.value.field == "t"


def test_feed_takes_a_json_line_and_a_checked_event_too() -> None:
    with Session(BREAKFAST, ["geometry"]) as session:
        session.feed(json.dumps(FORK_DOWN))
        assert session.scene.time == 1.0
        session.feed(parse_event('{"t": 2.0, "context": {"phase": "lunch"}}', session.scene))
        assert session.scene.context["phase"] == "lunch"
        with pytest.raises(InputError, match="invalid JSON"):
            session.feed('{"t": 3.0')


def test_feed_many_feeds_in_order_and_names_the_refused_index() -> None:
    with Session(BREAKFAST, ["geometry"]) as session:
        assert session.feed_many([{"t": 0.5}, FORK_DOWN]) == 2
        with pytest.raises(InputError) as info:
            session.feed_many([{"t": 2.0}, {"t": 3.0, "pose": {"ghost": {}}}, {"t": 4.0}])
        assert info.value.field == "events[1].pose.ghost"
        assert session.scene.time == 2.0  # the event before stays applied, as in a stream
        with pytest.raises(InputError) as top:
            session.feed_many([[]])  # type: ignore[list-item]
        assert top.value.field == "events[0]"


# -- validations out: the very dicts the command line prints ----------------------------------


def test_expectations_and_check_are_what_the_command_line_prints(tmp_path: Path) -> None:
    check, expectations = (cli(command, str(BREAKFAST), "--format", "json")
                           for command in ("check", "expectations"))
    assert check.returncode == 0 and expectations.returncode == 0, check.stderr
    with Session(BREAKFAST) as session:  # every available source, as the command's default
        assert dumps({"world": session.name, "expectations": session.expectations()}) == \
            expectations.stdout.rstrip("\n")
        assert dumps(session.check()) == check.stdout.rstrip("\n")
    named = cli("check", "breakfast", "--source", "geometry", "--format", "json", cwd=tmp_path)
    with Session("breakfast", ["geometry"]) as session:
        assert json.loads(named.stdout) == session.check()


# -- the end: every source closed ------------------------------------------------------------


def test_leaving_the_block_closes_every_source_once_even_on_an_error() -> None:
    log: list[str] = []
    with Session(BREAKFAST, [Closing(log), "geometry"]) as session:
        assert session.check()["normality"] == 1.0
        assert log == [] and not session.closed
    assert log == ["closed"] and session.closed
    assert session.close() == {}  # again: nothing more
    assert log == ["closed"]
    with pytest.raises(SourceError, match="closed"):
        session.validate()
    with pytest.raises(ZeroDivisionError), Session(BREAKFAST, [Closing(log)]):
        1 / 0  # noqa: B018
    assert log == ["closed", "closed"]
    assert "closed" in repr(session) and "closing" in repr(session)


class ClosingByName(Closing):
    """The same, made by a registry from its name (with no arguments)."""

    name = "closing_by_name"
    made: list[str] = []

    def __init__(self) -> None:
        super().__init__(self.made)


def test_a_session_that_cannot_be_made_closes_only_what_it_made_itself() -> None:
    registry = kb_expect.SourceRegistry(eps=[])
    registry.register(ClosingByName)
    log: list[str] = []
    with pytest.raises(UnknownSourceError, match="installed: closing_by_name"):
        Session(BREAKFAST, [Closing(log), "closing_by_name", "geometry"], registry=registry)
    assert ClosingByName.made == ["closed"]  # made from its name here: closed here
    assert log == []  # the caller's instance: the caller's to close
    with Session(BREAKFAST, ["closing_by_name"], registry=registry) as session:
        assert [s.name for s in session.sources] == ["closing_by_name"]
    assert ClosingByName.made == ["closed", "closed"]


# -- the README's example ----------------------------------------------------------------------

README = '''
from kb_expect import Session

with Session("breakfast", ["geometry"]) as session:  # a world file, a bundled name or a dict
    print(session.validate().normality)  # 1.0: everything as expected
    session.feed({"t": 1.0, "pose": {"fork_1": {"position": [0.5, 0.3, 0.0]}}})
    report = session.check()  # the dict `kb-expect check --format json` prints
    for v in report["violations"]:
        print(v["id"], v["normality"])  # geometry:not_on_floor(fork_1) 0.0
'''


def test_the_readme_example_runs_as_it_says() -> None:
    assert len(README.strip().splitlines()) <= 10
    out = io.StringIO()
    with redirect_stdout(out):
        exec(compile(README, "README.md", "exec"), {})
    lines = out.getvalue().splitlines()
    assert lines[0] == "1.0"
    assert "geometry:not_on_floor(fork_1) 0.0" in lines[1:]
