"""kb_expect.client.Client against the real service: a ``kb-expect serve`` subprocess (the
``server`` fixture of conftest.py, and servers of their own for a kill and restart).

The whole flow of the README: the breakfast scene from the bundled file, the bump stream
posted in batches, check, expectations, history, a stream that sees the snapshots of events
posted meanwhile, and the same numbers as a local :class:`~kb_expect.runtime.session.Session`
fed the same batches. Then resuming: with ``Last-Event-ID`` given, and across a SIGKILL and
restart of the server under an open stream, no snapshot is lost or repeated. Then errors: a
wrong token, an unknown scene, a bad event in a later batch (its index counted from the
first event), no service at all.
"""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")

from kb_expect.client import Client, batches, read_events, read_world  # noqa: E402
from kb_expect.errors import ServiceError  # noqa: E402
from kb_expect.io.bundled import bundled_file  # noqa: E402

from .conftest import TOKEN, ServerProcess, free_port, start_server  # noqa: E402

WORLD = bundled_file("breakfast.yaml")
BUMP = bundled_file("breakfast_bump.jsonl")
BATCH = 3  # the bump stream's 9 events in 3 batches: 3 validations after the first


class Listener:
    """A stream read on a thread of its own, so the test can post meanwhile."""

    def __init__(self, kb: Client, scene: str, **kwargs: Any) -> None:
        self.got: list[dict[str, Any]] = []
        self.error: BaseException | None = None

        def run() -> None:
            try:
                for snapshot in kb.stream(scene, **kwargs):
                    self.got.append(snapshot)
            except BaseException as exc:  # handed to the test thread, which raises it
                self.error = exc

        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()

    def join(self, timeout: float) -> list[dict[str, Any]]:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), f"the stream did not end; it had {self.got}"
        if self.error is not None:
            raise self.error
        return self.got


def wait_for_subscriber(seconds: float = 1.0) -> None:
    """Give a just-started stream time to subscribe (a new subscriber gets only what is
    validated after it connects)."""
    time.sleep(seconds)


def local_lines(sources: list[str]) -> list[dict[str, Any]]:
    """The replay lines a local Session gives for the service's rule: one validation when
    the scene is made, then one after each batch."""
    from kb_expect.runtime.session import Session

    session = Session(read_world(WORLD), sources)
    try:
        lines = [session.validate().to_line()]
        for batch in batches(read_events(BUMP), BATCH):
            session.feed_many(batch)
            lines.append(session.validate().to_line())
        return lines
    finally:
        session.close()


def test_the_whole_flow_from_the_bundled_files(server: ServerProcess) -> None:
    with Client(server.url, token=TOKEN) as kb:
        assert kb.health()["status"] == "ok"
        names = [s["name"] for s in kb.sources()["sources"]]
        assert {"geometry", "naive_physics"} <= set(names)
        scene = kb.create_scene(WORLD, id="breakfast-flow")
        assert scene == "breakfast-flow"
        listed = {s["id"]: s for s in kb.scenes()}
        assert listed[scene]["world"] == "breakfast" and listed[scene]["seq"] == 1
        described = kb.scene(scene)
        assert described["world"] == read_world(WORLD)  # the world as posted, as JSON
        sources = described["sources"]
        assert {"geometry", "naive_physics"} <= set(sources)

        listener = Listener(Client(server.url, token=TOKEN), scene, max_events=3, timeout=60)
        wait_for_subscriber()
        answer = kb.post_events(scene, BUMP, batch=BATCH)
        assert answer == {"accepted": 9, "t": 6.0}
        streamed = listener.join(60)

        # the stream saw the three validations of the events posted meanwhile, in order
        assert [s["seq"] for s in streamed] == [2, 3, 4]
        history = kb.history(scene)
        assert [h["seq"] for h in history] == [1, 2, 3, 4]
        assert streamed == history[1:]
        assert [h["t"] for h in history] == [0.0, 2.0, 3.5, 6.0]
        assert [h["seq"] for h in kb.history(scene, since=3.0)] == [3, 4]

        # the same numbers as a local session fed the same batches
        expected = local_lines(sources)
        assert [{k: v for k, v in h.items() if k != "seq"} for h in history] == expected
        # the bump: the table turned and things fell, so the breakfast is less normal
        assert history[-1]["normality"] < history[0]["normality"]
        assert history[-1]["violations"]

        check = kb.check(scene)
        assert (check["world"], check["time"]) == ("breakfast", 6.0)
        assert check["normality"] == history[-1]["normality"]
        assert [v["id"] for v in check["violations"]] == history[-1]["violations"]
        assert check["tree"]["kind"] == "category" and check["tree"]["sources"]
        assert kb.scene(scene)["normality"] == history[-1]["normality"]

        listed_expectations = kb.expectations(scene)
        assert listed_expectations["world"] == "breakfast"
        ids = {e["id"] for e in listed_expectations["expectations"]}
        assert {v["id"] for v in check["violations"]} <= ids
        assert all(e["id"].startswith(e["source"] + ":")
                   for e in listed_expectations["expectations"])

        kb.delete_scene(scene)
        assert scene not in {s["id"] for s in kb.scenes()}
        with pytest.raises(ServiceError) as info:
            kb.check(scene)
        assert info.value.status == 404


def test_a_stream_resumed_with_last_event_id_misses_nothing(server: ServerProcess) -> None:
    with Client(server.url, token=TOKEN) as kb:
        scene = kb.create_scene(WORLD, sources=["geometry"], id="resume")
        events = list(read_events(BUMP))
        kb.post_events(scene, events[:3], batch=1)  # snapshots 2, 3, 4
        first = list(kb.stream(scene, last_event_id=1, max_events=2, timeout=30))
        assert [s["seq"] for s in first] == [2, 3]
        # away for a while: more is validated meanwhile
        kb.post_events(scene, events[3:6], batch=1)  # snapshots 5, 6, 7
        listener = Listener(Client(server.url, token=TOKEN), scene,
                            last_event_id=first[-1]["seq"], max_events=6, timeout=60)
        wait_for_subscriber()
        kb.post_events(scene, events[6:], batch=1)  # snapshots 8, 9, 10, live
        resumed = listener.join(60)
        assert [s["seq"] for s in resumed] == [4, 5, 6, 7, 8, 9]  # max_events: 6
        assert first + resumed == kb.history(scene)[1:9]
        kb.delete_scene(scene)


def test_the_stream_reconnects_across_a_kill_and_restart(tmp_path: Path) -> None:
    """An open stream whose server is killed (SIGKILL) and restarted on the same port and
    state: the client reconnects with Last-Event-ID by itself, and the snapshots it yields
    are every one the restarted server holds, each once, in order."""
    state, port = tmp_path / "state", free_port()
    first = start_server(state, port=port)
    restarted: ServerProcess | None = None
    try:
        kb = Client(first.url, token=TOKEN)
        scene = kb.create_scene(WORLD, sources=["geometry"], id="kill")
        events = list(read_events(BUMP))
        listener = Listener(Client(first.url, token=TOKEN, timeout=5), scene,
                            max_events=8, timeout=120, reconnect=40)
        wait_for_subscriber()
        kb.post_events(scene, events[:4], batch=1)  # snapshots 2..5, acknowledged
        deadline = time.monotonic() + 30
        while len(listener.got) < 4 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert [s["seq"] for s in listener.got] == [2, 3, 4, 5]
        first.stop(signal.SIGKILL)
        restarted = start_server(state, port=port)
        kb.post_events(scene, events[4:8], batch=1)  # snapshots 6..9, after the restart
        got = listener.join(120)
        assert [s["seq"] for s in got] == [2, 3, 4, 5, 6, 7, 8, 9]
        assert got == kb.history(scene)[1:]
        kb.close()
    finally:
        for proc in (first, restarted):
            if proc is not None:
                proc.stop(signal.SIGKILL if proc is first else signal.SIGTERM)
                proc.process.communicate()


def test_a_wrong_token_is_refused_and_changes_nothing(server: ServerProcess) -> None:
    with Client(server.url, token="not-the-token") as wrong:
        assert wrong.health()["status"] == "ok"  # the one route without a token
        for call in (wrong.scenes, lambda: wrong.create_scene(WORLD, id="intruder"),
                     lambda: list(wrong.stream("intruder", timeout=5))):
            with pytest.raises(ServiceError) as info:
                call()
            assert info.value.status == 401
            assert "token" in info.value.error
    with Client(server.url, token=None) as anonymous:
        if anonymous.token is None:  # KB_EXPECT_TOKEN may be set where the tests run
            with pytest.raises(ServiceError) as info:
                anonymous.scenes()
            assert info.value.status == 401
    with Client(server.url, token=TOKEN) as kb:
        assert "intruder" not in {s["id"] for s in kb.scenes()}


def test_unknown_scenes_and_bad_events_name_what_is_wrong(server: ServerProcess) -> None:
    with Client(server.url, token=TOKEN) as kb:
        for call in (lambda: kb.check("nosuch"), lambda: kb.history("nosuch"),
                     lambda: kb.post_events("nosuch", [{"t": 0.0}]),
                     lambda: next(kb.stream("nosuch", timeout=5))):
            with pytest.raises(ServiceError) as info:
                call()
            assert info.value.status == 404
            assert "nosuch" in info.value.error

        scene = kb.create_scene(WORLD, sources=["geometry"], id="bad-events")
        events = list(read_events(BUMP))
        events[7] = {"t": 5.5, "pose": {"cup_9": {"position": [0.0, 0.0, 0.8]}}}
        with pytest.raises(ServiceError) as info:
            kb.post_events(scene, events, batch=3)
        error = info.value
        assert error.status == 422
        assert error.error.startswith("events[7].pose.cup_9: ")  # [1] within its batch
        assert "cup_9" in error.error
        assert (error.index, error.accepted) == (7, 6)  # type: ignore[attr-defined]
        # the two batches before it stay; nothing of the refused batch is applied
        assert kb.scene(scene)["t"] == 3.5  # events[5], the last of the second batch
        assert [h["seq"] for h in kb.history(scene)] == [1, 2, 3]

        with pytest.raises(ServiceError) as info:
            kb.create_scene(WORLD, id="bad-events")  # the id is taken
        assert info.value.status in (409, 422) and "bad-events" in info.value.error
        kb.delete_scene(scene)


def test_no_service_at_the_address_is_a_clear_error() -> None:
    port = free_port()
    with Client(f"http://127.0.0.1:{port}", token=TOKEN, timeout=2) as kb:
        with pytest.raises(ServiceError, match="no answer from the service") as info:
            kb.scenes()
    assert info.value.status is None
    assert "kb-expect serve" in str(info.value)


def _body(id: str, position: list[float], shape: dict[str, Any]) -> dict[str, Any]:
    return {"id": id, "type": "Box", "pose": {"position": position}, "shape": shape,
            "mass": 0.2, "friction": 0.5}


CUP = {"cylinder": {"radius": 0.04, "height": 0.10}}
BALL = {"sphere": {"radius": 0.05}}


def test_projection_jobs_run_report_and_cancel(server: ServerProcess) -> None:
    pytest.importorskip("pybullet")
    pytest.importorskip("trimesh")
    resting = {"format": "kb-expect/world@1", "name": "resting",
               "entities": [_body("cup_1", [0.0, 0.0, 0.05], CUP)]}
    floating = {"format": "kb-expect/world@1", "name": "floating",
                "entities": [_body("cup_1", [0.0, 0.0, 0.6], CUP)]}
    with Client(server.url, token=TOKEN) as kb:
        job = kb.project([resting, floating], horizon=1.0, samples=4, seed=3)
        status = kb.wait(job, poll=0.1, timeout=240)
        assert (status["state"], status["done"], status["total"]) == ("done", 2, 2)
        results = {r["world"]: r for r in status["results"]}
        assert set(results) == {"resting", "floating"}
        assert all((r["horizon"], r["samples"], r["seed"]) == (1.0, 4, 3)
                   for r in results.values())
        assert results["floating"]["objects"]["cup_1"]["p_moved"] == 1.0  # it falls
        assert results["resting"]["objects"]["cup_1"]["p_moved"] == 0.0
        assert kb.cancel(job) is False  # finished already

        # a ball balanced on a ball rolls on for the whole horizon: long enough to cancel
        balls = {"format": "kb-expect/world@1", "name": "balls",
                 "entities": [_body("ball_0", [0.0, 0.0, 0.05], BALL),
                              _body("ball_1", [0.001, 0.0, 0.15], BALL)]}
        long = kb.project(balls, horizon=60.0, samples=64, seed=0)
        assert kb.job(long)["state"] in ("queued", "running")
        assert kb.cancel(long) is True
        assert kb.wait(long, poll=0.1, timeout=60)["state"] == "cancelled"

        with pytest.raises(ServiceError) as info:
            kb.project([resting], samples=0)
        assert info.value.status == 422 and info.value.error.startswith("samples")
        with pytest.raises(ServiceError) as info:
            kb.job("nosuch")
        assert info.value.status == 404
