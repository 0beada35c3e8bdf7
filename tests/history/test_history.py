"""The SQLite history: round trip, WAL, resume points, alerts, refusals of bad records and
bad files (nothing created or changed), failing writes, intervals, a SIGKILL, and the
in-place upgrades of versions 1 and 2."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

import kb_expect
from kb_expect.errors import InputError
from kb_expect.runtime.history import (
    SCHEMA_VERSION,
    HistoryError,
    HistoryStore,
    ResumePoint,
    StoredViolation,
)
from kb_expect.testing import chattr_immutable


def violation(eid: str, normality: float | None = 0.0) -> dict[str, Any]:
    """A SPEC §4 violation dict for ``eid``."""
    source, name = eid.split(":", 1)
    return {"id": eid, "source": source, "subjects": [name, "täble_1"],
            "statement": f"{name} holds", "normality": normality,
            "evidence": f"{name} does not hold", "path": ["situation", "objects", name]}


def test_round_trip_through_a_file(tmp_path: Path) -> None:
    path = tmp_path / "h.sqlite"
    cup, milk = violation("naive_physics:supported(cup_1)", 0.25), violation("storage:milk", None)
    with HistoryStore(path) as store:
        run = store.start_run("breakfast", meta={"period": 0.5, "events": "a.jsonl"})
        assert [store.record(t, n, vs) for t, n, vs in
                [(0.0, 1.0, []), (0.5, 0.6, [cup, milk]), (1.0, None, [milk])]] == [0, 1, 2]
    with HistoryStore(path) as store:
        (r,) = store.runs()
        assert r["run_id"] == run and r["world"] == "breakfast" and r["snapshots"] == 3
        assert r["meta"] == {"period": 0.5, "events": "a.jsonl"}
        assert "T" in r["started_at"] and r["started_at"].endswith("+00:00")
        assert store.snapshots(run) == [
            {"seq": 0, "t": 0.0, "normality": 1.0, "violations": [], "line": None},
            {"seq": 1, "t": 0.5, "normality": 0.6, "violations": [cup["id"], milk["id"]],
             "line": None},
            {"seq": 2, "t": 1.0, "normality": None, "violations": [milk["id"]],
             "line": None}]
        assert store.violations(run, 1) == [cup, milk]  # same keys, values, order
        assert store.violations(run, 0) == []
        assert store.last_time(run) == 1.0
        assert store.last_time(run + 1) is None


def test_violation_keys_are_those_of_the_tree() -> None:
    from kb_expect import ExpectationCategory, LogicalExpectation

    tree = ExpectationCategory("situation", [
        LogicalExpectation("demo:dry", "the floor is dry", holds=False)]).validate(None, 0.0)
    stored = [v.to_dict() for v in tree.violations()]
    with HistoryStore() as store:
        run = store.start_run("w")
        store.record(0.0, tree.normality, stored)
        assert store.violations(run, 0) == stored


def test_wal_mode_is_on(tmp_path: Path) -> None:
    path = tmp_path / "h.sqlite"
    HistoryStore(path).close()
    db = sqlite3.connect(path)
    try:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 3
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        assert {"runs", "snapshots", "violations", "alerts"} <= tables
    finally:
        db.close()


def test_commits_in_batches_and_reports_them(tmp_path: Path) -> None:
    committed: list[list[int]] = []
    path = tmp_path / "h.sqlite"
    store = HistoryStore(path, commit_every=3, on_commit=committed.append)
    run = store.start_run("w")
    for i in range(7):
        store.record(float(i), 1.0, [])
    assert committed == [[0, 1, 2], [3, 4, 5]] and store.pending() == 1
    other = sqlite3.connect(path)  # another connection sees only what is committed
    assert other.execute("SELECT count(*) FROM snapshots").fetchone()[0] == 6
    store.flush()
    assert committed[-1] == [6] and store.pending() == 0
    assert other.execute("SELECT count(*) FROM snapshots").fetchone()[0] == 7
    store.flush()                 # nothing pending: no empty callback
    assert len(committed) == 3
    store.record(7.0, 1.0, [])
    store.close()                 # close commits
    assert committed[-1] == [7]
    assert other.execute("SELECT max(seq) FROM snapshots WHERE run_id = ?",
                         (run,)).fetchone()[0] == 7
    other.close()


def test_resume_continues_the_latest_run_of_the_world(tmp_path: Path) -> None:
    path = tmp_path / "h.sqlite"
    with HistoryStore(path) as store:
        first = store.start_run("kitchen")
        for t in (0.0, 1.0, 2.0):
            store.record(t, 1.0, [])
        other = store.start_run("hall")
        store.record(5.0, 1.0, [])
    with HistoryStore(path) as store:
        run = store.start_run("kitchen", resume=True, meta={"ignored": True})
        assert run == first and store.run_id == first
        assert store.last_time(run) == 2.0
        with pytest.raises(InputError):
            store.record(1.5, 1.0, [])   # the resumed run remembers where it was
        assert store.record(2.0, 0.5, [violation("demo:x")]) == 3
        assert store.record(3.0, 1.0, []) == 4
        assert store.last_time(run) == 3.0
        assert [s["seq"] for s in store.snapshots(run)] == [0, 1, 2, 3, 4]
        assert store.runs()[0]["meta"] == {}
        assert store.start_run("hall", resume=True) == other
        assert store.last_time(other) == 5.0
        fresh = store.start_run("kitchen")            # without resume: a new run
        assert fresh not in (first, other) and store.last_time(fresh) is None
        assert store.start_run("kitchen", resume=True) == fresh   # now the latest


def test_resume_without_an_earlier_run_starts_one(tmp_path: Path) -> None:
    with HistoryStore(tmp_path / "h.sqlite") as store:
        run = store.start_run("new", resume=True)
        assert store.last_time(run) is None
        assert store.record(0.0, 1.0, []) == 0
        assert [r["world"] for r in store.runs()] == ["new"]


def test_a_decreasing_time_is_refused_and_stores_nothing(tmp_path: Path) -> None:
    path = tmp_path / "h.sqlite"
    with HistoryStore(path, commit_every=1) as store:
        run = store.start_run("w")
        store.record(1.0, 1.0, [])
        store.record(1.0, 0.5, [violation("demo:a")])   # equal times are fine
        with pytest.raises(InputError) as info:
            store.record(0.5, 0.0, [violation("demo:b")])
        assert info.value.field == "t" and "0.5" in str(info.value)
        assert store.pending() == 0
        assert store.record(2.0, 1.0, []) == 2           # no seq was used up
    with HistoryStore(path) as store:
        assert [s["t"] for s in store.snapshots(run)] == [1.0, 1.0, 2.0]
        assert all(v["id"] != "demo:b" for s in store.snapshots(run) for v in
                   store.violations(run, s["seq"]))


@pytest.mark.parametrize(("t", "normality", "violations", "field"), [
    (float("nan"), 1.0, [], "t"),
    (float("inf"), 1.0, [], "t"),
    ("1.0", 1.0, [], "t"),
    (1.0, 1.5, [], "normality"),
    (1.0, float("nan"), [], "normality"),
    (1.0, True, [], "normality"),
    (1.0, 0.5, [{"id": "demo:a"}], "violations[0]"),
    (1.0, 0.5, [{**violation("demo:a"), "subjects": "cup_1"}], "violations[0].subjects"),
    (1.0, 0.5, [{**violation("demo:a"), "path": [1, 2]}], "violations[0].path"),
    (1.0, 0.5, [violation("demo:a"), {**violation("demo:b"), "normality": -1}],
     "violations[1].normality"),
])
def test_bad_records_are_refused(t: Any, normality: Any, violations: Any, field: str) -> None:
    with HistoryStore() as store:
        run = store.start_run("w")
        with pytest.raises(InputError) as info:
            store.record(t, normality, violations)
        assert info.value.field == field
        assert store.pending() == 0 and store.snapshots(run) == []


def test_usage_out_of_order() -> None:
    store = HistoryStore()
    with pytest.raises(HistoryError):
        store.record(0.0, 1.0, [])
    store.start_run("w")
    store.close()
    store.close()                                  # twice is harmless
    with pytest.raises(HistoryError):
        store.record(0.0, 1.0, [])
    with pytest.raises(InputError):
        HistoryStore(commit_every=0)


def test_a_file_that_is_not_a_history_is_refused(tmp_path: Path) -> None:
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"not a database at all" * 100)
    with pytest.raises(InputError) as info:
        HistoryStore(junk)
    assert info.value.file == str(junk)
    other = tmp_path / "other.sqlite"
    db = sqlite3.connect(other)
    db.execute("CREATE TABLE things (x)")
    db.commit()
    db.close()
    with pytest.raises(InputError, match="no kb-expect history schema"):
        HistoryStore(other)
    newer = tmp_path / "newer.sqlite"
    HistoryStore(newer).close()
    db = sqlite3.connect(newer)
    db.execute("PRAGMA user_version = 99")
    db.close()
    with pytest.raises(InputError, match="newer"):
        HistoryStore(newer)
    with pytest.raises(InputError):
        HistoryStore(tmp_path / "no" / "such" / "folder" / "h.sqlite")


def test_intervals_of_a_hand_made_sequence() -> None:
    a, b, c = violation("demo:a"), violation("demo:b"), violation("other:c")
    sequence = [
        (0.0, 1.0, []),
        (1.0, 0.5, [a]),          # a begins
        (2.0, 0.3, [b, a]),       # b begins (listed first: worse)
        (3.0, 0.6, [b]),          # a ends
        (4.0, None, []),          # unknown: b ends
        (5.0, 0.5, [a]),          # a begins again
        (6.0, 0.5, [a, c]),       # c begins
        (6.0, 0.2, [a, c]),       # same moment, still violated
    ]
    with HistoryStore() as store:
        run = store.start_run("w")
        for t, n, vs in sequence:
            store.record(t, n, vs)
        assert store.intervals(run) == [
            {"id": "demo:a", "source": "demo", "start": 1.0, "end": 3.0},
            {"id": "demo:b", "source": "demo", "start": 2.0, "end": 4.0},
            {"id": "demo:a", "source": "demo", "start": 5.0, "end": None},
            {"id": "other:c", "source": "other", "start": 6.0, "end": None},
        ]
        empty = store.start_run("empty")
        assert store.intervals(empty) == []
        first = store.start_run("from the start")
        store.record(0.0, 0.0, [a])
        store.record(1.0, 1.0, [])
        assert store.intervals(first) == [{"id": "demo:a", "source": "demo",
                                           "start": 0.0, "end": 1.0}]


CHILD = textwrap.dedent("""
    import sys
    from kb_expect.runtime.history import HistoryStore

    def committed(seqs):
        sys.stdout.write("".join(f"{s}\\n" for s in seqs))
        sys.stdout.flush()

    store = HistoryStore(sys.argv[1], commit_every=10, on_commit=committed)
    store.start_run("kill")
    v = {"id": "demo:x", "source": "demo", "subjects": ["cup_1"], "statement": "x",
         "normality": 0.0, "evidence": "e", "path": ["situation", "x"]}
    i = 0
    while True:
        store.record(i * 0.25, 0.5 if i % 3 == 0 else 1.0, [v] * (i % 3 == 0))
        i += 1
""")


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL (POSIX)")
def test_everything_reported_committed_survives_sigkill(tmp_path: Path) -> None:
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    path = tmp_path / "h.sqlite"
    env = dict(os.environ)
    package_root = str(Path(kb_expect.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [package_root, env.get("PYTHONPATH")]))
    err_path = tmp_path / "child.err"
    printed: list[int] = []
    with open(err_path, "w") as err_file:
        child = subprocess.Popen([sys.executable, str(script), str(path)],
                                 stdout=subprocess.PIPE, stderr=err_file, text=True, env=env)
        try:
            assert child.stdout is not None
            deadline = time.monotonic() + 60
            while len(printed) < 2000 and time.monotonic() < deadline:
                line = child.stdout.readline()
                if not line:
                    break
                printed.append(int(line))
            os.kill(child.pid, signal.SIGKILL)
            # What the child printed before it died: in the pipe, or already read ahead
            # into the stream's buffer (so read the stream, not the raw pipe).
            rest = child.stdout.read()
            child.wait(timeout=30)
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
    err = err_path.read_text()
    assert child.returncode == -signal.SIGKILL, err
    assert len(printed) >= 2000, f"the child printed {len(printed)} lines: {err}"
    printed += [int(x) for x in rest.split()]
    assert printed == list(range(len(printed)))

    db = sqlite3.connect(path)
    try:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        stored = dict(db.execute("SELECT seq, t FROM snapshots"))
        counts = dict(db.execute("SELECT seq, violations FROM snapshots"))
        stored_violations = db.execute("SELECT count(*) FROM violations").fetchone()[0]
        own_rows = db.execute("SELECT sum(violations) FROM snapshots "
                              "WHERE listed_at = seq").fetchone()[0] or 0
    finally:
        db.close()
    for seq in printed:
        assert stored[seq] == seq * 0.25
        assert counts[seq] == (1 if seq % 3 == 0 else 0)
    assert sorted(stored) == list(range(len(stored)))  # whole batches, no holes
    assert len(stored) % 10 == 0
    assert stored_violations == own_rows  # a snapshot stores rows only for a new list

    with HistoryStore(path) as store:                  # the run can be resumed
        run = store.start_run("kill", resume=True)
        last = store.last_time(run)
        assert last is not None and last == max(stored) * 0.25
        assert store.record(last + 1.0, 1.0, []) == len(stored)


def test_a_lasting_stored_violation_is_encoded_once_and_read_back_the_same() -> None:
    plain = {"id": "g:a", "source": "g", "subjects": ["cup_1"], "statement": "s",
             "normality": 0.0, "evidence": "e", "path": ["situation", "g", "a"]}
    stored = StoredViolation(plain)
    assert dict(stored) == {**plain, "subjects": ("cup_1",), "path": ("situation", "g", "a")}
    with HistoryStore() as store:
        run = store.start_run("w")
        store.record(0.0, 0.5, [stored])
        assert stored.row is not None          # encoded at its first record
        store.record(1.0, 0.5, [stored])       # and reused, not re-encoded
        store.record(2.0, 0.5, [plain])
        assert store.violations(run, 0) == store.violations(run, 1) == \
            store.violations(run, 2) == [plain]


def test_a_repeated_list_of_violations_is_stored_once_and_read_back_for_each_snapshot(
        tmp_path: Path) -> None:
    a, b = violation("demo:a"), violation("demo:b")
    lists = [[a], [a], [a, b], [a, b], [b, a], [], [a]]
    path = tmp_path / "h.sqlite"
    with HistoryStore(path) as store:
        run = store.start_run("w")
        for t, vs in enumerate(lists):
            store.record(float(t), 0.5, vs)
        assert [s["violations"] for s in store.snapshots(run)] == \
            [[v["id"] for v in vs] for vs in lists]
        for seq, vs in enumerate(lists):
            assert store.violations(run, seq) == vs
        assert [(i["id"], i["start"], i["end"]) for i in store.intervals(run)] == \
            [("demo:a", 0.0, 5.0), ("demo:b", 2.0, 5.0), ("demo:a", 6.0, None)]
    db = sqlite3.connect(path)
    try:
        listed = [r[0] for r in db.execute("SELECT listed_at FROM snapshots ORDER BY seq")]
        rows = db.execute("SELECT count(*) FROM violations").fetchone()[0]
    finally:
        db.close()
    assert listed == [0, 0, 2, 2, 4, 5, 6]   # a new list (or a new order) stores its rows
    assert rows == 1 + 2 + 2 + 0 + 1


def test_a_version_1_database_is_upgraded_in_place(tmp_path: Path) -> None:
    path = tmp_path / "v1.sqlite"
    db = sqlite3.connect(path)
    db.executescript("""
        CREATE TABLE runs (run_id INTEGER PRIMARY KEY, world TEXT NOT NULL,
                           started_at TEXT NOT NULL, meta TEXT NOT NULL DEFAULT '{}');
        CREATE TABLE snapshots (run_id INTEGER NOT NULL, seq INTEGER NOT NULL, t REAL NOT NULL,
                                normality REAL, violations INTEGER NOT NULL,
                                PRIMARY KEY (run_id, seq)) WITHOUT ROWID;
        CREATE TABLE violations (run_id INTEGER NOT NULL, seq INTEGER NOT NULL,
            rank INTEGER NOT NULL, expectation_id TEXT NOT NULL, source TEXT NOT NULL,
            subjects TEXT NOT NULL, statement TEXT NOT NULL, normality REAL,
            evidence TEXT NOT NULL, path TEXT NOT NULL,
            PRIMARY KEY (run_id, seq, rank)) WITHOUT ROWID;
        INSERT INTO runs VALUES (1, 'w', '2026-12-12T00:00:00+00:00', '{}');
        INSERT INTO snapshots VALUES (1, 0, 0.0, 1.0, 0), (1, 1, 1.0, 0.0, 1);
        INSERT INTO violations VALUES (1, 1, 0, 'demo:a', 'demo', '["cup_1"]', 's', 0.0,
                                       'e', '["situation","a"]');
        PRAGMA user_version = 1;
    """)
    db.close()
    with HistoryStore(path) as store:
        run = store.start_run("w", resume=True)
        assert run == 1
        assert [s["violations"] for s in store.snapshots(run)] == [[], ["demo:a"]]
        assert store.violations(run, 1)[0]["evidence"] == "e"
        store.record(2.0, 0.0, [store.violations(run, 1)[0]])
        assert [s["violations"] for s in store.snapshots(run)][-1] == ["demo:a"]
    db = sqlite3.connect(path)
    try:
        assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        assert db.execute("SELECT seq, listed_at, line FROM snapshots ORDER BY seq").fetchall() \
            == [(0, 0, None), (1, 1, None), (2, 2, None)]
    finally:
        db.close()


# -- schema 3: event lines, alerts, resume points ---------------------------------------------


def alert(t: float, state: str, node: str = "situation",
          normality: float | None = 0.4) -> dict[str, Any]:
    """An :meth:`kb_expect.runtime.alerts.Alert.to_dict` of a threshold alert."""
    return {"t": t, "kind": "threshold", "state": state, "node": node, "normality": normality}


def test_lines_and_alerts_are_stored_with_their_snapshot_and_resume_goes_on(
        tmp_path: Path) -> None:
    path = tmp_path / "h.sqlite"
    with HistoryStore(path, commit_every=2) as store:
        run = store.start_run("w")
        assert store.resume_point(run) is None
        store.record(0.0, 1.0, [], line=-1)                       # the world before any event
        store.record(0.5, 0.4, [violation("demo:a")], line=3, alerts=[alert(0.5, "raised")])
        store.record(0.5, 0.4, [violation("demo:a")], line=4)     # a tie: same t, next line
    with HistoryStore(path) as store:
        assert store.resume_point(run) == ResumePoint(seq=2, t=0.5, line=4)
        assert [s["line"] for s in store.snapshots(run)] == [-1, 3, 4]
        assert store.alerts(run) == [{"seq": 1, **alert(0.5, "raised")}]
        assert store.start_run("w", resume=True) == run
        with pytest.raises(InputError) as info:
            store.record(0.6, 1.0, [], line=3)   # the resumed run remembers its last line
        assert info.value.field == "line"
        assert store.record(0.6, 1.0, [], line=4, alerts=[alert(0.6, "cleared", normality=1.0)]) \
            == 3
        assert store.record(0.7, 1.0, []) == 4   # a record without a line stores none
        assert store.resume_point(run) == ResumePoint(seq=4, t=0.7, line=None)
        assert [(a["seq"], a["state"]) for a in store.alerts(run)] == \
            [(1, "raised"), (3, "cleared")]
        assert store.meta(run) == {}
        with pytest.raises(HistoryError):
            store.meta(run + 1)


def test_a_resume_point_covers_lines_or_else_times() -> None:
    by_line = ResumePoint(seq=9, t=17.4, line=41)
    assert by_line.covers(41, 17.4) and not by_line.covers(42, 17.4)   # ties do not matter
    by_time = ResumePoint(seq=9, t=17.4, line=None)                    # stored before v3
    assert by_time.covers(42, 17.4) and not by_time.covers(42, 17.5)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"line": -2}, "line"),
    ({"line": 1.0}, "line"),
    ({"line": True}, "line"),
    ({"line": "3"}, "line"),
    ({"alerts": [{"t": 1.0, "kind": "threshold"}]}, "alerts[0]"),
    ({"alerts": [alert(float("nan"), "raised")]}, "alerts[0].t"),
    ({"alerts": [alert(1.0, "raised", normality=2.0)]}, "alerts[0].normality"),
    ({"alerts": ["raised"]}, "alerts[0]"),
])
def test_bad_lines_and_alerts_are_refused_and_store_nothing(kwargs: dict[str, Any],
                                                            field: str) -> None:
    with HistoryStore() as store:
        run = store.start_run("w")
        with pytest.raises(InputError) as info:
            store.record(1.0, 0.5, [violation("demo:a")], **kwargs)
        assert info.value.field == field
        assert store.pending() == 0
        assert store.snapshots(run) == [] and store.alerts(run) == []
        assert store.record(1.0, 0.5, [violation("demo:a")]) == 0   # no seq used up
        assert store.violations(run, 0) == [violation("demo:a")]


def _version_2(path: Path) -> None:
    """A history file as kb-expect wrote it with schema version 2."""
    db = sqlite3.connect(path)
    db.executescript("""
        PRAGMA journal_mode = WAL;
        CREATE TABLE runs (run_id INTEGER PRIMARY KEY, world TEXT NOT NULL,
                           started_at TEXT NOT NULL, meta TEXT NOT NULL DEFAULT '{}');
        CREATE INDEX runs_by_world ON runs (world, run_id);
        CREATE TABLE snapshots (run_id INTEGER NOT NULL REFERENCES runs (run_id),
            seq INTEGER NOT NULL, t REAL NOT NULL, normality REAL, violations INTEGER NOT NULL,
            listed_at INTEGER NOT NULL, PRIMARY KEY (run_id, seq)) WITHOUT ROWID;
        CREATE TABLE violations (run_id INTEGER NOT NULL, seq INTEGER NOT NULL,
            rank INTEGER NOT NULL, expectation_id TEXT NOT NULL, source TEXT NOT NULL,
            subjects TEXT NOT NULL, statement TEXT NOT NULL, normality REAL,
            evidence TEXT NOT NULL, path TEXT NOT NULL,
            PRIMARY KEY (run_id, seq, rank),
            FOREIGN KEY (run_id, seq) REFERENCES snapshots (run_id, seq)) WITHOUT ROWID;
        INSERT INTO runs VALUES (1, 'w', '2026-12-12T00:00:00+00:00', '{"period": 0.0}');
        INSERT INTO snapshots VALUES (1, 0, 0.0, 1.0, 0, 0), (1, 1, 1.0, 0.0, 1, 1),
                                     (1, 2, 1.0, 0.0, 1, 1);
        INSERT INTO violations VALUES (1, 1, 0, 'demo:a', 'demo', '["cup_1"]', 's', 0.0,
                                       'e', '["situation","a"]');
        PRAGMA user_version = 2;
    """)
    db.close()


def test_a_version_2_database_is_upgraded_in_place_and_resumes_by_time(
        tmp_path: Path) -> None:
    path = tmp_path / "v2.sqlite"
    _version_2(path)
    with HistoryStore(path) as store:
        run = store.start_run("w", resume=True)
        assert run == 1 and store.meta(run) == {"period": 0.0}
        assert store.resume_point(run) == ResumePoint(seq=2, t=1.0, line=None)
        assert [s["violations"] for s in store.snapshots(run)] == [[], ["demo:a"], ["demo:a"]]
        assert store.alerts(run) == []
        assert store.record(2.0, 1.0, [], line=7, alerts=[alert(2.0, "cleared")]) == 3
    db = sqlite3.connect(path)
    try:
        assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        assert db.execute("SELECT seq, line FROM snapshots ORDER BY seq").fetchall() == \
            [(0, None), (1, None), (2, None), (3, 7)]
        assert db.execute("SELECT count(*) FROM alerts").fetchone()[0] == 1
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    finally:
        db.close()


# -- files that cannot be a history: refused, and left as they were --------------------------------


def _tree(folder: Path) -> dict[str, tuple[int, int]]:
    """Every path under ``folder`` with its size and modification time."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*"))}


def _future(path: Path) -> None:
    HistoryStore(path).close()
    db = sqlite3.connect(path)
    db.execute("PRAGMA journal_mode = DELETE")   # so that a WAL switch would show
    db.execute("PRAGMA user_version = 99")
    db.close()


@pytest.mark.parametrize(("name", "prepare", "message"), [
    ("folder", lambda p: p.mkdir(), "is a folder, not a file"),
    ("no/such/folder/h.sqlite", None, "its folder does not exist"),
    ("text.sqlite", lambda p: p.write_text("kitchen notes\n" * 200),
     "cannot open as a kb-expect history database (file is not a database)"),
    ("future.sqlite", _future, "history schema version 99 is newer than this kb-expect's (3)"),
    ("nul\0.sqlite", None, "contains a NUL character"),
])
def test_a_bad_database_path_is_one_error_naming_the_field_and_changes_nothing(
        tmp_path: Path, name: str, prepare: Callable[[Path], None] | None,
        message: str) -> None:
    path = tmp_path / name
    if prepare is not None:
        prepare(path)
    before = _tree(tmp_path)
    contents = path.read_bytes() if path.is_file() else None
    with pytest.raises(InputError) as info:
        HistoryStore(path, field="--db")
    assert info.value.field == "--db" and message in info.value.message
    assert "\n" not in str(info.value)
    assert _tree(tmp_path) == before            # no -wal, -shm or empty file left behind
    if contents is not None:
        assert path.read_bytes() == contents    # not even the header's journal mode
    if name != "nul\0.sqlite":
        with pytest.raises(InputError) as plain:   # without field: the file is named
            HistoryStore(path)
        assert plain.value.file == str(path)


@pytest.fixture
def immutable(tmp_path: Path) -> Iterator[Callable[[Path], None]]:
    """Make paths immutable (``chattr +i``); undone at the end. Skips where impossible."""
    made: list[Path] = []

    def make(path: Path) -> None:
        if not chattr_immutable(True, path):
            pytest.skip("chattr +i is not available here")
        made.append(path)
    yield make
    if made:
        chattr_immutable(False, *made)


def test_a_read_only_database_or_folder_is_refused_before_sqlite_touches_it(
        tmp_path: Path, immutable: Callable[[Path], None]) -> None:
    """Even root cannot write an immutable file; ``os.access`` knows it, and SQLite would
    otherwise open the file read-only, leave ``-wal`` and ``-shm`` files beside it and fail
    at the first write."""
    path = tmp_path / "h.sqlite"
    with HistoryStore(path) as store:
        store.start_run("w")
    immutable(path)
    before = _tree(tmp_path)
    with pytest.raises(InputError, match="the file is read-only") as info:
        HistoryStore(path, field="--db")
    assert info.value.field == "--db"
    assert _tree(tmp_path) == before
    locked = tmp_path / "locked"
    locked.mkdir()
    immutable(locked)
    with pytest.raises(InputError, match="its folder is not writable"):
        HistoryStore(locked / "h.sqlite", field="--db")
    assert list(locked.iterdir()) == []


def test_a_write_that_fails_is_an_input_error_and_the_records_stay_pending(
        tmp_path: Path, immutable: Callable[[Path], None]) -> None:
    path = tmp_path / "h.sqlite"
    store = HistoryStore(path, commit_every=100, field="--db")
    run = store.start_run("w")
    store.record(0.0, 1.0, [], line=0)
    immutable(path)                      # made read-only while open: the commit fails
    immutable(Path(f"{path}-wal"))
    with pytest.raises(InputError) as info:
        store.flush()
    assert info.value.field == "--db" and "cannot write the history" in info.value.message
    assert store.pending() == 1
    chattr_immutable(False, path, Path(f"{path}-wal"))
    store.flush()                        # writable again: the same records go in
    assert store.resume_point(run) == ResumePoint(seq=0, t=0.0, line=0)
    store.close()


def test_two_writers_of_one_run_are_a_history_error(tmp_path: Path) -> None:
    path = tmp_path / "h.sqlite"
    with HistoryStore(path) as store:
        store.start_run("w")
        store.record(0.0, 1.0, [], line=0)
    first, second = HistoryStore(path, commit_every=10), HistoryStore(path, commit_every=10)
    try:
        for store in (first, second):
            store.start_run("w", resume=True)
            store.record(1.0, 1.0, [], line=1)   # both want seq 1
        first.flush()
        with pytest.raises(HistoryError, match="another writer"):
            second.flush()
        assert second.pending() == 1             # rolled back, still pending
        with pytest.raises(HistoryError):
            second.close()                       # tries once more, and closes all the same
        with pytest.raises(HistoryError, match="closed"):
            second.record(2.0, 1.0, [])
    finally:
        first.close()
    with HistoryStore(path) as store:
        assert [s["line"] for s in store.snapshots(1)] == [0, 1]
