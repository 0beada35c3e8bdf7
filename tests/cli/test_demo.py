"""``kb-expect demo`` as a user runs it (real subprocesses): the morning demo's files, its
summary on standard output, the wall time on standard error, ``kb-expect replay``
reproducing its lines, the same bytes from a second process (another seed's other events
are tests/scenarios' business), and the one-line errors of an
unknown scenario, a bad seed and a missing extra."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from kb_expect.scenarios.registry import SCENARIOS_GROUP
from kb_expect.testing import install_plugin

pytest.importorskip("pybullet")
pytest.importorskip("matplotlib")

STABLE = ("world.yaml", "events.jsonl", "lines.jsonl", "normality.csv", "summary.json",
          "runs/normal/events.jsonl", "runs/normal/lines.jsonl",
          "runs/cleaning/events.jsonl", "runs/cleaning/lines.jsonl")
"""The files that the same seed must give byte for byte (the pictures aside)."""


def _cli(*args: str, cwd: Path | None = None, env: dict[str, str] | None = None,
         timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "kb_expect", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd, env=env, check=False)


@pytest.fixture(scope="module")
def morning(tmp_path_factory: pytest.TempPathFactory
            ) -> tuple[Path, subprocess.CompletedProcess[str], float]:
    out = tmp_path_factory.mktemp("demo") / "morning"
    start = time.monotonic()
    done = _cli("demo", "morning", "--out", str(out), "--seed", "0", "--format", "json")
    return out, done, time.monotonic() - start


def test_the_demo_prints_its_summary_and_its_time(
        morning: tuple[Path, subprocess.CompletedProcess[str], float]) -> None:
    out, done, seconds = morning
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == json.loads((out / "summary.json").read_text())
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("kb-expect demo morning: ") and "simulation" in last
    print(f"kb-expect demo morning: {seconds:.1f} s wall in a subprocess")
    assert seconds < 120


def test_kb_expect_replay_reproduces_the_demo_lines(
        morning: tuple[Path, subprocess.CompletedProcess[str], float]) -> None:
    out = morning[0]
    for folder in (out, out / "runs" / "normal"):
        done = subprocess.run([sys.executable, "-m", "kb_expect", "replay",
                               str(folder / "world.yaml"), str(folder / "events.jsonl"),
                               "--period", "2"], capture_output=True, timeout=300, check=False)
        assert done.returncode == 0, done.stderr
        assert done.stdout == (folder / "lines.jsonl").read_bytes(), folder
        assert done.stdout.count(b"\n") > 100


def test_a_second_process_gives_the_same_bytes_into_out_name(
        morning: tuple[Path, subprocess.CompletedProcess[str], float], tmp_path: Path) -> None:
    done = _cli("demo", "morning", "--format", "text", cwd=tmp_path)  # default --out, seed 0
    assert done.returncode == 0, done.stderr
    again = tmp_path / "out" / "morning"
    for name in STABLE:
        assert (again / name).read_bytes() == (morning[0] / name).read_bytes(), name
    text = done.stdout.splitlines()
    assert text[0].startswith("morning (seed 0): Morning routine")
    assert any(line.startswith("  interrupted at t = ") for line in text)
    assert any(line.startswith("  run cleaning: mean normality ") for line in text)


def test_demo_is_listed_with_its_scenarios() -> None:
    top = _cli("--help")
    assert top.returncode == 0 and "demo" in top.stdout
    own = _cli("demo", "--help")
    assert own.returncode == 0
    assert "the scenario: " in own.stdout and "morning" in own.stdout
    assert "--seed K" in own.stdout and "default: out/NAME" in own.stdout


@pytest.mark.parametrize(("args", "message"), [
    (("demo", "nosuch"), "error: NAME: invalid choice: 'nosuch' (choose from "),
    (("demo",), "error: NAME: is required"),
    (("demo", "morning", "--seed", "-1"), "error: --seed: must be an integer from 0 to"),
    (("demo", "morning", "--seed", "many"), "error: --seed: invalid int value: 'many'"),
])
def test_bad_input_is_one_line_and_status_2(args: tuple[str, ...], message: str,
                                            tmp_path: Path) -> None:
    done = _cli(*args, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.startswith(message) and done.stderr.count("\n") == 1, done.stderr
    assert not (tmp_path / "out").exists()


def test_a_missing_extra_is_one_line_naming_it(tmp_path: Path) -> None:
    site = tmp_path / "site"
    site.mkdir()
    install_plugin(site, "needs-physics", {SCENARIOS_GROUP: {"heavy": "heavy_scenario:Heavy"}},
                   modules={"heavy_scenario": '''
        from kb_expect.base.extras import require

        class Heavy:
            name, title, period, paper, moments = "heavy", "Heavy", 2.0, (), ()

            def simulate(self, seed, progress=None):
                require("no_such_physics_engine_kb", "projection")
        '''})
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(site), os.environ.get("PYTHONPATH", "")]))
    done = _cli("demo", "heavy", "--out", str(tmp_path / "out"), env=env)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1
    assert done.stderr.startswith("error: no_such_physics_engine_kb is not installed")
    assert "pip install 'kb-expect[projection]'" in done.stderr
