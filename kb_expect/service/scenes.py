"""The scenes of the service: each a session on a thread of its own, journaled.

A :class:`SceneHost` holds one scene: its :class:`~kb_expect.runtime.session.Session` (made
from the posted world, with mesh files only from ``--data``), and a single worker thread
that runs everything the session does: feeding, validating, checking. So validation never
runs on the HTTP event loop, a scene's work happens in the order it was asked for, and a
slow scene (a source that takes its time) delays nobody else's requests. The methods whose
names end in ``_now`` run on that thread (through :meth:`SceneHost.submit`); the others may
be called from anywhere.

A batch of events (:meth:`SceneHost.post_now`) goes through four steps:

1. **Checked, all of it, first.** Each event is checked against the scene as the events
   before it in the batch will have left it, without applying any: plain events (poses,
   state, context, ``seen``) against the scene itself, each ``t`` against the one before;
   once an event of the batch adds or removes something, the rest are checked against an
   :class:`_Overlay`, the scene with those ids added or removed, so an entity that one event
   adds can be moved by a later one. A refused event is an
   :class:`~kb_expect.errors.InputError` naming its index and field
   (``events[3].pose.cup_1.position: ...``), and nothing of the batch is applied.
2. **Journaled** (:meth:`~kb_expect.service.journal.Journal.append_events`: durable when it
   returns), and then **answered**: the request's answer does not wait for steps 3 and 4,
   which the scene's thread does while the client prepares its next batch. Anything asked of
   the scene later (the next batch, a check, the expectations) runs after them, on the same
   thread, so every read after an answer sees the batch applied.
3. **Applied**, in order.
4. **Validated**: after every batch, or, for a scene made with a ``period``, when the batch
   has moved the scene's time ``period`` seconds or more past the last validation. Each
   validation is a snapshot numbered by the scene's sequence (1 for the validation made
   when the scene is created), recorded in the journal and published to the scene's stream
   subscribers.

Restarting with the same state folder rebuilds each scene from the journal
(:meth:`SceneRegistry.restore`): the session is made again from the world, and each batch is
fed and validated by the same rule, which gives the same snapshots with the same numbers;
nothing is published while rebuilding.
"""

from __future__ import annotations

import math
import re
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any, Protocol, TypeVar

from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.errors import (
    DuplicateIdError,
    InputError,
    KbExpectError,
    NotFoundError,
    UnknownSourceError,
)
from kb_expect.io.events import Event, event_from_dict
from kb_expect.plugins.registry import SourceRegistry
from kb_expect.runtime.monitor import Snapshot
from kb_expect.runtime.session import Session
from kb_expect.service.config import ServiceLimits
from kb_expect.tree.display import check_report

__all__ = ["SceneHost", "SceneRegistry", "LimitExceeded", "Subscriber", "SCENE_ID"]

T = TypeVar("T")

SCENE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
"""What a scene id may be: 1 to 64 letters, digits, ``_``, ``.`` and ``-``, starting with a
letter or digit (it is part of URLs)."""

_NODE_LISTS = ("entities", "regions", "agents")


class LimitExceeded(InputError):
    """Raised when a request goes beyond one of the service's limits
    (:class:`~kb_expect.service.config.ServiceLimits`); ``status`` is the HTTP status it
    is answered with (413 for a body or a batch too large, 422 otherwise)."""

    def __init__(self, message: str, *, field: str, status: int = 422) -> None:
        super().__init__(message, field=field)
        self.status = status


class Subscriber(Protocol):
    """What a scene publishes its snapshots to (a stream's queue,
    :class:`kb_expect.service.stream.StreamQueue`): ``offer`` is called on the scene's
    thread and must never block."""

    def offer(self, seq: int, line: Mapping[str, Any]) -> None:
        """Take snapshot number ``seq`` (its replay line, ``seq`` included)."""


class JournalLike(Protocol):
    """The part of :class:`kb_expect.service.journal.Journal` that scenes use."""

    def create_scene(self, scene_id: str, world: Mapping[str, Any], sources: list[str],
                     period: float | None) -> None: ...
    def delete_scene(self, scene_id: str) -> None: ...
    def append_events(self, scene_id: str, events: Sequence[Mapping[str, Any]], *,
                      text: str | None = None) -> tuple[int, int]: ...
    def record_snapshot(self, scene_id: str, seq: int, line: Mapping[str, Any]) -> None: ...
    def snapshots(self, scene_id: str, since_seq: int = 0, since_t: float | None = None
                  ) -> list[tuple[int, dict[str, Any]]]: ...
    def scenes(self) -> list[Any]: ...
    def batches(self, scene_id: str) -> Iterable[tuple[int, list[dict[str, Any]]]]: ...


class _Overlay:
    """The scene as the checked events of a batch will leave it, for checking the next one:
    the ids added and removed so far, and the latest time; everything else is the scene's.

    Only what the event checker asks of a scene is answered here (``in``, ``kind``,
    ``agent``, ``time``); ``_attrs`` is empty so that its fast path for plain frames hands
    every event to the full check, which asks those.
    """

    def __init__(self, scene: Any) -> None:
        self._scene = scene
        self._attrs: dict[str, Any] = {}
        self.kinds: dict[str, str] = {}
        self.added: dict[str, Any] = {}  # id -> the record an earlier event adds
        self.gone: set[str] = set()
        self.time = float(scene.time)

    def __contains__(self, id: object) -> bool:
        return id in self.kinds or (id not in self.gone and id in self._scene)

    def kind(self, id: str) -> str:
        return self.kinds[id] if id in self.kinds else str(self._scene.kind(id))

    def agent(self, id: str) -> Any:
        """The agent ``id`` (its type decides whether it may navigate), added earlier in
        the batch or the scene's."""
        node = self.added.get(id)
        return node if node is not None else self._scene.agent(id)

    def apply(self, event: Event) -> None:
        """What ``event`` changes of what this overlay answers."""
        from kb_expect.scene.graph import Agent

        self.time = event.t
        for node in event.add:
            self.kinds[node.id] = "agent" if isinstance(node, Agent) else "entity"
            self.added[node.id] = node
            self.gone.discard(node.id)
        for id in event.remove:
            self.kinds.pop(id, None)
            self.added.pop(id, None)
            self.gone.add(id)

    def __getattr__(self, name: str) -> Any:  # meta, ontology, is_a, has_floor, ...
        return getattr(self._scene, name)


def count_nodes(world: Mapping[str, Any]) -> int:
    """The entities, regions and agents a world document lists (0 for what is not a list).

    >>> count_nodes({"entities": [{}, {}], "regions": [{}], "agents": "nonsense"})
    3
    """
    return sum(len(world[k]) for k in _NODE_LISTS if isinstance(world.get(k), list))


class SceneHost:
    """One scene of the service: its session, its worker thread, its subscribers.

    Parameters
    ----------
    scene_id:
        The scene's id (:data:`SCENE_ID`).
    world:
        The SPEC §2 world, as JSON data.
    sources:
        Source names, or ``None`` for every available source.
    period:
        Seconds of scene time between validations, or ``None``: after every batch.
    data:
        The folder mesh files may come from (``--data``), or ``None``.
    limits:
        The service's limits (the entities a scene may grow to).
    journal:
        Where the scene is journaled, or ``None`` (nothing is durable: for tests).
    registry:
        Where source names are looked up (default: the installed sources).
    """

    def __init__(self, scene_id: str, world: Mapping[str, Any], sources: list[str] | None,
                 period: float | None, *, data: Path | None, limits: ServiceLimits,
                 journal: JournalLike | None, registry: SourceRegistry | None = None) -> None:
        self._registry = registry
        self.id = scene_id
        self.world = dict(world)
        self.requested_sources = sources
        self.period = period
        self.created = time.time()
        self._data = data
        self._limits = limits
        self._journal = journal
        self._executor = ThreadPoolExecutor(1, thread_name_prefix=f"scene-{scene_id}")
        self._session: Session | None = None
        self._subscribers: set[Subscriber] = set()
        self._lock = threading.Lock()
        self.seq = 0
        self.latest: dict[str, Any] | None = None
        self._last_validated: float = -math.inf
        self._pending = False  # events applied since the last validation

    # -- the worker thread -------------------------------------------------------------------
    def submit(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> Future[T]:
        """Run ``fn(*args, **kwargs)`` on the scene's thread, after what was submitted
        before."""
        return self._executor.submit(fn, *args, **kwargs)

    @property
    def session(self) -> Session:
        """The scene's session (use it on the scene's thread only)."""
        if self._session is None:
            raise NotFoundError(f"scene {self.id!r} is not open")
        return self._session

    @property
    def sources(self) -> list[str]:
        """The names of the scene's sources (those asked for until the session is open)."""
        if self._session is not None:
            return [s.name for s in self._session.sources]
        return list(self.requested_sources or [])

    def open_now(self, *, journal_it: bool, publish: bool = True) -> None:
        """Make the session from the world and validate once (snapshot 1); journal the
        scene first if ``journal_it`` (a new scene, not one being restored)."""
        roots = [self._data] if self._data is not None else []
        try:
            self._session = Session(self.world, self.requested_sources, mesh_roots=roots,
                                    registry=self._registry)
        except UnknownSourceError as exc:  # the registry names its own field, 'source'
            raise InputError(exc.message, field="sources") from None
        try:
            if journal_it and self._journal is not None:
                self._journal.create_scene(self.id, self.world, self.sources, self.period)
            self._validate_now(publish)
        except BaseException:
            self._session.close()
            self._session = None
            raise

    def check_events_now(self, events: Sequence[Any]) -> list[Event]:
        """Check every event of a batch against the scene as the ones before it leave it,
        applying none (see the module docstring); the first refused one raises an
        :class:`InputError` naming ``events[i]`` and its field."""
        scene = self.session.scene
        overlay: _Overlay | None = None
        last_t: float | None = None
        checked: list[Event] = []
        added = 0
        for i, raw in enumerate(events):
            try:
                if not isinstance(raw, Mapping):
                    raise InputError(f"must be an object, got {_json_type(raw)}")
                if overlay is None and ("add" in raw or "remove" in raw):
                    overlay = _Overlay(scene)
                    overlay.time = scene.time if last_t is None else last_t
                target: Any = overlay if overlay is not None else scene  # a scene to it
                event = event_from_dict(raw, target, last_t=last_t)
            except InputError as exc:
                field = f"events[{i}]"
                if exc.field and exc.field != "event":
                    field += exc.field if exc.field.startswith("[") else f".{exc.field}"
                raise InputError(exc.message, field=field) from None
            added += len(event.add) - len(event.remove)
            if added > 0 and _nodes(scene) + added > self._limits.entities:
                raise LimitExceeded(
                    f"the scene would hold more than {self._limits.entities} entities, "
                    f"regions and agents (the limit: --max-entities)", field=f"events[{i}].add")
            if overlay is not None:
                overlay.apply(event)
            last_t = event.t
            checked.append(event)
        return checked

    def post_now(self, events: Sequence[Any], *, journal_it: bool = True,
                 publish: bool = True, text: str | None = None,
                 acknowledge: Callable[[dict[str, Any]], None] | None = None
                 ) -> dict[str, Any]:
        """Check, journal, apply and (when due) validate one batch; the answer of
        ``POST /scenes/{id}/events``: ``{"accepted": N, "t": the scene's time}``.

        ``acknowledge``, when given, is called with that answer as soon as the batch is
        journaled, before it is applied: the service answers the request then, and the
        scene's thread goes on applying and validating while the client sends its next
        batch. Everything submitted to the scene afterwards (the next batch, a check, a
        read) still runs after this batch is applied and validated, so what a client reads
        after the answer always includes the batch.

        ``text``, when given, is ``events`` as the JSON text of a list (the request's own,
        :func:`kb_expect.service.app.parse_events`): the journal stores it as it is.
        """
        checked = self.check_events_now(events)
        if journal_it and self._journal is not None and checked:
            self._journal.append_events(self.id, list(events), text=text)
        session = self.session
        # each accepted t is >= the scene's time (checked), so the last one is the new time
        answer = {"accepted": len(checked),
                  "t": checked[-1].t if checked else session.scene.time}
        if acknowledge is not None:
            acknowledge(answer)
        session.monitor.feed_many(checked)  # one handoff to the observing sources' thread
        if checked:
            self._pending = True
            slack = DEFAULT_TOLERANCES.time_slack * max(1.0, abs(session.scene.time))
            if self.period is None or \
                    session.scene.time >= self._last_validated + self.period - slack:
                self._validate_now(publish)
        return answer

    def _validate_now(self, publish: bool) -> Snapshot:
        snap = self.session.validate()
        self.seq += 1
        line = {"seq": self.seq, **snap.to_line()}
        self._last_validated = snap.t
        self._pending = False
        self.latest = line
        if self._journal is not None:
            self._journal.record_snapshot(self.id, self.seq, line)
        if publish:
            with self._lock:
                subscribers = list(self._subscribers)
            for sub in subscribers:
                sub.offer(self.seq, line)
        return snap

    def check_now(self) -> dict[str, Any]:
        """The SPEC §4 ``check`` object of the scene's latest validation (no new one is
        made: a validation changes the alert state, so only the rule of
        :meth:`post_now` makes them, which a restart repeats)."""
        session = self.session
        snap = session.monitor.snapshot
        if snap is None:
            snap = self._validate_now(publish=True)
        return check_report(session.name, snap.t, snap.tree)

    def expectations_now(self) -> dict[str, Any]:
        """``{"world": name, "expectations": [...]}``, as ``kb-expect expectations``."""
        session = self.session
        return {"world": session.name, "expectations": session.expectations()}

    def describe(self, *, world: bool = True) -> dict[str, Any]:
        """``{"id", "world", "sources", "t", "normality", "seq", "period"}`` (``world``
        is the posted world, or with ``world=False`` its name only)."""
        latest = self.latest or {}
        name = self.world.get("name", "world")
        return {"id": self.id, "world": self.world if world else name,
                "name": name, "sources": self.sources,
                "t": latest.get("t"), "normality": latest.get("normality"),
                "seq": self.seq, "period": self.period}

    # -- subscribers -------------------------------------------------------------------------
    def subscribe(self, sub: Subscriber) -> None:
        """Have ``sub`` offered every snapshot from now on."""
        with self._lock:
            self._subscribers.add(sub)

    def unsubscribe(self, sub: Subscriber) -> None:
        """Stop offering snapshots to ``sub`` (nothing if it was not subscribed)."""
        with self._lock:
            self._subscribers.discard(sub)

    # -- the end -----------------------------------------------------------------------------
    def close(self, wait: bool = True) -> None:
        """Finish what was submitted, close the session's sources, stop the thread."""
        def shut() -> None:
            if self._session is not None:
                self._session.close()
        try:
            self._executor.submit(shut).result() if wait else self._executor.submit(shut)
        finally:
            self._executor.shutdown(wait=wait)


def _nodes(scene: Any) -> int:
    return len(scene.entities()) + len(scene.regions()) + len(scene.agents())


def _json_type(value: Any) -> str:
    """The JSON name of a value's type."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    return type(value).__name__


class SceneRegistry:
    """Every scene of the service, by id, bounded by the limits.

    Parameters
    ----------
    limits:
        The service's limits (scenes, entities).
    data:
        ``--data``: the folder mesh files may come from.
    journal:
        The journal, or ``None`` (nothing durable).
    sources:
        Where source names are looked up (default: the installed sources).
    """

    def __init__(self, limits: ServiceLimits, data: Path | None,
                 journal: JournalLike | None, sources: SourceRegistry | None = None) -> None:
        self.sources = sources
        self.limits = limits
        self.data = data
        self.journal = journal
        self._hosts: dict[str, SceneHost] = {}
        self._reserved: set[str] = set()
        self._lock = threading.Lock()
        self._counter = 0

    def get(self, scene_id: str) -> SceneHost:
        """The scene ``scene_id``, or :class:`NotFoundError`."""
        host = self._hosts.get(scene_id)
        if host is None:
            raise NotFoundError(f"id: no scene {scene_id!r}")
        return host

    def all(self) -> list[SceneHost]:
        """Every scene, in the order they were made."""
        return list(self._hosts.values())

    def reserve(self, scene_id: str | None, world: Any) -> str:
        """Check a new scene's id and size against the limits and hold its id: the id
        (made if not given: ``scene-<n>``)."""
        if not isinstance(world, Mapping):
            raise InputError(f"must be a world object, got {_json_type(world)}", field="world")
        nodes = count_nodes(world)
        if nodes > self.limits.entities:
            raise LimitExceeded(f"{nodes} entities, regions and agents is more than the "
                                f"limit {self.limits.entities} (--max-entities)",
                                field="world.entities")
        with self._lock:
            if len(self._hosts) + len(self._reserved) >= self.limits.scenes:
                raise LimitExceeded(f"the service holds {self.limits.scenes} scenes, its "
                                    f"limit (--max-scenes); delete one first", field="scenes")
            if scene_id is None:
                while True:
                    self._counter += 1
                    scene_id = f"scene-{self._counter}"
                    if scene_id not in self._hosts and scene_id not in self._reserved:
                        break
            elif not isinstance(scene_id, str) or not SCENE_ID.fullmatch(scene_id):
                raise InputError(f"must be 1 to 64 letters, digits, '_', '.' or '-', "
                                 f"starting with a letter or digit, got {scene_id!r}",
                                 field="id")
            elif scene_id in self._hosts or scene_id in self._reserved:
                raise DuplicateIdError(f"a scene {scene_id!r} exists", field="id")
            self._reserved.add(scene_id)
        return scene_id

    def release(self, scene_id: str) -> None:
        """Give up a reserved id (its scene could not be made)."""
        with self._lock:
            self._reserved.discard(scene_id)

    def host(self, scene_id: str, world: Mapping[str, Any], sources: list[str] | None,
             period: float | None) -> SceneHost:
        """A new, unopened host for a reserved id."""
        return SceneHost(scene_id, world, sources, period, data=self.data,
                         limits=self.limits, journal=self.journal, registry=self.sources)

    def add(self, host: SceneHost) -> None:
        """Register an opened host under its reserved id."""
        with self._lock:
            self._reserved.discard(host.id)
            self._hosts[host.id] = host

    def remove(self, scene_id: str) -> SceneHost:
        """Unregister a scene and forget it in the journal; the caller closes it."""
        with self._lock:
            host = self._hosts.pop(scene_id, None)
        if host is None:
            raise NotFoundError(f"id: no scene {scene_id!r}")
        if self.journal is not None:
            self.journal.delete_scene(scene_id)
        return host

    def restore(self) -> list[str]:
        """Rebuild every journaled scene (see the module docstring); the ids restored.
        A scene that cannot be rebuilt any more (a source gone) is a
        :class:`~kb_expect.errors.KbExpectError` naming it."""
        if self.journal is None:
            return []
        done = []
        for js in self.journal.scenes():
            host = SceneHost(js.id, js.world, list(js.sources), js.period, data=self.data,
                             limits=self.limits, journal=self.journal, registry=self.sources)
            try:
                host.submit(host.open_now, journal_it=False, publish=False).result()
                for _, batch in self.journal.batches(js.id):
                    host.submit(host.post_now, batch, journal_it=False,
                                publish=False).result()
            except KbExpectError as exc:
                host.close()
                raise KbExpectError(f"scene {js.id!r} cannot be restored from the "
                                    f"journal: {exc}") from exc
            with self._lock:
                self._hosts[js.id] = host
            done.append(js.id)
        return done

    def close(self) -> None:
        """Finish each scene's work and close its sources."""
        with self._lock:
            hosts = list(self._hosts.values())
            self._hosts.clear()
        for host in hosts:
            host.close()
