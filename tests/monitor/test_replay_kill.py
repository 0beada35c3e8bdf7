"""A replay killed with SIGKILL loses nothing it printed, and ``--resume`` finishes it.

Every printed line is stored (the first test). A run killed at any point and then resumed
prints, in all, exactly the bytes of one uninterrupted run, and leaves the database with
exactly its snapshots and alerts: after every line (``--period 0``) and with a period, on
streams of ten lines per ``t``, killed before anything was printed, in the first batch,
mid-batch, and where only the restored alert hysteresis gives the right next line. Last,
in process: the warm-up validation of a resume keeps a lasting critical alarm from being
raised twice.

The runs are real processes, started together by one module fixture (each resume after the
run it resumes), so the file costs a few seconds.
"""

from __future__ import annotations

import io
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from kb_expect import KnowledgeSource, LogicalExpectation
from kb_expect.expectations.expectation import Expectation
from kb_expect.io.events import Event, read_events
from kb_expect.io.world import load_world
from kb_expect.plugins.source import Reads
from kb_expect.runtime.history import HistoryStore, ResumePoint
from kb_expect.runtime.monitor import Monitor
from kb_expect.runtime.replay import indexed_validations
from kb_expect.scene.graph import SceneGraph

ROOT = Path(__file__).resolve().parents[2]
BREAKFAST = ROOT / "worlds" / "breakfast.yaml"

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")


def _replay(events: Path, db: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "kb_expect", "replay", str(BREAKFAST), str(events),
            "--db", str(db), "--format", "json", "--source", "geometry", *extra]


def test_sigkill_during_replay_keeps_every_printed_snapshot(tmp_path: Path) -> None:
    # a long stream: the table example, then a slow walk of the robot, 0.01 s apart
    lines = [json.dumps({"t": round(i * 0.01, 2),
                         "agents": {"robot": {"position": [2.0 + (i % 50) * 0.01, 1.0, 0.0]}}})
             for i in range(200_000)]
    events = tmp_path / "events.jsonl"
    events.write_text("\n".join(lines) + "\n")
    db = tmp_path / "history.sqlite"
    proc = subprocess.Popen(
        [sys.executable, "-m", "kb_expect", "replay", str(BREAKFAST), str(events),
         "--db", str(db), "--format", "json"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=tmp_path)
    assert proc.stdout is not None
    printed = []
    for line in proc.stdout:
        printed.append(json.loads(line))
        if len(printed) >= 300:
            break
    os.kill(proc.pid, signal.SIGKILL)
    rest, _ = proc.communicate()
    printed += [json.loads(x) for x in rest.splitlines() if x.strip()]
    assert proc.returncode == -signal.SIGKILL

    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    stored = [row[0] for row in con.execute("SELECT t FROM snapshots ORDER BY seq")]
    con.close()
    assert len(stored) >= len(printed) >= 300
    assert stored[:len(printed)] == [p["t"] for p in printed]


# -- kill, resume, compare with one uninterrupted run --------------------------------------------

ON_TABLE = {"jam_1": [0.9, 1.15, 0.805], "cereals_1": [1.25, 1.2, 0.9]}
ON_FLOOR = {"jam_1": [0.55, 1.3, 0.04], "cereals_1": [1.3, 1.5, 0.035]}
# (groups of ten lines, the items on the floor). With the geometry source alone (five rule
# categories, the items' three of 7 each) the root is 1 with nothing down, 33/35 = 0.94
# with the jam down and 31/35 = 0.89 with both, once they lie still (the validation that
# first sees an item moved is 1/35 lower: not_moving); the alert situation=0.9:0.95 rises
# when both are down and clears only when nothing is: through the long "jam" stretch after
# "both" it stays raised (the band between 0.9 and 0.95).
SEGMENTS = [(20, ()), (20, ("jam_1",)), (20, ("jam_1", "cereals_1")), (40, ("jam_1",)),
            (60, ())]
ALERT = ("--alert", "situation=0.9:0.95")
PERIOD = "0.15"  # with 0.1 s between the groups: the first line of every other group


def _stream(cycles: int) -> str:
    """Ten lines per ``t`` (0.1 s apart): the robot, the jam, the cereals, a line with only
    ``t`` in every third group (a validation mid-group with ``--period``), and sightings."""
    lines: list[dict[str, Any]] = []
    k = 0
    for _ in range(cycles):
        for groups, down in SEGMENTS:
            for _ in range(groups):
                t = round(k * 0.1, 1)
                for j in range(10):
                    if j == 0:
                        lines.append({"t": t, "agents": {"robot": {
                            "position": [2.0 + 0.01 * (k % 30), 1.0, 0.0]}}})
                    elif j in (2, 3):
                        item = "jam_1" if j == 2 else "cereals_1"
                        x, y, z = (ON_FLOOR if item in down else ON_TABLE)[item]
                        lines.append({"t": t, "pose": {item: {"position": [
                            x, y + 0.001 * (k % 3), z]}}, "seen": [item]})
                    elif j == 5 and k % 3 == 0:
                        lines.append({"t": t})
                    else:
                        lines.append({"t": t, "seen": ["plate_1", "bowl_1"]})
                k += 1
    return "".join(json.dumps(line) + "\n" for line in lines)


@dataclass
class Killed:
    """A run killed once ``after`` lines were read (and ``delay`` seconds more), resumed."""

    returncode: int
    printed: bytes
    resumed: subprocess.CompletedProcess[bytes]
    db: Path


def _kill_after(events: Path, db: Path, extra: tuple[str, ...], after: int,
                delay: float) -> tuple[int, bytes]:
    """Start a replay, read ``after`` lines, wait ``delay`` s, SIGKILL it; return its
    status and everything it printed (what was in the pipe included)."""
    proc = subprocess.Popen(_replay(events, db, *extra), stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL)
    assert proc.stdout is not None
    try:
        printed = b"".join(proc.stdout.readline() for _ in range(after))
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGKILL)
        printed += proc.stdout.read()  # the stream's buffer and the pipe: all it printed
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, printed


def _run(args: list[str]) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(args, capture_output=True, timeout=120)


def _history(db: Path) -> tuple[list[tuple[Any, ...]], list[dict[str, Any]]]:
    """The one run's snapshots (seq, t, normality, violations, line) and alerts."""
    with HistoryStore(db) as store:
        (run,) = store.runs()
        snaps = [(s["seq"], s["t"], s["normality"], tuple(s["violations"]), s["line"])
                 for s in store.snapshots(run["run_id"])]
        return snaps, store.alerts(run["run_id"])


# (name, period options, cycles, lines to read before the kill, then seconds to wait)
SCENARIOS = [
    ("p0-before-any-line", (), 1, 0, 0.3),
    ("p0-first-batch", (), 1, 1, 0.0),
    ("p0-mid-batch", (), 1, 137, 0.005),
    ("p0-in-the-hysteresis-band", (), 1, 620, 0.0),
    ("period-mid-batch", ("--period", PERIOD), 3, 70, 0.003),
    ("period-later", ("--period", PERIOD), 3, 150, 0.0),
]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    d = tmp_path_factory.mktemp("kill")
    streams = {1: d / "one.jsonl", 3: d / "three.jsonl"}
    for cycles, path in streams.items():
        path.write_text(_stream(cycles), encoding="utf-8")

    def fresh(period: tuple[str, ...], cycles: int) -> Callable[[], Any]:
        db = d / f"fresh{len(period)}.sqlite"
        return lambda: (_run(_replay(streams[cycles], db, *period, *ALERT)), db)

    def killed(name: str, period: tuple[str, ...], cycles: int, after: int,
               delay: float) -> Callable[[], Killed]:
        db = d / f"{name}.sqlite"
        extra = (*period, *ALERT)

        def job() -> Killed:
            status, printed = _kill_after(streams[cycles], db, extra, after, delay)
            resumed = _run(_replay(streams[cycles], db, *extra, "--resume"))
            return Killed(status, printed, resumed, db)
        return job

    jobs: dict[str, Callable[[], Any]] = {
        "fresh-p0": fresh((), 1), "fresh-period": fresh(("--period", PERIOD), 3)}
    for name, period, cycles, after, delay in SCENARIOS:
        jobs[name] = killed(name, period, cycles, after, delay)
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {name: pool.submit(job) for name, job in jobs.items()}
        results = {name: f.result() for name, f in futures.items()}
    # a run that had finished, resumed: nothing more
    results["again"] = _run(_replay(streams[1], results["p0-mid-batch"].db, *ALERT,
                                    "--resume"))
    return results


def _fresh_of(runs: dict[str, Any], name: str) -> tuple[bytes, Path]:
    res, db = runs["fresh-p0" if name.startswith("p0") else "fresh-period"]
    assert res.returncode == 0, res.stderr
    return res.stdout, db


@pytest.mark.parametrize("name", [s[0] for s in SCENARIOS])
def test_killed_then_resumed_prints_the_bytes_of_one_run(runs: dict[str, Any],
                                                         name: str) -> None:
    fresh, _ = _fresh_of(runs, name)
    k: Killed = runs[name]
    assert k.returncode == -signal.SIGKILL, "the run ended before it was killed"
    assert k.resumed.returncode == 0 and k.resumed.stderr == b"", k.resumed.stderr
    assert k.printed + k.resumed.stdout == fresh
    if name != "p0-before-any-line":
        assert k.printed and k.resumed.stdout  # it did stop in the middle


@pytest.mark.parametrize("name", [s[0] for s in SCENARIOS])
def test_killed_then_resumed_stores_the_snapshots_of_one_run(runs: dict[str, Any],
                                                             name: str) -> None:
    _, fresh_db = _fresh_of(runs, name)
    k: Killed = runs[name]
    snaps, alerts = _history(k.db)
    fresh_snaps, fresh_alerts = _history(fresh_db)
    assert [s[0] for s in snaps] == list(range(len(fresh_snaps)))
    assert snaps == fresh_snaps          # t, normality, violations and line, in order
    assert alerts == fresh_alerts
    con = sqlite3.connect(k.db)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    finally:
        con.close()


def test_the_streams_have_ties_and_the_runs_cross_batches(runs: dict[str, Any]) -> None:
    """What the comparisons above rest on: many lines share a t, the period validates
    mid-group too (ties in the history), and every run spans several commits of 64."""
    for fresh in ("fresh-p0", "fresh-period"):
        res, db = runs[fresh]
        snaps, alerts = _history(db)
        assert len(snaps) > 3 * 64, fresh
        assert len({s[1] for s in snaps}) < len(snaps), fresh   # equal times
        assert [(a["state"], a["node"]) for a in alerts][:2] == \
            [("raised", "situation"), ("cleared", "situation")], fresh
    period_snaps, _ = _history(runs["fresh-period"][1])
    lines = [s[4] for s in period_snaps]
    assert any(line % 10 == 5 for line in lines)        # the t-only lines mid-group
    assert any(b - a > 10 for a, b in zip(lines, lines[1:]))  # and the period's gaps


def test_the_hysteresis_case_resumes_between_the_raise_and_the_clear(
        runs: dict[str, Any]) -> None:
    """The kill of ``p0-in-the-hysteresis-band`` lands where the root is 0.94, in the band
    of the alert after it rose: only the restored raised state lets the resumed run print
    the ``cleared`` alert that one uninterrupted run prints."""
    k: Killed = runs["p0-in-the-hysteresis-band"]
    printed = [json.loads(line) for line in k.printed.splitlines()]
    resumed = [json.loads(line) for line in k.resumed.stdout.splitlines()]
    assert any(a["state"] == "raised" for line in printed for a in line.get("alerts", ()))
    assert resumed[0]["normality"] == pytest.approx(33 / 35)
    assert [a["state"] for line in resumed for a in line.get("alerts", ())][:1] == ["cleared"]


def test_resuming_a_finished_run_prints_nothing(runs: dict[str, Any]) -> None:
    again = runs["again"]
    assert again.returncode == 0, again.stderr
    assert again.stdout == b"" and again.stderr == b""
    snaps, _ = _history(runs["p0-mid-batch"].db)
    fresh_snaps, _ = _history(runs["fresh-p0"][1])
    assert snaps == fresh_snaps


# -- the warm-up validation, in process ---------------------------------------------------------


class DoorSource(KnowledgeSource):
    """A critical expectation: the door is closed (below 1, it alarms at once)."""

    name = "door"
    reads = Reads(context=frozenset({"door"}))

    def generate(self, scene: Any) -> Iterator[Expectation]:
        yield LogicalExpectation(
            "door:closed", "the front door is closed", critical=0.5,
            holds=lambda view, t: view.context.get("door", "closed") == "closed")


def _door_events(scene: SceneGraph) -> list[Event]:
    """Ten lines per t; the door opens at t = 2 and closes at t = 6."""
    text = "".join(
        json.dumps({"t": k / 10, "context": {"door": "open" if 20 <= k < 60 else "closed"}}
                   if j == 0 else {"t": k / 10, "seen": ["table_1"]}) + "\n"
        for k in range(80) for j in range(10))
    return list(read_events(io.StringIO(text), scene))


def _lines(period: float, resume: ResumePoint | None = None) -> list[tuple[int, str]]:
    scene = load_world(BREAKFAST)
    monitor = Monitor(scene, [DoorSource()])
    monitor.expectations()
    return [(line, json.dumps(snap.to_line())) for line, snap in indexed_validations(
        monitor, _door_events(scene), period, resume=resume)]


@pytest.mark.parametrize("period", [0.0, 0.25])
def test_a_resume_warms_the_monitor_up_so_a_lasting_alarm_is_not_raised_again(
        period: float) -> None:
    """Resumed where the door's critical alarm is on, the monitor validates once, unseen,
    before going on: the alarm is then already raised, as in one uninterrupted run, and the
    first resumed line does not raise it a second time."""
    fresh = _lines(period)
    raised = [i for i, (_, text) in enumerate(fresh) if '"raised"' in text]
    cleared = [i for i, (_, text) in enumerate(fresh) if '"cleared"' in text]
    assert len(raised) == len(cleared) == 1
    for k in (raised[0] + 1, raised[0] + 7, cleared[0] - 1, len(fresh) - 1):
        line, text = fresh[k]
        point = ResumePoint(seq=k, t=json.loads(text)["t"], line=line)
        assert fresh[:k + 1] + _lines(period, point) == fresh, k
