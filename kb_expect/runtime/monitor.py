"""The monitor: events in, expectations (re)generated, validated, snapshots out.

The monitor owns a scene graph and an expectation pool. It feeds events into the scene,
asks each knowledge source to regenerate its expectations only when something the source
reads changed (``structure``, or a context key it names in
:class:`~kb_expect.plugins.source.Reads`),
validates the pool with the set of keys that changed (so only the affected expectations are
revalidated), turns the trees into alerts, and records every snapshot in the history.

A source may also *observe* every event (:meth:`KnowledgeSource.observe`, for online
sources such as a stop detector that needs each tracked position): the monitor calls it
after each :meth:`Monitor.feed` for the sources that override it, and regenerates at the next
validation a source that answered ``True``. The new expectations are adapted into the pool
when their :func:`signature` changed.

A source that raises, hangs (longer than ``timeout`` seconds) or returns nonsense does not
take the monitor down: its expectations are replaced by one placeholder,
``<source>:source``, that is unknown (status ``failed``) with the reason, and the other
sources go on. A hung source's thread is abandoned (Python threads cannot be killed: it is
sent an exception that ends it if it ever runs Python code again) and the source is not
called again in this run.

``observe`` is asked at every event, so it cannot have a thread started for each call as
``generate`` has (about 50 µs each, more than the work). The observing sources are asked on
one thread of the monitor's own, started at the first :meth:`Monitor.feed` and handed each
event through a pair of locks (a round trip of about 12 µs): :meth:`Monitor.feed` waits for
it at most ``timeout`` seconds per source, so an ``observe`` that never returns does not
block the caller, from whatever thread it calls.

The monitor drives each source through its life
(:class:`~kb_expect.plugins.source.KnowledgeSource`): ``relation_provider`` and ``setup``
when it is made, ``observe``, ``generate`` and ``category_of`` while it runs, ``close``
when it is closed. It owns its sources from then
on: :meth:`Monitor.close` (or leaving a ``with Monitor(...)`` block) closes each once, so
the worker processes and files they hold are released.

Examples
--------
>>> from kb_expect import KnowledgeSource, LogicalExpectation
>>> from kb_expect.scene.graph import SceneGraph
>>> class Door(KnowledgeSource):
...     name = "door"
...     def generate(self, scene):
...         yield LogicalExpectation("door:closed", "the door is closed", holds=True)
...     def close(self):
...         print("door closed")
>>> with Monitor(SceneGraph("hall"), [Door()]) as monitor:
...     monitor.validate(t=1.0).normality
1.0
door closed
"""

from __future__ import annotations

import ctypes
import functools
import threading
import time
import warnings
import weakref
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

from kb_expect.errors import SourceError
from kb_expect.expectations.expectation import Expectation, Measurement, SceneView, Unknown
from kb_expect.expectations.status import Status
from kb_expect.io.events import Event, apply_event
from kb_expect.plugins.source import KnowledgeSource
from kb_expect.runtime.alerts import Alert, AlertRule, AlertTracker
from kb_expect.runtime.stored import StoredViolation
from kb_expect.scene.graph import SceneGraph
from kb_expect.tree.category import ExpectationCategory
from kb_expect.tree.nodes import NormalityNode, Violation, diagnose
from kb_expect.tree.pool import ExpectationPool

__all__ = ["Monitor", "Snapshot", "SourceFailure", "signature"]


class SourceFailure(Expectation):
    """Stands for a source's expectations when the source failed: always unknown."""

    type = "source"
    __slots__ = ("reason",)

    def __init__(self, source: str, reason: str) -> None:
        super().__init__(f"{source}:source", f"the {source} source generates its expectations",
                         hooks=())
        self.reason = reason

    def measure(self, scene: SceneView, t: float) -> Measurement | Unknown:
        return Unknown(self.reason, Status.FAILED)


@dataclass(frozen=True)
class Snapshot:
    """One validation: the time, the tree, its ranked violations and the alert changes."""

    t: float
    tree: NormalityNode
    violations: list[Violation]
    alerts: list[Alert] = field(default_factory=list)

    @property
    def normality(self) -> float | None:
        """The root's normality."""
        return self.tree.normality

    def to_line(self) -> dict[str, Any]:
        """The SPEC §4 ``replay`` JSON line (``alerts`` added when there are any)."""
        d: dict[str, Any] = {"t": self.t, "normality": self.normality,
                             "violations": [v.node.key for v in self.violations]}
        if self.alerts:
            d["alerts"] = [a.to_dict() for a in self.alerts]
        return d


class _Abandoned(BaseException):
    """Sent to the thread of a hung call once it is abandoned: if the call ever runs Python
    code again it ends there, instead of spinning (and holding the interpreter lock) for
    ever. A ``BaseException``, so that a source's ``except Exception`` does not catch it."""


def _abandon(thread: threading.Thread) -> None:
    """Ask an abandoned thread to end (CPython's ``PyThreadState_SetAsyncExc``). A thread
    blocked in C (a lock, a socket) is not woken: it ends if it ever returns to Python."""
    ident = thread.ident
    if ident is not None and thread.is_alive() and hasattr(ctypes, "pythonapi"):
        ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(ident),
                                                   ctypes.py_object(_Abandoned))


class _Watch:
    """The thread on which a monitor applies events and asks its observing sources to
    ``observe``.

    :meth:`ask` hands it a batch of checked events and the sources to ask, and waits for it
    to finish them: for each event it applies the event to the scene, then asks each source
    in order (a source whose ``observe`` raised is not asked again). It times each call:
    when one has not returned within ``timeout`` seconds, :meth:`ask` gives up on the
    thread (it is abandoned, with what it does later) and says where it was, and the monitor
    makes a new watch for what is left. One handoff serves a whole batch, so the service's
    batches of 100 perception frames cost one wake-up, not a hundred.

    The handoff is two locks (``go`` and ``done``) that the two threads release for each
    other, the cheapest wake-up CPython has; a third, ``guard``, makes "the call returned"
    and "the call is given up on" exclusive, so an abandoned thread records nothing and
    asks no further source.
    """

    def __init__(self, view: SceneView, name: str) -> None:
        self.view = view
        self._go = threading.Lock()
        self._go.acquire()
        self._done = threading.Lock()
        self._done.acquire()
        self._guard = threading.Lock()
        self._events: Sequence[Event] = ()
        self._sources: Sequence[KnowledgeSource] = ()
        self._apply: Callable[[Event], None] = _no_apply
        self._start = 0
        self._applied = False  # the first event of the batch was applied already
        self._at: tuple[int, int] | None = None  # (event, source) being asked; None: all done
        self._began = 0.0  # when that call began (time.perf_counter)
        self._abandoned = self._stopping = False
        self.error: BaseException | None = None
        """What applying an event raised (the monitor raises it again), else ``None``."""
        self.stirred: set[str] = set()
        """The names of the sources whose ``observe`` returned ``True`` in the batch."""
        self.failed: dict[str, str] = {}
        """Why each source whose ``observe`` raised in the batch failed, by name."""
        self._thread = threading.Thread(target=self._work, name=name, daemon=True)
        self._thread.start()

    def ask(self, events: Sequence[Event], sources: Sequence[KnowledgeSource],
            apply: Callable[[Event], None], timeout: float, *, start: int = 0,
            applied: bool = False) -> tuple[int, int] | None:
        """Apply ``events[start:]`` in order, each observed by ``sources`` after it is
        applied, and wait: ``None`` once all is done, else ``(event, source)``, the indices
        of the call that did not return within ``timeout`` seconds (the thread is abandoned
        then: do not ask it again). With ``applied``, ``events[start]`` was applied already
        (after a hang, the sources after the hung one still observe it)."""
        self.stirred = set()
        self.failed = {}
        self.error = None
        self._events, self._sources, self._apply = events, sources, apply
        self._start, self._applied = start, applied
        self._at = (start, 0)
        self._began = time.perf_counter()
        self._go.release()
        wait = timeout
        done = self._done
        while not done.acquire(True, wait):
            with self._guard:
                at = self._at
                if at is None:  # it just finished: done is being released
                    break
                left = self._began + timeout - time.perf_counter()
                if left <= 0:
                    self._abandoned = True
                    _abandon(self._thread)
                    return at
            wait = left
        else:
            return None
        done.acquire()
        return None

    def stop(self) -> None:
        """End the thread once it is idle (a hung thread is left as it is)."""
        with self._guard:
            if self._abandoned or self._stopping:
                return
            self._stopping = True
        self._go.release()

    def _work(self) -> None:
        try:
            self._serve()
        except _Abandoned:  # sent by _abandon: the hung call came back to Python code
            pass

    def _serve(self) -> None:
        go, done, guard = self._go, self._done, self._guard
        view = self.view
        while True:
            go.acquire()
            if self._stopping:
                return
            events, sources, apply = self._events, self._sources, self._apply
            failed, stirred_names = self.failed, self.stirred
            last = len(sources) - 1
            # ask() started the clock of the first call, (start, 0); each call's end starts
            # the next one's under the same hold of the guard, so the watcher never sees a
            # finished call as the one running
            try:
                for j in range(self._start, len(events)):
                    event = events[j]
                    if j != self._start or not self._applied:
                        apply(event)
                    t = event.t
                    for i in range(last + 1):
                        source = sources[i]
                        following = (j, i + 1) if i < last else (j + 1, 0)
                        if source.name in failed:  # it raised earlier in the batch: skipped
                            with guard:
                                self._at, self._began = following, time.perf_counter()
                            continue
                        stirred, reason = False, None
                        try:
                            stirred = bool(source.observe(view, t))
                        except Exception as exc:  # a failing source must not stop the others
                            reason = f"observe raised {type(exc).__name__}: {exc}"
                        with guard:
                            if self._abandoned:
                                return  # given up on while it ran: what it did is ignored
                            if reason is not None:
                                failed[source.name] = reason
                            elif stirred:
                                stirred_names.add(source.name)
                            self._at, self._began = following, time.perf_counter()
            except Exception as exc:  # applying an event failed: the caller raises it
                self.error = exc
            with guard:
                self._at = None
            done.release()


def _no_apply(event: Event) -> None:
    """The watch's ``apply`` before it is given one."""


class Monitor:
    """Watches a scene with a set of knowledge sources.

    Parameters
    ----------
    scene:
        The scene graph (from :func:`kb_expect.io.world.load_world`).
    sources:
        Instances of knowledge sources.
    alerts:
        Threshold rules; critical expectations always alarm.
    history:
        A :class:`kb_expect.runtime.history.HistoryStore` (or anything with ``record(t, normality,
        violations)``) that every snapshot is written to. The caller owns it: closing the
        monitor does not close it.
    timeout:
        Seconds a source's ``setup``, ``generate`` or ``observe`` may take before it counts
        as hung: the monitor stops waiting for it, shows it as one ``<source>:source``
        failure and does not call it again.

    Notes
    -----
    Making a monitor attaches each source's relation provider to the scene and calls each
    source's :meth:`~kb_expect.plugins.source.KnowledgeSource.setup` (those that override
    it), under the same protection as ``generate``. The monitor then owns its sources:
    :meth:`close` closes them; use it as a context manager to have that happen for sure.
    """

    def __init__(self, scene: SceneGraph, sources: Sequence[KnowledgeSource], *,
                 alerts: Iterable[AlertRule] = (), history: Any = None,
                 timeout: float = 10.0) -> None:
        self.scene = scene
        self.view = scene.view()
        self.sources = list(sources)
        names = [s.name for s in self.sources]
        for s in self.sources:
            if not s.name:
                raise SourceError(f"{type(s).__qualname__} has no name: set its class "
                                  "attribute 'name'")
        if len(set(names)) != len(names):
            raise ValueError(f"a source is given twice: {names}")
        for s in self.sources:  # derived relations (supported_by, ...) for every source
            provider = s.relation_provider()
            if provider is not None:
                scene.provide(provider)
        self.pool = ExpectationPool(ExpectationCategory("situation"))
        self.history = history
        self.timeout = timeout
        self.tracker = AlertTracker(tuple(alerts))
        self._generated: dict[str, int] = {}
        self._owned: dict[str, dict[str, tuple[str, ...]]] = {s.name: {} for s in self.sources}
        self._dead: set[str] = set()
        self._observers = [s for s in self.sources
                           if type(s).observe is not KnowledgeSource.observe]
        """The sources that override :meth:`KnowledgeSource.observe` (asked at every feed)."""
        self._stirred: set[str] = set()  # sources whose observe asked for a regeneration
        self._observe_failed: dict[str, str] = {}  # source -> why its observe (or setup) failed
        self._hung: set[str] = set()  # not to be asked again once their failure is shown
        self._watch: _Watch | None = None  # the thread observe is asked on (made at need)
        self._unwatch: weakref.finalize | None = None  # stops it if the monitor is dropped
        self._closed = False
        self._validated_rev = -1
        self.snapshot: Snapshot | None = None
        self._rows: dict[NormalityNode, StoredViolation] = {}
        self._rows_of: list[Violation] | None = None  # the violations _row_list is made of
        self._row_list: list[StoredViolation] = []
        self.last_record: Any = None
        """What the history returned for the latest snapshot (its sequence number)."""
        for s in self.sources:  # once, before any observe or generate
            if type(s).setup is not KnowledgeSource.setup:
                self._set_up(s)

    def _set_up(self, source: KnowledgeSource) -> None:
        """Call the source's ``setup``; a failure is shown at the first validation, as
        when ``observe`` raises, and the source is not asked again."""
        failed, _ = self._guarded(source, "setup", lambda: source.setup(self.view))
        if failed is not None:
            self._observe_failed[source.name] = failed
            self._hung.add(source.name)  # shown once at the next regeneration, then dead

    # -- generation --------------------------------------------------------------------------
    def _needs(self, source: KnowledgeSource, changes: set[str]) -> bool:
        """Whether a change concerns what the source declares it reads: an added or removed
        entity of one of its types (``"*"``: any), an agent coming or going if it reads
        agents, a region (they bound what sources see), or one of its context keys."""
        reads = source.reads
        if "structure" in changes:
            if "*" in reads.entity_types or (reads.agents and "agents" in changes):
                return True
            for k in changes:
                if k.startswith("region:"):
                    return True
                if k.startswith("type:") and any(self.scene.is_a(k[5:], c)
                                                 for c in reads.entity_types):
                    return True
        return any(k.startswith("context:") and k[8:] in reads.context for k in changes)

    def _guarded(self, source: KnowledgeSource, what: str,
                 call: Callable[[], object]) -> tuple[str | None, bool]:
        """Run ``call`` (the source's method ``what``) in a thread of its own, waiting at
        most ``timeout`` seconds: why it failed (``None`` when it returned), and whether it
        is still running (its thread is abandoned)."""
        error: list[str] = []

        def work() -> None:
            try:
                call()
            except Exception as exc:  # a failing source must not take the monitor down
                error.append(f"{what} raised {type(exc).__name__}: {exc}")
            except _Abandoned:  # given up on (below); it came back to Python code later
                pass

        worker = threading.Thread(target=work, name=f"kb-expect:{source.name}", daemon=True)
        worker.start()
        worker.join(self.timeout)
        if worker.is_alive():
            _abandon(worker)
            return f"{what} did not finish within {self.timeout:g} s", True
        return (error[0] if error else None), False

    def _run(self, source: KnowledgeSource) -> list[Expectation] | str:
        """The source's expectations, or why they could not be had."""
        result: list[Any] = []
        failed, hung = self._guarded(source, "generate",
                                     lambda: result.extend(source.generate(self.view)))
        if hung:
            self._dead.add(source.name)  # not called again in this run
        if failed is not None:
            return failed
        seen: set[str] = set()
        for e in result:
            if not isinstance(e, Expectation):
                return f"generate returned {type(e).__name__}, not an Expectation"
            if e.source != source.name:
                return f"expectation {e.id!r} does not belong to source {source.name!r}"
            if e.id in seen:
                return f"generate returned the id {e.id!r} twice"
            seen.add(e.id)
        return result

    def regenerate(self, *, force: bool = False, changed: set[str] | None = None) -> None:
        """Regenerate the expectations of every source whose inputs changed.

        ``changed`` is the set of keys changed since the last call (``None``: look it up
        per source from when it last generated).
        """
        self._check_open()
        for source in self.sources:
            rev = self._generated.get(source.name)
            if source.name in self._dead:
                continue
            failed = self._observe_failed.pop(source.name, None) if self._observe_failed \
                else None
            if failed is not None:  # observe or setup raised: like a failing generate
                self._stirred.discard(source.name)
                self._generated[source.name] = self.scene.revision
                self._replace(source, [SourceFailure(source.name, failed)])
                if source.name in self._hung:
                    self._dead.add(source.name)
                continue
            stirred = source.name in self._stirred
            delta = changed if changed is not None or rev is None else \
                self.scene.changes_since(rev)
            if not force and rev is not None and not stirred and \
                    not self._needs(source, delta or set()):
                continue
            self._stirred.discard(source.name)
            self._generated[source.name] = self.scene.revision
            got = self._run(source)
            if isinstance(got, str):
                self._replace(source, [SourceFailure(source.name, got)])
            else:
                self._replace(source, got)

    def _replace(self, source: KnowledgeSource, new: list[Expectation]) -> None:
        owned = self._owned[source.name]
        category_of = source.category_of
        wanted = {e.id: e for e in new}
        for id in [i for i in owned if i not in wanted]:
            self.pool.remove(id)
            del owned[id]
        for e in new:
            path = tuple(category_of(e))
            if e.id in owned:
                old = self.pool.get(e.id)
                if owned[e.id] != path:
                    self.pool.remove(e.id)
                    self.pool.add(e, path)
                elif signature(old) != signature(e):
                    self.pool.adapt(e)
            else:
                self.pool.add(e, path)
            owned[e.id] = path

    # -- running -----------------------------------------------------------------------------
    def feed(self, event: Event) -> None:
        """Apply a checked event to the scene, then let the observing sources look at it
        (:meth:`KnowledgeSource.observe`): :meth:`feed_many` of one event."""
        self.feed_many((event,))

    def feed_many(self, events: Sequence[Event]) -> None:
        """Apply checked events to the scene in order, each observed by the observing
        sources after it is applied, exactly as :meth:`feed` of each in turn.

        With observing sources, the events are applied and observed on the monitor's watch
        thread, one after the other, while this waits: it returns when all are done, or once
        a source's ``observe`` has not returned within ``timeout`` seconds. That one
        becomes one ``<source>:source`` failure ("observe took more than the timeout of
        10 s and was given up on") at the next validation and is not asked again; its
        call's thread is abandoned, whatever it does later is ignored, and the rest of the
        batch goes on, on a new watch. One handoff serves the whole batch. Any thread may
        call this (one at a time: the monitor is not meant to be shared between threads).
        """
        if self._closed:
            self._check_open()
        if not self._observers:
            scene = self.scene
            for event in events:
                apply_event(scene, event)
            return
        self._observe(events)

    def _observe(self, events: Sequence[Event]) -> None:
        """Apply ``events`` and have the observing sources that are not dead or failed
        observe after each, on the watch thread, waiting at most ``timeout`` seconds for
        each call."""
        start = 0
        while start < len(events):
            sources: Sequence[KnowledgeSource] = self._observers
            if self._dead or self._observe_failed:
                out = self._dead.union(self._observe_failed)
                sources = [s for s in sources if s.name not in out]
            if not sources:  # nobody left to ask: apply the rest here
                scene = self.scene
                for event in events[start:]:
                    apply_event(scene, event)
                return
            watch = self._watch or self._watch_start()
            # the scene's apply, not a method of the monitor: the idle watch must not keep
            # the monitor alive (its finalizer stops the watch)
            apply = functools.partial(apply_event, self.scene)
            hung = watch.ask(events, sources, apply, self.timeout, start=start)
            self._stirred.update(watch.stirred)
            self._observe_failed.update(watch.failed)
            if watch.error is not None:
                raise watch.error
            if hung is None:
                return
            at_event, at_source = hung
            name = sources[at_source].name  # not asked again; the rest are, on a new watch
            self._observe_failed[name] = (f"observe took more than the timeout of "
                                          f"{self.timeout:g} s and was given up on")
            self._hung.add(name)
            self._watch_drop()
            # go on after the hung call: the same event's later sources (it was applied),
            # then the events after it
            self._ask_rest_of_event(events[at_event], [
                s for s in sources[at_source + 1:] if s.name not in self._observe_failed])
            start = at_event + 1

    def _ask_rest_of_event(self, event: Event, sources: Sequence[KnowledgeSource]) -> None:
        """After a hang, ask the sources after the hung one to observe ``event`` (already
        applied), on a new watch; a further hang is handled the same way."""
        while sources:
            watch = self._watch or self._watch_start()
            apply = functools.partial(apply_event, self.scene)
            hung = watch.ask((event,), sources, apply, self.timeout, applied=True)
            self._stirred.update(watch.stirred)
            self._observe_failed.update(watch.failed)
            if hung is None:
                return
            name = sources[hung[1]].name
            self._observe_failed[name] = (f"observe took more than the timeout of "
                                          f"{self.timeout:g} s and was given up on")
            self._hung.add(name)
            self._watch_drop()
            sources = [s for s in sources[hung[1] + 1:] if s.name not in self._observe_failed]

    def _watch_start(self) -> _Watch:
        watch = self._watch = _Watch(self.view, f"kb-expect:observe:{self.scene.name}")
        self._unwatch = weakref.finalize(self, watch.stop)  # not to outlive the monitor
        return watch

    def _watch_drop(self) -> None:
        """Forget the watch (abandoned, or stopped when the monitor closes)."""
        if self._unwatch is not None:
            self._unwatch.detach()
        self._watch = self._unwatch = None

    def validate(self, t: float | None = None, events: Iterable[str] = ()) -> Snapshot:
        """Regenerate what is needed, validate, record, and return the snapshot."""
        if t is not None and t > self.scene.time:
            self.scene.set_time(t)
        t = self.scene.time
        changed = None if self._validated_rev < 0 else \
            self.scene.changes_since(self._validated_rev)
        self.regenerate(force=not self._generated, changed=changed)
        self._validated_rev = self.scene.revision
        tree = self.pool.validate(self.view, t, changed=changed, events=events)
        last = self.snapshot
        # an unchanged tree (the pool shares what did not change) has the same diagnosis
        violations = last.violations if last is not None and last.tree is tree \
            else diagnose(tree)
        snap = Snapshot(t, tree, violations, self.tracker.update(t, tree))
        if self.history is not None:
            self.last_record = self.history.record(t, tree.normality,
                                                   self._violation_rows(violations))
        self.snapshot = snap
        return snap

    def _violation_rows(self, violations: list[Violation]) -> list[StoredViolation]:
        """The violations for the history. A leaf node is immutable and sits at one path,
        so the record made for it at the previous snapshot is handed in again while it
        lasts, and the store encodes a lasting violation once, not at every snapshot."""
        if violations is self._rows_of:  # the diagnosis of an unchanged tree: the same rows
            return self._row_list
        previous = self._rows
        rows = {v.node: previous.get(v.node) or StoredViolation(v.to_dict())
                for v in violations}
        self._rows, self._rows_of, self._row_list = rows, violations, list(rows.values())
        return self._row_list

    def expectations(self) -> list[Expectation]:
        """Every expectation now in the pool, generated fresh if none was yet."""
        if self.snapshot is None and not self._generated:
            self.regenerate(force=True)
        return list(self.pool)

    # -- the end -----------------------------------------------------------------------------
    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._closed

    def close(self) -> dict[str, str]:
        """Close every source once (:meth:`KnowledgeSource.close`) and return why any
        failed to, by source name.

        A source whose ``close`` raises is reported (in the result, and as a
        :class:`RuntimeWarning`) and the others are closed all the same. Calling this
        again does nothing and returns ``{}``. Sources that hung are closed too (their
        abandoned thread may still be running). The history is not closed: the caller
        gave it and owns it. Afterwards :meth:`feed`, :meth:`validate` and
        :meth:`regenerate` raise :class:`~kb_expect.errors.SourceError`; the last
        :attr:`snapshot` stays readable.
        """
        if self._closed:
            return {}
        self._closed = True
        if self._watch is not None:
            self._watch.stop()
            self._watch_drop()
        failures: dict[str, str] = {}
        for source in self.sources:
            try:
                source.close()
            except Exception as exc:  # one source's failure must not keep the others open
                failures[source.name] = f"close raised {type(exc).__name__}: {exc}"
                warnings.warn(f"knowledge source {source.name!r}: {failures[source.name]}",
                              RuntimeWarning, stacklevel=2)
        return failures

    def _check_open(self) -> None:
        if self._closed:
            raise SourceError("the monitor is closed: its knowledge sources were released")

    def __enter__(self) -> Monitor:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def signature(e: Expectation) -> tuple[Any, ...]:
    """What the monitor compares to tell whether a regenerated expectation differs from the
    one in the pool with the same id (then it adapts the pool to the new one): its type,
    statement, subjects, critical threshold, read keys, and its
    :attr:`~kb_expect.expectations.expectation.Expectation.content` (``None`` unless the
    type sets it: an expectation whose meaning lies in numbers the statement does not show,
    such as an online source's distribution or expected duration, sets it to a tuple of
    them, so a changed number is adapted).

    >>> from kb_expect import LogicalExpectation
    >>> a = LogicalExpectation("demo:lit", "the lamp is lit", holds=True)
    >>> signature(a) == signature(LogicalExpectation("demo:lit", "the lamp is lit",
    ...                                              holds=False))
    True
    """
    return (type(e), e.statement, e.subjects, e.critical, e.reads, e.content)
