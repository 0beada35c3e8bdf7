"""The client over real HTTP without the service: a small standard-library server that speaks
the parts of SPEC §6 these tests need and behaves badly on purpose (drops the stream midway,
resends what was seen, refuses one batch), so the client's batching, errors and reconnects
are tested on real sockets. The client against the real service is tests/service/test_client.py.
"""

from __future__ import annotations

import json
import socket
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import pytest

from kb_expect.client import Client
from kb_expect.errors import InputError, ServiceError

TOKEN = "s3cret"
SNAPSHOTS = 7
"""How many snapshots the stand-in stream has; it drops the connection after every 3 new
ones."""


class StandIn(BaseHTTPRequestHandler):
    """Answers as the service would, and remembers what it was sent."""

    server: Server
    protocol_version = "HTTP/1.1"

    def log_message(self, *args: object) -> None:  # quiet
        pass

    def reply(self, status: int, body: Any, kind: str = "application/json") -> None:
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def authorised(self) -> bool:
        self.server.seen_auth.append(self.headers.get("Authorization"))
        if self.headers.get("Authorization") == f"Bearer {TOKEN}":
            return True
        self.reply(401, {"error": "Authorization: a bearer token is required"})
        return False

    def do_GET(self) -> None:  # noqa: N802 (the standard library's name)
        if self.path == "/health":
            return self.reply(200, {"status": "ok", "version": "0.1.0"})
        if not self.authorised():
            return None
        if self.path == "/scenes/kitchen/stream":
            return self.stream()
        if self.path.startswith("/scenes/kitchen/history"):
            lines = b'{"t": 0.0, "normality": 1.0}\n{"t": 1.0, "normality": 0.5}\n'
            return self.reply(200, lines, "application/x-ndjson")
        if self.path == "/broken":
            return self.reply(500, b"Internal Server Error", "text/plain")
        return self.reply(404, {"error": f"id: no scene {self.path.split('/')[2]!r}"})

    def do_POST(self) -> None:  # noqa: N802
        if not self.authorised():
            return None
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        if self.path == "/scenes":
            self.server.posted_worlds.append(body)
            return self.reply(201, {"id": body.get("id", "scene-1")})
        for i, event in enumerate(body):
            if "bad" in event:
                return self.reply(422, {"error": f"[{i}].bad: not a field of an event"})
        self.server.batches.append(body)
        return self.reply(200, {"accepted": len(body), "t": body[-1]["t"]})

    def stream(self) -> None:
        """Snapshots after Last-Event-ID, three at a time, with the two before it sent again
        first (as a careless server might), then the connection is cut mid-stream."""
        last = int(self.headers.get("Last-Event-ID", "0"))
        self.server.resumed_from.append(self.headers.get("Last-Event-ID"))
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Transfer-Encoding", "chunked")
        self.end_headers()
        end = min(last + 3, SNAPSHOTS)
        for seq in range(max(1, last - 1), end + 1):
            text = (f"event: snapshot\r\nid: {seq}\r\n"
                    f'data: {{"t": {seq / 2}, "normality": 1.0, "violations": []}}\r\n\r\n')
            if seq == 2:
                text += f'event: alert\r\nid: {seq}\r\ndata: {{"t": {seq / 2}}}\r\n\r\n'
            data = (": keep-alive\r\n\r\n" + text).encode()
            self.wfile.write(f"{len(data):x}\r\n".encode() + data + b"\r\n")
            self.wfile.flush()
        if end == SNAPSHOTS:  # nothing more to send: wait for the client to leave
            self.server.done.wait(5)
        self.close_connection = True
        self.connection.shutdown(socket.SHUT_RDWR)  # a dropped connection, mid-stream


class Server(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self) -> None:
        super().__init__(("127.0.0.1", 0), StandIn)
        self.seen_auth: list[str | None] = []
        self.posted_worlds: list[dict[str, Any]] = []
        self.batches: list[list[dict[str, Any]]] = []
        self.resumed_from: list[str | None] = []
        self.done = threading.Event()


@pytest.fixture
def server() -> Iterator[Server]:
    running = Server()
    thread = threading.Thread(target=running.serve_forever, daemon=True)
    thread.start()
    yield running
    running.done.set()
    running.shutdown()
    running.server_close()


def url(server: Server) -> str:
    return f"http://127.0.0.1:{server.server_address[1]}"


def test_the_token_is_sent_as_a_bearer_and_read_from_the_environment(
        server: Server, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("KB_EXPECT_TOKEN", TOKEN)
    with Client(url(server)) as kb:
        assert kb.token == TOKEN
        assert kb.health() == {"status": "ok", "version": "0.1.0"}
        assert kb.create_scene({"name": "w", "entities": []}, id="kitchen") == "kitchen"
    assert server.seen_auth == [f"Bearer {TOKEN}"]  # /health asks for none, but it is sent
    assert TOKEN not in repr(Client(url(server)))
    monkeypatch.delenv("KB_EXPECT_TOKEN")
    assert Client(url(server)).token is None


def test_a_refusal_is_a_service_error_with_status_and_the_service_text(server: Server) -> None:
    with Client(url(server), token="wrong") as kb:
        with pytest.raises(ServiceError) as info:
            kb.check("kitchen")
        assert info.value.status == 401
        assert info.value.error == "Authorization: a bearer token is required"
        assert "GET /scenes/kitchen/check: 401" in str(info.value)
    with Client(url(server), token=TOKEN) as kb:
        with pytest.raises(ServiceError) as info:
            kb.scene("nosuch")
        assert (info.value.status, info.value.error) == (404, "id: no scene 'nosuch'")
        with pytest.raises(ServiceError) as info:
            kb._json("GET", "/broken")
        assert (info.value.status, info.value.error) == (500, "Internal Server Error")
        with pytest.raises(InputError, match="id: a scene id is a non-empty string"):
            kb.check("")


def test_no_service_there_is_a_service_error_without_status() -> None:
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    with Client(f"http://127.0.0.1:{port}", token=TOKEN, timeout=2) as kb:
        with pytest.raises(ServiceError, match="no answer from the service") as info:
            kb.health()
    assert info.value.status is None
    assert f"127.0.0.1:{port}/health" in str(info.value)


def test_bad_arguments_name_their_field() -> None:
    with pytest.raises(InputError, match="url: the service's address is http://host:port"):
        Client("127.0.0.1:8765")
    with pytest.raises(InputError, match="timeout: seconds to wait"):
        Client(timeout=0)


def test_events_go_in_batches_and_the_refused_index_counts_from_the_first(
        server: Server) -> None:
    events = [{"t": float(i)} for i in range(10)]
    with Client(url(server), token=TOKEN) as kb:
        assert kb.post_events("kitchen", events, batch=4) == {"accepted": 10, "t": 9.0}
        assert [len(b) for b in server.batches] == [4, 4, 2]
        assert [e for b in server.batches for e in b] == events
        assert kb.post_events("kitchen", [], batch=4) == {"accepted": 0, "t": None}
        server.batches.clear()
        events[6] = {"t": 6.0, "bad": True}
        with pytest.raises(ServiceError) as info:
            kb.post_events("kitchen", events, batch=4)
    error = info.value
    assert error.status == 422
    assert error.error == "[6].bad: not a field of an event"  # [2] within its batch
    assert (error.index, error.accepted) == (6, 4)  # type: ignore[attr-defined]
    assert "the 4 events before this batch were accepted" in str(error)
    assert server.batches == [events[:4]]  # the third batch was never sent


def test_history_reads_json_lines(server: Server) -> None:
    with Client(url(server), token=TOKEN) as kb:
        assert kb.history("kitchen", since=0.0) == [{"t": 0.0, "normality": 1.0},
                                                    {"t": 1.0, "normality": 0.5}]


def test_the_stream_reconnects_after_each_drop_and_misses_and_repeats_nothing(
        server: Server) -> None:
    with Client(url(server), token=TOKEN, timeout=5) as kb:
        got = list(kb.stream("kitchen", max_events=SNAPSHOTS, timeout=20))
    assert [s["seq"] for s in got] == list(range(1, SNAPSHOTS + 1))
    assert got[3] == {"t": 2.0, "normality": 1.0, "violations": [], "seq": 4}
    # it connected fresh, then resumed after the last snapshot it had, every time
    assert server.resumed_from == [None, "3", "6"]


def test_the_stream_resumes_from_a_given_id_with_alerts_when_asked(server: Server) -> None:
    with Client(url(server), token=TOKEN, timeout=5) as kb:
        got = list(kb.stream("kitchen", last_event_id=1, max_events=3, alerts=True,
                             timeout=20))
    assert server.resumed_from[0] == "1"
    assert got == [
        {"t": 1.0, "normality": 1.0, "violations": [], "seq": 2},
        {"event": "alert", "t": 1.0},
        {"t": 1.5, "normality": 1.0, "violations": [], "seq": 3},
    ]


def test_the_stream_stops_at_its_timeout(server: Server) -> None:
    import time

    with Client(url(server), token=TOKEN, timeout=5) as kb:
        start = time.monotonic()
        got = list(kb.stream("kitchen", last_event_id=SNAPSHOTS, timeout=1.0))
    assert got == []  # the ones it sends again, 6 and 7, it had already
    assert time.monotonic() - start < 3


def test_a_refused_stream_raises_at_once(server: Server) -> None:
    with Client(url(server), token="wrong", timeout=5) as kb:
        with pytest.raises(ServiceError) as info:
            next(kb.stream("kitchen", timeout=5))
    assert info.value.status == 401
