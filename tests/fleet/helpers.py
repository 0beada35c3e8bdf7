"""Shared helpers of the fleet tests: small worlds and logs written as files, a task module
that kills its own worker, the kb-expect command line in this process, and tests/bags'
bag writer."""

from __future__ import annotations

import contextlib
import importlib
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

from kb_expect.cli.main import main

WORLDS = Path(__file__).resolve().parents[2] / "worlds"

KILLER = '''
import os, signal
from pathlib import Path

def kill_first(item):
    """Kill this worker the first time an item marked "die" comes; then answer."""
    value, marks = item
    marker = Path(marks) / f"{value}.seen"
    if value.startswith("die") and not marker.exists():
        marker.write_text("killed once")
        os.kill(os.getpid(), signal.SIGKILL)
    return value.upper()

def kill_always(item):
    """Kill this worker whenever an item marked "die" comes."""
    value, marks = item
    if value.startswith("die"):
        os.kill(os.getpid(), signal.SIGKILL)
    return value.upper()

def boom(item):
    raise MemoryError("cannot allocate 8 GiB")
'''


def killer_module(folder: Path, monkeypatch: Any) -> Any:
    """The module of :data:`KILLER`, written into ``folder`` and imported (spawned workers
    inherit ``sys.path``)."""
    (folder / "fleet_killer.py").write_text(KILLER, encoding="utf-8")
    monkeypatch.syspath_prepend(str(folder))
    import fleet_killer  # type: ignore[import-not-found]

    return fleet_killer


def box(id: str, z: float) -> dict[str, Any]:
    return {"id": id, "type": "Box", "pose": {"position": [0.0, 0.0, z]},
            "shape": {"box": {"size": [0.1, 0.1, 0.1]}}, "mass": 0.2}


def write_world(folder: Path, name: str, entities: list[dict[str, Any]]) -> Path:
    path = folder / f"{name}.json"
    path.write_text(json.dumps({"format": "kb-expect/world@1", "name": name,
                                "entities": entities}), encoding="utf-8")
    return path


def small_fleet(folder: Path, n: int = 6) -> list[Path]:
    """``n`` one-box worlds: every third box floats 0.5 m up (unusual to naive physics),
    the others rest on the floor."""
    folder.mkdir(parents=True, exist_ok=True)
    return [write_world(folder, f"w{i:02d}", [box("box_1", 0.55 if i % 3 == 1 else 0.05)])
            for i in range(n)]


def replay_pair(folder: Path) -> list[Path]:
    """The bundled breakfast and patrol worlds, each with its log next to it."""
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for world, log in (("breakfast", "breakfast_bump"), ("patrol", "patrol_burglar")):
        out.append(Path(shutil.copy(WORLDS / f"{world}.yaml", folder / f"{world}.yaml")))
        shutil.copy(WORLDS / f"{log}.jsonl", folder / f"{world}.jsonl")
    return out


def cli(*args: str) -> tuple[int, str, str]:
    """``kb-expect ARGS`` in this process: status, standard output, standard error."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(list(args))
    return status, out.getvalue(), err.getvalue()


def bag_tests(name: str) -> ModuleType:
    """The module ``name`` of tests/bags (``writing``: the bag writer; ``test_patrol``: the
    patrol stream as messages), imported as ``bags.<name>``, the name pytest gives it, so
    that a session collecting tests/bags too shares the one module. tests/ is no package,
    so no relative import reaches it: it is put on ``sys.path`` for the import alone."""
    tests = str(Path(__file__).resolve().parents[1])
    sys.path.insert(0, tests)
    try:
        return importlib.import_module(f"bags.{name}")
    finally:
        sys.path.remove(tests)


def kill_after_lines(cmd: list[str], watched: Path, lines: int = 2, **popen: Any) -> None:
    """Run ``cmd`` in a session of its own until ``watched`` holds ``lines`` complete lines
    (or the command ends, or 120 s pass), then SIGKILL its whole process group: the command
    and its workers, as a crash or the OOM killer would end them. ``popen`` goes to
    :class:`subprocess.Popen` (``stdout=...``)."""
    proc = subprocess.Popen(cmd, start_new_session=True, **popen)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if watched.exists() and watched.read_bytes().count(b"\n") >= lines:
            break
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
