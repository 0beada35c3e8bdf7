"""The live stream (issue 15, point 5): Server-Sent Events on a real server, a snapshot after
each validation and its alerts, ``Last-Event-ID`` resuming without a gap or a repeat."""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import yaml

from kb_expect.runtime.session import world_file


@pytest.fixture(scope="module")
def breakfast() -> dict[str, Any]:
    return yaml.safe_load(world_file("breakfast").read_text(encoding="utf-8"))


def read_events(lines: Iterator[str], count: int) -> list[dict[str, Any]]:
    """The next ``count`` events of a stream: ``{"id", "event", "data"}`` each."""
    out: list[dict[str, Any]] = []
    current: dict[str, Any] = {}
    for line in lines:
        if line == "":
            if "event" in current:
                out.append(current)
                if len(out) == count:
                    return out
            current = {}
        elif line.startswith(":"):
            continue
        else:
            key, _, value = line.partition(": ")
            current[key] = json.loads(value) if key == "data" else value
    return out


def post(client: httpx.Client, scene: str, t: float, z: float) -> None:
    r = client.post(f"/scenes/{scene}/events",
                    json={"t": t, "pose": {"fork_1": {"position": [0.5, 0.3, z]}}})
    assert r.status_code == 200, r.text


def test_snapshots_stream_and_resume(server: Any, auth: dict[str, str],
                                     breakfast: dict[str, Any]) -> None:
    with httpx.Client(base_url=server.url, headers=auth, timeout=30) as client:
        client.post("/scenes", json={"world": breakfast, "sources": ["geometry"], "id": "live"})
        got: list[dict[str, Any]] = []
        ready = threading.Event()

        def listen() -> None:
            with client.stream("GET", "/scenes/live/stream") as r:
                assert r.status_code == 200
                assert r.headers["content-type"].startswith("text/event-stream")
                ready.set()
                got.extend(read_events(r.iter_lines(), 3))

        listener = threading.Thread(target=listen)
        listener.start()
        assert ready.wait(10)
        for i in range(3):
            post(client, "live", 1.0 + i, 0.8 if i % 2 else 0.0)
        listener.join(30)
        assert [e["event"] for e in got] == ["snapshot"] * 3
        assert [int(e["id"]) for e in got] == [2, 3, 4]
        assert [e["data"]["seq"] for e in got] == [2, 3, 4]
        history = client.get("/scenes/live/history").json()
        assert [e["data"] for e in got] == history[1:]

        # missed while away: 5 and 6, then live 7; resume after 4 gets 5, 6, 7 in order
        post(client, "live", 4.0, 0.0)
        post(client, "live", 5.0, 0.8)
        resumed: list[dict[str, Any]] = []
        with client.stream("GET", "/scenes/live/stream", headers={"Last-Event-ID": "4"}) as r:
            lines = r.iter_lines()
            resumed.extend(read_events(lines, 2))
            post(client, "live", 6.0, 0.0)
            resumed.extend(read_events(lines, 1))
        assert [int(e["id"]) for e in resumed] == [5, 6, 7]
        assert [e["data"] for e in resumed] == client.get("/scenes/live/history").json()[4:7]


def test_stream_needs_the_token(base_url: str) -> None:
    r = httpx.get(f"{base_url}/scenes/live/stream", timeout=10)
    assert r.status_code == 401


def test_a_subscriber_that_falls_behind_is_dropped_and_resumes() -> None:
    import asyncio

    from kb_expect.service.stream import StreamQueue, event_stream

    async def run() -> tuple[list[str], list[str]]:
        queue = StreamQueue(asyncio.get_running_loop(), size=2)
        ended: list[bool] = []
        lines = [{"seq": s, "t": float(s), "normality": 1.0, "violations": []}
                 for s in range(1, 6)]
        for line in lines:  # a reader that has not read anything yet
            queue.offer(line["seq"], line)
        await asyncio.sleep(0.05)
        assert queue.dropped

        async def missed(after: int) -> list[tuple[int, dict[str, Any]]]:
            return [(line["seq"], line) for line in lines if line["seq"] > after]

        first = [text async for text in event_stream(queue, 0, missed, 1.0,
                                                     lambda: ended.append(True))]
        again = StreamQueue(asyncio.get_running_loop(), size=2)
        stream = event_stream(again, 1, missed, 1.0, lambda: None)
        resumed = [await stream.__anext__() for _ in range(5)]
        await stream.aclose()
        assert ended == [True]
        return first, resumed

    first, resumed = asyncio.run(run())
    # its queue held 2: the oldest made room for the end, so it got 2 and then its end
    assert [t for t in first if t.startswith("id:")] == ["id: 2\nevent: snapshot\ndata: "
                                                         '{"seq":2,"t":2.0,"normality":1.0,'
                                                         '"violations":[]}\n\n']
    assert [t.split("\n")[0] for t in resumed[1:]] == ["id: 2", "id: 3", "id: 4", "id: 5"]
