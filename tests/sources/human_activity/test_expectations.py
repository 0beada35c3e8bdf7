"""The next-location and dwell expectations through a real monitor, at values computed by
hand on the tiny model (tests/sources/human_activity/helpers.py).

By hand (10 Hz samples, the person appears standing in a's region at t = 0):

- Stop 1 at a begins at t = 0. Filter: [0.75, 0, 0.25, 0]. Forecast of the next location
  (a left out): P(b) = 0.625 / 0.9 = 25/36, P(c) = 0.275 / 0.9 = 11/36. Expected maximum
  dwell: 0.75·(10 + 2·2) + 0.25·(4 + 2·1) = 12 s.
- The person is at b from t = 5.1: stop 1 ends at 5.1 (its first sample out of reach, the
  person stays out), stop 2 begins at 5.1 and is known at 5.6.
  - next_location is judged: observed b, raw P = 25/36; pvalue: Σ P(o) ≤ 25/36 = 1.
  - Filter: [0, 0.6, 0, 0.025] / 0.625 = [0, 0.96, 0, 0.04]; dwell maximum
    0.96·(20 + 2·5) + 0.04·(30 + 2·10) = 30.8 s: normality 1 up to 5.1 + 30.8 = 35.9,
    0.5 at 5.1 + 1.5·30.8 = 51.3, 0 from 5.1 + 61.6 = 66.7.
- Or at c from t = 5.1: raw = pvalue = 11/36 (nothing is less likely); filter
  [0, 0.075, 0, 0.2] / 0.275 = [0, 3/11, 0, 8/11]; maximum 3/11·30 + 8/11·50 = 490/11 s.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from kb_expect.sources.human_activity import HumanActivityConfig, HumanActivitySource
from kb_expect.testing import leaf, start, step

from .helpers import stand, write

NEXT = "human_activity:next_location(person_1)"
DWELL = "human_activity:dwell(person_1)"


def _run(tmp_path: Path, mode: str, second: str, until: float):
    model, world = write(tmp_path)
    source = HumanActivitySource(HumanActivityConfig(model=model, mode=mode))
    scene, monitor, first = start(world, source)
    snaps = {}
    for e in stand("a", 0.0, 5.0) + stand(second, 5.1, until):
        snaps[e["t"]] = step(monitor, e)
    return source, monitor, first, snaps


def test_before_any_stop_nothing_is_judged(tmp_path: Path) -> None:
    model, world = write(tmp_path)
    source = HumanActivitySource(HumanActivityConfig(model=model))
    _, monitor, first = start(world, source)
    assert first.normality is None
    assert leaf(first, NEXT).validation.status.value == "unready"
    assert leaf(first, DWELL).validation.status.value == "unready"
    # after the first stop: the dwell is judged, the next location not yet
    for e in stand("a", 0.0, 3.0):
        s = step(monitor, e)
    assert leaf(s, DWELL).normality == 1.0
    assert leaf(s, NEXT).normality is None
    assert monitor.pool.get(DWELL).statement == "person_1 stays at the a at most 12 s"
    assert monitor.pool.get(NEXT).statement == \
        "person_1 stops next where the routine model 'tiny' expects"


@pytest.mark.parametrize("mode, expected", [("raw", 25 / 36), ("pvalue", 1.0)])
def test_next_location_and_dwell_at_b(tmp_path: Path, mode: str, expected: float) -> None:
    source, monitor, _, snaps = _run(tmp_path, mode, "b", 70.0)
    assert leaf(snaps[5.5], NEXT).normality is None          # stop 2 not known yet
    assert math.isclose(leaf(snaps[5.6], NEXT).normality, expected, rel_tol=1e-12)
    assert "observed b" in leaf(snaps[5.6], NEXT).evidence
    b = source.belief("person_1")
    assert b.location == "b" and b.since == 5.1
    assert math.isclose(b.expected_max, 30.8)
    assert math.isclose(b.activities["X"], 0.96)
    for t, want in [(35.9, 1.0), (51.3, 0.5), (66.7, 0.0), (70.0, 0.0)]:
        assert math.isclose(leaf(snaps[t], DWELL).normality, want, abs_tol=1e-9), t
    assert math.isclose(leaf(snaps[43.6], DWELL).normality, 1 - 7.7 / 30.8, abs_tol=1e-9)
    # the root: the mean of the two
    assert math.isclose(snaps[51.3].normality, (expected + 0.5) / 2, abs_tol=1e-9)
    assert snaps[51.3].tree.find(DWELL) is not None
    assert monitor.pool.get(DWELL).subjects == ("person_1", "b")


@pytest.mark.parametrize("mode", ["raw", "pvalue"])
def test_next_location_and_dwell_at_c(tmp_path: Path, mode: str) -> None:
    source, _, _, snaps = _run(tmp_path, mode, "c", 60.0)
    assert math.isclose(leaf(snaps[5.6], NEXT).normality, 11 / 36, rel_tol=1e-12)
    b = source.belief("person_1")
    assert math.isclose(b.expected_max, 490 / 11)
    assert math.isclose(b.activities["Y"], 8 / 11)
    assert leaf(snaps[5.1 + 490 / 11 // 1], DWELL).normality == 1.0  # t = 49.1 < 49.65
    t = round(5.1 + 1.2 * 490 / 11, 1)                                # 58.6
    assert math.isclose(leaf(snaps[t], DWELL).normality, 1 - ((t - 5.1) / (490 / 11) - 1),
                        abs_tol=1e-9)


def test_leaving_stops_the_clock(tmp_path: Path) -> None:
    model, world = write(tmp_path)
    source = HumanActivitySource(HumanActivityConfig(model=model))
    _, monitor, _ = start(world, source)
    # at a from 0 to 18 s (T = 12: 1 - 6/12 = 0.5 when leaving at 18), then walking far
    # from every location
    for e in stand("a", 0.0, 18.0):
        step(monitor, e)
    snap = None
    for k in range(1, 200):
        snap = step(monitor, {"t": 18.0 + k / 10,
                              "agents": {"person_1": {"position": [2.0, 2.0 + k * 0.01, 0]}}})
    node = leaf(snap, DWELL)
    assert math.isclose(node.normality, 1 - (18.1 - 12.0) / 12.0, abs_tol=1e-9)
    assert "then left" in node.evidence
    assert source.belief("person_1").until == 18.1


def test_the_expectations_sit_in_the_human_activity_category(tmp_path: Path) -> None:
    _, monitor, _, snaps = _run(tmp_path, "raw", "b", 6.0)
    tree = snaps[6.0].tree
    cat = tree.find("human activity")
    assert cat is not None and not cat.is_leaf
    person = cat.children[0]
    assert person.name == "person_1"
    assert sorted(c.key for c in person.children) == sorted([DWELL, NEXT])
    for e in monitor.expectations():
        assert e.id.startswith("human_activity:") and e.subjects[0] == "person_1"
        assert e.statement
