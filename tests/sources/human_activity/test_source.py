"""The source in the monitor: registered, online through ``observe``, adapted through the
pool, failing safely, end to end through ``kb-expect replay``, and the generator's stops
found again from its trajectories."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from kb_expect.expectations.logical import LogicalExpectation
from kb_expect.io.bundled import bundled_file
from kb_expect.io.events import parse_event
from kb_expect.io.world import load_world
from kb_expect.plugins.registry import SourceRegistry
from kb_expect.plugins.source import KnowledgeSource
from kb_expect.runtime.monitor import Monitor
from kb_expect.sources.geometry import GeometrySource
from kb_expect.sources.human_activity import HumanActivityConfig, HumanActivitySource
from kb_expect.sources.human_activity.generator import (
    Noise,
    Tracking,
    cleaning_stops,
    events,
    morning_plan,
    routine_stops,
    stand_points,
    trajectory,
    write_events,
)
from kb_expect.testing import leaf, modules_loaded, start, step

from .helpers import stand, write

KITCHEN = bundled_file("kitchen_morning.yaml")
NEXT = "human_activity:next_location(person_1)"


def test_registered_and_available() -> None:
    info = {i.name: i for i in SourceRegistry().all()}["human_activity"]
    assert info.available, info.reason
    assert isinstance(SourceRegistry().create("human_activity"), HumanActivitySource)


def test_importing_loads_no_heavy_library() -> None:
    loaded = modules_loaded("import kb_expect.sources.human_activity",
                            ["hmmlearn", "matplotlib", "sklearn", "scipy", "fcl", "pybullet"])
    assert loaded == []


def test_each_stop_adapts_the_pool_never_rebuilds(tmp_path: Path) -> None:
    model, world = write(tmp_path)
    source = HumanActivitySource(HumanActivityConfig(model=model))
    _, monitor, _ = start(world, source)
    adapted: list[str] = []
    added: list[str] = []
    real_adapt, real_add = monitor.pool.adapt, monitor.pool.add
    monitor.pool.adapt = lambda e: adapted.append(e.id) or real_adapt(e)  # type: ignore
    monitor.pool.add = lambda e, c=(): added.append(e.id) or real_add(e, c)  # type: ignore
    for e in stand("a", 0.0, 5.0) + stand("b", 5.1, 8.0) + stand("c", 8.1, 12.0):
        step(monitor, e)
    assert added == []
    # stop 1: the forecast and the dwell; stop 1's end: the dwell; stop 2: both; and so on
    assert adapted.count(NEXT) == 3
    assert adapted.count("human_activity:dwell(person_1)") == 5
    assert [loc for loc, _ in source.visits("person_1")] == ["a", "b", "c"]


class _Lights(KnowledgeSource):
    name = "lights"

    def generate(self, scene):  # type: ignore[no-untyped-def]
        yield LogicalExpectation("lights:off", "the lights are off", holds=True)


class _Broken(HumanActivitySource):
    def observe(self, scene, t):  # type: ignore[no-untyped-def]
        if t >= 2.0:
            raise RuntimeError("tracker exploded")
        return super().observe(scene, t)


def test_a_raising_observe_becomes_a_source_failure(tmp_path: Path) -> None:
    model, world = write(tmp_path)
    source = _Broken(HumanActivityConfig(model=model))
    _, monitor, _ = start(world, source, _Lights())
    for e in stand("a", 0.0, 3.0):
        snap = step(monitor, e)
    node = leaf(snap, "human_activity:source")
    assert node.validation.status.value == "failed"
    assert "observe raised RuntimeError: tracker exploded" in node.validation.evidence
    assert snap.tree.find(NEXT) is None
    assert leaf(snap, "lights:off").normality == 1.0  # the other source goes on
    # it is asked again: once it works, its expectations come back
    source.observe = HumanActivitySource.observe.__get__(source)  # type: ignore[method-assign]
    for e in stand("b", 3.1, 6.0):
        snap = step(monitor, e)
    assert snap.tree.find("human_activity:source") is None
    assert leaf(snap, NEXT).normality is not None


class _Counting(GeometrySource):
    """An online source of another kind: asks for a regeneration on every fifth event."""

    def __init__(self) -> None:
        super().__init__()
        self.events = self.generated = 0

    def observe(self, scene, t):  # type: ignore[no-untyped-def]
        self.events += 1
        return self.events % 5 == 0

    def generate(self, scene):  # type: ignore[no-untyped-def]
        self.generated += 1
        return super().generate(scene)


def test_observe_is_called_per_event_and_true_regenerates() -> None:
    scene = load_world(bundled_file("breakfast.yaml"))
    src = _Counting()
    monitor = Monitor(scene, [src])
    monitor.validate()
    assert src.generated == 1
    for k in range(1, 11):  # ten events, one validation at the end
        monitor.feed(parse_event(json.dumps({"t": k * 0.1}), scene))
    assert src.events == 10
    monitor.validate()
    assert src.generated == 2  # regenerated once, however many times it asked
    monitor.feed(parse_event(json.dumps({"t": 2.0}), scene))
    monitor.validate()
    assert src.generated == 2  # asked for nothing


def test_sources_without_observe_are_not_asked() -> None:
    class Quiet(KnowledgeSource):  # no observe (geometry observes since not_moving)
        name = "quiet"

        def generate(self, scene):  # type: ignore[no-untyped-def]
            yield LogicalExpectation("quiet:ok", "all is well", holds=True)

    monitor = Monitor(load_world(bundled_file("breakfast.yaml")), [Quiet()])
    assert monitor._observers == []  # the per-event cost for them is one empty check
    observing = Monitor(load_world(bundled_file("breakfast.yaml")), [Quiet(),
                                                                    GeometrySource()])
    assert [s.name for s in observing._observers] == ["geometry"]


def _day(seed: int) -> tuple[list[tuple[str, float]], list[tuple[float, float, float]]]:
    rng = np.random.default_rng(seed)
    points = stand_points(load_world(KITCHEN).regions())
    stops = routine_stops(morning_plan(rng, Noise()), rng, Noise())
    return stops, trajectory(stops, points, rng, Tracking())


def test_generator_is_deterministic() -> None:
    a, b = _day(3), _day(3)
    assert a == b and a != _day(4)
    t = [s[0] for s in a[1]]
    gaps = np.diff(t)
    assert np.isclose(gaps.min(), 1 / 15)  # 15 Hz, with dropouts as longer gaps
    rng = np.random.default_rng(0)
    clean = cleaning_stops(rng)
    assert clean[0][0] == "sink" and len({loc for loc, _ in clean}) == 7


def test_the_generated_stops_are_found_again() -> None:
    for seed in range(3):
        stops, samples = _day(seed)
        source = HumanActivitySource()
        scene = load_world(KITCHEN)
        monitor = Monitor(scene, [source])
        for e in events(samples):
            monitor.feed(parse_event(json.dumps(e), scene))
        found = source.visits("person_1")
        assert [loc for loc, _ in found] == [loc for loc, _ in stops]
        # and each visit lasts about its dwell: the next begins after it, plus the walk
        for (_, dwell), (_, since), (_, after) in zip(stops, found, found[1:]):
            assert dwell - 0.6 <= after - since <= dwell + 6.0


def test_kb_expect_replay_end_to_end(tmp_path: Path) -> None:
    stops, samples = _day(1)
    path = write_events(tmp_path / "day.jsonl", samples)
    proc = subprocess.run(
        [sys.executable, "-m", "kb_expect", "replay", str(KITCHEN), str(path),
         "--source", "human_activity", "--period", "5", "--format", "json",
         "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = [json.loads(x) for x in proc.stdout.splitlines()]
    known = [x["normality"] for x in lines if x["normality"] is not None]
    assert len(lines) > 50 and known and 0.5 < float(np.mean(known)) <= 1.0
    final = json.loads((tmp_path / "out" / "tree_final.json").read_text())
    ids = json.dumps(final)
    assert NEXT in ids and "human activity" in ids


def test_bad_config_names_the_field(tmp_path: Path) -> None:
    import pytest

    from kb_expect.errors import InputError

    with pytest.raises(InputError, match="mode"):
        HumanActivityConfig(mode="loud")
    with pytest.raises(InputError, match="no such file"):
        HumanActivitySource(HumanActivityConfig(model=tmp_path / "none.yaml"))
    with pytest.raises(InputError, match="unknown location"):
        HumanActivitySource().visit("person_1", "attic", 0.0)


class _Slow(KnowledgeSource):
    """An online source whose observe takes longer than the monitor's timeout."""

    name = "slow"

    def __init__(self) -> None:
        self.events = 0

    def observe(self, scene, t):  # type: ignore[no-untyped-def]
        self.events += 1
        time.sleep(0.3)
        return False

    def generate(self, scene):  # type: ignore[no-untyped-def]
        yield LogicalExpectation("slow:fine", "all is fine", holds=True)


def test_an_observe_slower_than_the_timeout_is_a_failure_not_asked_again() -> None:
    scene = load_world(bundled_file("breakfast.yaml"))
    slow, other = _Slow(), _Counting()
    monitor = Monitor(scene, [slow, other], timeout=0.1)
    first = monitor.validate()
    assert leaf(first, "slow:fine").normality == 1.0
    monitor.feed(parse_event(json.dumps({"t": 0.5}), scene))
    snap = monitor.validate()
    node = leaf(snap, "slow:source")
    assert node.normality is None and node.validation.status.value == "failed"
    assert "observe took" in node.validation.evidence
    assert "more than the timeout of 0.1 s" in node.validation.evidence
    assert snap.tree.find("slow:fine") is None
    for k in range(2, 8):
        monitor.feed(parse_event(json.dumps({"t": k * 0.5}), scene))
    last = monitor.validate()
    assert slow.events == 1  # not asked again
    assert other.events == 7  # the other online source goes on
    assert leaf(last, "slow:source").validation.status.value == "failed"
