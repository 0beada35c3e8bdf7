"""The two routine generators against the routine model: how much each shares with it.

:mod:`.generator` is built on the model file's own location sequences (partly circular, as
its docstring says); :mod:`.foreign` is built to share none of them. These tests pin both
statements to the model file, and check the foreign grammar's documented probabilities,
its dwell distribution and where its extra locations land on the kitchen's floor plan.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from kb_expect.io.bundled import bundled_file
from kb_expect.io.world import load_world
from kb_expect.sources.human_activity import DEFAULT_MODEL
from kb_expect.sources.human_activity.foreign import (
    FOREIGN_ACTIVITIES,
    FOREIGN_POINTS,
    SEEN_PLACES,
    ForeignNoise,
    foreign_plan,
    foreign_stops,
)
from kb_expect.sources.human_activity.generator import TRUE_ACTIVITIES, stand_points
from kb_expect.sources.human_activity.locations import LocationMap
from kb_expect.sources.human_activity.model import load_model

MODEL = load_model(DEFAULT_MODEL)
KITCHEN = load_world(bundled_file("kitchen_morning.yaml"))


def _sequence(steps: tuple[tuple[str, float], ...]) -> tuple[str, ...]:
    return tuple(loc for loc, _ in steps)


def test_the_first_generator_uses_the_models_sequences() -> None:
    """What makes the first evaluation partly circular: every activity's locations are the
    model file's, activity by activity."""
    model = {a.name: tuple(s.location for s in a.steps) for a in MODEL.activities}
    assert {a: _sequence(s) for a, s in TRUE_ACTIVITIES.items()} == model


def test_the_foreign_generator_shares_only_eating_at_the_table() -> None:
    model = {tuple(s.location for s in a.steps) for a in MODEL.activities}
    shared = {_sequence(s) for s in FOREIGN_ACTIVITIES.values()} & model
    assert shared == {("table",)}
    # and it goes where the model never does
    used = {loc for steps in FOREIGN_ACTIVITIES.values() for loc, _ in steps}
    assert used - set(MODEL.locations) == set(FOREIGN_POINTS) == {"dishwasher", "bin",
                                                                   "window"}
    assert set(SEEN_PLACES) == set(MODEL.locations) == {r.id for r in KITCHEN.regions()} \
        - {"kitchen"}


def test_foreign_days_are_deterministic_from_the_seed() -> None:
    def day(seed: int) -> list[tuple[str, float]]:
        rng = np.random.default_rng([seed, 4, 0])
        return foreign_stops(foreign_plan(rng), rng, ForeignNoise())

    assert day(1) == day(1)
    assert day(1) != day(2)


def test_the_foreign_grammar_has_its_documented_probabilities() -> None:
    """Counts over 4,000 mornings against the module docstring's probabilities, each within
    four binomial standard deviations."""
    n = 4000
    rng = np.random.default_rng(11)
    plans = [foreign_plan(rng) for _ in range(n)]
    counts: Counter[str] = Counter()
    for plan in plans:
        counts["dishwasher first"] += plan[0] == "empty_dishwasher"
        counts["plants first"] += plan[0] == "water_plants"
        meals = [a for a in plan if a.startswith("prepare_")]
        counts["no breakfast"] += not meals
        counts["toast"] += meals == ["prepare_toast"]
        if meals:
            k = plan.index(meals[0])
            tea = plan.index("make_tea")
            counts["tea before"] += tea == k - 1
            counts["tea between"] += tea == k + 1
            counts["tidied"] += "tidy_up" in plan
        counts["rubbish"] += "take_out_rubbish" in plan
        counts["leaves last"] += plan[-1] == "leave"
    breakfast = n - counts["no breakfast"]
    expected = {"dishwasher first": (0.25, n), "plants first": (0.15, n),
                "no breakfast": (0.1, n), "toast": (0.9 * 0.45, n),
                "tea before": (0.5, breakfast), "tea between": (0.3, breakfast),
                "tidied": (0.7, breakfast), "rubbish": (0.3, n)}
    for key, (p, m) in expected.items():
        assert abs(counts[key] - p * m) <= 4 * math.sqrt(m * p * (1 - p)), key
    assert counts["leaves last"] == n


def test_foreign_dwells_are_gamma_around_the_steps_means() -> None:
    """Without misdetection a toast day's stove stop is the step's own: mean 100 s, and a
    gamma of shape 4 has a coefficient of variation of 1/2."""
    rng = np.random.default_rng(3)
    noise = ForeignNoise(misdetect=0.0)
    stove = [dict(foreign_stops(["prepare_toast"], rng, noise))["stove"] for _ in range(3000)]
    assert np.mean(stove) == pytest.approx(100.0, rel=0.05)
    assert np.std(stove) / np.mean(stove) == pytest.approx(0.5, rel=0.08)
    short = [d for _ in range(500) for _, d in foreign_stops(["leave"], rng, noise)]
    assert min(short) >= 1.0  # cut at 1 s: the tracker sees every stop


def test_misdetection_moves_standing_stops_among_the_seen_places() -> None:
    rng = np.random.default_rng(8)
    noise = ForeignNoise(misdetect=1.0)
    for _ in range(200):
        first = foreign_stops(["make_tea"], rng, noise)[0][0]
        assert first in SEEN_PLACES and first != "sink"  # always moved off the kettle's sink
        assert foreign_stops(["eat_toast"], rng, noise)[0][0] == "table"  # a seated person
    # the foreign places have no region to be misread from: kept as they are
    assert foreign_stops(["water_plants"], rng, noise)[-1][0] == "window"


@pytest.mark.parametrize("name, seen", [("dishwasher", "sink"), ("bin", None),
                                        ("window", None)])
def test_the_foreign_places_on_the_kitchens_floor_plan(name: str, seen: str | None) -> None:
    """The trajectory stands within 0.15 m of a stand point (Tracking.spread): at every
    corner of that square the location rule gives the same answer."""
    where = LocationMap.from_regions(MODEL.locations, KITCHEN.regions())
    x, y = FOREIGN_POINTS[name]
    assert name not in stand_points(KITCHEN.regions())
    for dx in (-0.15, 0.0, 0.15):
        for dy in (-0.15, 0.0, 0.15):
            assert where(x + dx, y + dy) == seen, (dx, dy)
