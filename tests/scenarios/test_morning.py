"""The morning routine demo (Figure 10): one real run of run_demo with MorningScenario (the
source's generator, every available source, real PyBullet frames), timed, and its curves
against the paper's: the interrupted run falls after ``interrupted``, cleaning scores below
a normal morning."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from kb_expect.scenarios.base import Scenario
from kb_expect.scenarios.png import png_size
from kb_expect.scenarios.run import DemoResult, WithRuns, run_demo
from kb_expect.sources.human_activity.generator import TRUE_ACTIVITIES
from kb_expect.sources.human_activity.scenario import (
    FRAME_SIZE,
    PERSON_COLOUR,
    MorningScenario,
    render_kitchen,
)

pytest.importorskip("pybullet")
pytest.importorskip("matplotlib")

LIMIT_S = 120.0
"""Issue 16: each demo finishes in under two minutes on the 2-core machine."""


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[DemoResult, float]:
    out = tmp_path_factory.mktemp("morning") / "out"
    start = time.monotonic()
    result = run_demo(MorningScenario(), out, 0, progress=False)
    return result, time.monotonic() - start


def _paper(path: Path) -> list[tuple[float, float]]:
    """(t, paper normality) of a normality.csv, the unknown rows left out."""
    with path.open(newline="") as f:
        return [(float(r["t"]), float(r["paper"])) for r in csv.DictReader(f) if r["paper"]]


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)


def test_it_is_a_scenario_with_other_runs() -> None:
    scenario = MorningScenario()
    assert isinstance(scenario, Scenario) and isinstance(scenario, WithRuns)
    assert (scenario.name, scenario.period, scenario.moments) == ("morning", 2.0,
                                                                 ("interrupted",))


def test_the_demo_finishes_in_time(demo: tuple[DemoResult, float]) -> None:
    result, seconds = demo
    print(f"morning demo: {seconds:.1f} s wall ({result.elapsed})")
    assert seconds < LIMIT_S


def test_the_files_of_the_three_runs(demo: tuple[DemoResult, float]) -> None:
    out = demo[0].out
    for name in ("world.yaml", "events.jsonl", "lines.jsonl", "normality.csv", "figure.png",
                 "summary.json"):
        assert (out / name).is_file(), name
    for run in ("normal", "cleaning"):
        assert sorted(p.name for p in (out / "runs" / run).iterdir()) == [
            "events.jsonl", "lines.jsonl", "normality.csv", "world.yaml"]
    frames = sorted(p.name for p in (out / "frames").iterdir())
    assert frames == ["cleaning_wiping.png", "interrupted.png", "normal_eating.png",
                      "preparing.png"]
    for name in frames:
        assert png_size((out / "frames" / name).read_bytes()) == FRAME_SIZE


def test_the_moment_is_when_the_meal_would_have_ended(demo: tuple[DemoResult, float]) -> None:
    summary = demo[0].summary
    facts = summary["facts"]
    meal = facts["meal_true_length_s"]
    assert meal in {steps[0][1] for name, steps in TRUE_ACTIVITIES.items()
                    if name.startswith("eat_")}
    assert facts["stay_at_table_s"] == pytest.approx(4 * meal)
    assert summary["moments"]["interrupted"] == pytest.approx(facts["seated_at"] + meal,
                                                              abs=1e-3)
    assert facts["stops"][-1][0] == "table"


def test_the_interrupted_morning_falls_after_the_moment(demo: tuple[DemoResult, float]) -> None:
    result = demo[0]
    t_int = result.summary["moments"]["interrupted"]
    curve = _paper(result.out / "normality.csv")
    before = [n for t, n in curve if t <= t_int]
    after = [n for t, n in curve if t > t_int]
    assert before and after
    assert _mean(after) < _mean(before) - 0.1
    assert curve[-1][1] < result.summary["at_moments"]["interrupted"]["paper"]
    # the source sees it only once the stay outlasts the model's expected maximum: later
    assert min(after) < 0.6 and after[0] > 0.9


def test_cleaning_scores_below_a_normal_morning(demo: tuple[DemoResult, float]) -> None:
    out = demo[0].out
    normal = _mean([n for _, n in _paper(out / "runs" / "normal" / "normality.csv")])
    cleaning = _mean([n for _, n in _paper(out / "runs" / "cleaning" / "normality.csv")])
    assert cleaning < normal - 0.1
    runs = demo[0].summary["runs"]
    assert list(runs) == ["interrupted", "normal", "cleaning"]
    assert runs["normal"]["mean"]["paper"] == pytest.approx(normal, abs=1e-6)
    assert runs["cleaning"]["mean"]["paper"] == pytest.approx(cleaning, abs=1e-6)


def test_the_summary(demo: tuple[DemoResult, float]) -> None:
    summary: dict[str, Any] = json.loads((demo[0].out / "summary.json").read_text())
    assert summary == demo[0].summary
    assert (summary["scenario"], summary["seed"], summary["period"]) == ("morning", 0, 2.0)
    assert "human_activity" in summary["sources"]
    assert summary["paper"] == ["human_activity:*"]


def test_the_same_seed_gives_the_same_events_and_another_seed_others() -> None:
    scenario = MorningScenario()
    one = scenario.simulate_run("cleaning", 5, frames=False)
    two = scenario.simulate_run("cleaning", 5, frames=False)
    other = scenario.simulate_run("cleaning", 6, frames=False)
    assert one.events == two.events and one.facts == two.facts
    assert one.events != other.events


def test_a_frame_shows_the_person_where_they_are() -> None:
    world = MorningScenario().simulate_run("normal", 0, frames=False).world
    frames = render_kitchen(world, {"door": (0.6, 0.6), "stove": (4.3, 3.0),
                                    "again": (0.6, 0.6)})
    red = np.array(PERSON_COLOUR[:3]) * 255

    def person_columns(image: np.ndarray) -> np.ndarray:
        close = np.abs(image.astype(float) - red).max(axis=2) < 60
        return np.nonzero(close.any(axis=0))[0]

    at_door, at_stove = person_columns(frames["door"]), person_columns(frames["stove"])
    assert at_door.size > 3 and at_stove.size > 3
    assert at_door.mean() < FRAME_SIZE[0] / 2 < at_stove.mean()  # left of the room, right
    assert np.array_equal(frames["door"], frames["again"])  # the same inputs, the same pixels
    assert frames["door"].shape == (FRAME_SIZE[1], FRAME_SIZE[0], 3)
