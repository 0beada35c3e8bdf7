"""The service's journal: every scene's world and every accepted event, durable in SQLite.

The reasoning service keeps its scenes in memory, but what it acknowledged must survive a
kill of the process (SPEC §6). So before an answer says ``{"accepted": N}``, the events are
appended here in one transaction; after a restart with the same ``--state``, the service
reads :meth:`Journal.scenes` and rebuilds each scene by feeding its :meth:`Journal.batches`
again, in order, validating after each batch as it did the first time. The validations are
deterministic, so this gives back the same snapshots, and the next validation gives what it
would have given without the restart.

Durability contract
-------------------
The database runs in write-ahead-log mode with ``PRAGMA synchronous=FULL``:

1. **When** :meth:`Journal.create_scene`, :meth:`~Journal.delete_scene` **or**
   :meth:`~Journal.append_events` **returns, the change is durable**: committed and, with
   ``FULL``, ``fsync``-ed to the ``-wal`` file. In WAL mode ``NORMAL`` would be enough to
   survive a kill of the process (the committed pages are in the operating system's hands
   after ``write()``), but a power cut or a crash of the operating system could then roll
   back the last transactions, which the service has acknowledged already. Acknowledged
   means durable, so the journal pays one ``fsync`` a batch.
2. **A transaction is all or nothing**: a batch is stored whole or not at all, never half of
   it, and a scene's row and its first batch are separate transactions (a scene may be there
   with no events, never events without their scene).
3. **Snapshots need not be durable before an answer**: :meth:`~Journal.record_snapshot`
   commits with ``synchronous=NORMAL`` (no ``fsync`` of its own; the next batch's ``fsync``
   covers it), so a snapshot survives a kill but maybe not a power cut. That is enough,
   because a restart re-validates after each replayed batch and records the same snapshots
   again; recording is therefore idempotent: a ``(scene, seq)`` already stored is kept as
   it is.

Opening
-------
A path is checked before SQLite sees it (:func:`kb_expect.base.files.output_file`, and the
folder must be writable: SQLite keeps its ``-wal`` file beside the database). The file must
then be empty, or a journal written by this module: a file that is not an SQLite database,
a damaged one (``PRAGMA quick_check`` reads every page once at opening), an SQLite database
of another application (a monitor history, say: ``PRAGMA application_id`` tells) or a
journal of an unknown schema version (``PRAGMA user_version``) is one
:class:`~kb_expect.errors.InputError` naming the file, and nothing in it is changed.

The journal holds SQLite's lock on the file from opening to :meth:`Journal.close`
(``PRAGMA locking_mode=EXCLUSIVE``): a second service started on the same state fails at
once with an error saying so, instead of two processes appending to the same scenes. The
operating system releases the lock when the process dies, so a restart after a kill opens
the journal at once; no recovery step is needed (SQLite reads the committed transactions
from the ``-wal`` file).

Threads
-------
One connection, used under a lock: any thread may call any method. SQLite serialises
writers anyway, and with ``FULL`` the ``fsync`` dominates each append, so one connection per
thread would buy no write throughput and would add ``SQLITE_BUSY`` handling. What does buy
it is a *group commit*: batches that other threads append while one waits for its
``fsync`` are committed together by the next writer, in one transaction and one ``fsync``
(:meth:`Journal._commit_queued`); each is still answered only once it is durable.

Measured on the machine this was written on (2 shared cores, a virtual disk whose ``fsync``
took 0.5 to 8 ms depending on what else ran): encoding and inserting cost some 50 µs for a
batch of 10 events and 280 µs for a batch of 100 (``synchronous=NORMAL``, no ``fsync``);
with ``FULL``, one thread appending one batch after another took 0.6 to 6 ms a batch of 10
and 0.8 to 8 ms a batch of 100 (p50, from a quiet to a busy disk), that is some 17,000 to
24,000 events/s in batches of 100; eight threads appending batches of 10 at once stored
3,500 batches/s with the group commit against 575 without it. :meth:`Journal.batches` reads
in pages of :data:`PAGE` batches, taking the lock for each page, so a restart replaying a
long scene never holds it while the caller validates.

Schema
------
Version 1, in ``PRAGMA user_version``; ``PRAGMA application_id`` is :data:`APPLICATION_ID`.

``scenes``
    ``(scene_no INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT UNIQUE, world TEXT, sources TEXT,
    period REAL NULL, created TEXT, batches INTEGER, events INTEGER)``: one row a scene;
    ``scene_no`` orders the scenes by creation and is never reused, so a scene deleted and
    created again under the same ``id`` starts afresh; ``world`` and ``sources`` are
    canonical JSON; ``created`` is ISO 8601 UTC; ``batches`` and ``events`` count what
    was appended.
``batches``
    ``(scene_no, batch INTEGER, count INTEGER, events TEXT)``: one row an accepted batch,
    numbered from 1 within its scene; ``events`` is a JSON list of event objects: their
    canonical JSON, or the request's own text that the service parsed them from.
``snapshots``
    ``(scene_no, seq INTEGER, t REAL, line TEXT)``: one row a validation; ``line`` is the
    canonical JSON of the snapshot's line (SPEC §4's replay line, with whatever the service
    adds), ``t`` its time.

``batches`` and ``snapshots`` refer to ``scenes`` with ``ON DELETE CASCADE`` (foreign keys
are on), so deleting a scene removes its events and snapshots in the same transaction.

Canonical JSON is :func:`json.dumps` with sorted keys, no spaces, UTF-8 (not ``\\u``
escapes) and ``allow_nan=False``: a ``NaN`` or an infinity is refused (:class:`InputError`
naming the field), since JSON has no such numbers and the replay must read back exactly
what was accepted. Floats are written with :func:`repr`, so they read back bit for bit.

Examples
--------
>>> import tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "journal.sqlite"
>>> with Journal(path) as journal:
...     journal.create_scene("kitchen", {"name": "kitchen", "entities": []}, ["geometry"], None)
...     journal.append_events("kitchen", [{"t": 0.5, "type": "pose"}, {"t": 1.0, "type": "x"}])
...     journal.append_events("kitchen", [{"t": 1.5, "type": "pose"}])
(1, 2)
(2, 3)
>>> with Journal(path) as journal:          # reopened: everything is back
...     [(s.id, s.sources, s.batches, s.events) for s in journal.scenes()]
...     [(n, [e["t"] for e in events]) for n, events in journal.batches("kitchen")]
[('kitchen', ['geometry'], 2, 3)]
[(1, [0.5, 1.0]), (2, [1.5])]
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
import threading
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

from kb_expect.base.files import os_problem, output_file, remove_new_database, show_path
from kb_expect.errors import DuplicateIdError, InputError, KbExpectError, NotFoundError

__all__ = ["Journal", "JournaledScene", "JournalError", "SCHEMA_VERSION", "APPLICATION_ID",
           "PAGE", "canonical_json"]

SCHEMA_VERSION = 1
"""The schema this module writes, kept in ``PRAGMA user_version``. Any other version is
refused when a journal is opened."""

APPLICATION_ID = 0x6B62454A
"""``PRAGMA application_id`` of a journal (the bytes ``kbEJ``): it tells a journal from any
other SQLite database, a kb-expect monitor history included."""

PAGE = 256
""":meth:`Journal.batches` reads this many batches per statement (and per hold of the
lock)."""

_SCHEMA = (
    """CREATE TABLE scenes (
        scene_no INTEGER PRIMARY KEY AUTOINCREMENT,
        id       TEXT NOT NULL UNIQUE,
        world    TEXT NOT NULL,
        sources  TEXT NOT NULL,
        period   REAL,
        created  TEXT NOT NULL,
        batches  INTEGER NOT NULL DEFAULT 0,
        events   INTEGER NOT NULL DEFAULT 0
    )""",
    """CREATE TABLE batches (
        scene_no INTEGER NOT NULL REFERENCES scenes (scene_no) ON DELETE CASCADE,
        batch    INTEGER NOT NULL,
        count    INTEGER NOT NULL,
        events   TEXT NOT NULL,
        PRIMARY KEY (scene_no, batch)
    )""",
    """CREATE TABLE snapshots (
        scene_no INTEGER NOT NULL REFERENCES scenes (scene_no) ON DELETE CASCADE,
        seq      INTEGER NOT NULL,
        t        REAL NOT NULL,
        line     TEXT NOT NULL,
        PRIMARY KEY (scene_no, seq)
    )""",
)
"""The tables of a new journal. ``batches`` and ``snapshots`` keep their rowid (the rows
are large, a batch of 100 events is some 10 kB) and are indexed by their primary keys, which
is every look-up the journal makes."""

_TABLES = frozenset({"scenes", "batches", "snapshots", "sqlite_sequence"})

_encode = json.JSONEncoder(sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                           allow_nan=False).encode


def canonical_json(value: Any, field: str) -> str:
    """``value`` as canonical JSON (sorted keys, no spaces, no ``NaN``), or an
    :class:`InputError` naming ``field``.

    >>> canonical_json({"b": 1, "a": [1.5, "é"]}, "event")
    '{"a":[1.5,"é"],"b":1}'
    >>> canonical_json({"x": float("nan")}, "events[3]")
    Traceback (most recent call last):
    ...
    kb_expect.errors.InputError: events[3]: expected finite numbers (JSON has no NaN or infinity)
    """
    try:
        return _encode(value)
    except ValueError as exc:  # NaN, infinity, a circular reference
        if "float" in str(exc):
            raise InputError("expected finite numbers (JSON has no NaN or infinity)",
                             field=field) from None
        raise InputError(f"expected JSON without cycles ({exc})", field=field) from None
    except (TypeError, RecursionError) as exc:  # a set, an object, a nesting too deep
        raise InputError(f"expected a JSON value ({exc})", field=field) from None


class JournalError(KbExpectError):
    """Raised when the journal cannot do what it is asked, through no fault of the input:
    the journal is closed, or a write failed (a full disk, the file removed or made
    read-only meanwhile). Nothing of the failed call is stored. The service answers it
    with a server error, not a 4xx: the request was fine."""


@dataclass(frozen=True, slots=True)
class JournaledScene:
    """A scene as the journal holds it (:meth:`Journal.scenes`).

    Attributes
    ----------
    id:
        The scene's id.
    world:
        The world it was created with (a §2 world as a JSON object).
    sources:
        The names of its sources, as given.
    period:
        Its validation period in seconds, or ``None`` (validate after each batch).
    created:
        When it was created: ISO 8601, UTC, with microseconds.
    batches:
        How many batches were appended (they are numbered 1 to ``batches``).
    events:
        How many events those batches hold.
    """

    id: str
    world: dict[str, Any]
    sources: list[str]
    period: float | None
    created: str
    batches: int
    events: int


@dataclass(slots=True)
class _Append:
    """One batch waiting for the group commit (:meth:`Journal._commit_queued`), and then
    its answer or its error."""

    scene_id: str
    count: int
    text: str
    done: bool = False
    answer: tuple[int, int] = (0, 0)
    error: KbExpectError | None = None


@dataclass(slots=True)
class _Counts:
    """What the journal knows of a live scene without asking SQLite."""

    scene_no: int
    batches: int
    events: int


class Journal:
    """The durable record of the service's scenes and their events (SQLite, WAL).

    Parameters
    ----------
    path:
        The database file; created with its schema if it does not exist (the service uses
        a file in its ``--state`` folder).
    field:
        The name the errors about the file give it (``"--state"``), with the path in the
        message; by default they name the file itself.

    Raises
    ------
    InputError
        If ``path`` cannot be written (see *Opening* in the module docstring), is not an
        SQLite database, is damaged, belongs to another application, holds another schema
        version, or is held open by another process. Nothing in the file is changed then,
        and a file this call created is removed again.

    Notes
    -----
    Safe from several threads: every method takes the journal's lock. A journal is a
    context manager that closes it.
    """

    def __init__(self, path: str | os.PathLike[str], *, field: str | None = None) -> None:
        self.path = Path(path)
        self.field = field
        self._lock = threading.Lock()
        self._queue_lock = threading.Lock()
        self._queue: list[_Append] = []
        self._db: sqlite3.Connection | None = None
        self._scenes: dict[str, _Counts] = {}
        checked = output_file(self.path, field or "path")
        folder = checked.parent if str(checked.parent) else Path(".")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise self._error("its folder is not writable (SQLite keeps its -wal file "
                              "beside the database)")
        existed = checked.exists()
        try:
            # Autocommit mode: the journal says BEGIN and COMMIT itself, so a commit (and its
            # fsync) happens exactly where the durability contract says.
            self._db = sqlite3.connect(checked, isolation_level=None,
                                       check_same_thread=False, timeout=1.0)
            self._open()
        except BaseException as exc:
            if self._db is not None:
                self._db.close()
                self._db = None
            if not existed:
                remove_new_database(checked)
            if isinstance(exc, sqlite3.OperationalError) and "locked" in str(exc):
                raise self._error("the journal is open in another process (is another "
                                  "kb-expect serve using this state?)") from None
            if isinstance(exc, sqlite3.DatabaseError):
                raise self._error(f"cannot open as a kb-expect service journal ({exc})") \
                    from None
            if isinstance(exc, OSError):
                raise self._error(os_problem(exc)) from None
            raise

    # -- opening ---------------------------------------------------------------------------

    def _error(self, message: str) -> InputError:
        """An :class:`InputError` about the journal's file, named as ``field`` asks."""
        if self.field is not None:
            return InputError(f"{show_path(self.path)}: {message}", field=self.field)
        return InputError(message, file=str(self.path))

    def _open(self) -> None:
        """Check what the file holds, then set it up; read before anything is written."""
        db = self._db
        assert db is not None
        # Hold the file's lock until close: a second process on the same state fails here.
        db.execute("PRAGMA locking_mode=EXCLUSIVE")
        db.execute("BEGIN IMMEDIATE")  # takes the lock; a foreign file fails to be read
        try:
            app = int(db.execute("PRAGMA application_id").fetchone()[0])
            version = int(db.execute("PRAGMA user_version").fetchone()[0])
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master "
                                               "WHERE type = 'table'")}
        finally:
            db.execute("ROLLBACK")
        if app == 0 and version == 0 and not tables:
            fresh = True
        elif app != APPLICATION_ID:
            raise self._error(f"is an SQLite database of another application "
                              f"(application_id {app:#x}, tables "
                              f"{', '.join(sorted(tables)) or 'none'}), not a kb-expect "
                              "service journal")
        elif version != SCHEMA_VERSION:
            raise self._error(f"journal schema version {version} is not the version this "
                              f"kb-expect reads ({SCHEMA_VERSION})")
        elif not {"scenes", "batches", "snapshots"} <= tables or not tables <= _TABLES:
            raise self._error(f"the journal's tables are not its schema's: "
                              f"{', '.join(sorted(tables))}")
        else:
            fresh = False
            problem = db.execute("PRAGMA quick_check").fetchone()[0]
            if problem != "ok":
                raise self._error(f"the journal is damaged (PRAGMA quick_check: {problem})")
        if db.execute("PRAGMA journal_mode=WAL").fetchone()[0].lower() != "wal":
            raise self._error("SQLite cannot keep a write-ahead log for it")
        db.execute("PRAGMA synchronous=FULL")
        db.execute("PRAGMA foreign_keys=ON")
        if fresh:
            db.execute("BEGIN IMMEDIATE")
            try:
                for statement in _SCHEMA:
                    db.execute(statement)
                db.execute(f"PRAGMA application_id={APPLICATION_ID}")
                db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
                db.execute("COMMIT")
            except BaseException:
                db.execute("ROLLBACK")
                raise
        for scene_id, scene_no, batches, events in db.execute(
                "SELECT id, scene_no, batches, events FROM scenes ORDER BY scene_no"):
            self._scenes[scene_id] = _Counts(scene_no, batches, events)

    # -- context manager and closing -------------------------------------------------------

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        """Close the journal and release its file. Closing twice is harmless; any other
        call after it is a :class:`JournalError`."""
        with self._lock:
            if self._db is not None:
                self._db.close()
                self._db = None

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called."""
        return self._db is None

    def _conn(self) -> sqlite3.Connection:
        """The connection; call with the lock held."""
        if self._db is None:
            raise JournalError(f"the journal {show_path(self.path)} is closed")
        return self._db

    def _counts(self, scene_id: str) -> _Counts:
        """The live counts of ``scene_id``; call with the lock held."""
        counts = self._scenes.get(scene_id) if isinstance(scene_id, str) else None
        if counts is None:
            raise NotFoundError(f"no scene {scene_id!r} in the journal")
        return counts

    def _write(self, statements: Sequence[tuple[str, Sequence[Any]]], *,
               many: tuple[str, Sequence[Sequence[Any]]] | None = None) -> None:
        """Run ``statements`` (and ``many`` with :meth:`sqlite3.Connection.executemany`) in
        one transaction; call with the lock held. A failure rolls it back and is a
        :class:`JournalError`."""
        db = self._conn()
        try:
            db.execute("BEGIN IMMEDIATE")
            try:
                for sql, args in statements:
                    db.execute(sql, args)
                if many is not None:
                    db.executemany(*many)
                db.execute("COMMIT")
            except BaseException:
                if db.in_transaction:
                    db.execute("ROLLBACK")
                raise
        except sqlite3.Error as exc:
            raise JournalError(f"cannot write the journal {show_path(self.path)} "
                               f"({exc})") from None

    # -- scenes ----------------------------------------------------------------------------

    def create_scene(self, scene_id: str, world: Mapping[str, Any], sources: list[str],
                     period: float | None) -> None:
        """Journal a new scene, durably, before the service answers 201.

        Parameters
        ----------
        scene_id:
            The scene's id: a non-empty string, unique among the journal's scenes.
        world:
            Its §2 world as a JSON object (the request's, as given).
        sources:
            The names of its sources.
        period:
            Its validation period in seconds (finite and > 0), or ``None``.

        Raises
        ------
        DuplicateIdError
            If a scene ``scene_id`` is in the journal (field ``id``).
        InputError
            If an argument is not of its kind or cannot be stored as JSON, naming the field
            (``id``, ``world``, ``sources``, ``period``).
        JournalError
            If the journal is closed or the write fails.
        """
        if not isinstance(scene_id, str) or not scene_id:
            raise InputError(f"expected a non-empty string, got {scene_id!r}", field="id")
        if not isinstance(world, Mapping):
            raise InputError(f"expected a JSON object, got {type(world).__name__}",
                             field="world")
        if isinstance(sources, str) or not isinstance(sources, Sequence) or not all(
                isinstance(s, str) for s in sources):
            raise InputError(f"expected a list of source names, got {sources!r}",
                             field="sources")
        if period is not None and (isinstance(period, bool)
                                   or not isinstance(period, int | float)
                                   or not math.isfinite(period) or period <= 0):
            raise InputError(f"expected a finite number of seconds > 0, or null, got "
                             f"{period!r}", field="period")
        world_json = canonical_json(dict(world), "world")
        sources_json = canonical_json(list(sources), "sources")
        created = datetime.now(UTC).isoformat(timespec="microseconds")
        with self._lock:
            self._conn()
            if scene_id in self._scenes:
                raise DuplicateIdError(f"a scene {scene_id!r} exists already", field="id")
            self._write([("INSERT INTO scenes (id, world, sources, period, created) "
                          "VALUES (?, ?, ?, ?, ?)",
                          (scene_id, world_json, sources_json,
                           None if period is None else float(period), created))])
            row = self._conn().execute("SELECT scene_no FROM scenes WHERE id = ?",
                                       (scene_id,)).fetchone()
            self._scenes[scene_id] = _Counts(int(row[0]), 0, 0)

    def delete_scene(self, scene_id: str) -> None:
        """Remove a scene with its events and snapshots, durably, in one transaction.

        Raises
        ------
        NotFoundError
            If the journal has no scene ``scene_id``.
        JournalError
            If the journal is closed or the write fails.
        """
        with self._lock:
            self._conn()
            counts = self._counts(scene_id)
            self._write([("DELETE FROM scenes WHERE scene_no = ?", (counts.scene_no,))])
            del self._scenes[scene_id]

    def scenes(self) -> list[JournaledScene]:
        """Every scene of the journal, in the order they were created."""
        with self._lock:
            rows = self._conn().execute(
                "SELECT id, world, sources, period, created, batches, events FROM scenes "
                "ORDER BY scene_no").fetchall()
        return [JournaledScene(r[0], json.loads(r[1]), json.loads(r[2]), r[3], r[4], r[5], r[6])
                for r in rows]

    def __contains__(self, scene_id: object) -> bool:
        with self._lock:
            return scene_id in self._scenes

    # -- events ----------------------------------------------------------------------------

    def append_events(self, scene_id: str, events: Sequence[Mapping[str, Any]], *,
                      text: str | None = None) -> tuple[int, int]:
        """Append one accepted batch of events to a scene, durably, in one transaction.

        Call it after the events were checked and before the answer: when it returns, the
        batch is on disk (see the durability contract), whole. An empty batch is stored
        too (its validation is replayed like any other).

        Parameters
        ----------
        scene_id:
            The scene.
        events:
            The batch, in order: §3 event objects (mappings that JSON can hold).
        text:
            ``events`` as JSON text already: a list of exactly those objects, which
            :func:`json.loads` reads back as they are (the service's request body, which
            it parsed into ``events`` with its strict reader, so no ``NaN`` and no key
            twice). It is stored as it is, and ``events`` is not encoded again (some 3 µs
            an event).

        Returns
        -------
        tuple of int
            The batch's number within the scene (the first batch is 1) and the number of
            events the scene has now, this batch's included.

        Raises
        ------
        NotFoundError
            If the journal has no scene ``scene_id``.
        InputError
            If ``events`` is not a list of mappings or an event cannot be stored as JSON
            (``NaN``, say), naming it (``events[3]``). Nothing is stored then.
        JournalError
            If the journal is closed or the write fails. Nothing is stored then.
        """
        if isinstance(events, str | bytes | Mapping) or not isinstance(events, Sequence):
            raise InputError(f"expected a list of event objects, got "
                             f"{type(events).__name__}", field="events")
        if text is None:
            text = self._encoded(events)
        mine = _Append(scene_id, len(events), text)
        with self._queue_lock:
            self._queue.append(mine)
        with self._lock:
            if not mine.done:  # no earlier writer took it along: commit what is queued
                self._commit_queued()
        if mine.error is not None:
            raise mine.error
        return mine.answer

    @staticmethod
    def _encoded(events: Sequence[Mapping[str, Any]]) -> str:
        """A batch as the canonical JSON of a list, or an :class:`InputError` naming the
        event that JSON cannot hold."""
        batch_list = [event if type(event) is dict else _event_dict(event, i)
                      for i, event in enumerate(events)]
        try:
            return _encode(batch_list)  # one call of the C encoder: some 3 µs an event
        except (ValueError, TypeError, RecursionError):
            for i, event in enumerate(batch_list):  # which one? (raises, naming it)
                canonical_json(event, f"events[{i}]")
            raise InputError("expected a list of JSON event objects", field="events") \
                from None

    def _commit_queued(self) -> None:
        """Group commit: store every queued batch in one transaction and one ``fsync``,
        then answer each; call with the lock held.

        While one writer waits for its ``fsync``, the batches of other threads queue up;
        the next writer to get the lock commits them all at once, so concurrent scenes
        share ``fsync``-s instead of waiting for one each. Each batch is still stored
        whole and answered only once it is durable. A batch for a scene that is gone gets
        its :class:`NotFoundError` alone; a failed write fails the group, and stores none
        of it.
        """
        with self._queue_lock:
            group, self._queue = self._queue, []
        try:
            self._conn()
        except JournalError as exc:
            for a in group:
                a.error, a.done = exc, True
            raise
        rows: list[tuple[Any, ...]] = []
        totals: dict[int, tuple[int, int]] = {}
        taken: list[tuple[_Append, _Counts, int, int]] = []
        for a in group:
            try:
                counts = self._counts(a.scene_id)
            except NotFoundError as exc:
                a.error, a.done = exc, True
                continue
            batch, total = totals.get(counts.scene_no, (counts.batches, counts.events))
            batch, total = batch + 1, total + a.count
            totals[counts.scene_no] = (batch, total)
            rows.append((counts.scene_no, batch, a.count, a.text))
            taken.append((a, counts, batch, total))
        try:
            if rows:
                self._write([("UPDATE scenes SET batches = ?, events = ? WHERE scene_no = ?",
                              (batch, total, scene_no))
                             for scene_no, (batch, total) in totals.items()],
                            many=("INSERT INTO batches (scene_no, batch, count, events) "
                                  "VALUES (?, ?, ?, ?)", rows))
        except JournalError as exc:
            for a, _, _, _ in taken:
                a.error, a.done = exc, True
            return
        for a, counts, batch, total in taken:
            counts.batches, counts.events = batch, total
            a.answer, a.done = (batch, total), True

    def batches(self, scene_id: str) -> Iterator[tuple[int, list[dict[str, Any]]]]:
        """The scene's batches in order: ``(number, events)``, numbered from 1.

        Reads :data:`PAGE` batches at a time, so a long scene is never all in memory and
        the journal stays usable by other threads between pages. Batches appended while
        the iteration runs are included; a scene deleted meanwhile ends it.

        Raises
        ------
        NotFoundError
            If the journal has no scene ``scene_id`` (when the iteration starts).
        """
        with self._lock:
            self._conn()
            scene_no = self._counts(scene_id).scene_no
        last = 0
        while True:
            with self._lock:
                rows = self._conn().execute(
                    "SELECT batch, events FROM batches WHERE scene_no = ? AND batch > ? "
                    "ORDER BY batch LIMIT ?", (scene_no, last, PAGE)).fetchall()
            for batch, text in rows:
                yield batch, json.loads(text)
            if len(rows) < PAGE:
                return
            last = rows[-1][0]

    # -- snapshots -------------------------------------------------------------------------

    def record_snapshot(self, scene_id: str, seq: int, line: Mapping[str, Any]) -> bool:
        """Record the snapshot ``seq`` of a scene: its line (SPEC §4, with what the service
        adds), for the history and a stream's resume.

        Idempotent: a ``(scene, seq)`` already recorded is kept as it was (a restart
        records the same snapshots again while it replays). The commit is not ``fsync``-ed
        (see the durability contract).

        Parameters
        ----------
        scene_id:
            The scene.
        seq:
            The snapshot's sequence number within the scene (an integer >= 0).
        line:
            A JSON object with a finite number ``t``.

        Returns
        -------
        bool
            Whether it was stored now (``False``: that seq was recorded already).

        Raises
        ------
        NotFoundError
            If the journal has no scene ``scene_id``.
        InputError
            If ``seq`` is not an integer >= 0 or ``line`` is not a JSON object with a
            finite ``t``, naming the field.
        JournalError
            If the journal is closed or the write fails.
        """
        if isinstance(seq, bool) or not isinstance(seq, int) or seq < 0:
            raise InputError(f"expected an integer >= 0, got {seq!r}", field="seq")
        if not isinstance(line, Mapping):
            raise InputError(f"expected a JSON object, got {type(line).__name__}",
                             field="line")
        t = line.get("t")
        if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
            raise InputError(f"expected a finite number, got {t!r}", field="line.t")
        text = canonical_json(line, "line")
        with self._lock:
            db = self._conn()
            scene_no = self._counts(scene_id).scene_no
            try:
                db.execute("PRAGMA synchronous=NORMAL")
                try:
                    cur = db.execute("INSERT OR IGNORE INTO snapshots (scene_no, seq, t, line) "
                                     "VALUES (?, ?, ?, ?)", (scene_no, seq, float(t), text))
                finally:
                    db.execute("PRAGMA synchronous=FULL")
            except sqlite3.Error as exc:
                raise JournalError(f"cannot write the journal {show_path(self.path)} "
                                   f"({exc})") from None
            return cur.rowcount == 1

    def snapshots(self, scene_id: str, since_seq: int = 0,
                  since_t: float | None = None) -> list[tuple[int, dict[str, Any]]]:
        """The scene's recorded snapshots, in order of ``seq``: ``(seq, line)``.

        Parameters
        ----------
        scene_id:
            The scene.
        since_seq:
            Only snapshots with ``seq >= since_seq`` (inclusive: a stream that has seen
            event id ``n`` asks for ``since_seq=n + 1``).
        since_t:
            Only snapshots with ``t >= since_t`` (inclusive, as ``GET /history?since=T``),
            if given.

        Raises
        ------
        NotFoundError
            If the journal has no scene ``scene_id``.
        InputError
            If ``since_seq`` is not an integer or ``since_t`` not a finite number.
        """
        if isinstance(since_seq, bool) or not isinstance(since_seq, int):
            raise InputError(f"expected an integer, got {since_seq!r}", field="since_seq")
        if since_t is not None and (isinstance(since_t, bool)
                                    or not isinstance(since_t, int | float)
                                    or not math.isfinite(since_t)):
            raise InputError(f"expected a finite number, got {since_t!r}", field="since_t")
        sql = "SELECT seq, line FROM snapshots WHERE scene_no = ? AND seq >= ?"
        args: list[Any] = [since_seq]
        if since_t is not None:
            sql += " AND t >= ?"
            args.append(float(since_t))
        with self._lock:
            db = self._conn()
            scene_no = self._counts(scene_id).scene_no
            rows = db.execute(sql + " ORDER BY seq", (scene_no, *args)).fetchall()
        return [(seq, json.loads(text)) for seq, text in rows]


def _event_dict(event: object, i: int) -> dict[str, Any]:
    """An event of a batch that is not a plain dict, as one, or an :class:`InputError`
    naming it."""
    if not isinstance(event, Mapping):
        raise InputError(f"expected an event object, got {type(event).__name__}",
                         field=f"events[{i}]")
    return dict(event)
