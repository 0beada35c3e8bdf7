"""A session: knowledge sources watching one world, the way to run kb-expect from Python.

A :class:`Session` is what every command of ``kb-expect`` runs on, and what a program,
a notebook, a test or the reasoning service uses: it loads a world (a file, a bundled
world's name, or the world as a dict), makes the knowledge sources (by their registered
names, or instances), and puts both under a :class:`~kb_expect.runtime.monitor.Monitor`.
Events go in as the SPEC §3 objects they are on the wire, checked as a stream's lines are;
what comes out is the :class:`~kb_expect.runtime.monitor.Snapshot` of a validation, or the
very dicts that ``kb-expect expectations`` and ``kb-expect check`` print as JSON.

Examples
--------
>>> with Session("breakfast", ["geometry"]) as session:
...     session.validate().normality
...     session.feed({"t": 1.0, "pose": {"fork_1": {"position": [0.5, 0.3, 0.0]}}})
...     report = session.check()
1.0
>>> report["violations"][0]["id"], report["violations"][0]["normality"]
('geometry:not_moving(fork_1)', 0.0)

Leaving the ``with`` block closes every source (:meth:`Session.close`): a source may hold
worker processes or files.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

from kb_expect.base.files import check_folder
from kb_expect.errors import InputError
from kb_expect.io.bundled import resolve_world
from kb_expect.io.events import Event, event_from_dict, parse_event
from kb_expect.io.world import load_world, parse_world
from kb_expect.plugins.registry import SourceRegistry
from kb_expect.plugins.source import KnowledgeSource
from kb_expect.runtime.alerts import AlertRule
from kb_expect.runtime.monitor import Monitor, Snapshot
from kb_expect.scene.graph import SceneGraph
from kb_expect.tree.display import check_report

__all__ = ["Session", "world_file"]

World = str | os.PathLike[str] | Mapping[str, Any]
"""What a session is made from: a world file, a bundled world's name, or a SPEC §2 world."""

EventLike = Mapping[str, Any] | str | Event
"""One SPEC §3 event: its object as a mapping, one JSON line, or an :class:`Event` already
checked against the session's scene."""


def world_file(world: str | os.PathLike[str]) -> Path:
    """The world file that ``world`` names: an existing path as it is, else a bundled
    world's name (``"breakfast"``: :func:`kb_expect.io.bundled.resolve_world`), else the
    path as given, for the loader to say what is wrong with it (``no such file``, naming
    the file as every other problem of a world file is named).

    >>> world_file("breakfast").name
    'breakfast.yaml'
    >>> world_file("no/such/world.yaml")
    PosixPath('no/such/world.yaml')
    """
    try:
        return resolve_world(world)
    except (InputError, OSError, ValueError):  # neither (or no name a file system takes):
        return Path(world)  # the loader's error names the file (SPEC §4)


class Session:
    """Knowledge sources watching one world: events in, validations out.

    Parameters
    ----------
    world:
        A world file (YAML or JSON; a ``str`` or path), a bundled world's name
        (``"breakfast"``, see :func:`world_file`), or the world itself as a mapping (a
        SPEC §2 document, as ``yaml.safe_load`` or ``json.load`` make it; mesh files are
        then found only through ``mesh_roots`` and the bundled worlds' folder). It is
        checked completely: a problem is an :class:`~kb_expect.errors.InputError` naming
        the file (if any), the line (if known) and the field.
    sources:
        The knowledge sources: registered names (looked up in ``registry``) and
        :class:`~kb_expect.plugins.source.KnowledgeSource` instances, in any mix; a name
        given twice counts once. ``None`` (the default): every available source.
    registry:
        Where names are looked up (default: the installed sources,
        :class:`~kb_expect.plugins.registry.SourceRegistry`).
    mesh_roots:
        More folders that mesh files may come from.
    alerts:
        Threshold alert rules (critical expectations always alarm).
    history:
        Where each snapshot is recorded (a :class:`~kb_expect.runtime.history.HistoryStore`,
        or anything with ``record(t, normality, violations)``); the caller owns it.
    timeout:
        Seconds a source's ``setup``, ``generate`` or ``observe`` may take.

    Notes
    -----
    The session owns its sources, those made from names and the instances it was given:
    :meth:`close` (or leaving a ``with`` block) closes each once. Validation is
    incremental: :meth:`validate` revalidates only what the events fed since the last one
    changed, and regenerates a source's expectations only when what it reads changed.
    """

    def __init__(self, world: World, sources: Iterable[str | KnowledgeSource] | None = None,
                 *, registry: SourceRegistry | None = None,
                 mesh_roots: Iterable[str | os.PathLike[str]] = (),
                 alerts: Iterable[AlertRule] = (), history: Any = None,
                 timeout: float = 10.0) -> None:
        roots = [Path(p) for p in mesh_roots]
        self._path: Path | None
        if isinstance(world, Mapping):
            from kb_expect.ontology.hierarchy import default_ontology

            for root in roots:
                check_folder(root, "mesh_roots")
            self._path = None
            scene = parse_world(world, ontology=default_ontology(), mesh_roots=roots)
        elif isinstance(world, str | os.PathLike):
            self._path = world_file(world)
            scene = load_world(self._path, mesh_roots=roots)
        else:
            raise InputError(f"must be a world file, a bundled world's name or a world "
                             f"mapping, got {type(world).__name__}", field="world")
        made, mine = _sources(sources, registry)
        try:
            self._monitor = Monitor(scene, made, alerts=alerts, history=history,
                                    timeout=timeout)
        except BaseException:
            _close_quietly(mine)  # no monitor owns them, and nobody else has them
            raise

    # -- what it watches ---------------------------------------------------------------------
    @property
    def scene(self) -> SceneGraph:
        """The scene graph the events change (read it; change it only through :meth:`feed`)."""
        return self._monitor.scene

    @property
    def monitor(self) -> Monitor:
        """The monitor underneath: its pool, its latest :attr:`~Monitor.snapshot`, its
        alert tracker."""
        return self._monitor

    @property
    def sources(self) -> list[KnowledgeSource]:
        """The knowledge sources, in the order given."""
        return list(self._monitor.sources)

    @property
    def name(self) -> str:
        """The world's name (its ``name`` field, else the file's stem)."""
        return self._monitor.scene.name

    @property
    def path(self) -> Path | None:
        """The world file, or ``None`` for a session made from a mapping."""
        return self._path

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._monitor.closed

    # -- events in ---------------------------------------------------------------------------
    def feed(self, event: EventLike) -> None:
        """Check one event against the scene, apply it, and let the observing sources look
        at it.

        ``event`` is a SPEC §3 event: its object as a mapping
        (``{"t": 1.0, "pose": {...}}``, checked by
        :func:`~kb_expect.io.events.event_from_dict`), one JSON line (by
        :func:`~kb_expect.io.events.parse_event`), or an :class:`Event` that was checked
        against this scene as it is now. A refused event raises
        :class:`~kb_expect.errors.InputError` naming the field, exactly as that line of an
        event stream would, and changes nothing. Nothing is validated: call
        :meth:`validate` when a validation is due.
        """
        if isinstance(event, str):
            checked = parse_event(event, self.scene)
        elif isinstance(event, Event):
            checked = event
        else:
            checked = event_from_dict(event, self.scene)
        self._monitor.feed(checked)

    def feed_many(self, events: Iterable[EventLike]) -> int:
        """Feed ``events`` in order, as the lines of a stream; return how many were fed.

        The events before a refused one stay applied, as the lines before a bad line of
        ``kb-expect replay``'s stream are; the refused one changes nothing, and its error
        names its index: ``events[3].t: must not decrease: ...``.
        """
        count = 0
        for count, event in enumerate(events, 1):
            try:
                self.feed(event)
            except InputError as exc:
                field = f"events[{count - 1}]"
                if exc.field and exc.field != "event":
                    field += exc.field if exc.field.startswith("[") else f".{exc.field}"
                raise InputError(exc.message, file=exc.file, line=exc.line,
                                 field=field) from None
        return count

    # -- validations out ---------------------------------------------------------------------
    def validate(self, t: float | None = None) -> Snapshot:
        """Validate now (or at time ``t``, if it is later than the scene's): the snapshot
        with the normality tree, its violations worst first, and the alerts raised or
        cleared. The first validation generates the expectations."""
        return self._monitor.validate(t)

    def expectations(self) -> list[dict[str, Any]]:
        """The expectations the sources hold now, unvalidated, sorted by id: the list that
        ``kb-expect expectations --format json`` prints under ``"expectations"`` (SPEC §4).
        They are generated first if nothing was validated yet."""
        return [e.describe() for e in sorted(self._monitor.expectations(), key=lambda e: e.id)]

    def check(self, t: float | None = None) -> dict[str, Any]:
        """Validate (as :meth:`validate`) and return the SPEC §4 ``check`` object: the dict
        that ``kb-expect check --format json`` prints."""
        snap = self.validate(t)
        return check_report(self.name, snap.t, snap.tree)

    # -- the end -----------------------------------------------------------------------------
    def close(self) -> dict[str, str]:
        """Close every source once (:meth:`Monitor.close`); return why any failed to, by
        source name (each failure is also a :class:`RuntimeWarning`). Calling it again does
        nothing. Afterwards :meth:`feed` and :meth:`validate` raise
        :class:`~kb_expect.errors.SourceError`."""
        return self._monitor.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        names = ", ".join(s.name for s in self._monitor.sources)
        state = ", closed" if self.closed else ""
        return f"Session({self.name!r}, sources=[{names}], t={self.scene.time:g}{state})"


def _sources(sources: Iterable[str | KnowledgeSource] | None, registry: SourceRegistry | None
             ) -> tuple[list[KnowledgeSource], list[KnowledgeSource]]:
    """The source instances, and those of them made here: names made by the registry
    (every available one for ``None``), instances as they are. A name twice counts once;
    two sources of one name otherwise are an :class:`InputError`."""
    if registry is None:
        registry = SourceRegistry()
    given: list[str | KnowledgeSource] = list(registry.available() if sources is None
                                              else sources)
    for item in given:
        if not isinstance(item, str | KnowledgeSource):
            raise InputError(f"expected source names or KnowledgeSource instances, got "
                             f"{type(item).__name__}", field="sources")
    names = [s if isinstance(s, str) else s.name for s in given]
    for item in given:
        if not isinstance(item, str) and names.count(item.name) > 1:
            raise InputError(f"source {item.name!r} is given twice", field="sources")
    made: list[KnowledgeSource] = []
    mine: list[KnowledgeSource] = []
    try:
        for item in given:
            if isinstance(item, KnowledgeSource):
                made.append(item)
            elif all(s.name != item for s in made):  # a name again counts once
                source = registry.create(item)
                made.append(source)
                mine.append(source)
    except BaseException:
        _close_quietly(mine)
        raise
    return made, mine


def _close_quietly(sources: Iterable[KnowledgeSource]) -> None:
    """Close ``sources`` on the way out of an error, which is the one that goes up."""
    for source in sources:
        with contextlib.suppress(Exception):
            source.close()
