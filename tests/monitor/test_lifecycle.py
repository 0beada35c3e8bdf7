"""A source's life in a monitor: setup once before anything else, category_of and content as
declared members, close once for every source (a failing close warns and the others still
close), the monitor as a context manager."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from kb_expect import Expectation, KnowledgeSource, LogicalExpectation, Reads, SourceError, Status
from kb_expect.expectations.expectation import Measurement, Unknown
from kb_expect.io.events import parse_event
from kb_expect.plugins.source import by_rule
from kb_expect.runtime.monitor import Monitor, signature
from kb_expect.scene.graph import Entity, SceneGraph
from kb_expect.scene.shapes import Box
from kb_expect.scene.transforms import Pose


def scene() -> SceneGraph:
    g = SceneGraph("hall")
    g.add_entity(Entity("cup_1", "Cup", Pose(np.array([0.0, 0.0, 0.05])), Box((0.1,) * 3), 0.2))
    return g


class Recording(KnowledgeSource):
    """Writes down every call the monitor makes to it, in order, in ``log``."""

    name = "recording"
    reads = Reads(context=frozenset({"phase"}))

    def __init__(self, log: list[str], *, close_raises: bool = False) -> None:
        self.log = log
        self.close_raises = close_raises
        self.scenes: list[Any] = []

    def setup(self, scene: Any) -> None:
        self.log.append(f"{self.name}.setup")
        self.scenes.append(scene)

    def observe(self, scene: Any, t: float) -> bool:
        self.log.append(f"{self.name}.observe")
        return False

    def generate(self, scene: Any) -> Iterator[Expectation]:
        self.log.append(f"{self.name}.generate")
        self.scenes.append(scene)
        yield LogicalExpectation(f"{self.name}:ok", "all is well", holds=True)

    def close(self) -> None:
        self.log.append(f"{self.name}.close")
        if self.close_raises:
            raise OSError("the device is gone")


class Second(Recording):
    name = "second"


# -- setup ---------------------------------------------------------------------------------

def test_setup_is_called_once_with_the_view_before_any_observe_or_generate() -> None:
    log: list[str] = []
    source = Recording(log)
    monitor = Monitor(scene(), [source])
    assert log == ["recording.setup"]  # at once, when the monitor is made
    monitor.feed(parse_event('{"t": 1.0, "context": {"phase": "x"}}', monitor.scene))
    monitor.validate()
    monitor.feed(parse_event('{"t": 2.0, "context": {"phase": "y"}}', monitor.scene))
    monitor.validate()
    assert log == ["recording.setup", "recording.observe", "recording.generate",
                   "recording.observe", "recording.generate"]
    assert source.scenes[0] is monitor.view  # the read-only view, as generate gets it
    assert all(s is monitor.view for s in source.scenes)


class SetupRaises(KnowledgeSource):
    name = "fragile"

    def __init__(self) -> None:
        self.generated = 0
        self.observed = 0

    def setup(self, scene: Any) -> None:
        raise RuntimeError("no model for this house")

    def observe(self, scene: Any, t: float) -> bool:
        self.observed += 1
        return True

    def generate(self, scene: Any) -> list[Expectation]:
        self.generated += 1
        return [LogicalExpectation("fragile:ok", "fine", holds=True)]


def test_a_failing_setup_makes_the_source_a_failure_and_it_is_not_asked_again() -> None:
    fragile, log = SetupRaises(), []
    monitor = Monitor(scene(), [fragile, Recording(log)])
    monitor.feed(parse_event('{"t": 1.0}', monitor.scene))
    snap = monitor.validate()
    node = snap.tree.find("fragile:source")
    assert node is not None and node.normality is None and node.status is Status.FAILED
    assert "setup raised RuntimeError: no model for this house" in node.evidence
    assert snap.tree.find("recording:ok") is not None and snap.tree.normality == 1.0
    monitor.feed(parse_event('{"t": 2.0, "context": {"phase": "night"}}', monitor.scene))
    again = monitor.validate()
    assert again.tree.find("fragile:source") is not None
    assert fragile.generated == 0 and fragile.observed == 0


class SetupHangs(KnowledgeSource):
    name = "slow"

    def __init__(self) -> None:
        self.release = threading.Event()

    def setup(self, scene: Any) -> None:
        self.release.wait(30)

    def generate(self, scene: Any) -> list[Expectation]:
        return []


def test_a_setup_that_hangs_times_out() -> None:
    slow = SetupHangs()
    try:
        monitor = Monitor(scene(), [slow], timeout=0.2)
        node = monitor.validate().tree.find("slow:source")
        assert node is not None and "setup did not finish within 0.2 s" in node.evidence
    finally:
        slow.release.set()


def test_the_base_class_setup_and_close_do_nothing() -> None:
    class Plain(KnowledgeSource):
        name = "plain"

        def generate(self, scene: Any) -> list[Expectation]:
            return []

    plain = Plain()
    assert plain.setup(scene().view()) is None
    plain.close()
    plain.close()  # twice is harmless


# -- category_of and content -----------------------------------------------------------------

class Grouped(KnowledgeSource):
    name = "grouped"

    def __init__(self) -> None:
        self.by: Any = None

    def generate(self, scene: Any) -> list[Expectation]:
        return [LogicalExpectation("grouped:dry(floor)", "the floor is dry", holds=True)]

    def category_of(self, expectation: Expectation) -> tuple[str, ...]:
        return super().category_of(expectation) if self.by is None else self.by(self,
                                                                                 expectation)


def test_category_of_places_the_expectations_and_a_changed_path_moves_them() -> None:
    source = Grouped()
    monitor = Monitor(scene(), [source])
    paths = {n.key: p for p, n in monitor.validate().tree.walk()}
    assert source.category_of(monitor.pool.get("grouped:dry(floor)")) == ("grouped",)
    assert paths["grouped:dry(floor)"] == ("situation", "grouped", "dry(floor)")
    source.by = by_rule
    monitor.regenerate(force=True)
    paths = {n.key: p for p, n in monitor.validate().tree.walk()}
    assert paths["grouped:dry(floor)"] == ("situation", "grouped", "dry", "dry(floor)")


class Duration(Expectation):
    """Met; its meaning is a number the statement does not show, kept in ``content``."""

    type = "duration"
    __slots__ = ("content",)

    def __init__(self, id: str, seconds: float) -> None:
        super().__init__(id, "the visit lasts as long as usual")
        self.content = (seconds,)

    def measure(self, scene: Any, t: float) -> Measurement | Unknown:
        return Measurement(1.0, "")


class Durations(KnowledgeSource):
    name = "durations"

    def __init__(self) -> None:
        self.seconds = 4.0

    def generate(self, scene: Any) -> list[Expectation]:
        return [Duration("durations:visit", self.seconds),
                LogicalExpectation("durations:plain", "plain", holds=True)]


def test_a_changed_content_is_adapted_and_an_unchanged_one_is_kept() -> None:
    source = Durations()
    monitor = Monitor(scene(), [source])
    monitor.validate()
    first, plain = monitor.pool.get("durations:visit"), monitor.pool.get("durations:plain")
    assert plain.content is None and first.content == (4.0,)
    monitor.regenerate(force=True)  # the same numbers: the pool keeps the old ones
    assert monitor.pool.get("durations:visit") is first
    assert monitor.pool.get("durations:plain") is plain
    source.seconds = 6.0
    monitor.regenerate(force=True)
    assert monitor.pool.get("durations:visit").content == (6.0,)  # adapted
    assert monitor.pool.get("durations:plain") is plain
    assert signature(Duration("durations:visit", 6.0)) != signature(first)


# -- close ------------------------------------------------------------------------------------

def test_close_closes_every_source_once_and_a_failing_one_does_not_stop_the_others() -> None:
    log: list[str] = []
    monitor = Monitor(scene(), [Recording(log, close_raises=True), Second(log)])
    monitor.validate()
    log.clear()
    with pytest.warns(RuntimeWarning, match="'recording': close raised OSError: the device"):
        failures = monitor.close()
    assert failures == {"recording": "close raised OSError: the device is gone"}
    assert log == ["recording.close", "second.close"]
    assert monitor.closed
    assert monitor.close() == {} and log == ["recording.close", "second.close"]  # once


def test_a_closed_monitor_refuses_work_and_keeps_its_last_snapshot() -> None:
    monitor = Monitor(scene(), [Recording([])])
    snap = monitor.validate()
    monitor.close()
    assert monitor.snapshot is snap and snap.normality == 1.0
    with pytest.raises(SourceError, match="the monitor is closed"):
        monitor.validate()
    with pytest.raises(SourceError, match="the monitor is closed"):
        monitor.feed(parse_event('{"t": 5.0}', monitor.scene))
    with pytest.raises(SourceError, match="the monitor is closed"):
        monitor.regenerate(force=True)


def test_the_monitor_is_a_context_manager_that_closes_on_the_way_out() -> None:
    log: list[str] = []
    with Monitor(scene(), [Recording(log)]) as monitor:
        assert monitor.validate().normality == 1.0
    assert log[-1] == "recording.close" and monitor.closed
    log.clear()
    with pytest.raises(ZeroDivisionError), Monitor(scene(), [Recording(log)]):
        1 / 0  # noqa: B018
    assert log == ["recording.setup", "recording.close"]  # closed on an exception too


class HangsAndCloses(SetupHangs):
    name = "stuck"

    def __init__(self) -> None:
        super().__init__()
        self.closed = 0

    def close(self) -> None:
        self.closed += 1


def test_a_source_that_hung_is_closed_too() -> None:
    stuck, log = HangsAndCloses(), []
    try:
        monitor = Monitor(scene(), [stuck, Recording(log)], timeout=0.2)
        monitor.validate()
        monitor.close()
        assert stuck.closed == 1 and log[-1] == "recording.close"
    finally:
        stuck.release.set()


# -- what the monitor depends on ---------------------------------------------------------------

def test_the_monitor_does_not_import_the_history_store() -> None:
    from tests.architecture.imports import graph

    imports = graph()
    assert "kb_expect.runtime.history" not in imports["kb_expect.runtime.monitor"]
    assert "kb_expect.runtime.stored" in imports["kb_expect.runtime.monitor"]
    assert "kb_expect.runtime.stored" in imports["kb_expect.runtime.history"]


def test_the_monitor_hands_the_history_the_same_record_while_a_violation_lasts() -> None:
    from kb_expect.runtime.history import HistoryStore
    from kb_expect.runtime.stored import StoredViolation

    class Broken(KnowledgeSource):
        name = "broken"

        def generate(self, scene: Any) -> list[Expectation]:
            return [LogicalExpectation("broken:dry", "the floor is dry", holds=False)]

    class Keeping(HistoryStore):
        def __init__(self) -> None:
            super().__init__()
            self.handed: list[list[Any]] = []

        def record(self, t: float, normality: float | None, violations: Any,
                   **kwargs: Any) -> int:
            self.handed.append(list(violations))
            return super().record(t, normality, violations, **kwargs)

    with Keeping() as store:
        run = store.start_run("hall")
        monitor = Monitor(scene(), [Broken()], history=store)
        for t in (0.0, 1.0, 2.0):
            monitor.validate(t)
        first, *rest = store.handed
        assert len(first) == 1 and type(first[0]) is StoredViolation
        assert first[0].row is not None  # encoded by the store the first time
        assert all(h[0] is first[0] for h in rest)
        assert [s["violations"] for s in store.snapshots(run)] == [["broken:dry"]] * 3
