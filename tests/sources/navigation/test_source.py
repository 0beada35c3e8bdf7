"""The navigation source through a real Session and monitor: the expected duration from the
path and the speed, the step and linear decays, a replan, the end, and the decay option."""

from __future__ import annotations

from typing import Any

import pytest

from kb_expect import Session
from kb_expect.sources.navigation import NavigationConfig, NavigationSource
from kb_expect.testing import leaf

from .worlds import PATH, end, start, world

ID = "navigation:arrives(robot)"


def _normality(session: Session, t: float) -> float | None:
    return leaf(session.validate(t), ID).normality


def _ids(session: Session, t: float) -> set[str]:
    snap = session.validate(t)
    return {node.key for _, node in snap.tree.walk() if node.is_leaf}


@pytest.mark.parametrize(("speed", "expected"), [(0.5, 10.0), (None, 5.0 / 0.3)])
def test_the_duration_is_the_path_length_over_the_speed(speed: float | None,
                                                        expected: float) -> None:
    with Session(world(speed), [NavigationSource()]) as session:
        session.feed(start(10.0))
        (e,) = session.expectations()
        assert e["id"] == ID and e["type"] == "temporal" and e["subjects"] == ["robot"]
        shown = 0.5 if speed else 0.3
        assert e["statement"] == (f"robot reaches wp_2 within {expected:.1f} s "
                                  f"(5.0 m at {shown:g} m/s)")
        # exactly at T still 1, just after it the first step
        assert _normality(session, 10.0 + expected) == 1.0
        assert _normality(session, 10.0 + expected * 1.01) == 0.75


def test_step_decay_at_the_original_systems_points() -> None:
    T = 10.0  # 5 m at 0.5 m/s
    with Session(world(0.5), [NavigationSource()]) as session:
        session.feed(start(0.0))
        got = [_normality(session, k * T) for k in (0.5, 1.0, 1.2, 1.3, 1.6, 2.1)]
    assert got == [1.0, 1.0, 0.75, 0.5, 0.25, 0.0]


@pytest.mark.parametrize("how", ["config", "context"])
def test_linear_decay_by_config_or_by_the_worlds_context(how: str) -> None:
    T = 10.0
    source = NavigationSource(NavigationConfig(decay="linear")) if how == "config" else \
        NavigationSource()
    w = world(0.5, navigation_decay="linear") if how == "context" else world(0.5)
    with Session(w, [source]) as session:
        session.feed(start(0.0))
        got = [_normality(session, k * T) for k in (1.0, 1.2, 1.3, 1.6, 2.1)]
        evidence = leaf(session.validate(1.5 * T), ID).evidence
    assert got == pytest.approx([1.0, 0.8, 0.7, 0.4, 0.0])
    assert "linear decay past T" in evidence


def test_the_context_wins_over_the_config_and_an_event_can_change_it() -> None:
    source = NavigationSource(NavigationConfig(decay="linear"))
    with Session(world(0.5, navigation_decay="step"), [source]) as session:
        session.feed(start(0.0))
        assert _normality(session, 12.0) == 0.75  # step
        session.feed({"t": 12.0, "context": {"navigation_decay": "linear"}})
        assert _normality(session, 12.0) == pytest.approx(0.8)


def test_a_bad_decay_in_the_context_fails_the_source_naming_the_field() -> None:
    with Session(world(0.5, navigation_decay="cubic"), [NavigationSource()]) as session:
        session.feed(start(0.0))
        node = leaf(session.validate(1.0), "navigation:source")
    assert node.normality is None
    assert "context.navigation_decay: must be 'step' or 'linear', got 'cubic'" in node.evidence


def test_a_replan_keeps_the_elapsed_time_and_uses_the_new_remaining_length() -> None:
    # 5 m at 0.5 m/s: T = 10 s from t = 0. At t = 6 the robot is stuck behind a chair
    # at (3, 3) and replans a detour of 4 m: T = 6 + 4 / 0.5 = 14 s, still from t = 0.
    detour = [[3.0, 3.0], [4.0, 3.0], [4.0, 5.0], [3.0, 5.0]]
    with Session(world(0.5), [NavigationSource()]) as session:
        session.feed(start(0.0))
        assert _normality(session, 6.0) == 1.0
        session.feed(start(6.0, detour, position=[3.0, 3.0, 0.0]))
        session.validate(6.0)  # regenerates: what the source holds now
        (e,) = session.expectations()
        assert e["id"] == ID  # the same expectation, adapted
        assert e["statement"] == ("robot reaches wp_2 within 14.0 s (6.0 s so far, then "
                                  "4.0 m at 0.5 m/s as replanned at t = 6 s)")
        # without the replan t = 13 would be 1.3T of 10 s (0.5); now it is within T
        assert _normality(session, 13.0) == 1.0
        assert _normality(session, 14.0) == 1.0
        assert _normality(session, 16.0) == 0.75   # 16 / 14 = 1.14
        assert _normality(session, 22.0) == 0.25   # 1.57
        assert _normality(session, 29.0) == 0.0    # 2.07
        evidence = leaf(session.validate(29.0), ID).evidence
    assert evidence.startswith("29.0 s elapsed of T = 14.0 s, step decay past T")
    assert "4.0 m of the 4.0 m path left (0.00 m from the path)" in evidence


def test_a_replan_along_the_rest_of_the_path_changes_nothing() -> None:
    # the robot keeps its schedule: at t = 4 it is 2 m along (at the corner) and replans
    # the 3 m that are left: T stays 4 + 3 / 0.5 = 10 s, every normality as without it
    rest = [[3.0, 2.0], [3.0, 5.0]]
    times = [5.0, 10.0, 11.0, 13.0, 14.0, 16.0, 19.0, 21.0]
    with Session(world(0.5), [NavigationSource()]) as session:
        session.feed(start(0.0))
        session.validate(2.0)
        session.feed(start(4.0, rest, position=[3.0, 2.0, 0.0]))
        replanned = [_normality(session, t) for t in times]
    with Session(world(0.5), [NavigationSource()]) as session:
        session.feed(start(0.0))
        plain = [_normality(session, t) for t in times]
    assert replanned == plain == [1.0, 1.0, 0.75, 0.5, 0.5, 0.25, 0.25, 0.0]


def test_a_new_goal_starts_a_new_navigation() -> None:
    back = [[3.0, 5.0], [3.0, 2.0], [1.0, 2.0]]
    with Session(world(0.5), [NavigationSource()]) as session:
        session.feed(start(0.0))
        assert _normality(session, 12.0) == 0.75
        session.feed(start(12.0, back, goal="wp_1"))
        session.validate(12.0)
        (e,) = session.expectations()
        assert e["statement"] == "robot reaches wp_1 within 10.0 s (5.0 m at 0.5 m/s)"
        assert _normality(session, 12.0) == 1.0
        assert _normality(session, 22.0) == 1.0
        assert _normality(session, 23.0) == 0.75


def test_the_end_removes_it_and_a_standing_robot_has_none() -> None:
    with Session(world(0.5), [NavigationSource()]) as session:
        assert session.expectations() == []  # standing at wp_1 from the start
        assert ID not in _ids(session, 0.0)
        session.feed(start(1.0))
        assert ID in _ids(session, 2.0)
        session.feed(end(9.0, position=[3.0, 5.0, 0.0]))
        assert ID not in _ids(session, 9.0)
        assert session.expectations() == []
        assert ID not in _ids(session, 40.0)  # standing at wp_2, long after T
        session.feed({"t": 41.0, "agents": {"robot": {"position": [3.0, 5.0, 0.0],
                                                       "navigation": None}}})
        assert ID not in _ids(session, 41.0)
        assert session.expectations() == []


def test_the_evidence_names_elapsed_time_t_and_the_path_left() -> None:
    with Session(world(0.5), [NavigationSource()]) as session:
        session.feed(start(0.0))
        session.feed({"t": 3.0, "agents": {"robot": {"position": [2.5, 2.1, 0.0]}}})
        evidence = leaf(session.validate(3.0), ID).evidence
    # 1.5 m along the first leg: 0.5 m of it and the 3 m leg left
    assert evidence == ("3.0 s elapsed of T = 10.0 s; 3.5 m of the 5.0 m path left "
                        "(0.10 m from the path)")


def test_it_is_validated_at_every_validation_without_events() -> None:
    with Session(world(0.5), [NavigationSource()]) as session:
        session.feed(start(0.0))
        got = [_normality(session, t) for t in (11.0, 14.0, 18.0, 25.0)]
    assert got == [0.75, 0.5, 0.25, 0.0]


def test_a_point_goal_and_a_one_point_path() -> None:
    with Session(world(0.5), [NavigationSource()]) as session:
        session.feed(start(0.0, [[1.0, 2.0]], goal=[1.0, 2.0]))
        (e,) = session.expectations()
        # at the goal already: T is the least duration, 1 s
        assert e["statement"] == "robot reaches (1, 2) within 1.0 s (0.0 m at 0.5 m/s)"
        assert _normality(session, 1.0) == 1.0
        assert _normality(session, 1.2) == 0.75


def test_two_robots_each_their_own() -> None:
    w: dict[str, Any] = world(0.5)
    w["agents"].append({"id": "robot_2", "type": "Robot", "position": [0, 0, 0]})
    with Session(w, [NavigationSource()]) as session:
        session.feed(start(0.0))
        session.feed({"t": 1.0, "agents": {"robot_2": {"navigation": {
            "goal": [0.0, 3.0], "path": [[0.0, 0.0], [0.0, 3.0]]}}}})
        ids = sorted(e["id"] for e in session.expectations())
        assert ids == [ID, "navigation:arrives(robot_2)"]
        snap = session.validate(11.0)  # robot: 11 s of 10; robot_2: 10 s of 3 m / 0.3 m/s
        assert leaf(snap, ID).normality == 0.75
        assert leaf(snap, "navigation:arrives(robot_2)").normality == 1.0


def test_the_config_is_checked() -> None:
    from kb_expect.errors import InputError

    with pytest.raises(InputError, match="decay: must be 'step' or 'linear'"):
        NavigationConfig(decay="steps")
    with pytest.raises(InputError, match="default_speed: must be a positive number"):
        NavigationConfig(default_speed=0.0)


def test_the_source_is_registered() -> None:
    from kb_expect.plugins.registry import SourceRegistry

    registry = SourceRegistry()
    assert "navigation" in registry.names()
    assert isinstance(registry.create("navigation"), NavigationSource)


def test_path_constant_is_five_metres() -> None:  # the worlds module's arithmetic
    from kb_expect.scene.graph import Navigation

    assert Navigation.plan("wp_2", PATH, 0.0).length == 5.0
