"""An ``observe`` that never returns does not block :meth:`Monitor.feed`.

The observing sources are asked on the monitor's watch thread; :meth:`Monitor.feed` waits
for each at most ``timeout`` seconds. A source that does not return in time becomes one
``<source>:source`` failure at the next validation and is not asked again; the other
sources, online or not, go on. Each test uses a real blocking call or a real endless Python
loop, and bounds the time ``feed`` takes.
"""

from __future__ import annotations

import gc
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from kb_expect import KnowledgeSource, LogicalExpectation, Status
from kb_expect.io.events import parse_event
from kb_expect.io.world import load_world
from kb_expect.runtime.monitor import Monitor
from kb_expect.sources.geometry import GeometrySource

WORLD = Path(__file__).resolve().parents[2] / "worlds" / "breakfast.yaml"
TIMEOUT = 0.3
SLACK = 1.5  # seconds beyond the timeout that a feed may take on 2 shared cores


class Blocking(KnowledgeSource):
    """Its observe blocks for ever, in C (a lock that nobody releases), from event ``at``."""

    name = "blocking"

    def __init__(self, at: int = 1) -> None:
        self.at = at
        self.calls = 0

    def observe(self, scene: Any, t: float) -> bool:
        self.calls += 1
        if self.calls >= self.at:
            threading.Event().wait()
        return False

    def generate(self, scene: Any) -> Iterator[LogicalExpectation]:
        yield LogicalExpectation("blocking:fine", "all is fine", holds=True)


class Looping(KnowledgeSource):
    """Its observe loops for ever in Python from the first event (and swallows Exception)."""

    name = "looping"

    def __init__(self) -> None:
        self.calls = 0
        self.spins = 0
        self.ended = threading.Event()  # set if the loop is ever left

    def observe(self, scene: Any, t: float) -> bool:
        self.calls += 1
        try:
            while True:
                try:
                    self.spins += 1
                except Exception:  # a careless source: it does not stop for an Exception
                    pass
        finally:
            self.ended.set()

    def generate(self, scene: Any) -> Iterator[LogicalExpectation]:
        yield LogicalExpectation("looping:fine", "all is fine", holds=True)


class Counting(KnowledgeSource):
    """A well-behaved online source: counts the events it observes; asks for a
    regeneration at every fifth."""

    name = "counting"

    def __init__(self) -> None:
        self.events = 0
        self.generated = 0
        self.threads: set[str] = set()

    def observe(self, scene: Any, t: float) -> bool:
        self.events += 1
        self.threads.add(threading.current_thread().name)
        return self.events % 5 == 0

    def generate(self, scene: Any) -> Iterator[LogicalExpectation]:
        self.generated += 1
        yield LogicalExpectation(f"{self.name}:seen", f"{self.events} events seen",
                                 holds=True)


class Second(Counting):
    name = "second"


def timed_feed(monitor: Monitor, t: float) -> float:
    """Feed a time-only event; the seconds it took."""
    event = parse_event(f'{{"t": {t}}}', monitor.scene)
    began = time.perf_counter()
    monitor.feed(event)
    return time.perf_counter() - began


def assert_given_up(snap: Any, name: str) -> None:
    node = snap.tree.find(f"{name}:source")
    assert node is not None and node.normality is None
    assert node.status is Status.FAILED
    assert f"observe took more than the timeout of {TIMEOUT:g} s" in node.evidence
    assert snap.tree.find(f"{name}:fine") is None


@pytest.mark.parametrize("make", [Blocking, Looping], ids=["blocks", "loops"])
def test_a_hung_observe_does_not_block_feed_and_the_others_go_on(make: Any) -> None:
    hung, counting = make(), Counting()
    with Monitor(load_world(WORLD), [hung, counting, GeometrySource()],
                 timeout=TIMEOUT) as monitor:
        first = monitor.validate()
        assert first.tree.find(f"{hung.name}:fine") is not None
        took = timed_feed(monitor, 0.5)
        assert TIMEOUT * 0.9 <= took <= TIMEOUT + SLACK
        assert counting.events == 1  # asked after the hung one, on a new watch
        snap = monitor.validate()
        assert_given_up(snap, hung.name)
        # the other sources' expectations are validated: geometry's all hold
        geometry = snap.tree.find("geometry:fixed_in_place(table_1)")
        assert geometry is not None and geometry.normality == 1.0
        assert snap.tree.find("counting:seen") is not None
        assert snap.normality == 1.0  # the failure is unknown, not 0
        for k in range(2, 12):  # the hung source is not asked again: each feed is quick
            assert timed_feed(monitor, k * 0.5) < TIMEOUT
        last = monitor.validate()
        assert hung.calls == 1
        assert counting.events == 11
        assert counting.generated >= 2  # its observe still asks for regenerations
        assert_given_up(last, hung.name)


def test_a_python_loop_that_was_given_up_on_is_ended() -> None:
    looping = Looping()
    with Monitor(load_world(WORLD), [looping], timeout=TIMEOUT) as monitor:
        timed_feed(monitor, 0.5)
        # the abandoned thread is sent an exception that its `except Exception` lets pass,
        # so it stops spinning (and holding the interpreter lock) soon after
        assert looping.ended.wait(5.0)
        spins = looping.spins
        time.sleep(0.05)
        assert looping.spins == spins
        assert_given_up(monitor.validate(), "looping")


def test_a_source_that_hangs_later_keeps_what_it_asked_for_before() -> None:
    hung, counting = Blocking(at=3), Counting()
    monitor = Monitor(load_world(WORLD), [counting, hung], timeout=TIMEOUT)
    for k in range(1, 3):
        assert timed_feed(monitor, k * 0.5) < TIMEOUT
    assert monitor.validate().tree.find("blocking:fine") is not None
    took = timed_feed(monitor, 1.5)
    assert TIMEOUT * 0.9 <= took <= TIMEOUT + SLACK
    assert counting.events == 3
    assert_given_up(monitor.validate(), "blocking")
    monitor.close()


def test_feed_from_another_thread_is_bounded_too() -> None:
    hung, counting = Blocking(), Counting()
    monitor = Monitor(load_world(WORLD), [hung, counting], timeout=TIMEOUT)
    monitor.validate()
    took: list[float] = []
    snaps: list[Any] = []

    def work() -> None:  # as the service does, from a scene's worker thread
        took.append(timed_feed(monitor, 0.5))
        took.append(timed_feed(monitor, 1.0))
        snaps.append(monitor.validate())

    worker = threading.Thread(target=work, name="scene-worker")
    worker.start()
    worker.join(TIMEOUT + 2 * SLACK)
    assert not worker.is_alive()
    assert took[0] <= TIMEOUT + SLACK and took[1] < TIMEOUT
    assert_given_up(snaps[0], "blocking")
    assert counting.events == 2
    assert "scene-worker" not in counting.threads  # observe runs on the watch thread
    monitor.close()


def test_the_watch_thread_ends_when_the_monitor_closes_or_is_dropped() -> None:
    def new_watch(before: set[threading.Thread]) -> threading.Thread:
        made = [t for t in set(threading.enumerate()) - before
                if t.name == "kb-expect:observe:breakfast"]
        assert len(made) == 1  # one watch thread for all the observing sources
        return made[0]

    before = set(threading.enumerate())
    monitor = Monitor(load_world(WORLD), [Counting(), Second()])
    timed_feed(monitor, 0.5)
    watch = new_watch(before)
    timed_feed(monitor, 1.0)
    assert new_watch(before) is watch  # the same thread for every event
    monitor.close()
    watch.join(5.0)
    assert not watch.is_alive()

    before = set(threading.enumerate())
    dropped = Monitor(load_world(WORLD), [Counting()])
    timed_feed(dropped, 0.5)
    watch = new_watch(before)
    del dropped
    gc.collect()
    watch.join(5.0)
    assert not watch.is_alive()


def test_an_observe_that_raises_is_still_asked_again() -> None:
    class Flaky(Counting):
        name = "flaky"

        def observe(self, scene: Any, t: float) -> bool:
            super().observe(scene, t)
            if self.events == 1:
                raise RuntimeError("the tracker lost the person")
            return False

    flaky = Flaky()
    monitor = Monitor(load_world(WORLD), [flaky], timeout=TIMEOUT)
    monitor.validate()
    timed_feed(monitor, 0.5)
    node = monitor.validate().tree.find("flaky:source")
    assert node is not None and node.status is Status.FAILED
    assert "observe raised RuntimeError: the tracker lost the person" in node.evidence
    timed_feed(monitor, 1.0)
    assert flaky.events == 2
    monitor.close()


class Recording(Counting):
    """Records the scene time and fork_1's x at each event it observes: what it saw."""

    name = "recording"

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[tuple[float, float]] = []

    def observe(self, scene: Any, t: float) -> bool:
        super().observe(scene, t)
        self.seen.append((t, float(scene.entity("fork_1").pose.position[0])))
        return False


def frames(monitor: Monitor, n: int) -> list[Any]:
    """``n`` checked events moving fork_1 along x, t = 1, 2, ..."""
    events = []
    for k in range(1, n + 1):
        line = f'{{"t": {float(k)}, "pose": {{"fork_1": {{"position": [{0.1 * k}, 0.3, 0.76]}}}}}}'
        events.append(parse_event(line, monitor.scene, last_t=float(k - 1)))
    return events


def test_a_batch_is_observed_event_by_event_after_each_is_applied() -> None:
    first, second = Recording(), Recording()
    second.name = "recording_2"
    with Monitor(load_world(WORLD), [first, second], timeout=TIMEOUT) as monitor:
        events = frames(monitor, 5)
        monitor.feed_many(events)
        # each source saw each event once, with the scene as that event left it
        want = [(float(k), 0.1 * k) for k in range(1, 6)]
        for source in (first, second):
            assert [t for t, _ in source.seen] == [t for t, _ in want]
            assert [x for _, x in source.seen] == pytest.approx([x for _, x in want])
        assert monitor.scene.time == 5.0
        assert first.threads == {"kb-expect:observe:breakfast"}  # one handoff, on the watch


@pytest.mark.parametrize("order", ["hung first", "hung last"])
def test_a_hang_in_the_middle_of_a_batch_gives_up_on_it_and_the_batch_goes_on(
        order: str) -> None:
    hung, recording = Blocking(at=3), Recording()
    sources = [hung, recording] if order == "hung first" else [recording, hung]
    with Monitor(load_world(WORLD), [*sources, GeometrySource()], timeout=TIMEOUT) as monitor:
        events = frames(monitor, 6)
        began = time.perf_counter()
        monitor.feed_many(events)
        took = time.perf_counter() - began
        assert TIMEOUT * 0.9 <= took <= TIMEOUT + SLACK  # one timeout, for the one hang
        # every event applied, and the well-behaved source saw all six, in order
        assert monitor.scene.time == 6.0
        assert [t for t, _ in recording.seen] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        assert recording.seen[-1][1] == pytest.approx(0.6)
        assert hung.calls == 3  # asked up to the event it hung at, never again
        assert_given_up(monitor.validate(), hung.name)
