"""A source that raises, hangs or returns nonsense does not take the monitor down."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from kb_expect import KnowledgeSource, LogicalExpectation, Reads, Status
from kb_expect.io.world import load_world
from kb_expect.runtime.monitor import Monitor
from kb_expect.sources.geometry import GeometrySource

WORLD = Path(__file__).resolve().parents[2] / "worlds" / "breakfast.yaml"


class Raising(KnowledgeSource):
    name = "raising"

    def generate(self, scene: Any) -> Iterator[LogicalExpectation]:
        yield LogicalExpectation("raising:first", "fine", holds=True)
        raise RuntimeError("the ontology server is down")


class Hanging(KnowledgeSource):
    name = "hanging"

    def __init__(self) -> None:
        self.release = threading.Event()

    def generate(self, scene: Any) -> Iterator[LogicalExpectation]:
        self.release.wait(30)
        return iter(())


class Nonsense(KnowledgeSource):
    name = "nonsense"

    def generate(self, scene: Any) -> list[Any]:
        return [42]


class Impostor(KnowledgeSource):
    name = "impostor"

    def generate(self, scene: Any) -> list[Any]:
        return [LogicalExpectation("geometry:fake", "pretends to be geometry", holds=False)]


class BadValues(KnowledgeSource):
    name = "badvalues"

    def generate(self, scene: Any) -> list[Any]:
        def boom(scene: Any, t: float) -> bool:
            raise ZeroDivisionError("division by zero")
        return [LogicalExpectation("badvalues:boom", "explodes when validated", holds=boom),
                LogicalExpectation("badvalues:fine", "holds", holds=True)]


@pytest.mark.parametrize("source, reason", [
    (Raising(), "generate raised RuntimeError: the ontology server is down"),
    (Nonsense(), "generate returned int, not an Expectation"),
    (Impostor(), "does not belong to source 'impostor'"),
])
def test_failed_source_is_unknown_with_its_reason_and_the_others_go_on(
        source: KnowledgeSource, reason: str) -> None:
    monitor = Monitor(load_world(WORLD), [source, GeometrySource()])
    snap = monitor.validate()
    node = snap.tree.find(f"{source.name}:source")
    assert node is not None and node.normality is None
    assert node.status is Status.FAILED and reason in node.evidence
    # the failure is unknown, not 0: the root is the geometry source's (all met) value
    assert snap.tree.normality == 1.0
    assert snap.tree.find("geometry:fixed_in_place(table_1)") is not None
    assert f"{source.name}:first" not in {e.id for e in monitor.pool}


def test_hanging_source_times_out_and_is_not_called_again() -> None:
    hanging = Hanging()
    monitor = Monitor(load_world(WORLD), [hanging, GeometrySource()], timeout=0.2)
    try:
        snap = monitor.validate()
        node = snap.tree.find("hanging:source")
        assert node is not None and node.normality is None
        assert "did not finish within 0.2 s" in node.evidence
        assert snap.tree.normality == 1.0
        monitor.scene.set_context({"phase": "night"})  # would make a live source regenerate
        again = monitor.validate()
        assert again.tree.find("hanging:source") is not None
    finally:
        hanging.release.set()


def test_expectation_raising_at_validation_is_failed_not_zero() -> None:
    monitor = Monitor(load_world(WORLD), [BadValues()])
    snap = monitor.validate()
    boom = snap.tree.find("badvalues:boom")
    assert boom is not None and boom.normality is None and boom.status is Status.FAILED
    assert "ZeroDivisionError" in boom.evidence
    assert snap.tree.normality == 1.0  # only the fine one counts


class Counting(KnowledgeSource):
    """Generates one expectation per cup and counts its calls."""

    name = "counting"
    reads = Reads(entity_types=frozenset({"Cup"}),
                  context=frozenset({"phase"}))

    def __init__(self) -> None:
        self.calls = 0

    def generate(self, scene: Any) -> list[Any]:
        self.calls += 1
        return [LogicalExpectation(f"counting:cup({e.id})", "a cup", holds=True)
                for e in scene.entities() if scene.is_a(e.type, "Cup")]


def test_source_regenerates_only_for_the_types_and_context_it_reads() -> None:
    from kb_expect.io.events import apply_event, parse_event

    source = Counting()
    monitor = Monitor(load_world(WORLD), [source])
    monitor.validate()
    assert source.calls == 1 and len(monitor.pool) == 0  # the breakfast table has no cup

    def feed(line: str) -> None:
        apply_event(monitor.scene, parse_event(line, monitor.scene))
        monitor.validate()

    feed('{"t": 1, "add": [{"id": "plate_2", "type": "Plate", "mass": 0.3, '
         '"pose": {"position": [1, 1, 0.76]}, "shape": {"sphere": {"radius": 0.01}}}]}')
    assert source.calls == 1  # a plate is not what it reads
    feed('{"t": 2, "pose": {"plate_1": {"position": [1.0, 0.7, 0.76]}}}')
    assert source.calls == 1  # nor a pose
    feed('{"t": 3, "add": [{"id": "cup_9", "type": "Cup", "mass": 0.2, '
         '"pose": {"position": [1, 1.2, 0.8]}, "shape": {"sphere": {"radius": 0.03}}}]}')
    assert source.calls == 2 and {e.id for e in monitor.pool} == {"counting:cup(cup_9)"}
    feed('{"t": 4, "context": {"phase": "after_meal"}}')
    assert source.calls == 3
    feed('{"t": 5, "remove": ["cup_9"]}')
    assert source.calls == 4 and len(monitor.pool) == 0
