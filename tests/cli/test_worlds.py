"""The bundled worlds on the command line: ``kb-expect worlds`` lists them, and a bundled
world's name stands wherever a WORLD path does, from any folder; a WORLD that is neither a
file nor a bundled name is the same one-line error as before."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from kb_expect.io.bundled import bundled_worlds

ROOT = Path(__file__).resolve().parents[2]
BREAKFAST = ROOT / "worlds" / "breakfast.yaml"
BUMP = ROOT / "worlds" / "breakfast_bump.jsonl"


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "kb_expect", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd,
                          env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))


CASES = {
    "worlds-json": ["worlds", "--format", "json"],
    "worlds-text": ["worlds", "--format", "text"],
    "check-name": ["check", "breakfast", "--source", "geometry", "--format", "json"],
    "check-path": ["check", str(BREAKFAST), "--source", "geometry", "--format", "json"],
    "check-name-yaml": ["check", "breakfast.yaml", "--source", "geometry", "--format", "json"],
    "expectations-name": ["expectations", "patrol", "--source", "geometry", "--format", "json"],
    "replay-name": ["replay", "breakfast", str(BUMP), "--source", "geometry", "--period", "1"],
    "replay-path": ["replay", str(BREAKFAST), str(BUMP), "--source", "geometry", "--period",
                    "1"],
    "missing": ["check", "no_such_world.yaml", "--format", "json"],
    "misspelt": ["check", "brekfast", "--format", "json"],
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, subprocess.CompletedProcess[str]]:
    """Every case, run in an empty folder far from the checkout."""
    cwd = tmp_path_factory.mktemp("elsewhere")
    with ThreadPoolExecutor(max_workers=3) as pool:
        return dict(zip(CASES, pool.map(lambda a: _run(a, cwd), CASES.values())))


def test_worlds_lists_every_bundled_world(runs: dict[str, subprocess.CompletedProcess[str]]
                                          ) -> None:
    res = runs["worlds-json"]
    assert res.returncode == 0 and res.stderr == ""
    listed = json.loads(res.stdout)["worlds"]
    assert listed == [w.to_dict() for w in bundled_worlds()]
    names = [w["name"] for w in listed]
    assert {"breakfast", "patrol"} <= set(names) and names == sorted(names)
    breakfast = next(w for w in listed if w["name"] == "breakfast")
    assert breakfast["events"] == ["breakfast_bump.jsonl"]
    assert breakfast["description"].startswith("The paper's breakfast table")
    text = runs["worlds-text"]
    assert text.returncode == 0
    lines = text.stdout.splitlines()
    assert [line.split()[0] for line in lines] == names
    first = next(line for line in lines if line.startswith("breakfast "))
    assert "The paper's breakfast table" in first and \
        first.endswith("(events: breakfast_bump.jsonl)")


def test_a_bundled_name_stands_for_its_file_from_any_folder(
        runs: dict[str, subprocess.CompletedProcess[str]]) -> None:
    for name in ("check-name", "check-path", "check-name-yaml", "expectations-name",
                 "replay-name", "replay-path"):
        assert runs[name].returncode == 0, (name, runs[name].stderr)
    assert runs["check-name"].stdout == runs["check-path"].stdout == \
        runs["check-name-yaml"].stdout
    assert json.loads(runs["check-name"].stdout)["world"] == "breakfast"
    assert json.loads(runs["expectations-name"].stdout)["world"] == "patrol"
    assert runs["replay-name"].stdout == runs["replay-path"].stdout
    assert len(runs["replay-name"].stdout.splitlines()) > 1


def test_a_world_that_is_neither_a_file_nor_a_bundled_name_is_one_located_error(
        runs: dict[str, subprocess.CompletedProcess[str]]) -> None:
    for name, arg in (("missing", "no_such_world.yaml"), ("misspelt", "brekfast")):
        res = runs[name]
        assert res.returncode == 2 and res.stdout == ""
        assert res.stderr == f"error: {arg}: no such file\n"


def test_project_takes_a_bundled_name_and_keeps_any_other_world_as_given() -> None:
    from kb_expect.sources.projection.cli import _world_args

    got = _world_args(["breakfast", "./no/such.yaml", str(BREAKFAST)])
    assert got[0] == str(next(w.path for w in bundled_worlds() if w.name == "breakfast"))
    assert got[1:] == ["./no/such.yaml", str(BREAKFAST)]  # as the user wrote them
