"""The demo runner (kb_expect.scenarios.run) on a tiny scenario of its own, without PyBullet:
every SPEC §5 file, the replay command reproducing the lines, determinism by seed, the CSV's
columns against an independent session, the summary, the figure, frames, other runs, and
bad input."""

from __future__ import annotations

import csv
import importlib
import json
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from kb_expect import Session
from kb_expect.errors import InputError
from kb_expect.scenarios.base import Scenario
from kb_expect.scenarios.figure import DPI, FIGURE_SIZE
from kb_expect.scenarios.png import png_size
from kb_expect.scenarios.registry import SCENARIOS_GROUP, load_scenario, scenario_names
from kb_expect.scenarios.run import WithRuns, run_demo
from kb_expect.testing import install_plugin

pytest.importorskip("matplotlib")

TINY = '''
import numpy as np
from kb_expect.sim.recording import Recording

WORLD = {"format": "kb-expect/world@1", "name": "tiny_table", "entities": [
    {"id": "table_1", "type": "Table", "pose": {"position": [0.0, 0.0, 0.7]},
     "shape": {"box": {"size": [1.0, 0.6, 0.05]}}, "mass": 0},
    {"id": "cup_1", "type": "Cup", "pose": {"position": [0.1, 0.0, 0.775]},
     "shape": {"box": {"size": [0.08, 0.08, 0.1]}}, "mass": 0.2}]}


def record(seed, lifted_at):
    rng = np.random.default_rng(seed)
    rec = Recording(WORLD)
    rec.add_event({"t": 0.0, "seen": ["table_1", "cup_1"]})
    for i in range(1, 9):
        t = i * 0.5
        x = 0.1 + round(float(rng.normal(0.0, 0.01)), 4)
        z = 0.775 if t < lifted_at else 1.2  # lifted: floating, unsupported
        rec.add_event({"t": t, "pose": {"cup_1": {"position": [x, 0.0, z]}},
                       "seen": ["table_1", "cup_1"]})
    rec.mark("lifted", lifted_at)
    rec.frames["table"] = np.full((6, 8, 3), 40 + seed % 200, dtype=np.uint8)
    rec.facts["lifted"] = ["cup_1"]
    return rec


class Tiny:
    name = "tiny"
    title = "A cup floats above a table"
    period = 1.0
    paper = ("naive_physics:*",)
    moments = ("lifted",)

    def simulate(self, seed, progress=None):
        if progress:
            progress(0.5)
        return record(seed, 2.5)


class TinyRuns(Tiny):
    name = "tiny_runs"
    main_run = "lifted"
    runs = ("stays",)

    def simulate_run(self, name, seed, progress=None):
        rec = record(seed + 1, 99.0)
        rec.moments.clear()
        return rec
'''


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ModuleType, Path]]:
    """The tiny scenarios, installed for real (a module and its entry points)."""
    site = tmp_path_factory.mktemp("site")
    install_plugin(site, "tiny-scenarios",
                   {SCENARIOS_GROUP: {"tiny": "tiny_scenario:Tiny",
                                      "tiny_runs": "tiny_scenario:TinyRuns"}},
                   modules={"tiny_scenario": TINY})
    sys.path.insert(0, str(site))
    importlib.invalidate_caches()
    try:
        yield importlib.import_module("tiny_scenario"), site
    finally:
        sys.path.remove(str(site))
        sys.modules.pop("tiny_scenario", None)


@pytest.fixture(scope="module")
def demos(tiny: tuple[ModuleType, Path], tmp_path_factory: pytest.TempPathFactory
          ) -> dict[str, Path]:
    """The tiny demo (a cup on a table, lifted at 2.5 s) with seed 1 twice and seed 2 once,
    and tiny_runs once."""
    out = {}
    for key, name, seed in (("a", "tiny", 1), ("b", "tiny", 1), ("c", "tiny", 2),
                            ("runs", "tiny_runs", 1)):
        folder = tmp_path_factory.mktemp(f"demo_{key}") / "out"
        run_demo(load_scenario(name), folder, seed, progress=False)
        out[key] = folder
    return out


def _lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in path.read_text(encoding="utf-8").splitlines()]


def test_the_installed_scenarios_are_listed_and_loaded(tiny: tuple[ModuleType, Path]) -> None:
    names = scenario_names()
    assert {"tiny", "tiny_runs", "morning"} <= set(names)
    assert names == sorted(names)
    scenario = load_scenario("tiny")
    assert isinstance(scenario, Scenario) and not isinstance(scenario, WithRuns)
    assert isinstance(load_scenario("tiny_runs"), WithRuns)
    with pytest.raises(InputError, match="no scenario 'nope'") as err:
        load_scenario("nope")
    assert err.value.field == "NAME"


def test_every_spec_file_is_written(demos: dict[str, Path]) -> None:
    out = demos["a"]
    assert sorted(p.name for p in out.iterdir()) == [
        "events.jsonl", "figure.png", "frames", "lines.jsonl", "normality.csv",
        "summary.json", "world.yaml"]
    assert [p.name for p in (out / "frames").iterdir()] == ["table.png"]
    assert len((out / "events.jsonl").read_text().splitlines()) == 9


def test_kb_expect_replay_reproduces_the_lines_byte_for_byte(demos: dict[str, Path]) -> None:
    out = demos["a"]
    done = subprocess.run([sys.executable, "-m", "kb_expect", "replay", str(out / "world.yaml"),
                           str(out / "events.jsonl"), "--period", "1"],
                          capture_output=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout == (out / "lines.jsonl").read_bytes()
    assert len(done.stdout.splitlines()) >= 5


def test_the_same_seed_gives_the_same_bytes_and_another_seed_other_events(
        demos: dict[str, Path]) -> None:
    for name in ("world.yaml", "events.jsonl", "lines.jsonl", "normality.csv", "summary.json",
                 "frames/table.png"):
        assert (demos["a"] / name).read_bytes() == (demos["b"] / name).read_bytes(), name
    assert (demos["a"] / "events.jsonl").read_bytes() != (demos["c"] / "events.jsonl").read_bytes()
    assert (demos["a"] / "world.yaml").read_bytes() == (demos["c"] / "world.yaml").read_bytes()


def test_the_csv_holds_the_lines_each_source_and_the_paper_mean(demos: dict[str, Path]) -> None:
    out = demos["a"]
    summary = json.loads((out / "summary.json").read_text())
    with (out / "normality.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    header = list(rows[0])
    assert header == ["t", "normality", *summary["sources"], "paper"]
    lines = _lines(out / "lines.jsonl")
    assert [float(r["t"]) for r in rows] == [x["t"] for x in lines]
    assert [None if r["normality"] == "" else float(r["normality"]) for r in rows] == \
        [x["normality"] for x in lines]
    # the last row against a session fed the same file, read independently of the runner
    with Session(str(out / "world.yaml")) as session:
        for line in (out / "events.jsonl").read_text().splitlines():
            session.feed(line)
        report = session.check()

    def leaves(d: dict[str, Any]) -> Iterator[dict[str, Any]]:
        if d["kind"] == "expectation":
            yield d
        for c in d.get("children", ()):
            yield from leaves(c)

    known = [x for x in leaves(report["tree"]) if x["normality"] is not None]
    physics = [x["normality"] for x in known if x["id"].startswith("naive_physics:")]
    assert physics, "the tiny world has naive physics expectations"
    assert math.isclose(float(rows[-1]["paper"]), sum(physics) / len(physics))
    assert float(rows[-1]["paper"]) < 1.0 and float(rows[0]["paper"]) == 1.0  # the cup floats
    assert math.isclose(float(rows[-1]["naive_physics"]), sum(physics) / len(physics))
    for source in summary["sources"]:
        mine = [x["normality"] for x in known if x["source"] == source]
        cell = rows[-1][source]
        assert (cell == "") == (not mine), source
        if mine:
            assert math.isclose(float(cell), sum(mine) / len(mine)), source


def test_the_summary_has_spec_keys_and_the_moments(demos: dict[str, Path]) -> None:
    summary = json.loads((demos["a"] / "summary.json").read_text())
    assert list(summary)[:5] == ["scenario", "seed", "period", "sources", "moments"]
    assert (summary["scenario"], summary["seed"], summary["period"]) == ("tiny", 1, 1.0)
    assert summary["moments"] == {"lifted": 2.5}
    listed = subprocess.run([sys.executable, "-m", "kb_expect", "sources", "--format", "json"],
                            capture_output=True, text=True, timeout=60, check=True)
    available = sorted(s["name"] for s in json.loads(listed.stdout)["sources"] if s["available"])
    assert summary["sources"] == available
    lines = _lines(demos["a"] / "lines.jsonl")
    before = [x for x in lines if x["t"] <= 2.5][-1]
    assert summary["at_moments"]["lifted"]["normality"] == round(before["normality"], 6)
    assert summary["final"]["normality"] == round(lines[-1]["normality"], 6)
    assert summary["final"]["paper"] < summary["at_moments"]["lifted"]["paper"] == 1.0
    assert summary["validations"] == len(lines) and summary["events"] == 9
    assert summary["frames"] == ["table"] and summary["facts"] == {"lifted": ["cup_1"]}
    assert "runs" not in summary


def test_the_figure_and_the_frames_are_pngs_of_their_size(demos: dict[str, Path]) -> None:
    data = (demos["a"] / "figure.png").read_bytes()
    assert png_size(data) == (int(FIGURE_SIZE[0] * DPI), int(FIGURE_SIZE[1] * DPI))
    assert b"tEXtSoftware" not in data
    assert png_size((demos["a"] / "frames" / "table.png").read_bytes()) == (8, 6)


def test_other_runs_go_under_runs_and_into_the_summary(demos: dict[str, Path]) -> None:
    out = demos["runs"]
    other = out / "runs" / "stays"
    assert sorted(p.name for p in other.iterdir()) == [
        "events.jsonl", "lines.jsonl", "normality.csv", "world.yaml"]
    assert sorted(p.name for p in (out / "frames").iterdir()) == ["stays_table.png",
                                                                 "table.png"]
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["runs"]) == ["lifted", "stays"]
    assert summary["runs"]["stays"]["final"]["paper"] == 1.0  # its cup is never lifted
    assert summary["runs"]["lifted"]["final"] == summary["final"]
    done = subprocess.run([sys.executable, "-m", "kb_expect", "replay",
                           str(other / "world.yaml"), str(other / "events.jsonl"),
                           "--period", "1"], capture_output=True, timeout=120, check=False)
    assert done.returncode == 0 and done.stdout == (other / "lines.jsonl").read_bytes()


def test_a_second_demo_into_the_folder_leaves_no_old_frames_or_runs(
        tiny: tuple[ModuleType, Path], tmp_path: Path) -> None:
    run_demo(load_scenario("tiny_runs"), tmp_path, 1, progress=False)
    assert (tmp_path / "runs" / "stays").is_dir()
    run_demo(load_scenario("tiny"), tmp_path, 1, progress=False)
    assert not (tmp_path / "runs").exists()
    assert [p.name for p in (tmp_path / "frames").iterdir()] == ["table.png"]


def test_the_simulation_progress_bar_is_drawn_when_asked(
        tiny: tuple[ModuleType, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
        ) -> None:
    run_demo(load_scenario("tiny"), tmp_path, 3, progress=True)
    err = capsys.readouterr().err
    assert "simulate tiny [" in err and "1,000/1,000 100%" in err


def test_bad_input_names_its_field(tiny: tuple[ModuleType, Path], tmp_path: Path) -> None:
    scenario = load_scenario("tiny")
    for seed in (-1, 2 ** 63, 1.5, True):
        with pytest.raises(InputError) as err:
            run_demo(scenario, tmp_path / "a", seed)  # type: ignore[arg-type]
        assert err.value.field == "--seed"
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="exists and is not a folder") as err:
        run_demo(scenario, tmp_path / "file", 0)
    assert err.value.field == "--out"

    class Wrong:
        name, title, period, paper, moments = "wrong", "Wrong", 1.0, (), ()

        def simulate(self, seed: int, progress: Any = None) -> object:
            return {"world": {}}

    with pytest.raises(InputError, match="gave dict for its run 'main', not a Recording"):
        run_demo(Wrong(), tmp_path / "w", 0)  # type: ignore[arg-type]


def test_a_bad_frame_is_refused(tiny: tuple[ModuleType, Path], tmp_path: Path) -> None:
    module, _ = tiny

    class BadFrame(module.Tiny):  # type: ignore[name-defined, misc]
        def simulate(self, seed: int, progress: Any = None) -> Any:
            rec = module.record(seed, 2.5)
            rec.frames["table"] = np.zeros((4, 4), dtype=np.uint8)
            return rec

    with pytest.raises(InputError, match="H×W×3") as err:
        run_demo(BadFrame(), tmp_path, 0)
    assert err.value.field == "frames.table"
    assert os.path.exists(tmp_path / "world.yaml")  # written before the frames
