"""The service's journal (kb_expect.service.journal), on real SQLite files.

What the service acknowledges must come back after a kill: these tests write journals,
close or kill the writer, open them again and compare. The kill tests run a real writer
process and send it SIGKILL, the only honest way to test that nothing acknowledged is lost.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

from kb_expect.errors import DuplicateIdError, InputError, NotFoundError
from kb_expect.runtime.history import HistoryStore
from kb_expect.service.journal import (
    APPLICATION_ID,
    PAGE,
    SCHEMA_VERSION,
    Journal,
    JournalError,
    canonical_json,
)

WORLD = {"name": "kitchen", "entities": [{"id": "cup_1", "type": "Cup",
                                          "pose": {"position": [0.1, 0.2, 0.75]}}]}


def event(t: float, i: int = 0) -> dict[str, object]:
    return {"t": t, "type": "pose", "entity": "cup_1",
            "pose": {"position": [0.1 + i * 1e-3, 0.2, 0.75]}}


@pytest.fixture
def path(tmp_path: Path) -> Path:
    return tmp_path / "journal.sqlite"


# -- round trip -------------------------------------------------------------------------------

def test_round_trip_of_scenes_and_events(path: Path) -> None:
    with Journal(path) as journal:
        journal.create_scene("a", WORLD, ["geometry", "naive_physics"], None)
        journal.create_scene("b", {"name": "b", "entities": []}, [], 0.5)
        assert journal.append_events("a", [event(0.0), event(0.5, 1)]) == (1, 2)
        assert journal.append_events("a", [event(1.0, 2)]) == (2, 3)
        assert journal.append_events("b", []) == (1, 0)  # an empty batch is a batch too
        scenes = journal.scenes()
    assert [s.id for s in scenes] == ["a", "b"]  # creation order
    a, b = scenes
    assert a.world == WORLD and a.sources == ["geometry", "naive_physics"]
    assert a.period is None and b.period == 0.5 and b.sources == []
    assert (a.batches, a.events, b.batches, b.events) == (2, 3, 1, 0)
    assert a.created <= b.created and a.created.endswith("+00:00")
    with Journal(path) as journal:
        assert journal.scenes() == scenes
        assert list(journal.batches("a")) == [(1, [event(0.0), event(0.5, 1)]),
                                              (2, [event(1.0, 2)])]
        assert list(journal.batches("b")) == [(1, [])]
        # the counts go on from where they were
        assert journal.append_events("a", [event(2.0)]) == (3, 4)


def test_events_are_stored_as_canonical_json_and_read_back_exactly(path: Path) -> None:
    e = {"z": 1, "t": 0.1 + 0.2, "a": {"y": "é", "b": [1e-300, 12345678901234567890]}}
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, [], None)
        journal.append_events("s", [e])
    db = sqlite3.connect(path)
    (text,) = db.execute("SELECT events FROM batches").fetchone()
    db.close()
    assert text == "[" + json.dumps(e, sort_keys=True, separators=(",", ":"),
                                    ensure_ascii=False) + "]"
    with Journal(path) as journal:
        [(_, [back])] = list(journal.batches("s"))
    assert back == e and back["t"] == 0.1 + 0.2  # bit for bit


def test_a_batch_given_as_text_is_stored_as_that_text(path: Path) -> None:
    text = '[{"t": 0.30000000000000004, "pose": {"cup_1": {"position": [1e-300, 0, 0.75]}}}]'
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, [], None)
        assert journal.append_events("s", json.loads(text), text=text) == (1, 1)
        assert journal.append_events("s", [event(1.0)]) == (2, 2)  # encoded: canonical
    db = sqlite3.connect(path)
    stored = [row[0] for row in db.execute("SELECT events FROM batches ORDER BY batch")]
    db.close()
    assert stored == [text, canonical_json([event(1.0)], "events")]
    with Journal(path) as journal:
        assert list(journal.batches("s")) == [(1, json.loads(text)), (2, [event(1.0)])]


def test_the_file_is_wal_full_with_foreign_keys_and_its_version(path: Path) -> None:
    journal = Journal(path)
    db = journal._db
    assert db is not None
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert db.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
    assert db.execute("PRAGMA foreign_keys").fetchone()[0] == 1
    assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    assert db.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
    journal.create_scene("s", WORLD, [], None)
    journal.record_snapshot("s", 0, {"t": 0.0, "normality": 1.0, "violations": []})
    # a snapshot is committed without fsync, and FULL is back for the next batch
    assert db.execute("PRAGMA synchronous").fetchone()[0] == 2
    journal.close()
    assert journal.closed


# -- batches ----------------------------------------------------------------------------------

def test_batches_come_back_in_order_across_pages(path: Path) -> None:
    n = PAGE * 2 + 3
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, [], None)
        for i in range(n):
            assert journal.append_events("s", [event(float(i), k) for k in range(i % 3)]) \
                == (i + 1, sum(j % 3 for j in range(i + 1)))
        got = list(journal.batches("s"))
    assert [b for b, _ in got] == list(range(1, n + 1))
    assert [len(events) for _, events in got] == [i % 3 for i in range(n)]
    assert all(e["t"] == float(b - 1) for b, events in got for e in events)


def test_batches_while_another_thread_appends(path: Path) -> None:
    """The iterator takes the lock a page at a time: a writer is not starved meanwhile."""
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, [], None)
        for i in range(PAGE + 1):
            journal.append_events("s", [event(float(i))])
        it = journal.batches("s")
        first = next(it)
        done = threading.Event()

        def write() -> None:
            journal.append_events("s", [event(1e6)])
            done.set()

        writer = threading.Thread(target=write)
        writer.start()
        assert done.wait(10), "append_events waited for an unfinished iteration"
        writer.join()
        rest = list(it)
    assert first[0] == 1 and [b for b, _ in rest] == list(range(2, PAGE + 3))


def test_appends_from_many_threads_are_each_one_whole_batch(path: Path) -> None:
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, [], None)
        answers: list[tuple[int, int]] = []

        def post(k: int) -> None:
            for i in range(20):
                answers.append(journal.append_events("s", [event(float(k), i)] * (k + 1)))

        threads = [threading.Thread(target=post, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        got = list(journal.batches("s"))
    assert sorted(b for b, _ in answers) == list(range(1, 81))
    assert max(total for _, total in answers) == 20 * (1 + 2 + 3 + 4)
    for _, events in got:  # each batch is one thread's, whole
        k = int(events[0]["t"])
        assert len(events) == k + 1 and {e["t"] for e in events} == {float(k)}
    # the totals answered are the running sums in batch order
    running = 0
    totals = dict(answers)
    for b, events in got:
        running += len(events)
        assert totals[b] == running


# -- refusals ---------------------------------------------------------------------------------

def test_a_duplicate_scene_id_is_refused_and_changes_nothing(path: Path) -> None:
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, ["geometry"], None)
        journal.append_events("s", [event(0.0)])
        with pytest.raises(DuplicateIdError, match="id: a scene 's' exists already"):
            journal.create_scene("s", {"name": "other", "entities": []}, [], 1.0)
        [scene] = journal.scenes()
    assert scene.world == WORLD and scene.events == 1 and scene.period is None


@pytest.mark.parametrize("args, field", [
    (("", WORLD, [], None), "id"),
    ((3, WORLD, [], None), "id"),
    (("s", [1, 2], [], None), "world"),
    (("s", {"x": float("nan")}, [], None), "world"),
    (("s", {"x": {1, 2}}, [], None), "world"),
    (("s", WORLD, "geometry", None), "sources"),
    (("s", WORLD, [1], None), "sources"),
    (("s", WORLD, [], 0.0), "period"),
    (("s", WORLD, [], float("inf")), "period"),
    (("s", WORLD, [], True), "period"),
])
def test_create_scene_names_the_bad_field(path: Path, args: tuple[object, ...],
                                          field: str) -> None:
    with Journal(path) as journal:
        with pytest.raises(InputError) as info:
            journal.create_scene(*args)  # type: ignore[arg-type]
        assert info.value.field == field
        assert journal.scenes() == []


def test_a_bad_event_stores_nothing_of_its_batch(path: Path) -> None:
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, [], None)
        journal.append_events("s", [event(0.0)])
        with pytest.raises(InputError, match=r"events\[1\]: expected finite numbers"):
            journal.append_events("s", [event(1.0), {"t": float("nan")}])
        with pytest.raises(InputError, match=r"events\[0\]: expected an event object"):
            journal.append_events("s", [[1, 2]])  # type: ignore[list-item]
        with pytest.raises(InputError, match="events: expected a list"):
            journal.append_events("s", {"t": 1.0})  # type: ignore[arg-type]
        assert journal.append_events("s", [event(2.0)]) == (2, 2)  # numbering went on
        assert [b for b, _ in journal.batches("s")] == [1, 2]


def test_unknown_scenes_are_not_found(path: Path) -> None:
    with Journal(path) as journal:
        for call in (lambda: journal.append_events("x", []),
                     lambda: journal.delete_scene("x"),
                     lambda: list(journal.batches("x")),
                     lambda: journal.record_snapshot("x", 0, {"t": 0.0}),
                     lambda: journal.snapshots("x")):
            with pytest.raises(NotFoundError, match="no scene 'x' in the journal"):
                call()
        assert "x" not in journal


def test_a_closed_journal_says_so(path: Path) -> None:
    journal = Journal(path)
    journal.create_scene("s", WORLD, [], None)
    journal.close()
    journal.close()  # harmless
    with pytest.raises(JournalError, match="is closed"):
        journal.append_events("s", [event(0.0)])
    with pytest.raises(JournalError, match="is closed"):
        journal.scenes()


# -- delete -----------------------------------------------------------------------------------

def test_delete_removes_the_scene_its_events_and_its_snapshots(path: Path) -> None:
    with Journal(path) as journal:
        journal.create_scene("gone", WORLD, [], None)
        journal.create_scene("kept", WORLD, [], None)
        for sid in ("gone", "kept"):
            journal.append_events(sid, [event(0.0), event(1.0)])
            journal.record_snapshot(sid, 0, {"t": 0.0, "normality": 1.0, "violations": []})
        journal.delete_scene("gone")
        assert [s.id for s in journal.scenes()] == ["kept"]
        assert "gone" not in journal
        # the same id again is a new scene: no events, no snapshots of the old one
        journal.create_scene("gone", {"name": "new", "entities": []}, [], None)
        assert list(journal.batches("gone")) == []
        assert journal.snapshots("gone") == []
        assert journal.append_events("gone", [event(5.0)]) == (1, 1)
    db = sqlite3.connect(path)
    counts = db.execute("SELECT (SELECT count(*) FROM batches), "
                        "(SELECT count(*) FROM snapshots)").fetchone()
    db.close()
    assert counts == (2, 1)  # kept's batches and snapshot; the new gone's one batch


# -- snapshots --------------------------------------------------------------------------------

def test_record_snapshot_is_idempotent_per_scene_and_seq(path: Path) -> None:
    line = {"t": 1.0, "normality": 0.5, "violations": ["naive_physics:supported(cup_1)"]}
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, [], None)
        journal.create_scene("u", WORLD, [], None)
        assert journal.record_snapshot("s", 0, {"t": 0.0, "normality": 1.0, "violations": []})
        assert journal.record_snapshot("s", 1, line)
        assert not journal.record_snapshot("s", 1, line)  # a replay records it again
        assert not journal.record_snapshot("s", 1, {**line, "normality": 0.1})  # first kept
        assert journal.record_snapshot("u", 1, line)  # another scene's seq 1
        assert journal.snapshots("s") == [
            (0, {"t": 0.0, "normality": 1.0, "violations": []}), (1, line)]
    with Journal(path) as journal:
        assert journal.snapshots("s", since_seq=1) == [(1, line)]
        assert journal.snapshots("u") == [(1, line)]


def test_snapshots_since_a_seq_and_a_time(path: Path) -> None:
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, [], None)
        for seq in range(6):
            journal.record_snapshot("s", seq, {"t": seq * 0.5, "normality": None,
                                               "violations": []})
        assert [s for s, _ in journal.snapshots("s")] == [0, 1, 2, 3, 4, 5]
        assert [s for s, _ in journal.snapshots("s", since_seq=4)] == [4, 5]
        assert [s for s, _ in journal.snapshots("s", since_t=1.0)] == [2, 3, 4, 5]
        assert [s for s, _ in journal.snapshots("s", since_seq=3, since_t=1.0)] == [3, 4, 5]
        assert journal.snapshots("s", since_seq=6) == []
        assert journal.snapshots("s")[1][1]["normality"] is None
        with pytest.raises(InputError, match="since_t: expected a finite number"):
            journal.snapshots("s", since_t=float("nan"))
        with pytest.raises(InputError, match="seq: expected an integer >= 0"):
            journal.record_snapshot("s", -1, {"t": 0.0})
        with pytest.raises(InputError, match="line.t: expected a finite number"):
            journal.record_snapshot("s", 9, {"normality": 1.0})
        with pytest.raises(InputError, match="line: expected finite numbers"):
            journal.record_snapshot("s", 9, {"t": 1.0, "normality": float("nan")})


# -- opening what is not a journal ------------------------------------------------------------

def test_a_file_that_is_not_sqlite_is_refused_and_left_alone(path: Path) -> None:
    path.write_bytes(b"not a database at all\n" * 100)
    before = path.read_bytes()
    with pytest.raises(InputError, match="cannot open as a kb-expect service journal") as info:
        Journal(path, field="--state")
    assert info.value.field == "--state" and str(path) in str(info.value)
    assert path.read_bytes() == before


def test_a_monitor_history_is_not_a_journal(path: Path) -> None:
    HistoryStore(path).close()
    with pytest.raises(InputError, match="another application .* not a kb-expect service"):
        Journal(path)


def test_another_applications_database_is_refused(path: Path) -> None:
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE notes (x)")
    db.commit()
    db.close()
    with pytest.raises(InputError, match="tables notes"):
        Journal(path)


def test_an_unknown_schema_version_is_refused(path: Path) -> None:
    Journal(path).close()
    db = sqlite3.connect(path)
    db.execute(f"PRAGMA user_version={SCHEMA_VERSION + 1}")
    db.close()
    with pytest.raises(InputError, match=f"schema version {SCHEMA_VERSION + 1} is not"):
        Journal(path)


def test_a_damaged_journal_is_refused(path: Path) -> None:
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, [], None)
        for i in range(200):  # enough pages that a scribble in the middle hits a B-tree
            journal.append_events("s", [event(float(i), k) for k in range(20)])
    db = sqlite3.connect(path)
    db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    db.close()
    size = path.stat().st_size
    with path.open("r+b") as f:
        f.seek(size // 2)
        f.write(b"\xff" * 8192)
    with pytest.raises(InputError, match="cannot open as a kb-expect service journal|damaged"):
        Journal(path)


def test_paths_that_cannot_hold_a_journal(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="is a folder"):
        Journal(tmp_path)
    with pytest.raises(InputError, match="its folder does not exist"):
        Journal(tmp_path / "nosuch" / "journal.sqlite")
    with pytest.raises(InputError, match="NUL"):
        Journal(str(tmp_path / "a\0b"))
    assert list(tmp_path.iterdir()) == []  # nothing was created


def test_a_second_opener_is_told_the_journal_is_in_use(path: Path) -> None:
    with Journal(path) as journal:
        journal.create_scene("s", WORLD, [], None)
        with pytest.raises(InputError, match="open in another process"):
            Journal(path)
        journal.append_events("s", [event(0.0)])  # the first goes on
    with Journal(path) as journal:  # and once it is closed, the file opens
        assert journal.scenes()[0].events == 1


# -- reopening and killing --------------------------------------------------------------------

def test_reopen_after_close_gives_everything(path: Path) -> None:
    lines = {seq: {"t": float(seq), "normality": 1.0 - seq / 10, "violations": []}
             for seq in range(4)}
    with Journal(path) as journal:
        for sid in ("one", "two", "three"):
            journal.create_scene(sid, {**WORLD, "name": sid}, ["geometry"], 2.0)
            for i in range(3):
                journal.append_events(sid, [event(float(i), k) for k in range(i + 1)])
            for seq, line in lines.items():
                journal.record_snapshot(sid, seq, line)
        journal.delete_scene("two")
        before = (journal.scenes(), {s: list(journal.batches(s)) for s in ("one", "three")})
    with Journal(path) as journal:
        after = (journal.scenes(), {s: list(journal.batches(s)) for s in ("one", "three")})
        assert journal.snapshots("three") == sorted(lines.items())
    assert after == before
    assert [s.id for s in after[0]] == ["one", "three"]


WRITER = textwrap.dedent("""
    import sys, time
    from kb_expect.service.journal import Journal
    journal = Journal(sys.argv[1])
    journal.create_scene("s", {"name": "w", "entities": []}, ["geometry"], None)
    print("created", flush=True)
    n = int(sys.argv[2])
    for b in range(n):
        events = [{"t": float(b), "type": "pose", "entity": "e", "k": k, "pad": "x" * 200}
                  for k in range(int(sys.argv[3]))]
        number, total = journal.append_events("s", events)
        print("acked", number, total, flush=True)
    time.sleep(60)
""")


def start_writer(path: Path, batches: int, size: int) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", WRITER, str(path), str(batches), str(size)],
                            stdout=subprocess.PIPE, text=True)


def kill(proc: subprocess.Popen[str]) -> None:
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait(10) == -signal.SIGKILL
    assert proc.stdout is not None
    proc.stdout.close()


def test_sigkill_right_after_an_acknowledged_append_loses_nothing(path: Path) -> None:
    proc = start_writer(path, 1, 10)
    assert proc.stdout is not None
    assert proc.stdout.readline() == "created\n"
    assert proc.stdout.readline() == "acked 1 10\n"
    kill(proc)  # it sleeps now, the journal open: no close, no checkpoint
    assert Path(str(path) + "-wal").exists()
    with Journal(path) as journal:
        [scene] = journal.scenes()
        assert (scene.id, scene.batches, scene.events) == ("s", 1, 10)
        [(number, events)] = list(journal.batches("s"))
        assert number == 1 and [e["k"] for e in events] == list(range(10))


def test_sigkill_under_load_keeps_every_acknowledged_batch_and_no_half_one(path: Path) -> None:
    size = 25
    proc = start_writer(path, 100_000, size)
    assert proc.stdout is not None
    assert proc.stdout.readline() == "created\n"
    acked = 0
    for _ in range(40):  # the writer is mid-stream when it dies
        word, number, total = proc.stdout.readline().split()
        assert word == "acked" and int(total) == int(number) * size
        acked = int(number)
    kill(proc)
    with Journal(path) as journal:
        got = list(journal.batches("s"))
        [scene] = journal.scenes()
        # every acknowledged batch; maybe the ones in flight, each whole
        assert scene.batches >= acked and scene.events == scene.batches * size
        assert [b for b, _ in got] == list(range(1, scene.batches + 1))
        assert all(len(events) == size and [e["k"] for e in events] == list(range(size))
                   and {e["t"] for e in events} == {float(b - 1)} for b, events in got)
        assert journal.append_events("s", [{"t": 1e9}]) == (scene.batches + 1,
                                                            scene.events + 1)


def test_canonical_json_refuses_what_json_cannot_hold() -> None:
    assert canonical_json({"b": [1, 2.5], "a": None}, "x") == '{"a":null,"b":[1,2.5]}'
    loop: list[object] = []
    loop.append(loop)
    with pytest.raises(InputError, match="x: expected JSON without cycles"):
        canonical_json(loop, "x")
    with pytest.raises(InputError, match="x: expected a JSON value"):
        canonical_json({"a": object()}, "x")


def test_a_group_commit_fails_only_the_batch_of_a_deleted_scene(path: Path) -> None:
    """Batches of several threads are committed together; one for a scene deleted
    meanwhile is NotFoundError alone, the others are stored and counted."""
    with Journal(path) as journal:
        journal.create_scene("kept", WORLD, [], None)
        journal.create_scene("gone", WORLD, [], None)
        errors: list[BaseException] = []

        def post(sid: str) -> None:
            for i in range(30):
                try:
                    journal.append_events(sid, [event(float(i))])
                except NotFoundError as exc:
                    errors.append(exc)

        threads = [threading.Thread(target=post, args=(sid,))
                   for sid in ("kept", "kept", "gone", "kept")]
        for t in threads:
            t.start()
        journal.delete_scene("gone")
        for t in threads:
            t.join()
        [scene] = journal.scenes()
        assert (scene.id, scene.batches, scene.events) == ("kept", 90, 90)
        assert [b for b, _ in journal.batches("kept")] == list(range(1, 91))
        assert all("no scene 'gone'" in str(e) for e in errors)
