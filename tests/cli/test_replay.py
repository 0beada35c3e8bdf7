"""``kb-expect replay`` end to end, as a real process: determinism, the breakfast bump, the
files of ``--out``, ``--db`` with ``--resume``, the patrol burglary, and a quiet stderr.

The processes are started together by one module fixture (the ``--resume`` runs after the
run they resume), so the file costs a few seconds.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from kb_expect.runtime.history import HistoryStore
from kb_expect.testing import chattr_immutable

ROOT = Path(__file__).resolve().parents[2]
WORLDS = ROOT / "worlds"
BREAKFAST = WORLDS / "breakfast.yaml"
BUMP = WORLDS / "breakfast_bump.jsonl"
PATROL = WORLDS / "patrol.yaml"
BURGLAR = WORLDS / "patrol_burglar.jsonl"

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([sys.executable, "-m", "kb_expect", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def _lines(res: subprocess.CompletedProcess[str]) -> list[dict[str, Any]]:
    assert res.returncode == 0, res.stderr
    return [json.loads(line) for line in res.stdout.splitlines()]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    d = tmp_path_factory.mktemp("replay")
    out_dir = d / "out"
    db = d / "history.sqlite"
    partial_db = d / "partial.sqlite"
    head = d / "bump_head.jsonl"
    head.write_text("".join(BUMP.read_text(encoding="utf-8").splitlines(True)[:5]),
                    encoding="utf-8")

    def chain(*steps: tuple[str, ...]) -> Callable[[], list[subprocess.CompletedProcess[str]]]:
        return lambda: [_run(*s) for s in steps]

    bump = ("replay", str(BREAKFAST), str(BUMP), "--format", "json")
    geo = ("--source", "geometry")
    jobs = {
        "bump_1": chain(bump),
        "bump_2": chain(bump),
        "bump_out": chain(bump + geo + ("--out", str(out_dir))),
        "db_resume": chain(bump + geo + ("--db", str(db)),
                           bump + geo + ("--db", str(db), "--resume")),
        "partial_resume": chain(("replay", str(BREAKFAST), str(head), "--format", "json",
                                 *geo, "--db", str(partial_db)),
                                bump + geo + ("--db", str(partial_db), "--resume")),
        "patrol": chain(("replay", str(PATROL), str(BURGLAR), "--format", "json", *geo)),
        "bump_period": chain(bump + geo + ("--period", "2")),
    }
    with ThreadPoolExecutor(max_workers=4) as pool:
        futures = {name: pool.submit(job) for name, job in jobs.items()}
        results = {name: f.result() for name, f in futures.items()}
    return {"dir": d, "out": out_dir, "db": db, "partial_db": partial_db, **results}


# -- determinism -------------------------------------------------------------------------------


def test_replay_is_deterministic(runs: dict[str, Any]) -> None:
    (a,), (b,) = runs["bump_1"], runs["bump_2"]
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert a.stdout, "replay printed nothing"
    assert a.stdout == b.stdout


def test_replay_lines_have_the_spec_fields(runs: dict[str, Any]) -> None:
    (res,) = runs["bump_1"]
    lines = _lines(res)
    # the bump has 9 lines and replay validates after every line by default (--period 0)
    assert [line["t"] for line in lines] == [0.0, 1.0, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0]
    for line in lines:
        assert set(line) >= {"t", "normality", "violations"}
        n = line["normality"]
        assert n is None or 0.0 <= n <= 1.0
        assert all(isinstance(v, str) and ":" in v for v in line["violations"])


# -- the breakfast bump --------------------------------------------------------------------------

FLOOR_ITEMS = ("jam_1", "spread_1", "cereals_1")


def test_bump_lowers_the_normality(runs: dict[str, Any]) -> None:
    (res,) = runs["bump_1"]
    lines = _lines(res)
    assert lines[0]["normality"] == 1.0
    assert lines[0]["violations"] == []
    # every available source votes in the root's mean; geometry alone falls further
    assert lines[-1]["normality"] is not None and lines[-1]["normality"] < 0.9
    (geometry_only,) = runs["bump_out"]
    assert _lines(geometry_only)[-1]["normality"] < 0.8
    last = set(lines[-1]["violations"])
    assert "geometry:fixed_in_place(table_1)" in last
    for item in FLOOR_ITEMS:
        assert f"geometry:not_on_floor({item})" in last, item
    # the things that stayed on the table are not on the floor
    for item in ("plate_1", "bowl_1", "fork_1", "knife_1"):
        assert f"geometry:not_on_floor({item})" not in last


def test_bump_step_by_step_with_geometry(runs: dict[str, Any]) -> None:
    """With the geometry source alone the numbers follow from the rules. The tree is
    situation → geometry → one category a rule, each a mean:

    - fixed_in_place: table_1 only;
    - in_region: the 8 bodies, all still in the kitchen throughout;
    - not_on_floor, unmoved_unattended and not_moving: the 7 kitchen items.

    The robot (no person) bumps the table at 2.5 s, knocks jam and spread down at 3 s and
    the cereals at 3.5 s; nobody else is there, so each fall is also an unattended move, and
    each is seen where it fell, away from where it was last seen (not_moving). None is seen
    again, so each keeps its not_moving verdict to the end.
    """
    (res,) = runs["bump_out"]
    lines = _lines(res)
    by_t = {line["t"]: line for line in lines}

    def root(table: float, items_ok: int) -> float:
        # not_on_floor, unmoved_unattended and not_moving hold for the same items here
        return (table + 1.0 + 3 * items_ok / 7) / 5

    for t in (0.0, 1.0, 2.0):
        assert by_t[t]["normality"] == 1.0
    assert by_t[2.5]["normality"] == pytest.approx(root(0.0, 7))        # 0.8
    assert by_t[2.5]["violations"] == ["geometry:fixed_in_place(table_1)"]
    assert by_t[3.0]["normality"] == pytest.approx(root(0.0, 5))        # 22/35
    assert by_t[3.5]["normality"] == pytest.approx(root(0.0, 4))        # 19/35
    for t in (4.0, 5.0, 6.0):
        assert by_t[t]["normality"] == pytest.approx(19 / 35)
    expected_last = {"geometry:fixed_in_place(table_1)"} | {
        f"geometry:{rule}({item})"
        for rule in ("not_on_floor", "unmoved_unattended", "not_moving")
        for item in FLOOR_ITEMS}
    assert set(by_t[6.0]["violations"]) == expected_last
    # worst first: the table's violation lowers the root by 1/5, each item's by 1/35
    assert by_t[6.0]["violations"][0] == "geometry:fixed_in_place(table_1)"


def test_period_validates_less_often(runs: dict[str, Any]) -> None:
    """--period 2: a validation when 2 s of stream time have passed since the last one, at
    every line with only t, and once at the end if anything came after the last one."""
    (res,) = runs["bump_period"]
    ts = [line["t"] for line in _lines(res)]
    # 0 (first), 2.0 (2 s after 0), 4.0 (a t-only line), 6.0 (2 s after 4, and t-only)
    assert ts == [0.0, 2.0, 4.0, 6.0]


# -- --out -------------------------------------------------------------------------------------


def test_out_writes_csv_png_and_final_tree(runs: dict[str, Any]) -> None:
    (res,) = runs["bump_out"]
    lines = _lines(res)
    out: Path = runs["out"]
    with (out / "normality.csv").open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(lines)
    assert "t" in rows[0] and "normality" in rows[0]
    for row, line in zip(rows, lines):
        assert float(row["t"]) == line["t"]
        assert math.isclose(float(row["normality"]), line["normality"])
    png = (out / "normality.png").read_bytes()
    assert png[:8] == PNG_SIGNATURE and len(png) > 1000
    final = json.loads((out / "tree_final.json").read_text(encoding="utf-8"))
    assert set(final) >= {"world", "time", "normality", "tree", "violations"}
    assert final["world"] == "breakfast"
    assert final["time"] == lines[-1]["t"] == 6.0
    assert final["normality"] == pytest.approx(lines[-1]["normality"])
    assert final["tree"]["name"] == "situation" and final["tree"]["kind"] == "category"
    assert [v["id"] for v in final["violations"]] == lines[-1]["violations"]
    for v in final["violations"]:
        assert set(v) >= {"id", "source", "subjects", "statement", "normality", "evidence",
                          "path"}
        assert v["source"] == "geometry" and v["path"][0] == "situation"


# -- --db and --resume ----------------------------------------------------------------------------


def test_resume_of_the_same_events_appends_nothing(runs: dict[str, Any]) -> None:
    first, again = runs["db_resume"]
    lines = _lines(first)
    assert again.returncode == 0, again.stderr
    assert again.stdout == ""  # everything was recorded already
    with HistoryStore(runs["db"]) as store:
        all_runs = store.runs()
        assert len(all_runs) == 1
        assert all_runs[0]["world"] == "breakfast"
        snaps = store.snapshots(all_runs[0]["run_id"])
    assert len(snaps) == len(lines) == 9
    assert [s["t"] for s in snaps] == [line["t"] for line in lines]
    assert [s["violations"] for s in snaps] == [line["violations"] for line in lines]


def test_resume_after_a_partial_stream_continues_it(runs: dict[str, Any]) -> None:
    head, rest = runs["partial_resume"]
    (full,) = runs["bump_out"]
    head_lines, rest_lines, full_lines = _lines(head), _lines(rest), _lines(full)
    assert [line["t"] for line in head_lines] == [0.0, 1.0, 2.0, 2.5, 3.0]
    assert [line["t"] for line in rest_lines] == [3.5, 4.0, 5.0, 6.0]
    assert head_lines + rest_lines == full_lines
    with HistoryStore(runs["partial_db"]) as store:
        (run,) = store.runs()
        snaps = store.snapshots(run["run_id"])
    assert [s["seq"] for s in snaps] == list(range(9))
    assert [s["normality"] for s in snaps] == [line["normality"] for line in full_lines]


# -- the patrol ------------------------------------------------------------------------------


def test_patrol_burglary(runs: dict[str, Any]) -> None:
    (res,) = runs["patrol"]
    lines = _lines(res)
    assert lines[0]["normality"] == 1.0
    by_t = {line["t"]: line for line in lines}
    # before the door opens at 25 s all is well
    for t in (0.0, 10.0, 20.0):
        assert by_t[t]["violations"] == []
    assert "geometry:door_state(front_door)" in by_t[25.0]["violations"]
    assert "geometry:person_allowed(intruder)" not in by_t[25.0]["violations"]
    # the intruder comes in at 26 s, into the hallway
    assert "geometry:person_allowed(intruder)" in by_t[26.0]["violations"]
    last = lines[-1]
    assert last["t"] == 40.0
    assert {"geometry:door_state(front_door)", "geometry:person_allowed(intruder)"} <= \
        set(last["violations"])
    assert "geometry:person_allowed(resident)" not in last["violations"]
    assert last["normality"] < 1.0


# -- the progress bar stays off pipes --------------------------------------------------------------


def test_stderr_is_empty_on_success(runs: dict[str, Any]) -> None:
    for name in ("bump_1", "bump_2", "bump_out", "db_resume", "partial_resume", "patrol",
                 "bump_period"):
        for res in runs[name]:
            assert res.returncode == 0, (name, res.stderr)
            assert res.stderr == "", (name, res.stderr)


def test_alert_option_raises_once_with_hysteresis(tmp_path: Path) -> None:
    root = Path(__file__).resolve().parents[2]
    run = subprocess.run(
        [sys.executable, "-m", "kb_expect", "replay", str(root / "worlds" / "breakfast.yaml"),
         str(root / "worlds" / "breakfast_bump.jsonl"), "--format", "json", "--source",
         "geometry", "--alert", "situation=0.85:0.9"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    lines = [json.loads(x) for x in run.stdout.splitlines()]
    alerts = [(line["t"], a["state"], a["node"]) for line in lines for a in line.get("alerts", [])]
    # the root first drops below 0.85 at the bump (t = 2.5, 0.8) and never recovers above 0.9
    assert alerts == [(2.5, "raised", "situation")]

    bad = subprocess.run(
        [sys.executable, "-m", "kb_expect", "replay", str(root / "worlds" / "breakfast.yaml"),
         str(root / "worlds" / "breakfast_bump.jsonl"), "--alert", "situation=lots"],
        capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.startswith("error: ") and "--alert" in bad.stderr


@pytest.mark.parametrize("text", ["situation=lots", "situation=0.8:0.5", "=0.5", "s=nan",
                                  "s=0.2:1.5"])
def test_a_bad_alert_rule_names_the_option(text: str) -> None:
    from kb_expect.cli.replay import parse_alert
    from kb_expect.errors import InputError

    with pytest.raises(InputError) as caught:
        parse_alert(text)
    assert caught.value.field == "--alert" and repr(text) in str(caught.value)


# -- --resume: a database without this world's run, another --period ------------------------------


@pytest.fixture(scope="module")
def resumes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    d = tmp_path_factory.mktemp("resumes")
    other, db = d / "other.sqlite", d / "period.sqlite"
    geo = ("--source", "geometry", "--format", "json")
    steps = {
        "other_world": [("replay", str(PATROL), str(BURGLAR), *geo, "--db", str(other)),
                        ("replay", str(BREAKFAST), str(BUMP), *geo, "--db", str(other),
                         "--resume"),
                        ("replay", str(BREAKFAST), str(BUMP), *geo)],
        "period": [("replay", str(BREAKFAST), str(BUMP), *geo, "--db", str(db)),
                   ("replay", str(BREAKFAST), str(BUMP), *geo, "--db", str(db), "--resume",
                    "--period", "2")],
    }
    def chain(step: list[tuple[str, ...]]) -> list[subprocess.CompletedProcess[str]]:
        return [_run(*args) for args in step]
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(chain, step) for name, step in steps.items()}
        return {"other": other, "db": db, **{n: f.result() for n, f in futures.items()}}


def test_resume_without_a_run_of_this_world_starts_a_new_run(resumes: dict[str, Any]) -> None:
    patrol, resumed, fresh = resumes["other_world"]
    assert patrol.returncode == resumed.returncode == fresh.returncode == 0, resumed.stderr
    assert resumed.stdout == fresh.stdout != ""
    with HistoryStore(resumes["other"]) as store:
        assert [r["world"] for r in store.runs()] == ["patrol", "breakfast"]
        run = store.runs()[1]["run_id"]
        assert [s["line"] for s in store.snapshots(run)] == list(range(9))
        assert store.meta(run)["period"] == 0.0


def test_resume_with_another_period_is_refused(resumes: dict[str, Any]) -> None:
    first, other = resumes["period"]
    assert first.returncode == 0
    assert other.returncode == 2 and other.stdout == ""
    assert other.stderr == ("error: --period: the run being resumed (run 1) validated with "
                            "--period 0; resume it with the same period, got 2\n")
    with HistoryStore(resumes["db"]) as store:
        assert store.runs()[0]["snapshots"] == 9


# -- hostile and careless paths: one error line, nothing created or changed -----------------------


def _tree(folder: Path) -> dict[str, tuple[int, int]]:
    """Every path under ``folder``, with its size and modification time."""
    return {str(p.relative_to(folder)): (p.lstat().st_size, p.lstat().st_mtime_ns)
            for p in sorted(folder.rglob("*"))}


# Root reads and writes whatever the permission bits say, by its capabilities
# CAP_DAC_OVERRIDE (1) and CAP_DAC_READ_SEARCH (2). Dropped from the bounding set
# (prctl PR_CAPBSET_DROP, 24) before exec, they are gone from the new program, which then
# obeys the bits like anyone else. (Running as nobody is no way out here: the interpreter
# lives under root's home.)
_WITHOUT_DAC = ("import ctypes, os, sys\n"
                "libc = ctypes.CDLL(None, use_errno=True)\n"
                "for cap in (1, 2):\n"
                "    if libc.prctl(24, cap, 0, 0, 0) != 0:\n"
                "        sys.exit(99)\n"
                "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])\n")


def _unprivileged() -> list[str]:
    """How to start a Python for which the permission bits hold."""
    return [sys.executable] if os.geteuid() != 0 else [sys.executable, "-c", _WITHOUT_DAC]


def _can_drop_privileges(folder: Path) -> bool:
    """Whether :func:`_unprivileged` really cannot read a file of mode 000."""
    secret = folder / "secret"
    secret.write_text("x")
    secret.chmod(0)
    try:
        check = "import os, sys; sys.exit(0 if not os.access(sys.argv[1], os.R_OK) else 1)"
        return subprocess.run([*_unprivileged(), "-c", check, str(secret)],
                              timeout=60).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        secret.unlink()


@dataclass
class Case:
    """One bad invocation: its folder, what it prints, and its folder's listing before."""

    folder: Path
    expected: str
    before: dict[str, tuple[int, int]]
    result: subprocess.CompletedProcess[str] | None = None
    skipped: str | None = None
    after: dict[str, tuple[int, int]] = field(default_factory=dict)


def _bump(*options: str) -> tuple[str, ...]:
    return ("replay", str(BREAKFAST), str(BUMP), "--source", "geometry", *options)


def _prepare(name: str, d: Path, undo: list[Callable[[], object]]
             ) -> tuple[tuple[str, ...], str, list[str]] | str:
    """Set up the case ``name`` in ``d``: its arguments, the start of its error line and
    the Python to run it with; or why it cannot be set up here."""
    def history(path: Path) -> Path:
        HistoryStore(path).close()
        return path

    if name == "out-is-a-file":
        (d / "notes.txt").write_text("not a folder")
        return _bump("--out", str(d / "notes.txt")), \
            f"error: --out: '{d}/notes.txt': exists and is not a folder", [sys.executable]
    if name == "out-under-an-immutable-folder":
        (d / "ro").mkdir()
        if not chattr_immutable(True, d / "ro"):
            return "chattr +i is not available here"
        undo.append(lambda: chattr_immutable(False, d / "ro"))
        return _bump("--out", str(d / "ro" / "new")), \
            f"error: --out: '{d}/ro/new': cannot be created: permission denied", [sys.executable]
    if name == "out-under-a-read-only-folder":
        (d / "ro").mkdir(mode=0o555)
        return _bump("--out", str(d / "ro" / "new" / "deeper")), \
            f"error: --out: '{d}/ro/new/deeper': cannot be created: permission denied", \
            _unprivileged()
    if name == "out-name-too-long":
        return _bump("--out", str(d / "new" / "newer" / ("a" * 300))), \
            "error: --out: '", [sys.executable]
    if name == "out-new-but-db-bad":
        (d / "notes.txt").write_text("not a database\n" * 100)
        return _bump("--out", str(d / "made" / "here"), "--db", str(d / "notes.txt")), \
            (f"error: --db: '{d}/notes.txt': cannot open as a kb-expect history database "
             "(file is not a database)"), [sys.executable]
    if name == "db-immutable-file":
        db = history(d / "h.sqlite")
        if not chattr_immutable(True, db):
            return "chattr +i is not available here"
        undo.append(lambda: chattr_immutable(False, db))
        return _bump("--db", str(db)), f"error: --db: '{db}': the file is read-only", \
            [sys.executable]
    if name == "db-read-only-file":
        db = history(d / "h.sqlite")
        db.chmod(0o444)
        return _bump("--db", str(db)), f"error: --db: '{db}': the file is read-only", \
            _unprivileged()
    if name == "db-in-a-missing-folder":
        return _bump("--db", str(d / "no" / "h.sqlite")), \
            f"error: --db: '{d}/no/h.sqlite': its folder does not exist", [sys.executable]
    if name == "db-is-a-folder":
        (d / "h.sqlite").mkdir()
        return _bump("--db", str(d / "h.sqlite")), \
            f"error: --db: '{d}/h.sqlite': is a folder, not a file", [sys.executable]
    if name == "db-is-text":
        (d / "h.sqlite").write_text("breakfast at nine\n" * 100)
        return _bump("--db", str(d / "h.sqlite")), \
            (f"error: --db: '{d}/h.sqlite': cannot open as a kb-expect history database "
             "(file is not a database)"), [sys.executable]
    if name == "db-of-a-future-schema":
        db = history(d / "h.sqlite")
        con = sqlite3.connect(db)
        con.execute("PRAGMA journal_mode = DELETE")
        con.execute("PRAGMA user_version = 99")
        con.close()
        return _bump("--db", str(db)), \
            (f"error: --db: '{db}': history schema version 99 is newer than this "
             "kb-expect's (3); upgrade kb-expect"), [sys.executable]
    if name == "events-is-a-folder":
        return ("replay", str(BREAKFAST), str(d)), \
            f"error: {d}: is a folder, not a file", [sys.executable]
    if name == "events-missing":
        return ("replay", str(BREAKFAST), str(d / "no.jsonl")), \
            f"error: {d}/no.jsonl: no such file", [sys.executable]
    if name == "events-unreadable":
        (d / "e.jsonl").write_text('{"t": 0.0}\n')
        (d / "e.jsonl").chmod(0)
        return ("replay", str(BREAKFAST), str(d / "e.jsonl")), \
            f"error: {d}/e.jsonl: permission denied", _unprivileged()
    if name == "events-fail-to-read":
        if not Path("/proc/self/mem").is_file():
            return "no /proc/self/mem here"
        return ("replay", str(BREAKFAST), "/proc/self/mem"), \
            "error: /proc/self/mem: cannot be read: Input/output error", [sys.executable]
    for bad in ("nan", "-1", "inf"):
        if name == f"period-{bad}":
            shown = {"nan": "nan", "-1": "-1.0", "inf": "inf"}[bad]
            return _bump("--period", bad), \
                f"error: --period: must be a finite number >= 0, got {shown}", [sys.executable]
    raise AssertionError(name)


UNPRIVILEGED = {"out-under-a-read-only-folder", "db-read-only-file", "events-unreadable"}
CASES = ["out-is-a-file", "out-under-an-immutable-folder", "out-under-a-read-only-folder",
         "out-name-too-long", "out-new-but-db-bad", "db-immutable-file", "db-read-only-file",
         "db-in-a-missing-folder", "db-is-a-folder", "db-is-text", "db-of-a-future-schema",
         "events-is-a-folder", "events-missing", "events-unreadable", "events-fail-to-read",
         "period-nan", "period--1", "period-inf"]


@pytest.fixture(scope="module")
def bad_paths() -> Iterator[dict[str, Case]]:
    # a folder of our own, readable by nobody too (pytest's is root's alone)
    root = Path(tempfile.mkdtemp(prefix="kb-expect-paths-"))
    undo: list[Callable[[], object]] = []
    unprivileged = _can_drop_privileges(root)
    cases: dict[str, Case] = {}
    try:
        jobs = {}
        for name in CASES:
            d = root / name
            d.mkdir()
            if name in UNPRIVILEGED and not unprivileged:
                cases[name] = Case(d, "", {}, skipped="cannot start a process that obeys "
                                                      "the permission bits")
                continue
            prepared = _prepare(name, d, undo)
            if isinstance(prepared, str):
                cases[name] = Case(d, "", {}, skipped=prepared)
                continue
            args, expected, python = prepared
            cases[name] = Case(d, expected, _tree(d))
            jobs[name] = [*python, "-m", "kb_expect", *args]
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")

        def run(argv: list[str]) -> subprocess.CompletedProcess[str]:
            return subprocess.run(argv, capture_output=True, text=True, timeout=120, env=env,
                                  cwd=root)
        with ThreadPoolExecutor(max_workers=4) as pool:
            futures = {name: pool.submit(run, argv) for name, argv in jobs.items()}
            for name, future in futures.items():
                cases[name].result = future.result()
                cases[name].after = _tree(cases[name].folder)
        yield cases
    finally:
        for step in undo:
            step()
        for p in root.rglob("*"):
            with contextlib.suppress(OSError):
                p.chmod(0o755) if p.is_dir() else p.chmod(0o644)
        shutil.rmtree(root, ignore_errors=True)


@pytest.mark.parametrize("name", CASES)
def test_a_bad_path_or_period_is_one_error_line_and_changes_nothing(
        bad_paths: dict[str, Case], name: str) -> None:
    case = bad_paths[name]
    if case.skipped:
        pytest.skip(case.skipped)
    res = case.result
    assert res is not None
    assert res.returncode == 2, res.stderr
    assert res.stdout == ""
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr, res.stderr
    assert res.stderr.startswith(case.expected), res.stderr
    assert case.after == case.before


def test_a_too_long_out_name_is_shortened_in_the_message(bad_paths: dict[str, Case]) -> None:
    res = bad_paths["out-name-too-long"].result
    assert res is not None
    assert res.stderr.endswith("characters)': cannot be created: the path is too long\n")
    assert len(res.stderr) < 300


@pytest.mark.parametrize("option", ["--out", "--db", "events"])
def test_a_nul_in_a_path_is_one_error_line(option: str, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """A NUL cannot reach a process through its arguments (``execve`` ends each at the
    first NUL), but it can through the Python API, which :func:`kb_expect.cli.main` is."""
    from kb_expect.cli.main import main

    bad = str(tmp_path / "a\0b")
    args = ["replay", str(BREAKFAST), bad if option == "events" else str(BUMP),
            "--source", "geometry"] + ([option, bad] if option != "events" else [])
    before = _tree(tmp_path)
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    field = "EVENTS" if option == "events" else option
    assert err.startswith(f"error: {field}: ") and "contains a NUL character" in err, err
    assert _tree(tmp_path) == before
