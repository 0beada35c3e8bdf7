"""Security (issue 15, point 2): the token, no CORS, the limits, the mesh folder, binding."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from kb_expect.runtime.session import world_file

PROTECTED = [("get", "/sources"), ("get", "/scenes"), ("post", "/scenes"),
             ("get", "/scenes/x"), ("delete", "/scenes/x"), ("post", "/scenes/x/events"),
             ("get", "/scenes/x/check"), ("get", "/scenes/x/expectations"),
             ("get", "/scenes/x/history"), ("get", "/scenes/x/stream")]


@pytest.fixture(scope="module")
def breakfast() -> dict[str, Any]:
    return yaml.safe_load(world_file("breakfast").read_text(encoding="utf-8"))


@pytest.mark.parametrize(("method", "path"), PROTECTED)
def test_no_token_is_401(anon_client: Any, method: str, path: str) -> None:
    r = getattr(anon_client, method)(path)
    assert r.status_code == 401
    assert r.json()["error"].startswith("authorization: missing")
    assert r.headers["www-authenticate"] == "Bearer"


@pytest.mark.parametrize(("method", "path"), PROTECTED)
def test_wrong_token_is_401(anon_client: Any, method: str, path: str) -> None:
    r = getattr(anon_client, method)(path, headers={"Authorization": "Bearer wrong"})
    assert r.status_code == 401 and r.json() == {"error": "authorization: wrong token"}


def test_a_token_in_the_query_string_is_refused(anon_client: Any, token: str) -> None:
    for name in ("token", "access_token"):
        r = anon_client.get(f"/scenes?{name}={token}")
        assert r.status_code == 401
        assert r.json()["error"].startswith(f"{name}: a token in the query string is refused")
    # even with the right header as well
    r = anon_client.get(f"/scenes?token={token}", headers={"Authorization": f"Bearer {token}"})
    assert r.status_code == 401


def test_a_refused_request_changes_nothing(anon_client: Any, app_client: Any,
                                           breakfast: dict[str, Any]) -> None:
    r = anon_client.post("/scenes", json={"world": breakfast, "id": "x"},
                         headers={"Authorization": "Bearer wrong"})
    assert r.status_code == 401
    assert anon_client.get("/scenes", headers=dict(app_client.headers)).json() == \
        {"scenes": []}


def test_health_and_dashboard_need_no_token(anon_client: Any) -> None:
    assert anon_client.get("/health").status_code == 200
    page = anon_client.get("/")
    assert page.status_code in (200, 404)  # 404 only while the dashboard is not installed
    assert anon_client.get("/openapi.json").status_code == 200


def test_no_cors(app_client: Any) -> None:
    origin = {"Origin": "http://evil.example"}
    r = app_client.get("/scenes", headers=origin)
    assert not [h for h in r.headers if h.lower().startswith("access-control-")]
    r = app_client.options("/scenes", headers={**origin,
                                               "Access-Control-Request-Method": "POST"})
    assert not [h for h in r.headers if h.lower().startswith("access-control-")]
    assert r.status_code >= 400


def test_over_limit_body_is_413(make_client: Any) -> None:
    client = make_client(body=1000)
    r = client.post("/scenes", content=b"{" + b" " * 2000 + b"}",
                    headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    assert r.json()["error"] == "body: more than 1000 bytes, the limit (--max-body)"

    def chunks() -> Any:  # no Content-Length: counted as it streams in
        for _ in range(10):
            yield b" " * 200
    r = client.post("/scenes", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and "--max-body" in r.json()["error"]


def test_over_limit_events_is_413(make_client: Any, breakfast: dict[str, Any]) -> None:
    client = make_client(events=5)
    client.post("/scenes", json={"world": breakfast, "sources": ["geometry"], "id": "s"})
    r = client.post("/scenes/s/events", json=[{"t": float(i)} for i in range(6)])
    assert r.status_code == 413 and r.json()["error"].startswith("events: more than 5")
    lines = b"".join(b'{"t": %d}\n' % i for i in range(6))
    r = client.post("/scenes/s/events", content=lines,
                    headers={"Content-Type": "application/x-ndjson"})
    assert r.status_code == 413
    assert client.get("/scenes/s").json()["t"] == 0.0
    assert client.post("/scenes/s/events", json=[{"t": float(i)} for i in range(5)]
                       ).status_code == 200


def test_over_limit_scenes_is_422(make_client: Any, breakfast: dict[str, Any]) -> None:
    client = make_client(scenes=2)
    for _ in range(2):
        assert client.post("/scenes", json={"world": breakfast, "sources": ["geometry"]}
                           ).status_code == 201
    r = client.post("/scenes", json={"world": breakfast, "sources": ["geometry"]})
    assert r.status_code == 422 and "--max-scenes" in r.json()["error"]
    assert len(client.get("/scenes").json()["scenes"]) == 2


def test_over_limit_entities_is_422(make_client: Any, breakfast: dict[str, Any]) -> None:
    client = make_client(entities=5)
    r = client.post("/scenes", json={"world": breakfast, "sources": ["geometry"]})
    assert r.status_code == 422
    assert r.json()["error"].startswith("world.entities:") and "--max-entities" in \
        r.json()["error"]
    small = make_client(entities=len(breakfast["entities"]) + len(breakfast.get("regions", []))
                        + 1)
    small.post("/scenes", json={"world": breakfast, "sources": ["geometry"], "id": "s"})
    plate = next(e for e in breakfast["entities"] if e["id"] == "plate_1")
    r = small.post("/scenes/s/events", json={"t": 1.0, "add": [{**plate, "id": "p2"},
                                                                 {**plate, "id": "p3"}]})
    assert r.status_code == 422 and "--max-entities" in r.json()["error"]


def test_a_mesh_path_escape_is_refused(make_client: Any, tmp_path: Path) -> None:
    secret = tmp_path / "secret.obj"
    secret.write_text("v 0 0 0\n")
    world = {"format": "kb-expect/world@1", "name": "escape", "entities": [
        {"id": "thing_1", "type": "Cup", "pose": {"position": [0, 0, 0.5]},
         "shape": {"mesh": {"file": str(secret)}}}]}
    client = make_client()
    for file in (str(secret), "../../../../../../../" + str(secret).lstrip("/")):
        world["entities"][0]["shape"]["mesh"]["file"] = file
        r = client.post("/scenes", json={"world": world, "sources": ["geometry"]})
        assert r.status_code == 422, r.text
        assert r.json()["error"].startswith("entities[0].shape.mesh"), r.json()
    assert client.get("/scenes").json() == {"scenes": []}


def _serve(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "kb_expect", "serve", *args],
                          capture_output=True, text=True, timeout=60, env=env)


def test_binding_beyond_loopback_needs_an_explicit_token(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "KB_EXPECT_TOKEN"}
    done = _serve(["--host", "0.0.0.0", "--state", str(tmp_path / "s")], env)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: --host: binding to 0.0.0.0 (not a loopback address) needs a token given "
        "explicitly: --token-file FILE or KB_EXPECT_TOKEN"]
    assert not (tmp_path / "s" / "journal.sqlite").exists()


def test_a_made_token_is_0600_and_the_command_says_where(tmp_path: Path) -> None:
    from tests.service.conftest import free_port

    env = {k: v for k, v in os.environ.items() if k != "KB_EXPECT_TOKEN"}
    state = tmp_path / "s"
    proc = subprocess.Popen([sys.executable, "-m", "kb_expect", "serve", "--port",
                             str(free_port()), "--state", str(state)],
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stderr.readline() if proc.stderr else ""
        assert f"token in {state / 'token'}" in line
        assert (state / "token").stat().st_mode & 0o777 == 0o600
    finally:
        proc.terminate()
        assert proc.wait(30) == 0
