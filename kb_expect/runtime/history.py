"""The monitor's history: every snapshot of a replay, kept in an SQLite database.

A monitor validates its pool again and again; each validation gives a *snapshot*: the time
``t``, the root ``normality`` (a number in [0, 1], or ``None`` for unknown) and the
violations (the SPEC §4 dicts of :meth:`kb_expect.tree.nodes.Violation.to_dict`). A
:class:`HistoryStore` appends those snapshots to a *run* (one replay of one world) and reads
them back for the command line and the plots. It uses only the standard library's
:mod:`sqlite3`, so the core can rely on it.

Durability contract
-------------------
The database runs in write-ahead-log mode (``PRAGMA journal_mode=WAL``) with
``PRAGMA synchronous=NORMAL`` unless told otherwise. Records are buffered in memory and
written in one transaction every ``commit_every`` records, or when :meth:`HistoryStore.flush`
(or :meth:`~HistoryStore.close`, or a read) is called. Precisely:

1. **Everything up to the last commit survives the process being killed**, even by
   ``SIGKILL``. When ``COMMIT`` returns, the transaction's pages have been written to the
   ``-wal`` file with ``write()``; the operating system owns them from then on, whatever
   happens to the process. The next connection that opens the database finds the WAL and
   uses it (no explicit recovery step is needed; the file stays consistent:
   ``PRAGMA integrity_check`` says ``ok``). Until then the ``-wal`` and ``-shm`` files lie
   beside the database; opening it needs write access to its folder, and copying the
   database alone, without its ``-wal`` file, loses those commits.
2. **Records after the last commit may be lost.** They live only in this process's memory
   until the next commit; :meth:`HistoryStore.pending` says how many there are.
3. **A crash of the operating system or a power cut** may, with ``synchronous="NORMAL"``,
   also roll back the last transactions committed before it (never half of one: the
   database stays consistent), because SQLite does not ``fsync`` the WAL at every commit in
   that mode. Pass ``synchronous="FULL"`` to make each commit durable against power loss
   too, at the cost of one ``fsync`` per commit.
4. A transaction is all or nothing: a commit holds a whole batch of snapshots with all
   their violations and alerts, never a snapshot without its violations. A run's row is
   committed by :meth:`HistoryStore.start_run` itself.

Opening and writing
-------------------
A path is checked before SQLite sees it: a NUL character, a folder, a missing folder, a
read-only file or a folder that cannot be written (SQLite keeps its ``-wal`` and ``-shm``
files beside the database) is one :class:`~kb_expect.errors.InputError`, and nothing is
created. So is a file that is not an SQLite database, a database with other tables, or a
newer schema; a file the store created itself is removed again when opening fails. A
failing write (a full disk, a database locked by another process) is an ``InputError``
too; two writers storing the same snapshots (two resumes of one run at once) is a
:class:`HistoryError`. Pass ``field`` (the command line passes ``"--db"``) to have these
errors name the option and show the path.

A caller that reports each snapshot (a line of JSON a validation, say) and wants every
reported snapshot to be in the database should report it only after the commit that holds
it: pass ``on_commit``, which is called with the sequence numbers just committed, and print
from there. A ``:memory:`` database has no WAL and survives nothing.

Schema (version 3, kept in ``PRAGMA user_version``)
----------------------------------------------------
``runs``
    ``(run_id INTEGER PRIMARY KEY, world TEXT, started_at TEXT, meta TEXT)``: one row a
    run; ``started_at`` is ISO 8601 UTC, ``meta`` a JSON object.
``snapshots``
    ``(run_id, seq, t REAL, normality REAL NULL, violations INTEGER, listed_at INTEGER,
    line INTEGER NULL)``: one row a snapshot; ``seq`` counts from 0 within a run;
    ``violations`` is their number; ``listed_at`` the seq whose rows in ``violations`` are
    this snapshot's list; ``line`` the 0-based index of the last event line fed before this
    validation (blank lines are not counted; ``-1``: none was), or ``NULL`` when the
    recorder gave none (every snapshot stored before version 3). A resumed replay continues
    after it.
``violations``
    ``(run_id, seq, rank, expectation_id, source, subjects TEXT, statement, normality REAL
    NULL, evidence, path TEXT)``: one row a violation of a snapshot; ``rank`` is its place
    in the snapshot's list (0 is the worst); ``subjects`` and ``path`` are JSON lists of
    strings.
``alerts``
    ``(run_id, seq, rank, t REAL, kind TEXT, state TEXT, node TEXT, normality REAL NULL)``:
    one row an alert raised or cleared at a snapshot (the fields of
    :meth:`kb_expect.runtime.alerts.Alert.to_dict`), in the snapshot's order. Alerts are
    rare, so this table is small; folding it says which alerts a run has raised and not
    cleared.

Versions 1 (without ``snapshots.listed_at``) and 2 (without ``snapshots.line`` and
``alerts``) are upgraded in place when opened, in one transaction: ``listed_at`` becomes
each snapshot's own seq, ``line`` is ``NULL`` for the snapshots already there (a resume of
such a run falls back to their times), and ``alerts`` starts empty. A newer version is
refused, before anything is written.

A violation usually lasts: the snapshots of a monitor list the same violations, in the same
order, many times over. A snapshot whose list equals the previous snapshot's (in the same
run and process) stores no rows of its own: its ``listed_at`` is the seq of the snapshot
that stored them (otherwise its own seq). The read methods resolve this; a direct SQL
reader joins ``violations.seq = snapshots.listed_at``.

``snapshots`` and ``violations`` are ``WITHOUT ROWID`` tables clustered on their primary
keys ``(run_id, seq)`` and ``(run_id, seq, rank)``: appends go to the end of the B-tree and
reading a run or a snapshot is one range scan, so no further index is needed (an index on
``expectation_id`` would halve the recording rate). ``runs`` has an index on
``(world, run_id)`` for the resume look-up.

Examples
--------
>>> with HistoryStore() as store:
...     run = store.start_run("breakfast")
...     store.record(0.0, 1.0, [])
...     store.record(1.0, 0.5, [{"id": "demo:dry", "source": "demo", "subjects": ["floor"],
...                              "statement": "the floor is dry", "normality": 0.0,
...                              "evidence": "wet", "path": ["situation", "dry"]}])
...     store.record(2.0, 1.0, [])
...     [s["violations"] for s in store.snapshots(run)]
...     store.intervals(run)
0
1
2
[[], ['demo:dry'], []]
[{'id': 'demo:dry', 'source': 'demo', 'start': 1.0, 'end': 2.0}]
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from itertools import groupby
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

from kb_expect.base.checks import check_int
from kb_expect.base.files import check_path_text, os_problem, remove_new_database, show_path
from kb_expect.errors import InputError, KbExpectError
from kb_expect.runtime.stored import StoredViolation

__all__ = ["HistoryStore", "HistoryError", "ResumePoint", "SCHEMA_VERSION", "StoredViolation"]

SCHEMA_VERSION = 3
"""The schema this module writes; stored in ``PRAGMA user_version``. Version 1 and 2 files
are upgraded in place when opened (see the module docstring)."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id     INTEGER PRIMARY KEY,
    world      TEXT NOT NULL,
    started_at TEXT NOT NULL,
    meta       TEXT NOT NULL DEFAULT '{}'
);
CREATE INDEX IF NOT EXISTS runs_by_world ON runs (world, run_id);
CREATE TABLE IF NOT EXISTS snapshots (
    run_id     INTEGER NOT NULL REFERENCES runs (run_id),
    seq        INTEGER NOT NULL,
    t          REAL NOT NULL,
    normality  REAL,
    violations INTEGER NOT NULL,
    listed_at  INTEGER NOT NULL,
    line       INTEGER,
    PRIMARY KEY (run_id, seq)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS violations (
    run_id         INTEGER NOT NULL,
    seq            INTEGER NOT NULL,
    rank           INTEGER NOT NULL,
    expectation_id TEXT NOT NULL,
    source         TEXT NOT NULL,
    subjects       TEXT NOT NULL,
    statement      TEXT NOT NULL,
    normality      REAL,
    evidence       TEXT NOT NULL,
    path           TEXT NOT NULL,
    PRIMARY KEY (run_id, seq, rank),
    FOREIGN KEY (run_id, seq) REFERENCES snapshots (run_id, seq)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS alerts (
    run_id    INTEGER NOT NULL,
    seq       INTEGER NOT NULL,
    rank      INTEGER NOT NULL,
    t         REAL NOT NULL,
    kind      TEXT NOT NULL,
    state     TEXT NOT NULL,
    node      TEXT NOT NULL,
    normality REAL,
    PRIMARY KEY (run_id, seq, rank),
    FOREIGN KEY (run_id, seq) REFERENCES snapshots (run_id, seq)
) WITHOUT ROWID;
"""

_INSERT_SNAPSHOT = ("INSERT INTO snapshots (run_id, seq, t, normality, violations, "
                    "listed_at, line) VALUES (?,?,?,?,?,?,?)")
_UPGRADES: dict[int, tuple[str, ...]] = {
    # from version 1: every snapshot stored its own rows
    1: ("ALTER TABLE snapshots ADD COLUMN listed_at INTEGER NOT NULL DEFAULT -1",
        "UPDATE snapshots SET listed_at = seq"),
    # from version 2: no event line per snapshot, no alerts
    2: ("ALTER TABLE snapshots ADD COLUMN line INTEGER",
        _SCHEMA[_SCHEMA.index("CREATE TABLE IF NOT EXISTS alerts"):].rstrip().rstrip(";")),
}
"""The statements that take a database from the key's version to the next one."""
_INSERT_ALERT = ("INSERT INTO alerts (run_id, seq, rank, t, kind, state, node, normality) "
                 "VALUES (?,?,?,?,?,?,?,?)")
_INSERT_VIOLATION = ("INSERT INTO violations (run_id, seq, rank, expectation_id, source, "
                     "subjects, statement, normality, evidence, path) "
                     "VALUES (?,?,?,?,?,?,?,?,?,?)")

_dumps = json.JSONEncoder(ensure_ascii=False, separators=(",", ":")).encode
_quote = json.encoder.encode_basestring  # the C version: a str in JSON quotes, or TypeError


def _json_strings(items: Sequence[str], field: str) -> str:
    """A JSON list of strings, about five times faster than :func:`json.dumps` for the short
    lists of ids that ``subjects`` and ``path`` are."""
    if isinstance(items, str):
        raise InputError(f"expected a list of strings, got the string {items!r}", field=field)
    try:
        return "[" + ",".join(map(_quote, items)) + "]"
    except TypeError:
        raise InputError(f"expected a list of strings, got {items!r}", field=field) from None

Synchronous = Literal["OFF", "NORMAL", "FULL", "EXTRA"]


class HistoryError(KbExpectError):
    """Raised when a :class:`HistoryStore` is used out of order: a record before any
    :meth:`~HistoryStore.start_run`, any call after :meth:`~HistoryStore.close`, a run that
    does not exist, or two writers appending the same snapshots to one run."""


@dataclass(frozen=True, slots=True)
class ResumePoint:
    """Where a run stopped: its last stored snapshot (:meth:`HistoryStore.resume_point`).

    A resumed replay feeds every event again, validates none up to and including ``line``,
    and goes on after it; a run stored without lines (schema 2 or earlier) falls back to
    ``t``: the events at or before it are taken as done.
    """

    seq: int
    """The last stored snapshot's sequence number."""
    t: float
    """Its time."""
    line: int | None
    """The 0-based index of the last event line fed before it (``-1``: none), or ``None``
    when it was stored without one."""

    def covers(self, index: int, t: float) -> bool:
        """Whether the event at ``index`` (with time ``t``) was validated already.

        >>> ResumePoint(seq=5, t=2.0, line=7).covers(7, 2.0), ResumePoint(5, 2.0, 7).covers(8, 2.0)
        (True, False)
        >>> ResumePoint(seq=5, t=2.0, line=None).covers(8, 2.0)  # by time: a tie is done
        True
        """
        return index <= self.line if self.line is not None else t <= self.t


def _check_normality(value: object, field: str) -> float | None:
    """``value`` as a float in [0, 1], or ``None``; anything else is an :class:`InputError`."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"expected a number in [0, 1] or null, got {value!r}", field=field)
    v = float(value)
    if not 0.0 <= v <= 1.0:  # also refuses NaN
        raise InputError(f"expected a number in [0, 1] or null, got {value!r}", field=field)
    return v


def _alert_rows(run_id: int, seq: int,
                alerts: Sequence[Mapping[str, Any]]) -> list[tuple[Any, ...]]:
    """The ``alerts`` rows of one snapshot's alerts, checked."""
    rows = []
    for i, a in enumerate(alerts):
        field = f"alerts[{i}]"
        try:
            t = a["t"]
            if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
                raise InputError(f"expected a finite number, got {t!r}", field=f"{field}.t")
            rows.append((run_id, seq, i, float(t), str(a["kind"]), str(a["state"]),
                         str(a["node"]), _check_normality(a["normality"],
                                                          f"{field}.normality")))
        except KeyError as exc:
            raise InputError(f"missing key {exc.args[0]!r}", field=field) from None
        except TypeError as exc:
            raise InputError(f"expected a mapping, got {type(a).__name__} ({exc})",
                             field=field) from None
    return rows


class HistoryStore:
    """An append-only SQLite history of monitor snapshots, grouped into runs.

    Parameters
    ----------
    path:
        The database file (created with its schema if missing), or ``":memory:"``.
    commit_every:
        Commit after this many records (at least 1). Larger batches record faster; the
        records of an uncommitted batch are lost if the process dies.
    on_commit:
        Called after each commit that holds records, with their sequence numbers in order.
        Whatever it does (print a line for each, say) happens only for records that are
        safely stored. An exception from it propagates; the records stay committed.
    synchronous:
        SQLite's ``synchronous`` setting. ``"NORMAL"`` (the default) makes commits survive
        the process dying; ``"FULL"`` makes them survive a power cut as well. See the
        module's *Durability contract*.
    field:
        The name the errors about the file give it (``"--db"``), with the path in the
        message; by default they name the file itself.

    Raises
    ------
    InputError
        If ``path`` cannot be opened or written (see *Opening and writing* in the module
        docstring), is not an SQLite database, holds other tables, or holds a newer history
        schema. Nothing is created or changed then.

    Notes
    -----
    Every read (:meth:`runs`, :meth:`snapshots`, :meth:`violations`, :meth:`last_time`,
    :meth:`resume_point`, :meth:`alerts`, :meth:`intervals`) commits what is pending first,
    so it sees everything recorded, and ``on_commit`` may be called from it. A store
    belongs to one thread (as its :class:`sqlite3.Connection` does); other processes may
    read the file while it is written, and see what is committed.

    Examples
    --------
    Print a line only for snapshots that are already committed:

    >>> store = HistoryStore(commit_every=2, on_commit=lambda seqs: print("stored", seqs))
    >>> store.start_run("kitchen")
    1
    >>> store.record(0.0, None, [])
    0
    >>> store.pending()
    1
    >>> store.record(0.5, 1.0, [])
    stored [0, 1]
    1
    >>> store.close()
    """

    def __init__(self, path: str | Path = ":memory:", *, commit_every: int = 256,
                 on_commit: Callable[[list[int]], object] | None = None,
                 synchronous: Synchronous = "NORMAL", field: str | None = None) -> None:
        check_int(commit_every, "commit_every", minimum=1)
        if synchronous not in ("OFF", "NORMAL", "FULL", "EXTRA"):
            raise InputError(f"expected OFF, NORMAL, FULL or EXTRA, got {synchronous!r}",
                             field="synchronous")
        self.path = str(path)
        self.field = field
        self.commit_every = commit_every
        self.on_commit = on_commit
        self._db: sqlite3.Connection | None = None
        existed = True if self.path == ":memory:" else self._check_path()
        try:
            # Autocommit mode: this class says BEGIN and COMMIT itself, so a commit happens
            # exactly where the durability contract says it does.
            self._db = sqlite3.connect(self.path, isolation_level=None)
            self._open_schema(synchronous)
        except BaseException as exc:
            if self._db is not None:
                self._db.close()
                self._db = None
            if not existed:
                remove_new_database(self.path)
            if isinstance(exc, sqlite3.DatabaseError):
                raise self._error(f"cannot open as a kb-expect history database ({exc})") \
                    from None
            raise
        self._run_id: int | None = None
        self._seq = 0
        self._last_t: float | None = None
        self._last_line: int | None = None
        self._snapshot_rows: list[tuple[Any, ...]] = []
        self._violation_rows: list[tuple[Any, ...]] = []
        self._alert_rows: list[tuple[Any, ...]] = []
        self._listed: tuple[int, list[tuple[Any, ...]]] | None = None
        """The seq that stored the last list of violations, and that list's encoded rows."""

    def _error(self, message: str) -> InputError:
        """An :class:`InputError` about the database file, named as ``field`` asks."""
        if self.field is not None:
            return InputError(f"{show_path(self.path)}: {message}", field=self.field)
        return InputError(message, file=self.path)

    def _check_path(self) -> bool:
        """Refuse a path SQLite could not write a database at, before it creates anything
        there (it would leave an empty file, or ``-wal`` and ``-shm`` files, behind). Return
        whether the file exists already."""
        p = check_path_text(self.path, self.field or "path")
        try:
            if p.is_dir():
                raise self._error("is a folder, not a file")
            folder = p.parent if str(p.parent) else Path(".")
            if not folder.is_dir():
                raise self._error("its folder does not exist")
            exists = p.exists()
            if exists and not p.is_file():
                raise self._error("is not a regular file")
            if exists and not os.access(p, os.R_OK):
                raise self._error("the file cannot be read (permission denied)")
            if exists and not os.access(p, os.W_OK):
                raise self._error("the file is read-only")
            if not os.access(folder, os.W_OK | os.X_OK):
                raise self._error("its folder is not writable (SQLite keeps its -wal and "
                                  "-shm files beside the database)")
        except InputError:
            raise
        except (OSError, ValueError) as exc:
            raise self._error(os_problem(exc)) from None
        return exists

    def _open_schema(self, synchronous: str) -> None:
        db = self._db
        assert db is not None
        # Read before writing anything: a file that is not a database fails here, and a
        # newer schema is refused before the journal mode below changes its header.
        version = self._schema_version()
        db.execute("PRAGMA journal_mode=WAL")
        db.execute(f"PRAGMA synchronous={synchronous}")
        if version == SCHEMA_VERSION:
            return
        db.execute("BEGIN IMMEDIATE")  # take the write lock, then look again: another
        try:                           # process may have created the schema meanwhile
            version = self._schema_version()
            if 0 < version < SCHEMA_VERSION:
                for from_version in range(version, SCHEMA_VERSION):
                    for statement in _UPGRADES[from_version]:
                        db.execute(statement)
            elif version == 0:
                if db.execute("SELECT count(*) FROM sqlite_master "
                              "WHERE name NOT LIKE 'sqlite_%'").fetchone()[0]:
                    raise self._error("the database holds tables but no kb-expect history "
                                      "schema (PRAGMA user_version is 0)")
                for statement in _SCHEMA.split(";"):
                    if statement.strip():
                        db.execute(statement)
            db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise

    def _schema_version(self) -> int:
        """The database's schema version; an :class:`InputError` if newer than ours."""
        assert self._db is not None
        version = int(self._db.execute("PRAGMA user_version").fetchone()[0])
        if version > SCHEMA_VERSION:
            raise self._error(f"history schema version {version} is newer than this "
                              f"kb-expect's ({SCHEMA_VERSION}); upgrade kb-expect")
        return version

    def _write_error(self, exc: sqlite3.Error) -> KbExpectError:
        """A failed write as one of the project's errors: two writers of the same run are
        a :class:`HistoryError`; anything else (a full disk, a lock held elsewhere, a file
        made read-only meanwhile) an :class:`InputError` about the file."""
        if isinstance(exc, sqlite3.IntegrityError):
            return HistoryError(f"run {self._run_id} of {self.path}: another writer stored "
                                f"the same snapshots ({exc}); resume a run from one process "
                                "at a time")
        return self._error(f"cannot write the history ({exc})")

    # -- context manager -------------------------------------------------------------------

    def __enter__(self) -> HistoryStore:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def _conn(self) -> sqlite3.Connection:
        if self._db is None:
            raise HistoryError(f"the history store {self.path} is closed")
        return self._db

    # -- writing ---------------------------------------------------------------------------

    @property
    def run_id(self) -> int | None:
        """The run that :meth:`record` appends to, or ``None`` before :meth:`start_run`."""
        return self._run_id

    def start_run(self, world: str, *, resume: bool = False,
                  meta: Mapping[str, Any] | None = None) -> int:
        """Begin the run that the next records go to, and return its id.

        Pending records of the previous run are committed first; the new run's row is
        committed at once, so a resume finds it even if the process dies before its first
        snapshot is committed.

        Parameters
        ----------
        world:
            The world's name; a resume looks for the latest run of the same name.
        resume:
            Continue the latest run of ``world`` instead of starting a new one: the next
            record gets the next sequence number and must not go back in time, nor to an
            earlier ``line``. :meth:`resume_point` says where the run stopped (the events
            up to its ``line`` were validated and recorded already). With no earlier run
            of ``world``, a new run begins.
        meta:
            A JSON-serialisable object stored with a *new* run (the command line, the
            period); ignored on a resume, which keeps the run's original ``meta``.

        Raises
        ------
        InputError
            If ``meta`` cannot be stored as JSON, or the run's row cannot be written (see
            :meth:`flush`).
        """
        db = self._conn()
        self.flush()
        if resume:
            row = db.execute("SELECT run_id FROM runs WHERE world = ? ORDER BY run_id DESC "
                             "LIMIT 1", (world,)).fetchone()
            if row is not None:
                run_id = int(row[0])
                self._run_id = run_id
                point = self.resume_point(run_id)
                self._seq = 0 if point is None else point.seq + 1
                self._last_t = None if point is None else point.t
                self._last_line = None if point is None else point.line
                self._listed = None
                return run_id
        try:
            meta_json = _dumps(dict(meta or {}))
        except (TypeError, ValueError) as exc:
            raise InputError(f"expected a JSON-serialisable object ({exc})",
                             field="meta") from None
        started = datetime.now(UTC).isoformat(timespec="microseconds")
        try:
            cur = db.execute("INSERT INTO runs (world, started_at, meta) VALUES (?, ?, ?)",
                             (world, started, meta_json))
        except sqlite3.Error as exc:
            raise self._write_error(exc) from None
        assert cur.lastrowid is not None
        self._run_id = int(cur.lastrowid)
        self._seq, self._last_t, self._last_line = 0, None, None
        self._listed = None
        return self._run_id

    def record(self, t: float, normality: float | None,
               violations: Sequence[Mapping[str, Any]], *, line: int | None = None,
               alerts: Sequence[Mapping[str, Any]] = ()) -> int:
        """Append a snapshot to the current run and return its sequence number.

        The snapshot is buffered; it is committed with the ``commit_every``-th pending
        record, or by :meth:`flush`. Nothing is stored when an argument is refused.

        Parameters
        ----------
        t:
            The validation time; finite, and not smaller than the run's last ``t`` (equal
            times are allowed: two validations at the same moment).
        normality:
            The root normality in [0, 1], or ``None`` when unknown.
        violations:
            The snapshot's violations, each a mapping with the keys of
            :meth:`kb_expect.tree.nodes.Violation.to_dict` (id, source, subjects, statement,
            normality, evidence, path), worst first.
        line:
            The 0-based index of the last event line fed before this validation (``-1``:
            none yet), so that a resume knows where to go on; not smaller than the run's
            last line. ``None`` (the default) stores none.
        alerts:
            The alerts raised or cleared at this snapshot, each a mapping with the keys of
            :meth:`kb_expect.runtime.alerts.Alert.to_dict` (t, kind, state, node, normality).

        Raises
        ------
        InputError
            If ``t`` is not finite or goes back in time (field ``t``), ``normality`` is not
            in [0, 1] or ``None``, a violation or an alert lacks a key or has a bad value,
            or ``line`` is not an integer >= -1 or goes back.
        HistoryError
            Before any :meth:`start_run`, or after :meth:`close`.
        """
        self._conn()
        run_id = self._run_id
        if run_id is None:
            raise HistoryError("record() before start_run(): no run to record into")
        if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
            raise InputError(f"expected a finite number, got {t!r}", field="t")
        t = float(t)
        if self._last_t is not None and t < self._last_t:
            raise InputError(f"expected a time >= {self._last_t!r} (the run's last), "
                             f"got {t!r}", field="t")
        root = _check_normality(normality, "normality")
        if line is not None and (type(line) is not int or line < -1 or (
                self._last_line is not None and line < self._last_line)):
            self._check_line(line)  # raises, naming the problem
        seq = self._seq
        tails = []
        for i, v in enumerate(violations):
            if type(v) is StoredViolation and v.row is not None:
                tails.append(v.row)  # immutable: checked and encoded once
                continue
            try:
                tail = (str(v["id"]), str(v["source"]),
                        _json_strings(v["subjects"], f"violations[{i}].subjects"),
                        str(v["statement"]),
                        _check_normality(v["normality"], f"violations[{i}].normality"),
                        str(v["evidence"]),
                        _json_strings(v["path"], f"violations[{i}].path"))
                if type(v) is StoredViolation:
                    v.row = tail
                tails.append(tail)
            except KeyError as exc:
                raise InputError(f"missing key {exc.args[0]!r}", field=f"violations[{i}]") \
                    from None
            except TypeError as exc:  # v is not a mapping
                raise InputError(f"expected a mapping, got {type(v).__name__} ({exc})",
                                 field=f"violations[{i}]") from None
        alert_rows = _alert_rows(run_id, seq, alerts) if alerts else None
        # every argument is checked: from here on, the record is stored
        listed = self._listed
        if listed is not None and listed[1] == tails:  # the same list as the last snapshot's
            listed_at = listed[0]
        else:
            listed_at = seq
            self._listed = (seq, tails)
            self._violation_rows.extend((run_id, seq, i, *tail) for i, tail in enumerate(tails))
        if alert_rows:
            self._alert_rows.extend(alert_rows)
        self._snapshot_rows.append((run_id, seq, t, root, len(tails), listed_at, line))
        self._seq = seq + 1
        self._last_t = t
        if line is not None:
            self._last_line = line
        if len(self._snapshot_rows) >= self.commit_every:
            self.flush()
        return seq

    def _check_line(self, line: object) -> None:
        """Refuse a ``line`` that is not an integer >= -1, or goes back."""
        if isinstance(line, bool) or not isinstance(line, int) or line < -1:
            raise InputError(f"expected an integer >= -1, got {line!r}", field="line")
        if self._last_line is not None and line < self._last_line:
            raise InputError(f"expected a line >= {self._last_line} (the run's last), got "
                             f"{line!r}", field="line")

    def pending(self) -> int:
        """How many records are not committed yet (and would be lost if the process died)."""
        return len(self._snapshot_rows)

    def flush(self) -> None:
        """Commit the pending records now, then call ``on_commit`` with their seqs.

        Does nothing when nothing is pending. If the commit fails, the transaction is
        rolled back, the records stay pending, and the error propagates: an
        :class:`InputError` for a full disk, a lock held by another process or a file made
        read-only; a :class:`HistoryError` if another writer stored the same snapshots.
        """
        if not self._snapshot_rows:
            return
        db = self._conn()
        try:
            db.execute("BEGIN")
            try:
                db.executemany(_INSERT_SNAPSHOT, self._snapshot_rows)
                if self._violation_rows:
                    db.executemany(_INSERT_VIOLATION, self._violation_rows)
                if self._alert_rows:
                    db.executemany(_INSERT_ALERT, self._alert_rows)
                db.execute("COMMIT")
            except BaseException:
                if db.in_transaction:
                    db.execute("ROLLBACK")
                raise
        except sqlite3.Error as exc:
            raise self._write_error(exc) from None
        seqs = [row[1] for row in self._snapshot_rows]
        self._snapshot_rows = []
        self._violation_rows = []
        self._alert_rows = []
        if self.on_commit is not None:
            self.on_commit(seqs)

    def close(self) -> None:
        """Commit what is pending and close the database. Closing twice is harmless."""
        if self._db is None:
            return
        try:
            self.flush()
        finally:
            self._db.close()
            self._db = None

    # -- reading ---------------------------------------------------------------------------
    # Every read commits what is pending first, so it sees everything recorded.

    def runs(self) -> list[dict[str, Any]]:
        """Every run, oldest first: ``run_id``, ``world``, ``started_at``, ``meta`` (a dict)
        and ``snapshots`` (how many)."""
        self.flush()
        rows = self._conn().execute(
            "SELECT r.run_id, r.world, r.started_at, r.meta, "
            "(SELECT count(*) FROM snapshots s WHERE s.run_id = r.run_id) "
            "FROM runs r ORDER BY r.run_id").fetchall()
        return [{"run_id": r[0], "world": r[1], "started_at": r[2], "meta": json.loads(r[3]),
                 "snapshots": r[4]} for r in rows]

    def snapshots(self, run_id: int) -> list[dict[str, Any]]:
        """The run's snapshots in order: ``seq``, ``t``, ``normality`` (``None`` when
        unknown), ``violations``, the list of violated expectation ids, worst first (the
        SPEC §4 ``replay`` line, plus ``seq``), and ``line``, the event line it validated
        (``None`` when stored without one)."""
        self.flush()
        db = self._conn()
        ids: dict[int, list[str]] = {}
        for seq, eid in db.execute("SELECT seq, expectation_id FROM violations "
                                   "WHERE run_id = ? ORDER BY seq, rank", (run_id,)):
            ids.setdefault(seq, []).append(eid)
        return [{"seq": seq, "t": t, "normality": n, "violations": list(ids.get(listed, ())),
                 "line": line}
                for seq, t, n, listed, line in db.execute(
                    "SELECT seq, t, normality, listed_at, line FROM snapshots "
                    "WHERE run_id = ? ORDER BY seq", (run_id,))]

    def violations(self, run_id: int, seq: int) -> list[dict[str, Any]]:
        """The violations of one snapshot, worst first, each a dict with exactly the keys of
        :meth:`kb_expect.tree.nodes.Violation.to_dict`."""
        self.flush()
        rows = self._conn().execute(
            "SELECT v.expectation_id, v.source, v.subjects, v.statement, v.normality, "
            "v.evidence, v.path FROM snapshots s JOIN violations v "
            "ON v.run_id = s.run_id AND v.seq = s.listed_at "
            "WHERE s.run_id = ? AND s.seq = ? ORDER BY v.rank", (run_id, seq))
        return [{"id": r[0], "source": r[1], "subjects": json.loads(r[2]), "statement": r[3],
                 "normality": r[4], "evidence": r[5], "path": json.loads(r[6])} for r in rows]

    def last_time(self, run_id: int) -> float | None:
        """The ``t`` of the run's last snapshot, or ``None`` if it has none. (A resume goes
        on after the last stored *line*, :meth:`resume_point`: many lines may share a
        time.)"""
        point = self.resume_point(run_id)
        return None if point is None else point.t

    def resume_point(self, run_id: int) -> ResumePoint | None:
        """Where the run stopped: its last snapshot's seq, time and event line; ``None``
        if it has no snapshot (a resume then starts from the beginning).

        >>> with HistoryStore() as store:
        ...     run = store.start_run("w")
        ...     for line in range(3):
        ...         _ = store.record(0.5, 1.0, [], line=line)
        ...     store.resume_point(run)
        ResumePoint(seq=2, t=0.5, line=2)
        """
        self.flush()
        row = self._conn().execute("SELECT seq, t, line FROM snapshots WHERE run_id = ? "
                                   "ORDER BY seq DESC LIMIT 1", (run_id,)).fetchone()
        return None if row is None else ResumePoint(int(row[0]), float(row[1]), row[2])

    def alerts(self, run_id: int) -> list[dict[str, Any]]:
        """The alerts raised and cleared in the run, in order: ``seq`` (the snapshot's)
        and the keys of :meth:`kb_expect.runtime.alerts.Alert.to_dict`."""
        self.flush()
        rows = self._conn().execute(
            "SELECT seq, t, kind, state, node, normality FROM alerts WHERE run_id = ? "
            "ORDER BY seq, rank", (run_id,))
        return [{"seq": r[0], "t": r[1], "kind": r[2], "state": r[3], "node": r[4],
                 "normality": r[5]} for r in rows]

    def meta(self, run_id: int) -> dict[str, Any]:
        """The ``meta`` object stored with the run when it began."""
        row = self._conn().execute("SELECT meta FROM runs WHERE run_id = ?",
                                   (run_id,)).fetchone()
        if row is None:
            raise HistoryError(f"no run {run_id} in {self.path}")
        meta: dict[str, Any] = json.loads(row[0])
        return meta

    def intervals(self, run_id: int) -> list[dict[str, Any]]:
        """When each expectation was violated, read from consecutive snapshots.

        An interval begins at the first snapshot that lists the expectation after one that
        did not (or at the run's first snapshot) and ends at the next snapshot that does not
        list it: ``end`` is that snapshot's ``t``, or ``None`` if the expectation is still
        violated in the run's last snapshot. A snapshot in which the expectation became
        unknown does not list it, so it ends the interval too.

        Returns
        -------
        list of dict
            ``id``, ``source``, ``start``, ``end``; ordered by ``start``, then ``id``.

        Examples
        --------
        >>> v = {"id": "demo:a", "source": "demo", "subjects": [], "statement": "a",
        ...      "normality": 0.0, "evidence": "", "path": ["root", "a"]}
        >>> with HistoryStore() as store:
        ...     run = store.start_run("w")
        ...     for t, vs in [(0, [v]), (1, []), (2, [v]), (3, [v])]:
        ...         _ = store.record(t, 1.0 if not vs else 0.0, vs)
        ...     [(i["start"], i["end"]) for i in store.intervals(run)]
        [(0.0, 1.0), (2.0, None)]
        """
        self.flush()
        rows = self._conn().execute(
            "SELECT s.seq, s.t, v.expectation_id, v.source FROM snapshots s "
            "LEFT JOIN violations v ON v.run_id = s.run_id AND v.seq = s.listed_at "
            "WHERE s.run_id = ? ORDER BY s.seq, v.rank", (run_id,))
        done: list[dict[str, Any]] = []
        open_: dict[str, dict[str, Any]] = {}
        for (_seq, t), group in groupby(rows, key=lambda r: (r[0], r[1])):
            listed: dict[str, str] = {eid: source for _, _, eid, source in group
                                      if eid is not None}
            for eid in [e for e in open_ if e not in listed]:
                interval = open_.pop(eid)
                interval["end"] = t
                done.append(interval)
            for eid, source in listed.items():
                if eid not in open_:
                    open_[eid] = {"id": eid, "source": source, "start": t, "end": None}
        done.extend(open_.values())
        done.sort(key=lambda i: (i["start"], i["id"]))
        return done
