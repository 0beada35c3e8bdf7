"""SIGTERM, SIGINT and SIGKILL leave no process behind (issue 12), in real processes.

``kb-expect project --jobs 2`` runs two ``spawn`` workers busy in PyBullet and
multiprocessing's resource tracker. Before the fix, SIGTERM to the command (what any
``timeout`` wrapper sends) killed it at once and left the workers running at 100 % CPU
with parent 1, holding the tracker alive. Each test here starts the real command on
worlds that take about a minute, waits until its workers are busy, records every
descendant (pid and start time, from ``/proc/*/stat``: after the parent is gone the
survivors' parent is 1, so the parent chain must be read *before*), sends the signal to
the command's process only (as ``timeout`` does, not to its group), and asserts:

* the command exits within 5 s with 143 (SIGTERM) or 130 (SIGINT), with no traceback and
  at most one line on standard error (it is killed outright by SIGKILL);
* within 5 s of that, none of the recorded descendants is running: each is gone, or a
  zombie waiting for a parent that is not ours to reap it (this container's pid 1 may
  not), or its pid was reused (another start time).

``replay`` has no workers of its own, but the projection source starts one for the
background projections; it is checked the same way on SIGTERM and SIGINT.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(),
                                reason="reads processes from /proc (Linux)")
pytest.importorskip("pybullet")

ROOT = Path(__file__).resolve().parents[2]
PROMPT = 5.0
"""Seconds within which the command must exit, and then every descendant end."""


def _stat(pid: int) -> tuple[int, str, int] | None:
    """(parent pid, state, start time) of process ``pid``, or ``None`` when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # the name may hold spaces and ')'
    return int(fields[1]), fields[0], int(fields[19])


def descendants(root: int) -> dict[int, int]:
    """Every living descendant of process ``root``: pid -> start time."""
    children: dict[int, list[int]] = {}
    starts: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (st := _stat(int(entry))) is not None and st[1] != "Z":
            children.setdefault(st[0], []).append(int(entry))
            starts[int(entry)] = st[2]
    found: dict[int, int] = {}
    todo = [root]
    while todo:
        for child in children.get(todo.pop(), []):
            found[child] = starts[child]
            todo.append(child)
    return found


def running(recorded: dict[int, int]) -> list[str]:
    """Those of ``recorded`` that still run (not gone, not a zombie, not a reused pid),
    each with its command line."""
    alive = []
    for pid, start in recorded.items():
        st = _stat(pid)
        if st is not None and st[1] != "Z" and st[2] == start:
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                cmd = "?"
            alive.append(f"{pid} ({st[1]}, parent {st[0]}): {cmd[:150]}")
    return alive


def _world(folder: Path, name: str, z: float) -> Path:
    """A cube balanced on the edge of a table ``z`` cm high, its centre of mass right above
    the edge: the noise decides whether it falls (p_moved about 0.5), so sequential
    sampling never finds the verdict clear and all the samples are run."""
    path = folder / f"{name}.json"
    height = z / 100.0
    path.write_text(json.dumps({"format": "kb-expect/world@1", "name": name, "entities": [
        {"id": "table_1", "type": "Table", "pose": {"position": [0, 0, height / 2]},
         "mass": 0, "shape": {"box": {"size": [1.0, 1.0, height]}}},
        {"id": "box_1", "type": "Box", "pose": {"position": [0.5, 0, height + 0.05]},
         "mass": 0.2, "shape": {"box": {"size": [0.1, 0.1, 0.1]}}}]}), encoding="utf-8")
    return path


class Run:
    """A real ``python -m kb_expect`` process, its output read as it comes (so that it
    never blocks on a full pipe), and the descendants recorded of it. Leaving the
    ``with`` block kills whatever of them still runs, so a failing test leaves nothing
    behind either."""

    def __init__(self, args: list[str]) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "kb_expect", *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))
        self.recorded: dict[int, int] = {}
        self.out: list[bytes] = []
        self.err: list[bytes] = []
        self.first_line = threading.Event()
        self.readers = [threading.Thread(target=self._read, args=(stream, into), daemon=True)
                        for stream, into in ((self.proc.stdout, self.out),
                                             (self.proc.stderr, self.err))]
        for reader in self.readers:
            reader.start()

    def _read(self, stream: Any, into: list[bytes]) -> None:
        for line in stream:
            into.append(line)
            if into is self.out:
                self.first_line.set()

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc: object) -> None:
        for line in running(self.recorded):
            os.kill(int(line.split()[0]), signal.SIGKILL)
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        for reader in self.readers:
            reader.join(PROMPT)

    def wait_for(self, at_least: int, seconds: float) -> dict[int, int]:
        """Record the descendants once there are ``at_least`` of them and they have had
        a while to get busy, or after ``seconds``."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            assert self.proc.poll() is None, b"".join(self.err).decode()
            if len(descendants(self.proc.pid)) >= at_least:
                time.sleep(1.5)  # past their start, into the PyBullet steps
                break
            time.sleep(0.1)
        self.recorded = descendants(self.proc.pid)
        return self.recorded

    def commands(self) -> list[str]:
        """The command lines of the recorded descendants."""
        out = []
        for pid in self.recorded:
            with contextlib.suppress(OSError):
                out.append(Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
                           .decode("utf-8", "replace"))
        return out

    def signal(self, sig: int) -> tuple[int, str, float]:
        """Send ``sig`` to the process alone (as ``timeout`` does); its status, its
        standard error, and the seconds it took to exit. Fails when it, or a recorded
        descendant, still runs :data:`PROMPT` seconds later."""
        name = signal.Signals(sig).name
        began = time.monotonic()
        os.kill(self.proc.pid, sig)
        try:
            self.proc.wait(timeout=PROMPT)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the command still runs {PROMPT:g} s after {name}")
        took = time.monotonic() - began
        deadline = time.monotonic() + PROMPT
        while running(self.recorded) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = running(self.recorded)
        assert not left, f"left running {PROMPT:g} s after {name}:\n" + "\n".join(left)
        for reader in self.readers:  # the pipes close once every holder has ended
            reader.join(PROMPT)
        return self.proc.returncode, b"".join(self.err).decode("utf-8", "replace"), took


@pytest.fixture(scope="module")
def slow_worlds(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    folder = tmp_path_factory.mktemp("signals")
    return [str(_world(folder, "falling_a", 100.0)), str(_world(folder, "falling_b", 90.0))]


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130),
                                             (signal.SIGKILL, -signal.SIGKILL)],
                         ids=["SIGTERM", "SIGINT", "SIGKILL"])
def test_a_signal_to_project_ends_every_worker_and_the_resource_tracker(
        slow_worlds: list[str], sig: int, status: int) -> None:
    with Run(["project", *slow_worlds, "--jobs", "2", "--samples", "5000",
              "--format", "json"]) as run:
        recorded = run.wait_for(3, 60.0)
        commands = run.commands()
        assert len(recorded) == 3, commands  # two workers and the resource tracker
        assert sum("resource_tracker" in c for c in commands) == 1, commands
        assert sum("--multiprocessing-fork" in c for c in commands) == 2, commands
        code, err, took = run.signal(sig)
        assert code == status, err
        assert took < PROMPT
        if sig != signal.SIGKILL:
            assert "Traceback" not in err and err.count("\n") <= 1, err


def _events(folder: Path) -> Path:
    """100,000 lines (about half a minute of replay): the robot moves, and every 50 lines
    the jam is put down elsewhere on the table (so the projection source projects again,
    in its worker process)."""
    path = folder / "events.jsonl"
    with path.open("w", encoding="utf-8") as f:
        for i in range(100_000):
            event: dict[str, object] = {"t": round(i * 0.01, 2), "agents": {
                "robot": {"position": [2.0 + (i % 100) * 0.001, 1.0, 0.0]}}}
            if i % 50 in (0, 1):
                event["pose"] = {"jam_1": {"position": [0.55 + 0.1 * (i // 50 % 2), 1.3,
                                                        0.805]}}
            f.write(json.dumps(event) + "\n")
    return path


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)],
                         ids=["SIGTERM", "SIGINT"])
def test_replay_ends_cleanly_on_a_signal(tmp_path: Path, sig: int, status: int) -> None:
    with Run(["replay", str(ROOT / "worlds" / "breakfast.yaml"), str(_events(tmp_path)),
              "--out", str(tmp_path / "out"), "--format", "json"]) as run:
        assert run.first_line.wait(60), b"".join(run.err).decode()
        assert json.loads(run.out[0])["t"] == 0.0  # it runs
        run.wait_for(2, 20.0)  # the projection's worker and the resource tracker
        assert any("--multiprocessing-fork" in c for c in run.commands()), \
            "the projection source started no worker"
        code, err, _ = run.signal(sig)
        assert code == status, err
        assert "Traceback" not in err and err.count("\n") <= 1, err
