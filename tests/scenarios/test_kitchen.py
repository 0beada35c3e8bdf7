"""The kitchen scenario (Figures 5 and 6): simulated once, replayed through the real monitor.

One simulation (seed 0) per module; its world and events are written with the recording's
writers and replayed as ``kb-expect replay DIR/world.yaml DIR/events.jsonl --period 2`` does,
with geometry alone and with every available source. What is asserted is the issue's
picture: three to five of the seven objects end on the floor by physics (the table stands);
the sensor sees some of them move at the bump and not others; looking back at the table
before the turn it sees the table and what stayed on it lying still; after the turn it sees
more on the floor; the paper's curve is 1 before the bump, drops, holds a plateau, drops
further after the turn and rises slightly (by 0.2 at most) at the end to
1 - (objects on the floor) / 15, no higher than the plateau.
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("pybullet")

from kb_expect import Session  # noqa: E402
from kb_expect.runtime.replay import json_line, replay  # noqa: E402
from kb_expect.scenarios.kitchen import OBJECTS, KitchenScenario  # noqa: E402
from kb_expect.scenarios.outputs import paper_matcher, paper_normality  # noqa: E402
from kb_expect.sim.recording import Recording  # noqa: E402

SCENARIO = KitchenScenario()


@pytest.fixture(scope="module")
def recording() -> Recording:
    return SCENARIO.simulate(0)


@pytest.fixture(scope="module")
def files(recording: Recording, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("kitchen")
    return (recording.write_world(folder / "world.yaml"),
            recording.write_events(folder / "events.jsonl"))


def _replay(files: tuple[Path, Path], sources: list[str] | None
            ) -> tuple[list[tuple[float, float | None, float | None]], list[str], str]:
    """``(t, paper, root)`` of each validation, the sources used, and the JSON lines."""
    world, events = files
    matcher = paper_matcher(SCENARIO.paper)
    rows: list[tuple[float, float | None, float | None]] = []
    with Session(str(world), sources) as session:
        names = sorted(s.name for s in session.sources)

        def line(snap: Any) -> str:
            rows.append((snap.t, paper_normality(snap.tree, matcher), snap.normality))
            return json_line(snap)

        out = io.StringIO()
        replay(session, events, period=SCENARIO.period, render=line, stream=out)
    return rows, names, out.getvalue()


@pytest.fixture(scope="module")
def curve(files: tuple[Path, Path]) -> list[tuple[float, float | None, float | None]]:
    return _replay(files, ["geometry"])[0]


def test_the_paper_patterns_name_the_fifteen_expectations(files: tuple[Path, Path]) -> None:
    with Session(str(files[0]), ["geometry"]) as session:
        tree = session.validate().tree
        ids = {n.key for _, n in tree.walk() if n.is_leaf}
    matcher = paper_matcher(SCENARIO.paper)
    paper = sorted(i for i in ids if matcher.match(i))
    assert len(paper) == 15
    assert {i for i in paper if i.startswith("geometry:not_on_floor(")} == {
        f"geometry:not_on_floor({o})" for o in OBJECTS}
    assert "geometry:not_moving(table)" in paper
    assert len(OBJECTS) == 7


def test_three_to_five_objects_fell_by_physics(recording: Recording) -> None:
    world = {e["id"]: e for e in recording.world["entities"]}
    final = recording.facts["final_poses"]
    # on the floor: the centre lower than any place on the table (top 0.75 m, tallest 0.29 m)
    fallen = sorted(o for o in OBJECTS if final[o]["position"][2] < 0.3)
    assert 3 <= len(fallen) <= 5, fallen
    assert fallen == recording.facts["fell"]
    for o in fallen:  # each started on the table top
        assert world[o]["pose"]["position"][2] > 0.75
    for o in set(OBJECTS) - set(fallen):  # the others are still on it
        assert final[o]["position"][2] > 0.75
    # the last pose the robot perceived of each fallen object is on the floor too
    last: dict[str, list[float]] = {}
    for event in recording.events:
        for id, pose in event.get("pose", {}).items():
            last[id] = pose["position"]
    assert all(last[o][2] < 0.3 for o in fallen)
    # the table stands again (upright, within its 5° tolerance) where the push left it
    table = final["table"]
    qx, qy = table["orientation"][:2]
    assert 2 * math.degrees(math.asin(math.hypot(qx, qy))) < 5.0
    assert table["position"][2] == pytest.approx(0.73, abs=0.005)


def test_the_table_was_hit_at_bump(recording: Recording) -> None:
    bump = recording.moments["bump"]
    start = recording.world["entities"]
    table0 = next(e for e in start if e["id"] == "table")["pose"]["position"]
    before = [e["pose"]["table"]["position"] for e in recording.events
              if e["t"] <= bump and "table" in e.get("pose", {})]
    after = [e["pose"]["table"]["position"] for e in recording.events
             if bump < e["t"] <= bump + 3.0 and "table" in e.get("pose", {})]
    assert before and after, "the sensor saw the table before and after the bump"
    assert all(math.dist(p, table0) < 0.005 for p in before)
    assert max(math.dist(p, table0) for p in after) > 0.02  # pushed: beyond the 2 cm rule
    assert 1.0 < bump < recording.moments["turn"]


def _moved_in_view(recording: Recording, since: float, until: float) -> set[str]:
    """The objects the sensor saw at two detections more than 2 cm apart in (since, until]."""
    last: dict[str, list[float]] = {e["id"]: e["pose"]["position"]
                                    for e in recording.world["entities"]}
    moved: set[str] = set()
    for event in recording.events:
        for id, pose in event.get("pose", {}).items():
            if id in OBJECTS and since < event["t"] <= until and math.dist(
                    pose["position"], last[id]) > 0.02:
                moved.add(id)
            last[id] = pose["position"]
    return moved


def _seen_on_floor(recording: Recording, since: float, until: float) -> set[str]:
    """The objects the sensor saw on the floor in (since, until]."""
    return {id for e in recording.events if since < e["t"] <= until
            for id, pose in e.get("pose", {}).items()
            if id in OBJECTS and pose["position"][2] < 0.3}


def test_the_sensor_sees_some_objects_move_at_the_bump_and_more_on_the_floor_after_the_turn(
        recording: Recording) -> None:
    bump, turn = recording.moments["bump"], recording.moments["turn"]
    fallen = set(recording.facts["fell"])
    # at the bump: some objects seen moving, not all of them
    seen_moving = _moved_in_view(recording, bump, bump + 3.0)
    assert seen_moving and seen_moving != set(OBJECTS)
    # then out of view until the turn: fallen objects among them
    unseen = set(OBJECTS) - {i for e in recording.events
                             if bump + 3.0 < e["t"] <= turn for i in e["seen"]}
    assert fallen & unseen
    # on the floor: every fallen object seen there after the turn, more than before it
    before, after = _seen_on_floor(recording, -1.0, turn), _seen_on_floor(
        recording, turn, math.inf)
    assert after == fallen
    assert len(after) > len(before)


def test_the_robot_sees_the_table_still_again_before_the_turn(recording: Recording) -> None:
    # the look back: the table and the objects that stayed on it, each seen at two detections
    # less than 1 mm apart, at their final places, after the bump and before the turn
    bump, turn = recording.moments["bump"], recording.moments["turn"]
    final = recording.facts["final_poses"]
    stayed = {"table", *(o for o in OBJECTS if o not in recording.facts["fell"])}
    seen: dict[str, list[list[float]]] = {id: [] for id in stayed}
    for event in recording.events:
        if bump + 3.0 < event["t"] <= turn:
            for id in stayed & set(event.get("pose", {})):
                seen[id].append(event["pose"][id]["position"])
    for id, positions in seen.items():
        assert len(positions) >= 2, id
        assert math.dist(positions[-1], positions[-2]) < 0.001, id
        assert math.dist(positions[-1], final[id]["position"]) < 0.001, id


def test_the_paper_curve_has_the_papers_shape(
        recording: Recording, curve: list[tuple[float, float | None, float | None]]) -> None:
    bump, turn = recording.moments["bump"], recording.moments["turn"]
    paper = [(t, p) for t, p, _ in curve]
    assert all(p is not None for _, p in paper)
    values = [p for _, p in paper]
    before = [p for t, p in paper if t <= bump]
    between = [p for t, p in paper if bump < t <= turn]
    after = [p for t, p in paper if t > turn]
    assert before and all(p == 1.0 for p in before)  # 1 before the bump
    assert between[0] < 1.0  # the drop: it saw objects move at the bump
    plateau = between[-1]  # a plateau: out of view, the verdicts stay until the turn
    assert sum(1 for p in between if abs(p - plateau) < 1e-9) >= 2
    low = min(after)
    assert low < plateau and low == min(values)  # the further drop, after the turn
    final = after[-1]
    assert low < final <= plateau  # the slight rise at the end, to no more than the plateau
    assert final - low <= 0.2 + 1e-9  # slight: three expectations of the fifteen at most
    # at the end every object lies still and seen: only not_on_floor of the fallen is violated
    assert final == pytest.approx(1 - len(recording.facts["fell"]) / 15)
    assert after.index(low) < len(after) - 1


def test_every_source_replays_it(files: tuple[Path, Path],
                                 curve: list[tuple[float, float | None, float | None]]) -> None:
    rows, names, lines = _replay(files, None)
    assert {"geometry", "naive_physics", "navigation"} <= set(names)
    assert len(rows) == len(curve)
    # the paper's curve is the geometry source's alone: the same with every source
    assert [p for _, p, _ in rows] == [p for _, p, _ in curve]
    assert all(r is not None and 0.0 <= r <= 1.0 for _, _, r in rows)
    assert '"t": 0.0' in lines.splitlines()[0]


def test_the_same_seed_gives_the_same_events(recording: Recording, tmp_path: Path) -> None:
    again = SCENARIO.simulate(0)
    a = recording.write_events(tmp_path / "a.jsonl").read_bytes()
    b = again.write_events(tmp_path / "b.jsonl").read_bytes()
    assert a == b
    assert again.moments == recording.moments
    assert set(again.frames) == {"before", "bump", "turn", "end"}
    for frame in again.frames.values():
        assert frame.dtype.name == "uint8" and frame.ndim == 3 and frame.shape[2] == 3
