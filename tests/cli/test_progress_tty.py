"""`replay` shows a progress bar on a terminal and none when piped (100,000 event lines)."""

from __future__ import annotations

import json
import os
import pty
import select
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LINES = 100_000


def _events(tmp_path: Path) -> Path:
    path = tmp_path / "events.jsonl"
    with path.open("w") as f:
        for i in range(LINES):
            x = 2.0 + (i % 100) * 0.001
            f.write(json.dumps({"t": i * 0.01, "agents": {"robot": {"position": [x, 1.0, 0.0]}}})
                    + "\n")
    return path


def _run(events: Path, stderr: int) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "kb_expect", "replay", str(ROOT / "worlds" / "breakfast.yaml"),
         str(events), "--period", "100", "--format", "json"],
        stdout=subprocess.PIPE, stderr=stderr)


def test_progress_bar_on_a_terminal_and_none_when_piped(tmp_path: Path) -> None:
    events = _events(tmp_path)

    master, slave = pty.openpty()
    proc = _run(events, slave)
    os.close(slave)
    seen = b""
    while True:
        ready, _, _ = select.select([master], [], [], 120)
        if not ready:
            break
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the terminal closes when the child exits
            break
        if not chunk:
            break
        seen += chunk
    out, _ = proc.communicate(timeout=120)
    os.close(master)
    assert proc.returncode == 0
    text = seen.decode("utf-8", "replace")
    assert "replay [" in text and f"{LINES:,}/{LINES:,}" in text  # the bar reached the end
    assert "\r" in text                                            # redrawn in place
    assert len(out.splitlines()) == 11  # t = 0, 100, ..., 900 and the end of the stream

    piped = _run(events, subprocess.PIPE)
    out2, err2 = piped.communicate(timeout=120)
    assert piped.returncode == 0
    assert err2 == b""
    assert out2 == out
