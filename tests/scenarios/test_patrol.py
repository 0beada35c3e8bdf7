"""The patrol demo (Figures 7 and 8): one real simulation of PatrolScenario (real PyBullet),
written as SPEC files and replayed through a real Session with every available source,
period 2 s, as ``kb-expect demo`` does; the events hold what the robot saw (the door open,
the TV out of the living room, the robot held while navigating), and the paper's curve has
the paper's shape."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import pytest

from kb_expect.io.events import read_events
from kb_expect.io.world import load_world
from kb_expect.runtime.replay import validations
from kb_expect.runtime.session import Session
from kb_expect.scenarios.base import Scenario
from kb_expect.scenarios.outputs import paper_matcher
from kb_expect.scenarios.patrol import DOOR, ROBOT, ROBOT_SPEED, TV, PatrolScenario
from kb_expect.sim.recording import Recording
from kb_expect.tree.nodes import NormalityNode

pytest.importorskip("pybullet")

NAV = f"navigation:arrives({ROBOT})"
PAPER_IDS = {f"geometry:in_region({TV})", f"geometry:not_moving({TV})",
             "geometry:person_allowed(burglar)", f"geometry:door_state({DOOR})", NAV}


@dataclass(frozen=True)
class Point:
    """One validation of the replay: its time, the paper's leaves (id → normality, None
    for unknown) and their known mean."""

    t: float
    leaves: dict[str, float | None]
    paper: float | None


@dataclass(frozen=True)
class Run:
    recording: Recording
    folder: Path
    sources: tuple[str, ...]
    points: tuple[Point, ...]


def _leaves(node: NormalityNode) -> list[NormalityNode]:
    if node.is_leaf:
        return [node]
    return [leaf for child in node.children for leaf in _leaves(child)]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    scenario = PatrolScenario()
    rec = scenario.simulate(0)
    folder = tmp_path_factory.mktemp("patrol")
    world, events = rec.write_world(folder / "world.yaml"), rec.write_events(
        folder / "events.jsonl")
    matcher = paper_matcher(scenario.paper)
    points = []
    with Session(world) as session, events.open(encoding="utf-8") as stream:
        sources = tuple(sorted(s.name for s in session.sources))
        for snap in validations(session.monitor, read_events(stream, session.scene,
                                                             file=events), scenario.period):
            leaves = {leaf.key: leaf.normality for leaf in _leaves(snap.tree)
                      if matcher.match(leaf.key)}
            known = [v for v in leaves.values() if v is not None]
            points.append(Point(snap.t, leaves, sum(known) / len(known) if known else None))
    return Run(rec, folder, sources, tuple(points))


def _moment(run: Run, name: str) -> float:
    return run.recording.moments[name]


def test_it_is_a_scenario() -> None:
    scenario = PatrolScenario()
    assert isinstance(scenario, Scenario)
    assert (scenario.name, scenario.period, scenario.moments) == (
        "patrol", 2.0, ("door_opened", "tv_taken", "blocked"))


def test_the_recording_is_spec_input_replayed_with_every_source(run: Run) -> None:
    scene = load_world(run.folder / "world.yaml")
    assert scene.context["phase"] == "night"
    assert {"geometry", "navigation", "naive_physics"} <= set(run.sources)
    moments = run.recording.moments
    assert list(moments) == ["door_opened", "tv_taken", "blocked"]
    assert 0 < moments["door_opened"] < moments["tv_taken"] <= moments["blocked"]
    last = run.recording.events[-1]["t"]
    # one validation every 2 s of stream time, the first at the first event
    assert len(run.points) == pytest.approx(last / 2.0, abs=2)
    assert all(b.t - a.t >= 1.99 for a, b in zip(run.points, run.points[1:-1]))
    assert last < 90.0  # the demo stays short


def test_the_paper_expectations_are_the_five_named(run: Run) -> None:
    after = [p for p in run.points if p.t > _moment(run, "blocked")]
    assert set(after[0].leaves) == PAPER_IDS
    assert all(set(p.leaves) <= PAPER_IDS for p in run.points)


def test_the_door_opens_in_the_events_when_the_robot_looks(run: Run) -> None:
    opened = _moment(run, "door_opened")
    states = [(e["t"], e["state"][DOOR]) for e in run.recording.events
              if DOOR in e.get("state", {})]
    before = [s for t, s in states if t < opened]
    after = [(t, s) for t, s in states if t >= opened]
    assert before and all(s == {"open": False, "locked": True} for s in before)
    assert after[0][1] == {"open": True, "locked": False}
    assert after[0][0] - opened < 1.0  # the robot was looking at it


def test_the_tv_leaves_the_living_room_in_the_robots_view(run: Run) -> None:
    poses = [(e["t"], e["pose"][TV]["position"]) for e in run.recording.events
             if TV in e.get("pose", {})]
    assert poses[0][1] == pytest.approx([5.2, 0.4, 0.8], abs=0.01)
    outside = [(t, p) for t, p in poses if not 2.0 <= p[0] <= 6.0]
    assert outside, "the sensor never saw the TV out of the living room"
    assert outside[0][0] >= _moment(run, "tv_taken") - 1e-9
    assert 0.0 < outside[-1][1][0] < 2.0 and 0.0 < outside[-1][1][1] < 3.0  # the hallway
    assert outside[-1][1][2] == pytest.approx(1.0, abs=0.01)  # in the burglar's hands


def _robot_track(run: Run) -> list[tuple[float, list[float], object]]:
    """(t, position, navigation report or the string 'none') of each event."""
    return [(e["t"], e["agents"][ROBOT]["position"],
             e["agents"][ROBOT].get("navigation", "none")) for e in run.recording.events]


def test_the_safety_stop_holds_the_navigating_robot(run: Run) -> None:
    blocked = _moment(run, "blocked")
    track = _robot_track(run)
    start = max(t for t, _, nav in track if isinstance(nav, dict) and t <= blocked + 0.5)
    plan = next(nav for t, _, nav in track if t == start)
    assert isinstance(plan, dict)
    path = plan["path"]
    duration = sum(math.dist(a, b) for a, b in zip(path, path[1:])) / ROBOT_SPEED
    held = [(t, p) for t, p, _ in track if blocked <= t <= start + 2 * duration]
    assert held[-1][0] - held[0][0] > 1.5 * duration  # held for more than 1.5 T
    x0, y0 = held[0][1][:2]
    assert max(math.hypot(p[0] - x0, p[1] - y0) for _, p in held) < 0.01
    # ... all that time with its navigation under way: no end reported
    assert not any(nav is None for t, _, nav in track if start < t <= start + 2 * duration)


def test_the_navigation_expectation_exists_only_while_navigating(run: Run) -> None:
    track = _robot_track(run)
    navigating = [False]
    status = []
    for t, _, nav in track:
        if nav != "none":
            navigating.append(isinstance(nav, dict))
        status.append((t, navigating[-1]))
    for point in run.points:
        now = [n for t, n in status if t <= point.t + 1e-9][-1]
        assert (NAV in point.leaves) == now, point.t
    assert any(NAV in p.leaves for p in run.points)
    assert any(NAV not in p.leaves for p in run.points)


def test_the_paper_curve_has_the_papers_shape(run: Run) -> None:
    door, taken = _moment(run, "door_opened"), _moment(run, "tv_taken")
    curve = [(p.t, p.paper) for p in run.points]
    assert all(v is not None for _, v in curve)
    before = [v for t, v in curve if t < door]
    assert len(before) >= 5 and all(v == 1.0 for v in before)
    between = [v for t, v in curve if door + 1.0 < t < taken]
    assert between and max(between) <= 0.8  # the open door, then the person in the hallway
    assert min(between) < 0.75
    after = [v for t, v in curve if t > taken + 1.0]
    assert after and max(after) < min(between)  # the TV moved and left the living room
    # never 0 while the navigation works, and falling as the held navigation decays
    assert all(p.paper > 0 for p in run.points if p.leaves.get(NAV) == 1.0)
    navs = [(p.t, p.leaves[NAV]) for p in run.points if p.t > taken and NAV in p.leaves]
    values = [v for _, v in navs]
    assert values[0] == 1.0 and values[-1] == 0.0
    assert values == sorted(values, reverse=True)
    paper_after = [v for t, v in curve if t > taken + 1.0]
    assert paper_after == sorted(paper_after, reverse=True)
    assert paper_after[0] == pytest.approx(0.2) and paper_after[-1] == 0.0


def test_the_frames_of_the_key_moments(run: Run) -> None:
    frames = run.recording.frames
    assert sorted(frames) == ["blocked", "door_open", "patrolling", "tv_carried"]
    for image in frames.values():
        assert image.shape == (360, 480, 3) and image.dtype.name == "uint8"
    assert (frames["patrolling"] != frames["blocked"]).any()


def test_the_same_seed_gives_the_same_events_and_another_seed_others(run: Run) -> None:
    again = PatrolScenario().simulate(0)
    assert again.events == run.recording.events
    assert again.moments == run.recording.moments and again.world == run.recording.world
    other = PatrolScenario().simulate(1)
    assert other.events != run.recording.events
    assert list(other.moments) == ["door_opened", "tv_taken", "blocked"]
