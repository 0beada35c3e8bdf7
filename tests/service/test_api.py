"""Every route of SPEC §6, in process (``app_client``) and on a real server (``server``)."""

from __future__ import annotations

from typing import Any

import httpx
import pytest
import yaml

from kb_expect.runtime.session import Session, world_file

BUMP = {"t": 1.0, "pose": {"fork_1": {"position": [0.5, 0.3, 0.0]}}}


@pytest.fixture(scope="module")
def breakfast() -> dict[str, Any]:
    """The bundled breakfast world as JSON data."""
    return yaml.safe_load(world_file("breakfast").read_text(encoding="utf-8"))


def test_health_needs_no_token(anon_client: Any) -> None:
    r = anon_client.get("/health")
    assert r.status_code == 200
    assert r.json()["status"] == "ok" and r.json()["version"]


def test_scene_round_trip_gives_the_command_lines_json(app_client: Any,
                                                       breakfast: dict[str, Any]) -> None:
    r = app_client.post("/scenes", json={"world": breakfast, "sources": ["geometry"],
                                         "id": "kitchen"})
    assert r.status_code == 201 and r.json() == {"id": "kitchen"}
    r = app_client.post("/scenes/kitchen/events", json=BUMP)
    assert r.status_code == 200 and r.json() == {"accepted": 1, "t": 1.0}
    check = app_client.get("/scenes/kitchen/check").json()
    with Session("breakfast", ["geometry"]) as session:
        session.validate()
        session.feed(BUMP)
        expected = session.check()
        assert app_client.get("/scenes/kitchen/expectations").json() == \
            {"world": "breakfast", "expectations": session.expectations()}
    assert check == expected
    one = app_client.get("/scenes/kitchen").json()
    assert one["world"] == breakfast and one["sources"] == ["geometry"]
    assert one["t"] == 1.0 and one["normality"] == expected["normality"] and one["seq"] == 2
    listed = app_client.get("/scenes").json()["scenes"]
    assert [s["id"] for s in listed] == ["kitchen"] and listed[0]["world"] == "breakfast"
    history = app_client.get("/scenes/kitchen/history").json()
    assert [h["seq"] for h in history] == [1, 2]
    assert history[1]["violations"] == [v["id"] for v in expected["violations"]]
    assert [h["seq"] for h in app_client.get("/scenes/kitchen/history?since=0.5").json()] == [2]
    assert app_client.delete("/scenes/kitchen").status_code == 204
    assert app_client.get("/scenes/kitchen").status_code == 404
    assert app_client.get("/scenes").json() == {"scenes": []}


def test_events_as_list_and_ndjson(app_client: Any, breakfast: dict[str, Any]) -> None:
    app_client.post("/scenes", json={"world": breakfast, "sources": ["geometry"], "id": "s"})
    r = app_client.post("/scenes/s/events", json=[{"t": 0.5}, BUMP])
    assert r.json() == {"accepted": 2, "t": 1.0}
    lines = b'{"t": 1.5}\n\n{"t": 2.0, "context": {"phase": "day"}}\n'
    r = app_client.post("/scenes/s/events", content=lines,
                        headers={"Content-Type": "application/x-ndjson"})
    assert r.status_code == 200 and r.json() == {"accepted": 2, "t": 2.0}
    assert app_client.get("/scenes/s").json()["seq"] == 3  # one validation a batch


def test_the_journal_keeps_each_body_form_as_the_events_it_was_parsed_into(
        tmp_path: Any, auth: dict[str, str], breakfast: dict[str, Any]) -> None:
    from fastapi.testclient import TestClient

    from kb_expect.service.app import create_app
    from kb_expect.service.config import ServiceConfig
    from kb_expect.service.journal import Journal

    config = ServiceConfig(state=tmp_path / "state", token=auth["Authorization"][7:],
                           token_explicit=True)
    bodies = [(b'  [{"t": 0.5}, {"t": 0.75, "context": {"phase": "day"}}]\n',
               "application/json"),
              (b'{"t": 1.0, "pose": {"fork_1": {"position": [0.5, 0.3, 1e-300]}}}',
               "application/json; charset=utf-8"),
              (b'{"t": 1.5}\r\n\n{"t": 2.0, "seen": ["fork_1"]}\n', "application/x-ndjson")]
    with TestClient(create_app(config), headers=auth) as client:
        client.post("/scenes", json={"world": breakfast, "sources": ["geometry"], "id": "s"})
        for body, kind in bodies:
            r = client.post("/scenes/s/events", content=body, headers={"Content-Type": kind})
            assert r.status_code == 200, r.text
    with Journal(tmp_path / "state" / "journal.sqlite") as journal:
        stored = [events for _, events in journal.batches("s")]
    assert stored == [[{"t": 0.5}, {"t": 0.75, "context": {"phase": "day"}}],
                      [{"t": 1.0, "pose": {"fork_1": {"position": [0.5, 0.3, 1e-300]}}}],
                      [{"t": 1.5}, {"t": 2.0, "seen": ["fork_1"]}]]


def test_a_bad_event_names_its_index_and_applies_nothing(app_client: Any,
                                                         breakfast: dict[str, Any]) -> None:
    app_client.post("/scenes", json={"world": breakfast, "sources": ["geometry"], "id": "s"})
    before = app_client.get("/scenes/s/check").json()
    bad = [BUMP, {"t": 2.0, "pose": {"plate_1": {"position": [0.1, "x", 0.2]}}}]
    r = app_client.post("/scenes/s/events", json=bad)
    assert r.status_code == 422
    assert r.json()["error"].startswith("events[1].pose.plate_1.position")
    assert app_client.get("/scenes/s/check").json() == before
    assert app_client.get("/scenes/s").json()["t"] == 0.0
    truncated = b'{"t": 1.0}\n{"t": 2.0, "pose": {'
    r = app_client.post("/scenes/s/events", content=truncated,
                        headers={"Content-Type": "application/x-ndjson"})
    assert r.status_code == 400 and r.json()["error"].startswith("events[1] (line 2)")
    assert app_client.get("/scenes/s").json()["t"] == 0.0


def test_an_entity_added_in_a_batch_can_be_moved_later_in_it(
        app_client: Any, breakfast: dict[str, Any]) -> None:
    app_client.post("/scenes", json={"world": breakfast, "sources": ["geometry"], "id": "s"})
    plate = next(e for e in breakfast["entities"] if e["id"] == "plate_1")
    new = {**plate, "id": "plate_9"}
    batch = [{"t": 1.0, "add": [new]},
             {"t": 2.0, "pose": {"plate_9": {"position": [0.2, 0.2, 0.9]}}}]
    r = app_client.post("/scenes/s/events", json=batch)
    assert r.status_code == 200, r.text
    # and one removed earlier in a batch cannot be moved later in it
    batch = [{"t": 3.0, "remove": ["plate_9"]},
             {"t": 4.0, "pose": {"plate_9": {"position": [0.2, 0.2, 0.9]}}}]
    r = app_client.post("/scenes/s/events", json=batch)
    assert r.status_code == 422 and r.json()["error"].startswith("events[1].pose.plate_9")
    assert app_client.get("/scenes/s").json()["t"] == 2.0


def test_period_validates_every_period_seconds(app_client: Any,
                                               breakfast: dict[str, Any]) -> None:
    app_client.post("/scenes", json={"world": breakfast, "sources": ["geometry"], "id": "p",
                                     "period": 2.0})
    for t in (0.5, 1.0, 1.5, 2.0, 2.5, 3.9, 4.0):
        assert app_client.post("/scenes/p/events", json={"t": t}).status_code == 200
    assert [h["t"] for h in app_client.get("/scenes/p/history").json()] == [0.0, 2.0, 4.0]


@pytest.mark.parametrize(("method", "path", "status"), [
    ("get", "/scenes/nosuch", 404), ("delete", "/scenes/nosuch", 404),
    ("post", "/scenes/nosuch/events", 404), ("get", "/scenes/nosuch/check", 404),
    ("get", "/scenes/nosuch/expectations", 404), ("get", "/scenes/nosuch/history", 404),
    ("get", "/scenes/nosuch/stream", 404), ("get", "/no/such/route", 404),
])
def test_unknown_things_are_json_404(app_client: Any, method: str, path: str,
                                     status: int) -> None:
    r = getattr(app_client, method)(path)
    assert r.status_code == status
    assert set(r.json()) == {"error"} and ": " in r.json()["error"]


@pytest.mark.parametrize(("body", "status", "starts"), [
    (b"{not json", 400, "body: invalid JSON"),
    (b'{"world": NaN}', 400, "body: invalid JSON"),
    (b'{"world": {}, "world": {}}', 400, "body: invalid JSON"),
    (b"[]", 422, "body:"),
    (b'{"sources": []}', 422, "world: is missing"),
    (b'{"world": {"format": "kb-expect/world@1"}, "colour": 1}', 422, "colour:"),
    (b'{"world": {"format": "kb-expect/world@1"}, "period": -1}', 422, "period:"),
    (b'{"world": {"format": "kb-expect/world@1"}, "id": "../x"}', 422, "id:"),
    (b'{"world": {"format": "nonsense"}}', 422, "format:"),
    (b'{"world": 3}', 422, "world:"),
    (b'{"world": {"format": "kb-expect/world@1"}, "sources": ["nosuch"]}', 422, "sources"),
])
def test_bad_scene_bodies(app_client: Any, body: bytes, status: int, starts: str) -> None:
    r = app_client.post("/scenes", content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == status, r.text
    assert r.json()["error"].startswith(starts), r.json()
    assert app_client.get("/scenes").json() == {"scenes": []}


def test_duplicate_scene_id(app_client: Any, breakfast: dict[str, Any]) -> None:
    body = {"world": breakfast, "sources": ["geometry"], "id": "twice"}
    assert app_client.post("/scenes", json=body).status_code == 201
    r = app_client.post("/scenes", json=body)
    assert r.status_code == 422 and r.json()["error"].startswith("id:")


def test_sources_as_the_command_prints_them(app_client: Any) -> None:
    from kb_expect.plugins.registry import SourceRegistry

    r = app_client.get("/sources")
    assert r.status_code == 200
    assert r.json() == {"sources": [i.to_dict() for i in SourceRegistry().all()]}


def test_openapi_documents_every_route(anon_client: Any) -> None:
    spec = anon_client.get("/openapi.json").json()
    paths = spec["paths"]
    for path in ("/health", "/sources", "/scenes", "/scenes/{scene_id}",
                 "/scenes/{scene_id}/events", "/scenes/{scene_id}/expectations",
                 "/scenes/{scene_id}/check", "/scenes/{scene_id}/history",
                 "/scenes/{scene_id}/stream"):
        assert path in paths, path
    fields = spec["components"]["schemas"]["SceneOut"]["properties"]
    assert {"id", "world", "sources", "t", "normality", "seq"} <= set(fields)
    assert anon_client.get("/docs").status_code == 200


def test_a_real_server_answers(server: Any, auth: dict[str, str],
                               breakfast: dict[str, Any]) -> None:
    with httpx.Client(base_url=server.url, headers=auth, timeout=60) as client:
        assert client.get("/health").json()["status"] == "ok"
        r = client.post("/scenes", json={"world": breakfast, "sources": ["geometry"]})
        assert r.status_code == 201
        scene = r.json()["id"]
        assert client.post(f"/scenes/{scene}/events", json=BUMP).json()["accepted"] == 1
        assert client.get(f"/scenes/{scene}/check").json()["violations"]
