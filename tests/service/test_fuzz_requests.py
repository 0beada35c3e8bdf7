"""Hostile requests against a real ``kb-expect serve`` (issue 15, point 9).

One server process (its stderr in a file) takes several hundred malformed or hostile
requests on every route: a fixed list of known weak spots (wrong types, missing fields,
NaN, 1e400, integers of 400 digits, control characters, deep nesting, bodies and batches
over the limits, mesh paths escaping ``--data``, truncated JSON Lines, wrong content types,
non-UTF-8 bytes, unknown scenes and entities, path traversal, bad ``since`` and
``Last-Event-ID``, wrong methods, no or a wrong token), then worlds, events, batches and
JSON Lines drawn by the fuzz suite's strategies (:mod:`tests.fuzz.strategies`, derandomized).

For each rejected request: a 4xx (never a 500), a JSON body ``{"error": "<field>: ..."}``,
and nothing of it applied: the scene (``GET /scenes/{id}``: ``t``, ``seq``, ``normality``),
its history and the list of scenes are the same before and after. Generated input that
happens to be valid may be accepted (2xx); the run must still reject at least 200. At the
end the process is alive, ``/health`` answers, a good event is accepted and validated, and
the server's stderr holds no traceback.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.fuzz.strategies import (
    EVENT_WORLD,
    MESH_FILES,
    event_docs,
    event_lines,
    fuzz_settings,
    materialize,
    mutated_events,
    mutated_worlds,
    to_json,
    write_meshes,
)
from tests.service.conftest import BIN, TOKEN, free_port

httpx = pytest.importorskip("httpx")

JSON = {"Content-Type": "application/json"}
NDJSON = {"Content-Type": "application/x-ndjson"}
ERROR = re.compile(r"^[^\s:][^:]*: \S")
"""What every error message looks like: a field, a colon, what is wrong."""

TOLERATED = ("body", "content-type", "events", "id", "path", "method", "world", "sources",
             "period", "since", "authorization", "token", "scenes", "worlds", "horizon",
             "samples", "seed", "job", "kind", "format", "name", "time", "context", "types",
             "floor", "entities", "regions", "agents")
"""Where an error message may start (the first part of its field)."""


@dataclass
class Fuzzer:
    """The server under attack and what the run has seen."""

    url: str
    client: Any
    process: subprocess.Popen[bytes]
    stderr: Path
    data: Path
    rejected: int = 0
    accepted: int = 0
    statuses: dict[int, int] = field(default_factory=dict)

    # -- the state a rejected request must leave as it was -----------------------------------
    def scene_state(self, scene_id: str) -> tuple[Any, Any, Any]:
        one = self.client.get(f"/scenes/{scene_id}")
        hist = self.client.get(f"/scenes/{scene_id}/history")
        assert one.status_code == 200 and hist.status_code == 200, (one.text, hist.text)
        scene = one.json()
        return ((scene["t"], scene["seq"], scene["normality"], scene["sources"]),
                hist.json(), self.scene_ids())

    def scene_ids(self) -> list[str]:
        r = self.client.get("/scenes")
        assert r.status_code == 200, r.text
        return [s["id"] for s in r.json()["scenes"]]

    # -- one request --------------------------------------------------------------------------
    def send(self, method: str, path: str, *, expect: int | tuple[int, ...] | None = None,
             starts: str | None = None, scene: str | None = None, may_accept: bool = False,
             **kwargs: Any) -> Any:
        """Send one request; check its answer and, for a rejected one, that nothing of it
        was applied (``scene``'s state and the list of scenes). The response."""
        before = self.scene_state(scene) if scene else None
        ids_before = self.scene_ids()
        headers = kwargs.pop("headers", None)
        r = self.client.request(method, path, headers=headers, **kwargs)
        self.statuses[r.status_code] = self.statuses.get(r.status_code, 0) + 1
        what = f"{method} {path[:80]} -> {r.status_code} {r.text[:300]}"
        assert r.status_code != 500 and r.status_code < 500, what
        if r.status_code < 400:
            assert may_accept and expect is None, f"accepted: {what}"
            self.accepted += 1
            return r
        self.rejected += 1
        if expect is not None:
            wanted = (expect,) if isinstance(expect, int) else expect
            assert r.status_code in wanted, what
        assert r.status_code in (400, 401, 404, 405, 413, 422, 429), what
        assert r.headers["content-type"].startswith("application/json"), what
        body = r.json()
        assert set(body) == {"error"} and isinstance(body["error"], str), what
        assert ERROR.match(body["error"]), what
        assert "Traceback" not in body["error"], what
        if starts is not None:
            assert body["error"].startswith(starts), what
        else:
            head = re.split(r"[\[.:\s]", body["error"], maxsplit=1)[0]
            assert head in TOLERATED or head.startswith("--"), what
        if scene:
            assert self.scene_state(scene) == before, f"changed by {what}"
        assert self.scene_ids() == ids_before, f"scenes changed by {what}"
        return r


def _start(state: Path, data: Path, stderr: Path) -> subprocess.Popen[bytes]:
    port = free_port()
    cmd = [str(BIN) if BIN.exists() else sys.executable,
           *([] if BIN.exists() else ["-m", "kb_expect"]), "serve", "--host", "127.0.0.1",
           "--port", str(port), "--state", str(state), "--data", str(data),
           "--max-scenes", "6", "--max-jobs", "2"]
    with stderr.open("wb") as err:
        process = subprocess.Popen(cmd, env={**os.environ, "KB_EXPECT_TOKEN": TOKEN},
                                   stdout=subprocess.DEVNULL, stderr=err)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        assert process.poll() is None, stderr.read_text(errors="replace")
        try:
            if httpx.get(f"{url}/health", timeout=1.0).status_code == 200:
                process.url = url  # type: ignore[attr-defined]
                return process
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    process.kill()
    raise RuntimeError("kb-expect serve did not answer /health within 60 s")


@pytest.fixture(scope="module")
def fuzz(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Fuzzer]:
    """A real server with ``--data`` holding the fuzz suite's mesh files, a scene ``ev``
    of the fuzz suite's event world; at the end, the checks of the whole run."""
    root = tmp_path_factory.mktemp("fuzz-requests")
    data = write_meshes(root / "data")
    stderr = root / "stderr.txt"
    process = _start(root / "state", data, stderr)
    url = process.url  # type: ignore[attr-defined]
    client = httpx.Client(base_url=url, headers={"Authorization": f"Bearer {TOKEN}"},
                          timeout=60)
    r = client.post("/scenes", json={"world": materialize(EVENT_WORLD), "id": "ev",
                                     "sources": ["geometry"]})
    assert r.status_code == 201, r.text
    r = client.post("/scenes", json={"world": materialize(EVENT_WORLD), "id": "ev2",
                                     "sources": ["geometry"]})
    assert r.status_code == 201, r.text
    fz = Fuzzer(url, client, process, stderr, data)
    try:
        yield fz
    finally:
        client.close()
        if process.poll() is None:
            process.terminate()
        status = process.wait(30)
        assert status == 0, f"kb-expect serve exited {status}"
    text = stderr.read_text(errors="replace")
    assert "Traceback" not in text and "ERROR" not in text, text[-4000:]


# -- the fixed list ---------------------------------------------------------------------------
FMT = "kb-expect/world@1"


def _cup(**over: Any) -> dict[str, Any]:
    cup = {"id": "c1", "type": "Cup", "pose": {"position": [0.0, 0.0, 0.5]},
           "shape": {"sphere": {"radius": 0.05}}, "mass": 0.2}
    cup.update(over)
    return cup


def _world(*entities: Any, **over: Any) -> dict[str, Any]:
    return {"format": FMT, "name": "w", "entities": list(entities), **over}


def _raw_world(entity_json: str) -> bytes:
    return ('{"world": {"format": "' + FMT + '", "entities": [' + entity_json + "]}}").encode()


BAD_SCENES: list[tuple[str, bytes | Any, dict[str, str], int, str]] = [
    # (what, body (bytes as they are, else JSON), headers, status, the error's start)
    ("not json", b"{nope", JSON, 400, "body: invalid JSON"),
    ("empty body", b"", JSON, 400, "body: invalid JSON"),
    ("not utf-8", b'{"world": "\xff\xfe"}', JSON, 400, "body: not UTF-8"),
    ("a BOM", b'\xef\xbb\xbf{"world": {}}', JSON, 400, "body: invalid JSON"),
    ("NaN", b'{"world": NaN}', JSON, 400, "body: invalid JSON"),
    ("Infinity", b'{"world": {"format": "%s", "time": Infinity}}' % FMT.encode(), JSON, 400,
     "body: invalid JSON"),
    ("a key twice", b'{"world": {}, "world": {}}', JSON, 400, "body: invalid JSON"),
    ("deep nesting", b'{"world": ' + b"[" * 50_000 + b"]" * 50_000 + b"}", JSON, 400,
     "body: invalid JSON"),
    ("an integer of 5000 digits", b'{"world": {"time": ' + b"9" * 5000 + b"}}", JSON, 400,
     "body: invalid JSON"),
    ("truncated", b'{"world": {"format": "kb-expect/wor', JSON, 400, "body: invalid JSON"),
    ("text/plain", json.dumps({"world": _world(_cup())}).encode(),
     {"Content-Type": "text/plain"}, 400, "content-type:"),
    ("a form", b"world=1", {"Content-Type": "application/x-www-form-urlencoded"}, 400,
     "content-type:"),
    ("xml", b"<world/>", {"Content-Type": "application/xml"}, 400, "content-type:"),
    ("a list", [], JSON, 422, "body:"),
    ("a string", "world", JSON, 422, "body:"),
    ("null", None, JSON, 422, "body:"),
    ("missing world", {"sources": ["geometry"]}, JSON, 422, "world: is missing"),
    ("world a number", {"world": 3}, JSON, 422, "world:"),
    ("world a list", {"world": [_cup()]}, JSON, 422, "world:"),
    ("world a string", {"world": "breakfast"}, JSON, 422, "world:"),
    ("world null", {"world": None}, JSON, 422, "world:"),
    ("missing format", {"world": {"entities": [_cup()]}}, JSON, 422, "format:"),
    ("wrong format", {"world": {"format": "kb-expect/world@9"}}, JSON, 422, "format:"),
    ("format a number", {"world": {"format": 1}}, JSON, 422, "format:"),
    ("an unknown key", {"world": _world(), "colour": "red"}, JSON, 422, "colour:"),
    ("sources a string", {"world": _world(), "sources": "geometry"}, JSON, 422, "sources:"),
    ("sources of numbers", {"world": _world(), "sources": [1, 2]}, JSON, 422, "sources:"),
    ("an unknown source", {"world": _world(), "sources": ["nosuch"]}, JSON, 422, "sources:"),
    ("a source with a NUL", {"world": _world(), "sources": ["geometry\x00"]}, JSON, 422,
     "sources:"),
    ("period negative", {"world": _world(), "period": -1}, JSON, 422, "period:"),
    ("period a string", {"world": _world(), "period": "1"}, JSON, 422, "period:"),
    ("period true", {"world": _world(), "period": True}, JSON, 422, "period:"),
    ("period huge", {"world": _world(), "period": 1e300}, JSON, 422, "period:"),
    ("period of 400 digits", b'{"world": {"format": "%s"}, "period": %s}'
     % (FMT.encode(), b"9" * 400), JSON, 422, "period:"),
    ("period 1e400", b'{"world": {"format": "%s"}, "period": 1e400}' % FMT.encode(), JSON,
     422, "period:"),
    ("id a number", {"world": _world(), "id": 7}, JSON, 422, "id:"),
    ("id empty", {"world": _world(), "id": ""}, JSON, 422, "id:"),
    ("id traversal", {"world": _world(), "id": "../../etc"}, JSON, 422, "id:"),
    ("id with a slash", {"world": _world(), "id": "a/b"}, JSON, 422, "id:"),
    ("id with a NUL", {"world": _world(), "id": "a\x00"}, JSON, 422, "id:"),
    ("id with a newline", {"world": _world(), "id": "a\nb"}, JSON, 422, "id:"),
    ("id with ESC", {"world": _world(), "id": "\x1b[31m"}, JSON, 422, "id:"),
    ("id with RTL override", {"world": _world(), "id": "\u202eab"}, JSON, 422, "id:"),
    ("id of 65 characters", {"world": _world(), "id": "a" * 65}, JSON, 422, "id:"),
    ("id a lone surrogate", b'{"world": {"format": "%s"}, "id": "\\ud800"}' % FMT.encode(),
     JSON, 422, "id:"),
    ("id taken", {"world": _world(), "id": "ev"}, JSON, 422, "id:"),
    ("entities a dict", {"world": {"format": FMT, "entities": {"c1": _cup()}}}, JSON, 422,
     "entities:"),
    ("entity a string", {"world": _world("cup")}, JSON, 422, "entities[0]"),
    ("entity without id", {"world": _world({k: v for k, v in _cup().items() if k != "id"})},
     JSON, 422, "entities[0].id:"),
    ("entity id with a newline", {"world": _world(_cup(id="c\n1"))}, JSON, 422,
     "entities[0].id:"),
    ("entity id with a tab", {"world": _world(_cup(id="c\t1"))}, JSON, 422, "entities[0].id:"),
    ("entity id with a record separator", {"world": _world(_cup(id="c\x1e1"))}, JSON, 422,
     "entities[0].id:"),
    ("entity id a number", {"world": _world(_cup(id=1))}, JSON, 422, "entities[0].id:"),
    ("two entities of one id", {"world": _world(_cup(), _cup())}, JSON, 422, "entities"),
    ("unknown type", {"world": _world(_cup(type="Gizmo"))}, JSON, 422, "entities[0].type"),
    ("position a string", {"world": _world(_cup(pose={"position": "0 0 0"}))}, JSON, 422,
     "entities[0].pose.position"),
    ("position of strings", {"world": _world(_cup(pose={"position": ["0", "0", "0"]}))}, JSON,
     422, "entities[0].pose.position"),
    ("position of two", {"world": _world(_cup(pose={"position": [0, 0]}))}, JSON, 422,
     "entities[0].pose.position"),
    ("position 1e308", {"world": _world(_cup(pose={"position": [1e308, 0, 0]}))}, JSON, 422,
     "entities[0].pose.position"),
    ("position 1e400", _raw_world('{"id": "c1", "type": "Cup", "pose": {"position": '
                                  '[1e400, 0, 0]}, "shape": {"sphere": {"radius": 0.05}}, '
                                  '"mass": 0.2}'), JSON, 422, "entities[0].pose.position"),
    ("position of 400 digits", _raw_world('{"id": "c1", "type": "Cup", "pose": {"position": '
                                          '[0, 0, ' + "9" * 400 + ']}, "shape": {"sphere": '
                                          '{"radius": 0.05}}, "mass": 0.2}'), JSON, 422,
     "entities[0].pose.position"),
    ("position NaN", _raw_world('{"id": "c1", "type": "Cup", "pose": {"position": '
                                '[NaN, 0, 0]}}'), JSON, 400, "body: invalid JSON"),
    ("orientation zero", {"world": _world(_cup(pose={"position": [0, 0, 0.5],
                                                     "orientation": [0, 0, 0, 0]}))}, JSON,
     422, "entities[0].pose.orientation"),
    ("radius a string", {"world": _world(_cup(shape={"sphere": {"radius": "0.05"}}))}, JSON,
     422, "entities[0].shape.sphere.radius"),
    ("radius negative", {"world": _world(_cup(shape={"sphere": {"radius": -0.05}}))}, JSON,
     422, "entities[0].shape.sphere.radius"),
    ("radius -0", {"world": _world(_cup(shape={"sphere": {"radius": -0.0}}))}, JSON, 422,
     "entities[0].shape.sphere.radius"),
    ("box of two", {"world": _world(_cup(shape={"box": {"size": [1, 1]}}))}, JSON, 422,
     "entities[0].shape.box.size"),
    ("an unknown shape", {"world": _world(_cup(shape={"blob": {}}))}, JSON, 422,
     "entities[0].shape"),
    ("mass a string", {"world": _world(_cup(mass="heavy"))}, JSON, 422, "entities[0].mass"),
    ("mass negative", {"world": _world(_cup(mass=-1))}, JSON, 422, "entities[0].mass"),
    ("mass 1e300", {"world": _world(_cup(mass=1e300))}, JSON, 422, "entities[0].mass"),
    ("time negative huge", {"world": _world(time=-1e300)}, JSON, 422, "time"),
    ("time 1e400", b'{"world": {"format": "%s", "time": 1e400}}' % FMT.encode(), JSON, 422,
     "time"),
    ("regions a string", {"world": _world(regions="kitchen")}, JSON, 422, "regions"),
    ("agents of a cup", {"world": _world(agents=[{"id": "a", "type": "Cup",
                                                  "position": [0, 0, 0]}])}, JSON, 422,
     "agents[0]"),
    ("6000 entities", {"world": _world(*[{} for _ in range(6000)])}, JSON, 422,
     "world.entities:"),
    ("a body over 8 MiB", b'{"world": "' + b"x" * (9 * 1024 * 1024) + b'"}', JSON, 413,
     "body: more than"),
]
for _name in ("../outside.obj", "/etc/passwd", "missing.obj", "folder.obj", "loop.obj",
              "dangling.obj", "garbage.obj", "garbage.stl", "empty.obj", "nanv.obj",
              "infv.obj", "liar.stl", "cube.txt", "badidx.obj", ""):
    BAD_SCENES.append((f"mesh {_name!r}", {"world": _world(_cup(shape={"mesh": {
        "file": _name}}))}, JSON, 422, "entities[0].shape.mesh"))
BAD_SCENES.append(("mesh escaping by its absolute path", None, JSON, 422,
                   "entities[0].shape.mesh"))  # filled in with the real path in the test
assert all(n in MESH_FILES for n in ("../outside.obj", "/etc/passwd"))


def test_bad_scene_bodies_are_refused_and_change_nothing(fuzz: Fuzzer) -> None:
    failed = []
    for what, body, headers, status, starts in BAD_SCENES:
        if what == "mesh escaping by its absolute path":
            body = {"world": _world(_cup(shape={"mesh": {
                "file": str(fuzz.data.parent / "outside.obj")}}))}
        content = body if isinstance(body, bytes) else json.dumps(body).encode()
        try:
            fuzz.send("POST", "/scenes", content=content, headers=headers, expect=status,
                      starts=starts, scene="ev")
        except AssertionError as exc:
            failed.append(f"{what}: {str(exc).splitlines()[0]}")
    assert not failed, "\n".join(failed)
    # a good mesh from --data is taken: the escapes above were refused for escaping
    r = fuzz.send("POST", "/scenes", json={"world": _world(_cup(shape={"mesh": {
        "file": str(fuzz.data / "cube.obj")}})), "sources": ["geometry"], "id": "meshed"},
        may_accept=True)
    assert r.status_code == 201, r.text
    assert fuzz.client.delete("/scenes/meshed").status_code == 204


def test_over_the_scene_limit_is_422(fuzz: Fuzzer) -> None:
    made = []
    while len(fuzz.scene_ids()) < 6:  # --max-scenes 6
        r = fuzz.client.post("/scenes", json={"world": _world(), "sources": ["geometry"]})
        assert r.status_code == 201, r.text
        made.append(r.json()["id"])
    fuzz.send("POST", "/scenes", json={"world": _world(), "sources": ["geometry"]},
              expect=422, starts="scenes:", scene="ev")
    for scene_id in made:
        assert fuzz.client.delete(f"/scenes/{scene_id}").status_code == 204


GOOD = {"t": 1.0, "pose": {"cup_1": {"position": [1.0, 1.0, 0.8]}}}


def _bad_events(t: float) -> list[tuple[str, bytes, dict[str, str], int, str]]:
    """Bad event bodies for a scene at time ``t`` (each would be good without its flaw)."""
    ok = json.dumps({**GOOD, "t": t + 1.0})
    ok2 = json.dumps({**GOOD, "t": t + 2.0})
    j = lambda v: json.dumps(v).encode()  # noqa: E731
    cases: list[tuple[str, bytes, dict[str, str], int, str]] = [
        ("empty body", b"", JSON, 400, "body: invalid JSON"),
        ("not json", b"{t: 1}", JSON, 400, "body: invalid JSON"),
        ("not utf-8", b'{"t": 1, "context": {"x": "\xc3\x28"}}', JSON, 400, "body: not UTF-8"),
        ("latin-1 bytes", '{"t": 1, "context": {"x": "é"}}'.encode("latin-1"), JSON, 400,
         "body: not UTF-8"),
        ("NaN", b'{"t": NaN}', JSON, 400, "body: invalid JSON"),
        ("Infinity", b'{"t": Infinity}', JSON, 400, "body: invalid JSON"),
        ("-Infinity in a pose", b'{"t": %g, "pose": {"cup_1": {"position": [-Infinity, 0, 0]}}}'
         % (t + 1), JSON, 400, "body: invalid JSON"),
        ("t 1e400", b'{"t": 1e400}', JSON, 422, "events[0].t"),
        ("t of 400 digits", b'{"t": ' + b"9" * 400 + b"}", JSON, 422, "events[0].t"),
        ("t of 5000 digits", b'{"t": ' + b"9" * 5000 + b"}", JSON, 400, "body: invalid JSON"),
        ("t going backwards", j({"t": t - 1.0}), JSON, 422, "events[0].t"),
        ("t a string", j({"t": "1"}), JSON, 422, "events[0].t"),
        ("t null", j({"t": None}), JSON, 422, "events[0].t"),
        ("t true", j({"t": True}), JSON, 422, "events[0].t"),
        ("t missing", j({"pose": GOOD["pose"]}), JSON, 422, "events[0]"),
        ("t 1e300", j({"t": 1e300}), JSON, 422, "events[0].t"),
        ("a key twice", b'{"t": %g, "t": %g}' % (t + 1, t + 2), JSON, 400,
         "body: invalid JSON"),
        ("an unknown key", j({"t": t + 1, "colour": "red"}), JSON, 422, "events[0]"),
        ("an unknown entity", j({"t": t + 1, "pose": {"ghost": {"position": [0, 0, 0]}}}),
         JSON, 422, "events[0].pose.ghost"),
        ("an entity id with a NUL", j({"t": t + 1, "pose": {"cup_1\x00": {
            "position": [0, 0, 0]}}}), JSON, 422, "events[0].pose"),
        ("a region moved", j({"t": t + 1, "pose": {"kitchen": {"position": [0, 0, 0]}}}),
         JSON, 422, "events[0].pose.kitchen"),
        ("state of an unknown entity", j({"t": t + 1, "state": {"ghost": {"open": True}}}),
         JSON, 422, "events[0].state"),
        ("seen an unknown entity", j({"t": t + 1, "seen": ["ghost"]}), JSON, 422,
         "events[0].seen"),
        ("an unknown agent", j({"t": t + 1, "agents": {"ghost": {"position": [0, 0, 0]}}}),
         JSON, 422, "events[0].agents"),
        ("remove an unknown entity", j({"t": t + 1, "remove": ["ghost"]}), JSON, 422,
         "events[0].remove"),
        ("add an existing id", j({"t": t + 1, "add": [_cup(id="cup_1")]}), JSON, 422,
         "events[0].add"),
        ("add a bad entity", j({"t": t + 1, "add": [_cup(id="c9", mass="x")]}), JSON, 422,
         "events[0].add"),
        ("add escaping --data", j({"t": t + 1, "add": [_cup(id="c9", shape={"mesh": {
            "file": "../outside.obj"}})]}), JSON, 422, "events[0].add"),
        ("position of strings", j({"t": t + 1, "pose": {"cup_1": {"position": ["a", 0, 0]}}}),
         JSON, 422, "events[0].pose.cup_1.position"),
        ("position 1e308", j({"t": t + 1, "pose": {"cup_1": {"position": [1e308, 0, 0]}}}),
         JSON, 422, "events[0].pose.cup_1.position"),
        ("position beyond float", b'{"t": %g, "pose": {"cup_1": {"position": [1e999, 0, 0]}}}'
         % (t + 1), JSON, 422, "events[0].pose.cup_1.position"),
        ("context 1e400", b'{"t": %g, "context": {"x": 1e400}}' % (t + 1), JSON, 422,
         "events[0].context"),
        ("deep context", b'{"t": %g, "context": {"x": ' % (t + 1) + b"[" * 5000
         + b"]" * 5000 + b"}}", JSON, 400, "body: invalid JSON"),
        ("a lone surrogate", b'{"t": %g, "context": {"x": "\\udfff"}}' % (t + 1), JSON, 422,
         "events[0]"),
        ("a number", b"3", JSON, 422, "events[0]"),
        ("a string", b'"event"', JSON, 422, "events[0]"),
        ("null", b"null", JSON, 422, "events[0]"),
        ("a list of lists", b"[[]]", JSON, 422, "events[0]"),
        ("one bad among good ones", f'[{ok}, {{"t": "x"}}, {ok2}]'.encode(), JSON, 422,
         "events[1].t"),
        ("a bad one last", f'[{ok}, {ok2}, {{"t": {t + 3}, "pose": {{"ghost": {{}}}}}}]'
         .encode(), JSON, 422, "events[2].pose.ghost"),
        ("backwards within a batch", f'[{ok2}, {ok}]'.encode(), JSON, 422, "events[1].t"),
        ("text/plain", ok.encode(), {"Content-Type": "text/plain"}, 400, "content-type:"),
        ("text/html", ok.encode(), {"Content-Type": "text/html"}, 400, "content-type:"),
        ("a form", ok.encode(), {"Content-Type": "application/x-www-form-urlencoded"}, 400,
         "content-type:"),
        ("multipart", ok.encode(), {"Content-Type": "multipart/form-data; boundary=x"}, 400,
         "content-type:"),
        ("octet-stream", ok.encode(), {"Content-Type": "application/octet-stream"}, 400,
         "content-type:"),
        ("ndjson cut mid-line", f"{ok}\n{ok2[:-7]}".encode(), NDJSON, 400,
         "events[1] (line 2)"),
        ("ndjson cut after a key", f'{ok}\n{{"t": '.encode(), NDJSON, 400,
         "events[1] (line 2)"),
        ("ndjson of a list", f"{ok}\n[{ok2}]".encode(), NDJSON, 422, "events[1]"),
        ("ndjson with junk", f"{ok}\n{ok2} x".encode(), NDJSON, 400, "events[1] (line 2)"),
        ("ndjson not utf-8", f"{ok}\n".encode() + b"\xff\xfe\n", NDJSON, 400,
         "events[1] (line 2): not UTF-8"),
        ("ndjson NaN", f'{ok}\n{{"t": NaN}}'.encode(), NDJSON, 400, "events[1] (line 2)"),
        ("ndjson backwards", f"{ok2}\n{ok}".encode(), NDJSON, 422, "events[1].t"),
        ("ndjson one bad among good", f'{ok}\n{{"t": {t + 1.5}, "pose": {{"ghost": {{}}}}}}\n'
         f'{ok2}'.encode(), NDJSON, 422, "events[1].pose.ghost"),
        ("ndjson a BOM", b"\xef\xbb\xbf" + ok.encode(), NDJSON, 400, "events[0] (line 1)"),
        ("10001 events", j([{"t": t + 1}] * 10_001), JSON, 413, "events: more than"),
        ("10001 ndjson lines", b"\n".join([ok.encode()] * 10_001), NDJSON, 413,
         "events: more than"),
        ("a 10 MB body", b"[" + b" " * (10 * 1000 * 1000) + b"]", JSON, 413,
         "body: more than"),
    ]
    return cases


def test_bad_event_bodies_are_refused_and_apply_nothing(fuzz: Fuzzer) -> None:
    t = fuzz.client.get("/scenes/ev").json()["t"]
    failed = []
    for what, body, headers, status, starts in _bad_events(t):
        try:
            fuzz.send("POST", "/scenes/ev/events", content=body, headers=headers,
                      expect=status, starts=starts, scene="ev")
        except AssertionError as exc:
            failed.append(f"{what}: {str(exc).splitlines()[0]}")
    assert not failed, "\n".join(failed)


def test_unknown_scenes_routes_methods_and_tokens(fuzz: Fuzzer) -> None:
    ok = json.dumps(GOOD).encode()
    for sid in ("nosuch", "..%2F..%2Fetc%2Fpasswd", "%2e%2e", "ev%00", "EV", "ev%20",
                "%ff", "a" * 300):
        for method, suffix in (("GET", ""), ("DELETE", ""), ("GET", "/check"),
                               ("GET", "/expectations"), ("GET", "/history"),
                               ("GET", "/stream")):
            fuzz.send(method, f"/scenes/{sid}{suffix}", expect=404, scene="ev")
        fuzz.send("POST", f"/scenes/{sid}/events", content=ok, headers=JSON, expect=404,
                  scene="ev")
    for since in ("abc", "nan", "NaN", "inf", "-inf", "1e400", "9" * 400, "", "1,5",
                  "0x10", "1 2"):
        fuzz.send("GET", f"/scenes/ev/history?since={since}", expect=422, starts="since:",
                  scene="ev")
    for method, path in (("PUT", "/scenes/ev"), ("PATCH", "/scenes"), ("DELETE", "/scenes"),
                         ("PUT", "/scenes/ev/events"), ("GET", "/scenes/ev/events"),
                         ("POST", "/scenes/ev/check"), ("POST", "/health"),
                         ("DELETE", "/health"), ("PUT", "/project"), ("GET", "/project"),
                         ("POST", "/jobs/x"), ("POST", "/sources")):
        fuzz.send(method, path, expect=405, starts="method:", scene="ev")
    for path in ("/no/such/route", "/scenes/ev/nothing", "/scenes/", "/scenes/ev/",
                 "/jobs/..%2F", "/jobs/nosuch", "/static/../../etc/passwd"):
        fuzz.send("GET", path, expect=404, scene="ev")
    anon = {"Authorization": ""}
    for headers in ({"Authorization": ""}, {"Authorization": "Bearer wrong"},
                    {"Authorization": f"Basic {TOKEN}"}, {"Authorization": f"Bearer {TOKEN}x"},
                    {"Authorization": f"Bearer {TOKEN[:-1]}"}, {"Authorization": "Bearer"},
                    {"Authorization": f"bearer  {TOKEN} extra"}):
        for method, path in (("POST", "/scenes/ev/events"), ("DELETE", "/scenes/ev"),
                             ("POST", "/scenes"), ("GET", "/scenes/ev")):
            content = ok if method == "POST" else None
            fuzz.send(method, path, content=content, headers={**JSON, **headers}, expect=401,
                      scene="ev")
    r = fuzz.send("GET", f"/scenes/ev?token={TOKEN}", headers=anon, expect=401,
                  starts="token:", scene="ev")
    assert r.headers["www-authenticate"] == "Bearer"


def test_bad_project_bodies(fuzz: Fuzzer) -> None:
    world = _world(_cup())
    bodies: list[tuple[bytes, dict[str, str], int, str]] = [
        (b"", JSON, 400, "body:"), (b"{nope", JSON, 400, "body:"),
        (b"[" * 100_000 + b"]" * 100_000, JSON, 400, "body:"),
        (b'{"worlds": [NaN]}', JSON, 400, "body:"), (b"\xff", JSON, 400, "body:"),
        (b"{}", {"Content-Type": "text/plain"}, 400, "body:"),
    ]
    j = lambda v: json.dumps(v).encode()  # noqa: E731
    for doc, starts in (([], "body"), ({}, "worlds"), ({"worlds": "x"}, "worlds"),
                        ({"worlds": [3]}, "worlds[0]"), ({"worlds": [world], "horizon": -1},
                                                         "horizon"),
                        ({"worlds": [world], "horizon": "5"}, "horizon"),
                        ({"worlds": [world], "samples": 1.5}, "samples"),
                        ({"worlds": [world], "samples": 10**30}, "samples"),
                        ({"worlds": [world], "seed": "x"}, "seed"),
                        ({"worlds": [{"format": FMT, "entities": [_cup(shape={"mesh": {
                            "file": "../outside.obj"}})]}]}, "worlds[0]")):
        bodies.append((j(doc), JSON, 422, starts))
    bodies.append((b'{"worlds": [{"format": "%s"}], "horizon": %s}' % (FMT.encode(),
                                                                       b"9" * 400), JSON,
                   422, "horizon"))
    for body, headers, status, starts in bodies:
        fuzz.send("POST", "/project", content=body, headers=headers, expect=status,
                  starts=starts, scene="ev")
    fuzz.send("DELETE", "/jobs/nosuch", expect=404, starts="job:")


def test_a_bad_last_event_id_resumes_without_harm(fuzz: Fuzzer) -> None:
    """The service documents a ``Last-Event-ID`` that is no number as "from the live
    stream" (200), and one beyond the sequence numbers as "seen everything": neither may
    break the stream or the server."""
    for header in ("x", "-3", "1e3", "9" * 30, "9" * 5000, "1 2", "0x10"):
        with fuzz.client.stream("GET", "/scenes/ev/stream", headers={"Last-Event-ID": header},
                                timeout=5) as r:
            assert r.status_code == 200
            assert r.headers["content-type"].startswith("text/event-stream")
            first = next(r.iter_lines())
            assert first == ": stream of snapshots"
    assert fuzz.client.get("/health").status_code == 200


# -- generated --------------------------------------------------------------------------------
def _next_t(fuzz: Fuzzer, scene: str = "ev") -> float:
    return float(fuzz.client.get(f"/scenes/{scene}").json()["t"]) + 0.25


def _post_events(fuzz: Fuzzer, body: bytes, headers: dict[str, str], scene: str = "ev"
                 ) -> None:
    r = fuzz.send("POST", f"/scenes/{scene}/events", content=body, headers=headers,
                  scene=scene, may_accept=True)
    if r.status_code >= 400:
        head = r.json()["error"].split(":", 1)[0]
        assert head.startswith(("events", "body", "content-type")), r.text


@given(world=mutated_worlds(deep=True))
@fuzz_settings(ci=70, long=2000)
def test_generated_worlds(fuzz: Fuzzer, world: Any) -> None:
    text = to_json({"world": world, "sources": ["geometry"]})
    r = fuzz.send("POST", "/scenes", content=text.encode(), headers=JSON, scene="ev",
                  may_accept=True)
    if r.status_code == 201:
        assert fuzz.client.delete(f"/scenes/{r.json()['id']}").status_code == 204


@given(event=mutated_events(deep=True), data=st.data())
@fuzz_settings(ci=70, long=2000)
def test_generated_events(fuzz: Fuzzer, event: Any, data: st.DataObject) -> None:
    if isinstance(event, dict) and isinstance(event.get("t"), float) and \
            0.0 <= event["t"] <= 1e4 and data.draw(st.integers(0, 3)) > 0:
        event["t"] = _next_t(fuzz)  # mostly in order, so the rest of it is what is judged
    _post_events(fuzz, to_json(event).encode(), JSON)


@given(data=st.data())
@fuzz_settings(ci=50, long=1000)
def test_generated_batches_with_one_bad_event(fuzz: Fuzzer, data: st.DataObject) -> None:
    t = _next_t(fuzz, "ev2")  # a scene of its own: generated events may take ev's t far
    n = data.draw(st.integers(1, 4))
    good = [{**data.draw(event_docs(removable=())), "t": t + 0.5 * i} for i in range(n)]
    for ev in good:
        ev.pop("add", None)  # ids added by one example would clash with the next
    bad_at = data.draw(st.integers(0, n))
    if data.draw(st.booleans()):  # as a JSON list
        bad = data.draw(mutated_events(deep=False))
        items = [to_json(e) for e in good]
        items.insert(bad_at, to_json(bad))
        _post_events(fuzz, ("[" + ", ".join(items) + "]").encode(), JSON, "ev2")
    else:  # as JSON Lines, one line damaged as text, the whole maybe cut short
        lines = [to_json(e) for e in good]
        lines.insert(bad_at, data.draw(event_lines(deep=False)))
        body = "\n".join(lines).encode("utf-8", "surrogatepass")
        if data.draw(st.booleans()):
            body = body[:data.draw(st.integers(1, max(1, len(body) - 1)))]
        _post_events(fuzz, body, NDJSON, "ev2")


def test_zz_after_the_run_the_server_is_whole(fuzz: Fuzzer) -> None:
    """Last (by name): every rejected request was counted, the server is up and works."""
    assert fuzz.rejected >= 200, (fuzz.rejected, fuzz.statuses)
    assert 500 not in fuzz.statuses
    assert fuzz.process.poll() is None
    assert fuzz.client.get("/health").json()["status"] == "ok"
    for scene in ("ev", "ev2"):
        before = fuzz.client.get(f"/scenes/{scene}").json()
        t = float(before["t"])  # generated events may have taken it to the limit of time
        # a context fact: valid whatever generated events added or removed
        r = fuzz.client.post(f"/scenes/{scene}/events", json={"t": t, "context": {
            "fuzzed": True}})
        assert r.status_code == 200 and r.json() == {"accepted": 1, "t": t}, r.text
        after = fuzz.client.get(f"/scenes/{scene}").json()
        assert after["t"] == t and after["seq"] == before["seq"] + 1
        assert fuzz.client.get(f"/scenes/{scene}/history").json()[-1]["seq"] == after["seq"]
        assert fuzz.client.get(f"/scenes/{scene}/check").json()["time"] == t
