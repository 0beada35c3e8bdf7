"""``kb_expect.runtime.replay.replay`` as a library function: a session and an events file in,
the very lines ``kb-expect replay`` prints out, with no command line involved."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from kb_expect import InputError, Session
from kb_expect.cli.replay import parse_alert, text_line
from kb_expect.runtime.history import HistoryStore
from kb_expect.runtime.replay import replay

ROOT = Path(__file__).resolve().parents[2]
BREAKFAST = ROOT / "worlds" / "breakfast.yaml"
BUMP = ROOT / "worlds" / "breakfast_bump.jsonl"


class Recorder:
    """A history of the session's own, to see that the replay gives it back."""

    def __init__(self) -> None:
        self.records: list[float] = []

    def record(self, t: float, normality: float | None, violations: object) -> int:
        self.records.append(t)
        return len(self.records)


def test_the_lines_are_those_of_the_command_line(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "kb_expect", "replay", str(BREAKFAST), str(BUMP),
                           "--source", "geometry", "--period", "1", "--alert",
                           "situation=0.9"], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))
    assert proc.returncode == 0, proc.stderr
    out = io.StringIO()
    own = Recorder()
    with Session(BREAKFAST, ["geometry"], alerts=[parse_alert("situation=0.9")],
                 history=own) as session:
        written = replay(session, BUMP, period=1.0, stream=out, out=tmp_path / "out")
        assert session.monitor.history is own and own.records == []  # given back, untouched
        session.feed({"t": 100.0})
        session.validate()
        assert own.records == [100.0]
    assert out.getvalue() == proc.stdout
    assert written == len(proc.stdout.splitlines()) > 1
    assert any("alerts" in json.loads(line) for line in proc.stdout.splitlines())
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert files == ["history.sqlite", "normality.csv", "normality.png", "tree_final.json"]
    store = HistoryStore(str(tmp_path / "out" / "history.sqlite"))
    try:
        (run,) = [r["run_id"] for r in store.runs()]
        assert store.meta(run)["world"] == str(BREAKFAST)  # the session's file by default
        assert len(store.snapshots(run)) == written
    finally:
        store.close()


def test_a_line_may_be_rendered_otherwise_and_the_parameters_are_checked() -> None:
    out = io.StringIO()
    with Session(BREAKFAST, ["geometry"]) as session:
        replay(session, BUMP, period=2.0, render=text_line, stream=out, world="breakfast")
        assert out.getvalue().splitlines()[0] == "t=0  normality=1.00  violations=0"
        with pytest.raises(InputError, match="^--period: must be a finite number >= 0"):
            replay(session, BUMP, period=-1.0)
        with pytest.raises(InputError, match="no such file"):
            replay(session, BUMP.with_name("nope.jsonl"))
