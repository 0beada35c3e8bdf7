"""A small navigation stream through ``kb-expect replay`` (a real process): the lines'
normalities, the same on a second run, and the CSV of ``--out``."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from kb_expect import Session

from .worlds import end, start, world

STREAM: list[dict[str, Any]] = [
    {"t": 0.0},
    start(1.0),                                            # 5 m at 0.5 m/s: T = 10 s from 1
    {"t": 6.0, "agents": {"robot": {"position": [3.0, 2.5, 0.0]}}},
    {"t": 12.0},                                           # 11 s of 10: 0.75
    start(13.0, [[3.0, 3.0], [3.0, 5.0]], position=[3.0, 3.0, 0.0]),  # T = 12 + 4 = 16 s
    {"t": 17.0},                                           # 16 s of 16: 1
    {"t": 18.0},                                           # 17 s of 16: 0.75
    end(19.0, position=[3.0, 5.0, 0.0]),                   # arrived: no expectation
    {"t": 30.0},
]
EXPECTED = [(0.0, None), (1.0, 1.0), (6.0, 1.0), (12.0, 0.75), (13.0, 1.0), (17.0, 1.0),
            (18.0, 0.75), (19.0, None), (30.0, None)]


def _run(tmp_path: Path, out: Path | None = None) -> subprocess.CompletedProcess[str]:
    (tmp_path / "world.json").write_text(json.dumps(world(0.5)))
    (tmp_path / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in STREAM))
    env = {**os.environ, "KB_EXPECT_CACHE": str(tmp_path / "cache")}
    args = [sys.executable, "-m", "kb_expect", "replay", "world.json", "events.jsonl",
            "--source", "navigation", "--period", "0", "--format", "json"]
    if out is not None:
        args += ["--out", str(out)]
    return subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)


def test_replay_gives_the_expected_normalities(tmp_path: Path) -> None:
    res = _run(tmp_path, out=tmp_path / "out")
    assert res.returncode == 0, res.stderr
    lines = [json.loads(x) for x in res.stdout.splitlines()]
    assert [(x["t"], x["normality"]) for x in lines] == EXPECTED
    late = [x["t"] for x in lines if x["violations"]]
    assert late == [12.0, 18.0]
    assert all(x["violations"] == ["navigation:arrives(robot)"] for x in lines
               if x["violations"])
    with (tmp_path / "out" / "normality.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(float(r["t"]), float(r["normality"]) if r["normality"] else None)
            for r in rows] == EXPECTED
    again = _run(tmp_path)
    assert again.returncode == 0 and again.stdout == res.stdout  # deterministic


def test_a_session_gives_the_same_as_the_replay() -> None:
    got = []
    with Session(world(0.5), ["navigation"]) as session:
        for event in STREAM:
            session.feed(event)
            got.append((event["t"], session.validate().normality))
    assert got == EXPECTED
