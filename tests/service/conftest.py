"""Shared fixtures of the service's tests.

* ``token``: the bearer token every server and app of these fixtures takes.
* ``auth``: ``{"Authorization": "Bearer <token>"}``.
* ``server``: a real ``kb-expect serve`` subprocess (module-scoped) on a free loopback port,
  with a fresh state folder and ``KB_EXPECT_TOKEN`` set to ``token``, waited for through
  ``GET /health`` and stopped with SIGTERM at the end (the test fails if it does not exit 0).
  It is a :class:`ServerProcess`: ``.url``, ``.state``, ``.process``.
* ``base_url``: the ``server``'s URL (``http://127.0.0.1:<port>``).
* ``app_client``: an in-process :class:`fastapi.testclient.TestClient` of a fresh app (its
  own state folder), already sending the token; ``anon_client``: one that sends none.

:func:`start_server` starts one more server, for a test that needs its own (a restart on
the same state, other limits); :func:`free_port` finds a port.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import pytest

pytest.importorskip("fastapi")
httpx = pytest.importorskip("httpx")

TOKEN = "test-token-0123456789abcdef"
"""The token of every server and app made here."""

BIN = Path(sys.executable).with_name("kb-expect")


def free_port() -> int:
    """A TCP port free on the loopback interface now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class ServerProcess:
    """A ``kb-expect serve`` subprocess."""

    process: subprocess.Popen[bytes]
    url: str
    state: Path
    port: int

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 30.0) -> int:
        """Send ``sig`` and wait; the exit status."""
        if self.process.poll() is None:
            self.process.send_signal(sig)
        return self.process.wait(timeout)


def start_server(state: Path, *, token: str = TOKEN, args: Sequence[str] = (),
                 port: int | None = None, timeout: float = 60.0,
                 env: dict[str, str] | None = None) -> ServerProcess:
    """Start ``kb-expect serve --state STATE`` on a free loopback port (or ``port``) with
    ``KB_EXPECT_TOKEN=token``, and wait until ``GET /health`` answers."""
    port = free_port() if port is None else port
    environ = {**os.environ, "KB_EXPECT_TOKEN": token, **(env or {})}
    cmd = [str(BIN) if BIN.exists() else sys.executable, *([] if BIN.exists() else
           ["-m", "kb_expect"]), "serve", "--host", "127.0.0.1", "--port", str(port),
           "--state", str(state), *args]
    process = subprocess.Popen(cmd, env=environ, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            out, err = process.communicate()
            raise RuntimeError(f"kb-expect serve exited {process.returncode}: "
                               f"{err.decode(errors='replace')}")
        try:
            if httpx.get(f"{url}/health", timeout=1.0).status_code == 200:
                return ServerProcess(process, url, state, port)
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    process.kill()
    raise RuntimeError(f"kb-expect serve did not answer /health within {timeout} s")


@pytest.fixture(scope="session")
def token() -> str:
    """The bearer token of the fixtures' servers and apps."""
    return TOKEN


@pytest.fixture(scope="session")
def auth(token: str) -> dict[str, str]:
    """The ``Authorization`` header carrying ``token``."""
    return {"Authorization": f"Bearer {token}"}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    """A real ``kb-expect serve`` for the module's tests; SIGTERM at the end must give 0."""
    proc = start_server(tmp_path_factory.mktemp("state"))
    try:
        yield proc
    finally:
        status = proc.stop()
        proc.process.communicate()
    assert status == 0, f"kb-expect serve exited {status} after SIGTERM"


@pytest.fixture(scope="module")
def base_url(server: ServerProcess) -> str:
    """The URL of ``server``."""
    return server.url


def _app(state: Path, sources: object = None, **limits: int):  # type: ignore[no-untyped-def]
    from kb_expect.service.app import create_app
    from kb_expect.service.config import ServiceConfig, ServiceLimits

    config = ServiceConfig(state=state, token=TOKEN, token_explicit=True,
                           limits=ServiceLimits(**limits))
    return create_app(config, sources=sources)


@pytest.fixture
def app_client(tmp_path: Path, auth: dict[str, str]) -> Iterator[object]:
    """An in-process client of a fresh app, sending the token."""
    from fastapi.testclient import TestClient

    with TestClient(_app(tmp_path / "state"), headers=auth) as client:
        yield client


@pytest.fixture
def anon_client(tmp_path: Path) -> Iterator[object]:
    """An in-process client of a fresh app, sending no token."""
    from fastapi.testclient import TestClient

    with TestClient(_app(tmp_path / "anon-state")) as client:
        yield client


@pytest.fixture
def make_client(tmp_path: Path, auth: dict[str, str]) -> Iterator[object]:
    """A function of limits (``scenes=2``, ``body=1000``...), an optional state folder and
    an optional ``sources`` registry (:class:`~kb_expect.plugins.registry.SourceRegistry`,
    for test sources) that returns a started in-process client sending the token; each is
    closed at the end."""
    from fastapi.testclient import TestClient

    made: list[TestClient] = []

    def make(state: Path | None = None, sources: object = None, **limits: int) -> TestClient:
        client = TestClient(_app(state or tmp_path / f"state{len(made)}", sources, **limits),
                            headers=auth)
        client.__enter__()
        made.append(client)
        return client

    yield make
    for client in made:
        client.__exit__(None, None, None)
