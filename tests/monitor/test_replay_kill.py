"""A replay killed with SIGKILL loses nothing it printed: every printed line is stored."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
def test_sigkill_during_replay_keeps_every_printed_snapshot(tmp_path: Path) -> None:
    # a long stream: the table example, then a slow walk of the robot, 0.01 s apart
    lines = [json.dumps({"t": round(i * 0.01, 2),
                         "agents": {"robot": {"position": [2.0 + (i % 50) * 0.01, 1.0, 0.0]}}})
             for i in range(200_000)]
    events = tmp_path / "events.jsonl"
    events.write_text("\n".join(lines) + "\n")
    db = tmp_path / "history.sqlite"
    proc = subprocess.Popen(
        [sys.executable, "-m", "kb_expect", "replay", str(ROOT / "worlds" / "breakfast.yaml"),
         str(events), "--db", str(db), "--format", "json"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=tmp_path)
    assert proc.stdout is not None
    printed = []
    for line in proc.stdout:
        printed.append(json.loads(line))
        if len(printed) >= 300:
            break
    os.kill(proc.pid, signal.SIGKILL)
    rest, _ = proc.communicate()
    printed += [json.loads(x) for x in rest.splitlines() if x.strip()]
    assert proc.returncode == -signal.SIGKILL

    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    stored = [row[0] for row in con.execute("SELECT t FROM snapshots ORDER BY seq")]
    con.close()
    assert len(stored) >= len(printed) >= 300
    assert stored[:len(printed)] == [p["t"] for p in printed]
