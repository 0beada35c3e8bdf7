"""SIGKILL of a real ``kb-expect serve`` under load, and a restart with the same ``--state``.

SPEC §6: what was acknowledged survives a kill of the process; after a restart with the same
``--state``, every scene and every acknowledged event is there, and the next validation gives
what it would have given without the restart. This test runs the real command in a
subprocess, posts from two threads at once (one scene each) in batches, records every batch
the server acknowledged (a 200 ``{"accepted": N, "t": last}``), kills the server with SIGKILL
while they post, starts it again on the same state, and compares with a fresh
:class:`kb_expect.Session` fed the same batches, computed here.

A batch that was sent but not answered when the server died may be there or not, but whole
or not at all: the test tells which from the scene's history and time, and then expects it
in full.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

httpx = pytest.importorskip("httpx")
pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")

from kb_expect.client import Client  # noqa: E402
from kb_expect.io.bundled import bundled_file  # noqa: E402
from kb_expect.runtime.session import Session  # noqa: E402
from kb_expect.service.journal import Journal  # noqa: E402
from kb_expect.tree.display import check_report  # noqa: E402

SOURCES = ["geometry", "naive_physics"]
TOKEN = "durability-test-token-0123456789abcdef"
BATCH = 5
"""Events per request."""
ACKED_BEFORE_KILL = 12
"""The kill comes once each poster has this many acknowledged batches."""
STARTUP = 90.0
"""Seconds a server may take to answer ``/health`` (it rebuilds the scenes first)."""


def breakfast() -> dict[str, Any]:
    world: dict[str, Any] = yaml.safe_load(bundled_file("breakfast.yaml").read_text())
    return world


def events(scene: int, start: int, count: int) -> list[dict[str, Any]]:
    """Events ``start`` to ``start + count`` of a scene's stream: the robot walks, the plate
    shifts, and every 20 events the jam falls off the table or is put back on it (which
    violates expectations, and clears them again), so the validations differ from batch
    to batch. Each event has its own time, so the scene's time says which was the last."""
    out: list[dict[str, Any]] = []
    for i in range(start, start + count):
        t = round(0.05 * (i + 1), 6)
        kind = i % 3
        if kind == 0:
            out.append({"t": t, "agents": {"robot": {
                "position": [round(2.2 - 0.01 * (i % 60), 6), 1.0 + 0.1 * scene, 0.0]}}})
        elif kind == 1:
            out.append({"t": t, "pose": {"plate_1": {
                "position": [round(1.0 + 0.002 * (i % 7), 6), 0.8, 0.76]}},
                "seen": ["plate_1"]})
        else:
            fallen = (i // 20) % 2 == 1
            position = [0.9, 1.3, 0.04] if fallen else [0.9, 1.15, 0.805]
            orientation = [0.7071, 0, 0, 0.7071] if fallen else [0, 0, 0, 1]
            out.append({"t": t, "pose": {"jam_1": {"position": position,
                                                   "orientation": orientation}},
                        "seen": ["jam_1", "table_1"]})
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    """One ``kb-expect serve`` process on a state folder."""

    def __init__(self, state: Path, log: Path) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {**os.environ, "KB_EXPECT_TOKEN": TOKEN, "PYTHONUNBUFFERED": "1"}
        self.log = log
        self._log_file = log.open("ab")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "kb_expect", "serve", "--state", str(state),
             "--port", str(self.port)],
            env=env, stdout=self._log_file, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + STARTUP
        while True:
            if self.proc.poll() is not None:
                raise AssertionError(f"the server exited with {self.proc.returncode}:\n"
                                     f"{log.read_text(errors='replace')[-4000:]}")
            try:
                if httpx.get(f"{self.url}/health", timeout=2).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline:
                self.kill()
                raise AssertionError(f"no /health within {STARTUP} s:\n"
                                     f"{log.read_text(errors='replace')[-4000:]}")
            time.sleep(0.1)

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(30)
        self._log_file.close()

    def stop(self) -> None:
        """End it the polite way (SIGTERM), or kill it if it will not go."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(30)
        self._log_file.close()


@pytest.fixture
def state(tmp_path: Path) -> Iterator[Path]:
    folder = tmp_path / "state"
    folder.mkdir()
    yield folder


class Poster(threading.Thread):
    """Posts a scene's batches one after another until the server stops answering; keeps
    the acknowledged batches (with their answers) and the one in flight when it died."""

    def __init__(self, url: str, scene_id: str, number: int) -> None:
        super().__init__(daemon=True)
        self.url, self.scene_id, self.number = url, scene_id, number
        self.acked: list[list[dict[str, Any]]] = []
        self.answers: list[dict[str, Any]] = []
        self.in_flight: list[dict[str, Any]] | None = None
        self.failure: str | None = None
        self.enough = threading.Event()

    def run(self) -> None:
        headers = {"Authorization": f"Bearer {TOKEN}"}
        with httpx.Client(base_url=self.url, headers=headers, timeout=60) as http:
            while True:
                batch = events(self.number, len(self.acked) * BATCH, BATCH)
                self.in_flight = batch
                try:
                    r = http.post(f"/scenes/{self.scene_id}/events", json=batch)
                except httpx.TransportError:
                    return  # the server is gone: this batch was not acknowledged
                if r.status_code != 200:
                    self.failure = f"{r.status_code} {r.text}"
                    return
                self.answers.append(r.json())
                self.acked.append(batch)
                self.in_flight = None
                if len(self.acked) >= ACKED_BEFORE_KILL:
                    self.enough.set()


def expected_run(batches: list[list[dict[str, Any]]]) -> tuple[list[dict[str, Any]],
                                                                 dict[str, Any], Session]:
    """What a fresh session gives for these batches, validated as the service validates
    (once at the start, then after each batch): the snapshot lines with their ``seq`` (from
    1), the check of the last validation (as ``GET /check`` reports it: no new validation),
    and the open session (to go on with)."""
    session = Session(breakfast(), SOURCES)
    snap = session.validate()
    lines = [{"seq": 1, **snap.to_line()}]
    for seq, batch in enumerate(batches, 2):
        session.feed_many(batch)
        snap = session.validate()
        lines.append({"seq": seq, **snap.to_line()})
    return lines, check_report(session.name, snap.t, snap.tree), session


def test_sigkill_under_load_loses_no_acknowledged_event(state: Path, tmp_path: Path) -> None:
    log = tmp_path / "server.log"
    server = Server(state, log)
    try:
        with Client(server.url, TOKEN) as kb:
            ids = [kb.create_scene(breakfast(), sources=SOURCES, id=f"scene-{n}")
                   for n in range(2)]
        posters = [Poster(server.url, sid, n) for n, sid in enumerate(ids)]
        for p in posters:
            p.start()
        for p in posters:
            assert p.enough.wait(120), f"{p.scene_id}: {len(p.acked)} batches acknowledged " \
                                       f"in 120 s ({p.failure})"
        server.kill()  # SIGKILL, in the middle of both streams
        for p in posters:
            p.join(60)
            assert not p.is_alive()
            assert p.failure is None, p.failure
            # the answers said what was stored: the count and the last time of each batch
            assert [a["accepted"] for a in p.answers] == [BATCH] * len(p.acked)
            assert [a["t"] for a in p.answers] == [b[-1]["t"] for b in p.acked]
    finally:
        server.kill()

    # The journal itself, read directly while no server runs: every acknowledged batch is
    # in it, as sent, and at most the one in flight after it, whole.
    journal = Journal(state / "journal.sqlite")
    try:
        assert [s.id for s in journal.scenes()] == ids
        for p in posters:
            journaled = [events for _, events in journal.batches(p.scene_id)]
            assert journaled[:len(p.acked)] == p.acked
            assert journaled[len(p.acked):] in ([], [p.in_flight])
    finally:
        journal.close()

    server = Server(state, log)  # the same state: the scenes are rebuilt from the journal
    try:
        with Client(server.url, TOKEN) as kb:
            assert sorted(s["id"] for s in kb.scenes()) == sorted(ids)
            for p in posters:
                history = kb.history(p.scene_id)
                scene = kb.scene(p.scene_id)
                stored = len(history) - 1  # the first snapshot is the scene's creation
                # every acknowledged batch; the one in flight whole or not at all
                assert stored in (len(p.acked), len(p.acked) + 1), \
                    f"{p.scene_id}: {stored} batches, {len(p.acked)} acknowledged"
                batches = list(p.acked)
                if stored > len(p.acked):
                    assert p.in_flight is not None
                    batches.append(p.in_flight)
                assert scene["t"] == batches[-1][-1]["t"]  # no half batch
                lines, check, session = expected_run(batches)
                try:
                    assert [line["seq"] for line in history] == list(range(1, stored + 2))
                    assert history == lines
                    assert kb.check(p.scene_id) == check
                    # the next validation gives what it would have given
                    more = events(p.number, len(batches) * BATCH, BATCH)
                    answer = kb.post_events(p.scene_id, more, batch=BATCH)
                    assert answer["accepted"] == BATCH and answer["t"] == more[-1]["t"]
                    session.feed_many(more)
                    snap = session.validate()
                    assert kb.check(p.scene_id) == check_report(session.name, snap.t,
                                                                snap.tree)
                finally:
                    session.close()
    finally:
        server.stop()
