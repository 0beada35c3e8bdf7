"""Alerts: thresholds with hysteresis on any node, critical alarms at once."""

from __future__ import annotations

import pytest

from kb_expect import ExpectationCategory, InputError, LogicalExpectation
from kb_expect.expectations.expectation import Expectation, Measurement
from kb_expect.runtime.alerts import AlertRule, AlertTracker


class Level(Expectation):
    """Reads its normality from the scene dict under its id."""

    type = "logical"

    def measure(self, scene, t):  # type: ignore[no-untyped-def]
        return Measurement(scene[self.id], "level")


def tree_at(values: dict[str, float]):  # type: ignore[no-untyped-def]
    root = ExpectationCategory("situation", [
        ExpectationCategory("objects", [Level("t:a", "a"), Level("t:b", "b")]),
        Level("t:smoke", "no smoke", critical=0.5),
    ])
    return root.validate(values, 0.0)


def test_threshold_raises_once_and_clears_only_above_the_upper_bound() -> None:
    tracker = AlertTracker((AlertRule(("situation", "objects"), below=0.5, clear_above=0.7),))
    seq = [1.0, 0.4, 0.45, 0.6, 0.65, 0.75, 0.3]
    states = []
    for i, v in enumerate(seq):
        alerts = tracker.update(float(i), tree_at({"t:a": v, "t:b": v, "t:smoke": 1.0}))
        states.append([a.state for a in alerts if a.kind == "threshold"])
    # raised at 0.4, not again at 0.45; 0.6 and 0.65 sit in the band: no flapping;
    # cleared above 0.7; raised again at 0.3
    assert states == [[], ["raised"], [], [], [], ["cleared"], ["raised"]]


def test_a_tracker_can_start_with_alerts_a_resumed_run_left_raised() -> None:
    rule = AlertRule(("situation", "objects"), below=0.5, clear_above=0.7)
    tracker = AlertTracker((rule,), raised=["situation/objects", "situation/unwatched"])
    assert tracker.active == ["situation/objects"]  # a path no rule watches is dropped
    states = [[a.state for a in tracker.update(float(i), tree_at(
        {"t:a": v, "t:b": v, "t:smoke": 1.0}))] for i, v in enumerate([0.4, 0.6, 0.8])]
    # already raised: 0.4 raises nothing, 0.6 is in the band, 0.8 clears
    assert states == [[], [], ["cleared"]]


def test_critical_alarm_is_raised_at_once_and_cleared_on_recovery() -> None:
    tracker = AlertTracker()
    ok = tracker.update(0.0, tree_at({"t:a": 1.0, "t:b": 1.0, "t:smoke": 1.0}))
    fire = tracker.update(1.0, tree_at({"t:a": 1.0, "t:b": 1.0, "t:smoke": 0.0}))
    still = tracker.update(2.0, tree_at({"t:a": 1.0, "t:b": 1.0, "t:smoke": 0.1}))
    gone = tracker.update(3.0, tree_at({"t:a": 1.0, "t:b": 1.0, "t:smoke": 0.9}))
    assert ok == [] and still == []
    assert [(a.kind, a.state, a.node, a.normality) for a in fire] == \
        [("critical", "raised", "t:smoke", 0.0)]
    assert [(a.state, a.node) for a in gone] == [("cleared", "t:smoke")]
    # the critical leaf also set the root to its value, not the mean 2/3
    assert tree_at({"t:a": 1.0, "t:b": 1.0, "t:smoke": 0.0}).normality == 0.0


def test_unknown_node_neither_raises_nor_clears() -> None:
    tracker = AlertTracker((AlertRule(("situation", "nowhere")),))
    assert tracker.update(0.0, tree_at({"t:a": 0.0, "t:b": 0.0, "t:smoke": 1.0})) == []


def test_bad_rule_is_refused() -> None:
    with pytest.raises(InputError):
        AlertRule(below=0.8, clear_above=0.5)


def test_logical_critical_expectation_in_monitor_tree() -> None:
    smoke = LogicalExpectation("t:no_smoke", "no smoke", holds=False, critical=1.0)
    root = ExpectationCategory("situation", [smoke] + [
        LogicalExpectation(f"t:ok{i}", "fine", holds=True) for i in range(50)])
    tree = root.validate(None, 0.0)
    assert tree.normality == 0.0 and [a.key for a in tree.alarms] == ["t:no_smoke"]
