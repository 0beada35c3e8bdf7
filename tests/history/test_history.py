"""The SQLite history: round trip, WAL, resume, refusals, intervals, and a SIGKILL."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import pytest

import kb_expect
from kb_expect.errors import InputError
from kb_expect.history import SCHEMA_VERSION, HistoryError, HistoryStore, StoredViolation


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
            {"seq": 0, "t": 0.0, "normality": 1.0, "violations": []},
            {"seq": 1, "t": 0.5, "normality": 0.6, "violations": [cup["id"], milk["id"]]},
            {"seq": 2, "t": 1.0, "normality": None, "violations": [milk["id"]]}]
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
        assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 2
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        assert {"runs", "snapshots", "violations"} <= tables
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
    from kb_expect.history import HistoryStore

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
        assert db.execute("PRAGMA user_version").fetchone()[0] == 2
    finally:
        db.close()
