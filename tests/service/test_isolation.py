"""Scenes are independent (issue 15, point 4): their own world, sources and history, and a
slow scene never delays another's requests (validation runs on each scene's own thread)."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
import yaml

from kb_expect.expectations.logical import LogicalExpectation
from kb_expect.plugins.registry import SourceRegistry
from kb_expect.plugins.source import KnowledgeSource, Reads
from kb_expect.runtime.session import world_file

SLOW = 1.5
"""Seconds the slow source's generate takes."""


class Slow(KnowledgeSource):
    """A source whose generate takes :data:`SLOW` seconds, run again at every new phase."""

    name = "slow"
    reads = Reads(context=frozenset({"phase"}))

    def generate(self, scene: Any) -> Iterator[LogicalExpectation]:
        time.sleep(SLOW)
        yield LogicalExpectation("slow:breakfast", "it is breakfast time",
                                 holds=lambda view, t: view.context.get("phase") == "breakfast")


@pytest.fixture(scope="module")
def breakfast() -> dict[str, Any]:
    return yaml.safe_load(world_file("breakfast").read_text(encoding="utf-8"))


@pytest.fixture
def client(make_client: Any) -> Any:
    registry = SourceRegistry()
    registry.register(Slow)
    return make_client(sources=registry)


def test_scenes_are_independent(client: Any, breakfast: dict[str, Any]) -> None:
    other = {**breakfast, "name": "other", "context": {"phase": "night"}}
    client.post("/scenes", json={"world": breakfast, "sources": ["geometry"], "id": "a"})
    client.post("/scenes", json={"world": other, "sources": ["geometry", "storage"],
                                 "id": "b"})
    client.post("/scenes/a/events", json={"t": 1.0, "pose": {
        "fork_1": {"position": [0.5, 0.3, 0.0]}}})
    a, b = client.get("/scenes/a").json(), client.get("/scenes/b").json()
    assert (a["t"], b["t"]) == (1.0, 0.0)
    assert a["sources"] == ["geometry"] and b["sources"] == ["geometry", "storage"]
    assert client.get("/scenes/a/check").json()["violations"]
    assert client.get("/scenes/b/check").json()["world"] == "other"
    assert len(client.get("/scenes/a/history").json()) == 2
    assert len(client.get("/scenes/b/history").json()) == 1
    client.delete("/scenes/a")
    assert client.get("/scenes/b").json()["t"] == 0.0


def test_a_slow_scene_does_not_delay_another(client: Any, breakfast: dict[str, Any]) -> None:
    assert client.post("/scenes", json={"world": breakfast, "sources": ["slow"], "id": "slow"}
                       ).status_code == 201
    client.post("/scenes", json={"world": breakfast, "sources": ["geometry"], "id": "fast"})
    slow_done: list[float] = []

    def busy() -> None:  # each new phase regenerates: SLOW seconds on the slow scene
        start = time.monotonic()
        for i, phase in enumerate(("lunch", "dinner")):
            r = client.post("/scenes/slow/events",
                            json={"t": float(i + 1), "context": {"phase": phase}})
            assert r.status_code == 200
        # a batch is answered once journaled; a read waits for its validation
        assert client.get("/scenes/slow/check").status_code == 200
        slow_done.append(time.monotonic() - start)

    worker = threading.Thread(target=busy)
    worker.start()
    time.sleep(0.2)  # the slow scene is validating now
    latencies = []
    for i in range(20):
        start = time.monotonic()
        r = client.post("/scenes/fast/events", json={"t": 1.0 + i * 0.1, "pose": {
            "fork_1": {"position": [0.5, 0.3, 0.8]}}})
        assert r.status_code == 200
        assert client.get("/scenes/fast/check").status_code == 200
        latencies.append(time.monotonic() - start)
    fast_total = sum(latencies)
    worker.join()
    assert slow_done and slow_done[0] >= 2 * SLOW  # it was slow all along
    assert fast_total < SLOW, f"the fast scene took {fast_total:.2f} s for 20 requests"
    assert max(latencies) < 0.5, latencies


class Gated(KnowledgeSource):
    """A source whose generate, at the phase ``lunch``, waits until the test opens the
    gate: the scene's thread is busy with that batch until then."""

    name = "gated"
    reads = Reads(context=frozenset({"phase"}))
    entered = threading.Event()
    gate = threading.Event()

    def generate(self, scene: Any) -> Iterator[LogicalExpectation]:
        if scene.context.get("phase") == "lunch":
            Gated.entered.set()
            Gated.gate.wait(20)
        yield LogicalExpectation("gated:breakfast", "it is breakfast time",
                                 holds=lambda view, t: view.context.get("phase") == "breakfast")


def test_a_batch_is_answered_once_journaled_and_reads_after_it_see_it(
        make_client: Any, breakfast: dict[str, Any]) -> None:
    registry = SourceRegistry()
    registry.register(Gated)
    client = make_client(sources=registry)
    assert client.post("/scenes", json={"world": breakfast, "sources": ["gated"],
                                        "id": "g"}).status_code == 201
    Gated.entered.clear()
    Gated.gate.clear()
    safety = threading.Timer(20, Gated.gate.set)  # never a deadlock, whatever happens
    safety.start()
    try:
        r = client.post("/scenes/g/events", json={"t": 1.0, "context": {"phase": "lunch"}})
        # answered while the batch is still being applied: its generate waits on the gate
        assert r.status_code == 200 and r.json() == {"accepted": 1, "t": 1.0}
        assert Gated.entered.wait(10) and not Gated.gate.is_set()
        reads: dict[str, Any] = {}

        def read() -> None:
            reads["check"] = client.get("/scenes/g/check").json()
            reads["scene"] = client.get("/scenes/g").json()
            reads["history"] = client.get("/scenes/g/history").json()

        reader = threading.Thread(target=read)
        reader.start()
        reader.join(0.5)
        assert reader.is_alive()  # the read waits for the batch answered before it
        Gated.gate.set()
        reader.join(20)
        assert not reader.is_alive()
    finally:
        safety.cancel()
        Gated.gate.set()
    assert reads["check"]["time"] == 1.0 and reads["check"]["normality"] == 0.0
    assert [v["id"] for v in reads["check"]["violations"]] == ["gated:breakfast"]
    assert reads["scene"]["t"] == 1.0 and reads["scene"]["seq"] == 2
    assert [line["t"] for line in reads["history"]] == [0.0, 1.0]
