"""The kitchen scenario (Figures 5 and 6): simulated once, replayed through the real monitor.

One simulation (seed 0) per module; its world and events are written with the recording's
writers and replayed as ``kb-expect replay DIR/world.yaml DIR/events.jsonl --period 2`` does,
with geometry alone and with every available source.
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


def test_objects_really_fell_by_physics(recording: Recording) -> None:
    world = {e["id"]: e for e in recording.world["entities"]}
    # the last pose the robot perceived of each object, from the simulation
    last: dict[str, list[float]] = {}
    for event in recording.events:
        for id, pose in event.get("pose", {}).items():
            last[id] = pose["position"]
    fallen = [o for o in OBJECTS if last[o][2] < 0.2]
    assert fallen, "nothing fell"
    assert len(fallen) < len(OBJECTS)  # the table did not go over with everything
    assert sorted(fallen) == recording.facts["fell"]
    for o in fallen:  # each started on the table top
        assert world[o]["pose"]["position"][2] > 0.75
    # the table stands again (upright, within its 5° tolerance) where the push left it
    table = recording.facts["final_poses"]["table"]
    qx, qy = table["orientation"][:2]
    assert 2 * math.degrees(math.asin(math.hypot(qx, qy))) < 5.0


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


def test_a_fallen_object_is_first_seen_on_the_floor_only_after_the_turn(
        recording: Recording) -> None:
    turn = recording.moments["turn"]
    first_on_floor: dict[str, float] = {}
    for event in recording.events:
        for id, pose in event.get("pose", {}).items():
            if id in OBJECTS and pose["position"][2] < 0.2:
                first_on_floor.setdefault(id, event["t"])
    assert first_on_floor
    assert any(t > turn for t in first_on_floor.values())
    # and it was out of view in between: frames after the bump that do not see it
    late = min(first_on_floor, key=lambda o: -first_on_floor[o])
    unseen = [e["t"] for e in recording.events
              if recording.moments["bump"] + 3 < e["t"] < turn and late not in e["seen"]]
    assert unseen


def test_the_paper_curve_has_the_papers_shape(
        recording: Recording, curve: list[tuple[float, float | None, float | None]]) -> None:
    bump, turn = recording.moments["bump"], recording.moments["turn"]
    paper = [(t, p) for t, p, _ in curve]
    assert all(p is not None for _, p in paper)
    before = [p for t, p in paper if t <= bump]
    between = [p for t, p in paper if bump < t <= turn]
    after = [p for t, p in paper if t > turn]
    assert before and all(p == 1.0 for p in before)
    assert between[0] < 1.0  # it saw objects moving at the bump
    plateau = between[-1]
    assert plateau < 1.0
    # a plateau: out of view, the verdicts stay until the turn
    assert sum(1 for p in between if p == plateau) >= 4
    low = min(after)
    assert low < plateau  # the further drop when it turns round
    final = after[-1]
    assert low < final < 1.0  # the rise at the end; not_on_floor stays violated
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
