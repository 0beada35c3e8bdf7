"""``kb-expect demo kitchen --out DIR`` as a user runs it (real subprocesses, once per
module): the files SPEC §5 lists, the summary's moments and figures, ``kb-expect replay
DIR/world.yaml DIR/events.jsonl --period 2`` reproducing ``lines.jsonl`` byte for byte, and
the wall time (the issue allows 2 minutes; it takes seconds)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("pybullet")
pytest.importorskip("matplotlib")

PNG = b"\x89PNG\r\n\x1a\n"


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run([sys.executable, "-m", "kb_expect", *args], capture_output=True,
                          timeout=timeout, check=False)


@pytest.fixture(scope="module")
def kitchen(tmp_path_factory: pytest.TempPathFactory
            ) -> tuple[Path, subprocess.CompletedProcess[bytes], float]:
    out = tmp_path_factory.mktemp("demo") / "kitchen"
    start = time.monotonic()
    done = _cli("demo", "kitchen", "--out", str(out), "--format", "json")
    return out, done, time.monotonic() - start


def test_the_demo_writes_what_spec_5_lists(
        kitchen: tuple[Path, subprocess.CompletedProcess[bytes], float]) -> None:
    out, done, seconds = kitchen
    assert done.returncode == 0, done.stderr.decode()
    print(f"kb-expect demo kitchen: {seconds:.1f} s wall in a subprocess")
    assert seconds < 120
    for name in ("world.yaml", "events.jsonl", "lines.jsonl", "normality.csv",
                 "summary.json", "figure.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "figure.png").read_bytes().startswith(PNG)
    frames = sorted(p.name for p in (out / "frames").iterdir())
    assert frames == ["before.png", "bump.png", "end.png", "turn.png"]
    assert all((out / "frames" / f).read_bytes().startswith(PNG) for f in frames)
    summary = json.loads((out / "summary.json").read_text())
    assert json.loads(done.stdout) == summary
    assert summary["scenario"] == "kitchen" and summary["seed"] == 0
    assert summary["period"] == 2.0
    assert set(summary["moments"]) == {"bump", "turn"}
    assert 0 < summary["moments"]["bump"] < summary["moments"]["turn"]
    assert {"geometry", "naive_physics", "navigation"} <= set(summary["sources"])
    with (out / "normality.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0][:2] == ["t", "normality"]
    assert set(summary["sources"]) <= set(rows[0]) and rows[0][-1] == "paper"
    # the paper's curve ends at 1 - (objects on the floor) / 15, 3 to 5 of them: 0.67-0.8
    assert 1 - 5 / 15 - 1e-9 <= float(rows[-1][-1]) <= 1 - 3 / 15 + 1e-9
    lines = (out / "lines.jsonl").read_text().splitlines()
    assert len(lines) == len(rows) - 1


def test_kb_expect_replay_reproduces_the_demo_lines(
        kitchen: tuple[Path, subprocess.CompletedProcess[bytes], float]) -> None:
    out = kitchen[0]
    done = _cli("replay", str(out / "world.yaml"), str(out / "events.jsonl"),
                "--period", "2")
    assert done.returncode == 0, done.stderr.decode()
    assert done.stdout == (out / "lines.jsonl").read_bytes()
    assert done.stdout.count(b"\n") > 10
