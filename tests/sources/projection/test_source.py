"""The projection source in the monitor: stays and ends_near, re-validation when poses
arrive, projection only when the scene changed in a way that matters, determinism."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kb_expect.cli.main import main
from kb_expect.expectations.status import Status
from kb_expect.io.events import parse_event
from kb_expect.io.world import load_world
from kb_expect.runtime.monitor import Monitor
from kb_expect.scene.graph import Entity
from kb_expect.scene.shapes import Shape
from kb_expect.scene.transforms import Pose
from kb_expect.tree.nodes import NormalityNode

from .helpers import CUP, TABLE, TABLE_TOP, body, write_world

pytest.importorskip("pybullet")
pytest.importorskip("trimesh")

from kb_expect.sources.projection import ProjectionConfig, ProjectionSource  # noqa: E402

CONFIG = ProjectionConfig(samples=4, horizon=1.5)
SCENE = [TABLE, body("cup_float", "Cup", [1.0, 1.0, 1.2], CUP, 0.2),
         body("cup_rest", "Cup", [1.3, 1.0, TABLE_TOP + 0.05], CUP, 0.2)]


def leaf(tree: NormalityNode, key: str) -> NormalityNode:
    node = next((n for _, n in tree.walk() if n.key == key), None)
    assert node is not None, key
    return node


def monitor(tmp_path: Path, config: ProjectionConfig = CONFIG) -> tuple[Monitor,
                                                                          ProjectionSource]:
    source = ProjectionSource(config)
    return Monitor(load_world(write_world(tmp_path, SCENE)), [source]), source


def feed(m: Monitor, line: dict[str, object]) -> None:
    m.feed(parse_event(json.dumps(line), m.scene))


def test_the_first_validation_judges_the_projection(tmp_path: Path) -> None:
    m, source = monitor(tmp_path)
    snap = m.validate()
    ids = sorted(n.key for _, n in snap.tree.walk() if n.is_leaf)
    assert ids == ["projection:ends_near(cup_float)", "projection:ends_near(cup_rest)",
                   "projection:stays(cup_float)", "projection:stays(cup_rest)"]
    floating = leaf(snap.tree, "projection:stays(cup_float)")
    assert floating.normality == 0.0 and floating.validation is not None
    assert floating.validation.status is Status.VALID
    assert floating.validation.source == "projection"
    assert "p_moved 1 over 4 samples" in floating.validation.evidence
    assert leaf(snap.tree, "projection:stays(cup_rest)").normality == 1.0
    for key, reason in (("projection:ends_near(cup_float)", "has not moved yet"),
                        ("projection:ends_near(cup_rest)", "does not expect cup_rest")):
        node = leaf(snap.tree, key)
        assert node.normality is None and node.validation is not None
        assert node.validation.status is Status.UNREADY and reason in node.validation.evidence
    assert [v.node.key for v in snap.violations] == ["projection:stays(cup_float)"]
    assert snap.violations[0].path == ("situation", "projection", "stays", "stays(cup_float)")


def test_a_fall_that_matches_the_projection_is_told_from_one_that_does_not(
        tmp_path: Path) -> None:
    results = {}
    for case in ("as projected", "elsewhere"):
        m, source = monitor(tmp_path)
        m.validate()
        taken = source.projector.step(m.view, m.scene.time)
        assert taken is not None and taken.projection is not None
        end = np.array(taken.projection.expected_end["cup_float"])
        assert abs(end[2] - (TABLE_TOP + 0.05)) < 0.03  # it lands on the table
        seen = end if case == "as projected" else np.array([2.5, 1.0, 0.05])  # on the floor
        feed(m, {"t": 1.0, "pose": {"cup_float": {"position": seen.tolist()}}})
        m.validate()
        moving = m.pool.validation("projection:ends_near(cup_float)")  # the latest one
        assert moving is not None and moving.normality is None and moving.time == 1.0
        assert "still moving" in moving.evidence  # seen once there: not yet
        feed(m, {"t": 1.2, "seen": ["cup_float"]})  # seen again at the same place: at rest
        snap = m.validate()
        results[case] = (leaf(snap.tree, "projection:stays(cup_float)"),
                         leaf(snap.tree, "projection:ends_near(cup_float)"))
    stays, ends = results["as projected"]
    assert stays.normality == 1.0  # it moved, as the projection said it would
    assert ends.normality == 1.0 and ends.validation is not None
    assert "projected to end at" in ends.validation.evidence
    stays, ends = results["elsewhere"]
    assert stays.normality == 1.0  # it did move ...
    assert ends.normality == 0.0  # ... but not to where it was projected to end up
    assert ends.validation is not None and "[2.500, 1.000, 0.050]" in ends.validation.evidence


@pytest.mark.parametrize("background", ["process", "thread"])
def test_projection_runs_only_when_the_scene_changed_in_a_way_that_matters(
        tmp_path: Path, background: str) -> None:
    m, source = monitor(tmp_path, ProjectionConfig(samples=4, horizon=1.5,
                                                   background=background))
    m.validate()
    projector = source.projector
    first = projector.step(m.view, m.scene.time)
    assert first is not None and first.number == 1 and not projector.pending
    for t in (1.0, 2.0, 3.0):  # time passes, nothing moves: no new projection
        m.validate(t)
    feed(m, {"t": 4.0, "pose": {"cup_rest": {"position": [1.305, 1.0, TABLE_TOP + 0.05]}}})
    snap = m.validate()  # 5 mm: within the tolerance, nothing to project
    assert not projector.pending
    assert projector.step(m.view, m.scene.time) is first
    assert leaf(snap.tree, "projection:stays(cup_rest)").normality == 1.0
    feed(m, {"t": 5.0, "pose": {"cup_rest": {"position": [1.4, 1.0, TABLE_TOP + 0.05]}}})
    snap = m.validate()  # 10 cm: judged against the old projection; it may still be moving
    assert not projector.pending
    assert leaf(snap.tree, "projection:stays(cup_rest)").normality == 0.0
    feed(m, {"t": 5.5, "seen": ["cup_rest"]})
    m.validate()  # seen again at the same place: settled, so a new projection is started
    assert projector.pending
    snap = m.validate(6.0)  # ... and taken up at the next validation, from where it is now
    assert not projector.pending
    taken = projector.step(m.view, m.scene.time)
    assert taken is not None and taken.number == 2 and taken.started_at == 5.5
    assert taken.projection is not None and taken.projection.p_moved["cup_rest"] == 0.0
    assert leaf(snap.tree, "projection:stays(cup_rest)").normality == 1.0
    source.close()


def test_a_bumped_table_is_projected_where_it_is_now(tmp_path: Path) -> None:
    m, source = monitor(tmp_path, ProjectionConfig(samples=2, horizon=1.0,
                                                   background="thread"))
    assert leaf(m.validate().tree, "projection:stays(cup_rest)").normality == 1.0
    # the table (fixed) is pushed 45 cm: its edge is now at x = 1.15, the cup at 1.3
    feed(m, {"t": 1.0, "pose": {"table_1": {"position": [0.55, 1.0, 0.725]}}})
    m.validate()
    assert source.projector.pending
    m.validate(1.5)
    taken = source.projector.step(m.view, m.scene.time)
    assert taken is not None and taken.projection is not None
    assert taken.projection.p_moved["cup_rest"] == 1.0  # nothing under it any more
    source.close()


def test_a_body_not_seen_again_counts_as_settled_after_a_second(tmp_path: Path) -> None:
    m, source = monitor(tmp_path, ProjectionConfig(samples=2, horizon=1.0,
                                                   background="thread"))
    m.validate()
    feed(m, {"t": 1.0, "pose": {"cup_rest": {"position": [1.4, 1.0, TABLE_TOP + 0.05]}}})
    m.validate()
    m.validate(1.5)  # no news for 0.5 s: maybe still moving
    assert not source.projector.pending
    m.validate(2.0)  # no news for 1 s (ends_near asked to be revalidated now): settled
    assert source.projector.pending
    m.validate(2.5)
    taken = source.projector.step(m.view, m.scene.time)
    assert taken is not None and taken.number == 2 and taken.started_at == 2.0
    source.close()


def test_without_waiting_the_first_result_comes_a_validation_later(tmp_path: Path) -> None:
    m, _ = monitor(tmp_path, ProjectionConfig(samples=2, horizon=1.0, wait_for_first=False))
    node = leaf(m.validate().tree, "projection:stays(cup_rest)")
    assert node.normality is None and node.validation is not None
    assert node.validation.status is Status.UNREADY
    assert "no projection" in node.validation.evidence
    assert leaf(m.validate(0.5).tree, "projection:stays(cup_rest)").normality == 1.0


def test_a_world_pybullet_cannot_build_makes_the_expectations_failed(tmp_path: Path) -> None:
    scene = load_world(write_world(tmp_path, SCENE))
    scene.add_entity(Entity("odd", "Box", Pose(np.array([0.0, 0.0, 0.5])), Shape(), 0.1))
    snap = Monitor(scene, [ProjectionSource(CONFIG)]).validate()
    node = leaf(snap.tree, "projection:stays(cup_rest)")
    assert node.normality is None and node.validation is not None
    assert node.validation.status is Status.FAILED
    assert "'odd'" in node.validation.evidence and "cannot be simulated" in \
        node.validation.evidence


def test_check_on_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_world(tmp_path, SCENE)
    assert main(["check", str(path), "--source", "projection", "--format", "json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [v["id"] for v in report["violations"]] == ["projection:stays(cup_float)"]
    assert report["tree"]["sources"] == ["projection"]


def test_replay_is_deterministic(tmp_path: Path) -> None:
    world = write_world(tmp_path, SCENE)
    events = tmp_path / "events.jsonl"
    lines = [{"t": 0.5, "pose": {"cup_float": {"position": [1.0, 1.0, 0.9]}}},
             {"t": 1.0, "pose": {"cup_float": {"position": [1.0, 1.0, TABLE_TOP + 0.05]}}},
             {"t": 1.5}, {"t": 2.0, "pose": {"cup_rest": {"position": [2.0, 1.0, 0.05]}}},
             {"t": 3.0}]
    events.write_text("".join(json.dumps(line) + "\n" for line in lines), encoding="utf-8")
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    command = [sys.executable, "-m", "kb_expect", "replay", str(world), str(events),
               "--source", "projection", "--format", "json"]
    runs = [subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
            for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr
    assert runs[0].stdout == runs[1].stdout
    out = [json.loads(line) for line in runs[0].stdout.splitlines()]
    assert out[0]["violations"] == ["projection:stays(cup_float)"]
    assert "projection:stays(cup_rest)" in out[-2]["violations"]  # it moved unexpectedly


def test_a_worker_process_that_dies_leaves_the_monitor_running(tmp_path: Path) -> None:
    import signal

    m, source = monitor(tmp_path, ProjectionConfig(samples=2, horizon=1.0,
                                                   wait_for_first=False))
    m.validate()  # starts the first projection in the worker process ...
    executor = source.projector._executor
    assert executor is not None
    for process in list(executor._processes.values()):  # type: ignore[attr-defined]
        os.kill(process.pid, signal.SIGKILL)  # ... which dies, as in a crash inside PyBullet
    node = leaf(m.validate(0.5).tree, "projection:stays(cup_rest)")
    assert node.normality is None and node.validation is not None
    assert node.validation.status is Status.FAILED
    assert "worker process died" in node.validation.evidence
    feed(m, {"t": 1.0, "pose": {"cup_rest": {"position": [1.4, 1.0, TABLE_TOP + 0.05]}}})
    m.validate()
    feed(m, {"t": 1.2, "seen": ["cup_rest"]})
    m.validate()  # the structure is the same, but a body moved and settled: a new worker
    node = leaf(m.validate(1.5).tree, "projection:stays(cup_rest)")
    assert node.normality == 1.0
    source.close()


def test_the_source_is_registered_and_available(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sources", "--format", "json"]) == 0
    infos = {s["name"]: s for s in json.loads(capsys.readouterr().out)["sources"]}
    info = infos["projection"]
    assert info["available"] is True and info["reason"] is None
    assert info["target"] == "kb_expect.sources.projection:ProjectionSource"
    assert info["reads"]["entity_types"] == ["*"]
