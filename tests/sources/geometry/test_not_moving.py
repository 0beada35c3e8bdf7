"""``geometry:not_moving(X)``: the paper's transient rule, through a real monitor.

X has not moved between its previous detection and its latest one. Each test builds a real
world file, watches it with the :class:`GeometrySource` in a :class:`Session`'s monitor, feeds
event lines and reads the validated tree.
"""

from __future__ import annotations

from pathlib import Path

from kb_expect import Session, testing
from kb_expect.runtime.monitor import Monitor, Snapshot
from kb_expect.sources.geometry import GeometrySource
from kb_expect.testing import leaf, step

WORLD = """\
format: kb-expect/world@1
name: table_top
entities:
  - id: counter
    type: Table
    pose: {position: [3.0, 0.0, 0.45]}
    shape: {box: {size: [1.0, 0.6, 0.9]}}
    mass: 0
  - id: table
    type: Table
    pose: {position: [1.0, 1.0, 0.725]}
    shape: {box: {size: [1.2, 0.8, 0.05]}}
    mass: 12.0
  - id: cup
    type: Cup
    pose: {position: [1.0, 1.0, 0.80]}
    shape: {cylinder: {radius: 0.04, height: 0.10}}
    mass: 0.2
  - id: plate
    type: Plate
    pose: {position: [0.7, 1.0, 0.76]}
    shape: {cylinder: {radius: 0.12, height: 0.02}}
    mass: 0.4
agents:
  - {id: anna, type: Person, position: [5.0, 3.0, 0.0]}
"""

CUP = "geometry:not_moving(cup)"


def start(tmp_path: Path) -> tuple[Monitor, Snapshot]:
    path = tmp_path / "table_top.yaml"
    path.write_text(WORLD, encoding="utf-8")
    monitor = Session(path, [GeometrySource()]).monitor
    return monitor, monitor.validate()


def seen(t: float, **poses: list[float]) -> dict[str, object]:
    """A perception frame that detects each named body at a position."""
    return {"t": t, "pose": {id: {"position": p} for id, p in poses.items()},
            "seen": sorted(poses)}


def test_it_is_generated_for_movable_bodies_only(tmp_path: Path) -> None:
    _, snap = start(tmp_path)
    got = {n.key for _, n in snap.tree.walk() if n.is_leaf}
    assert {CUP, "geometry:not_moving(plate)", "geometry:not_moving(table)"} <= got
    assert "geometry:not_moving(counter)" not in got  # fixed: fixed_in_place instead
    assert "geometry:fixed_in_place(counter)" in got
    assert leaf(snap, CUP).normality == 1.0


def test_moved_between_two_detections_is_violated_then_still_holds_again(
        tmp_path: Path) -> None:
    monitor, _ = start(tmp_path)
    snap = step(monitor, seen(1.0, cup=[1.0, 1.0, 0.80]))  # where the world file has it
    assert leaf(snap, CUP).normality == 1.0
    snap = step(monitor, seen(2.0, cup=[1.3, 1.1, 0.80]))  # 0.316 m further
    node = leaf(snap, CUP)
    assert node.normality == 0.0
    assert "0.316 m" in node.evidence and "t = 1 s and 2 s" in node.evidence
    (violation,) = [v for v in snap.violations if v.node.key == CUP]
    assert violation.path[1:3] == ("geometry", "not_moving")  # its rule's category
    # still between the next two detections: it holds again (the anchored rule would not)
    snap = step(monitor, seen(3.0, cup=[1.3, 1.1, 0.80]))
    assert leaf(snap, CUP).normality == 1.0
    assert "still" in leaf(snap, CUP).evidence
    assert leaf(snap, "geometry:unmoved_unattended(cup)").normality == 0.0


def test_a_body_not_seen_keeps_its_last_verdict(tmp_path: Path) -> None:
    monitor, _ = start(tmp_path)
    step(monitor, seen(1.0, cup=[1.0, 1.0, 0.80], plate=[0.7, 1.0, 0.76]))
    snap = step(monitor, seen(2.0, cup=[1.0, 1.4, 0.80], plate=[0.7, 1.0, 0.76]))
    assert leaf(snap, CUP).normality == 0.0
    # frames that detect only the plate, and one with nothing: the cup keeps "moved"
    for t in (3.0, 4.0, 5.0):
        snap = step(monitor, seen(t, plate=[0.7, 1.0, 0.76]))
        assert leaf(snap, CUP).normality == 0.0
        assert leaf(snap, "geometry:not_moving(plate)").normality == 1.0
    snap = step(monitor, {"t": 6.0})
    assert leaf(snap, CUP).normality == 0.0
    # the plate moves while the cup is away; then the cup is seen where it was: it holds
    snap = step(monitor, seen(7.0, cup=[1.0, 1.4, 0.80], plate=[0.5, 1.0, 0.76]))
    assert leaf(snap, CUP).normality == 1.0
    assert leaf(snap, "geometry:not_moving(plate)").normality == 0.0


def test_a_sighting_without_a_pose_is_a_detection_where_it_was(tmp_path: Path) -> None:
    monitor, _ = start(tmp_path)
    step(monitor, seen(1.0, cup=[1.5, 1.0, 0.80]))
    assert leaf(monitor.validate(), CUP).normality == 0.0  # moved from its world-file pose
    snap = step(monitor, {"t": 2.0, "seen": ["cup"]})
    assert leaf(snap, CUP).normality == 1.0


def test_within_the_movement_tolerances_is_not_a_move(tmp_path: Path) -> None:
    monitor, _ = start(tmp_path)
    # 1.5 cm and a 4° turn: inside 2 cm / 5°
    snap = step(monitor, {"t": 1.0, "pose": {"cup": {
        "position": [1.015, 1.0, 0.80], "orientation": [0.0, 0.0, 0.0349, 0.9994]}},
        "seen": ["cup"]})
    assert leaf(snap, CUP).normality == 1.0
    # a 10° turn in place is a move
    snap = step(monitor, {"t": 2.0, "pose": {"cup": {
        "position": [1.015, 1.0, 0.80], "orientation": [0.0, 0.0, 0.1219, 0.9925]}},
        "seen": ["cup"]})
    assert leaf(snap, CUP).normality == 0.0


def test_a_person_near_does_not_excuse_a_move(tmp_path: Path) -> None:
    """Unlike ``unmoved_unattended``: anna comes to the table, and the cup she moves is
    still a move between two detections."""
    monitor, _ = start(tmp_path)
    step(monitor, {"t": 0.5, "agents": {"anna": {"position": [1.2, 1.5, 0.0]}}})
    snap = step(monitor, seen(1.0, cup=[1.2, 1.2, 0.80]))
    assert leaf(snap, CUP).normality == 0.0
    assert leaf(snap, "geometry:unmoved_unattended(cup)").normality == 1.0


def test_each_monitor_keeps_its_own_detections(tmp_path: Path) -> None:
    first, _ = start(tmp_path)
    step(first, seen(1.0, cup=[1.5, 1.0, 0.80]))
    second, snap = start(tmp_path)
    assert leaf(snap, CUP).normality == 1.0
    assert leaf(testing.step(second, seen(1.0, cup=[1.0, 1.0, 0.80])), CUP).normality == 1.0
    assert leaf(first.validate(), CUP).normality == 0.0


def test_an_added_body_starts_from_the_pose_it_was_added_at(tmp_path: Path) -> None:
    monitor, _ = start(tmp_path)
    snap = step(monitor, {"t": 1.0, "add": [{
        "id": "bowl", "type": "Bowl", "pose": {"position": [1.2, 0.8, 0.78]},
        "shape": {"cylinder": {"radius": 0.07, "height": 0.06}}, "mass": 0.3}]})
    assert leaf(snap, "geometry:not_moving(bowl)").normality == 1.0
    snap = step(monitor, seen(2.0, bowl=[1.2, 0.8, 0.78]))
    assert leaf(snap, "geometry:not_moving(bowl)").normality == 1.0
    snap = step(monitor, seen(3.0, bowl=[1.2, 0.5, 0.78]))
    assert leaf(snap, "geometry:not_moving(bowl)").normality == 0.0
    snap = step(monitor, {"t": 4.0, "remove": ["bowl"]})
    assert snap.tree.find("geometry:not_moving(bowl)") is None
