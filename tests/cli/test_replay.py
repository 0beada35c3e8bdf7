"""``kb-expect replay`` end to end, as a real process: determinism, the breakfast bump, the
files of ``--out``, ``--db`` with ``--resume``, the patrol burglary, and a quiet stderr.

The processes are started together by one module fixture (the ``--resume`` runs after the
run they resume), so the file costs a few seconds.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from kb_expect.history import HistoryStore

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
    - not_on_floor and unmoved_unattended: the 7 kitchen items.

    The robot (no person) bumps the table at 2.5 s, knocks jam and spread down at 3 s and
    the cereals at 3.5 s; nobody else is there, so each fall is also an unattended move.
    """
    (res,) = runs["bump_out"]
    lines = _lines(res)
    by_t = {line["t"]: line for line in lines}

    def root(table: float, on_floor_ok: int, unmoved_ok: int) -> float:
        return (table + 1.0 + on_floor_ok / 7 + unmoved_ok / 7) / 4

    for t in (0.0, 1.0, 2.0):
        assert by_t[t]["normality"] == 1.0
    assert by_t[2.5]["normality"] == pytest.approx(root(0.0, 7, 7))        # 0.75
    assert by_t[2.5]["violations"] == ["geometry:fixed_in_place(table_1)"]
    assert by_t[3.0]["normality"] == pytest.approx(root(0.0, 5, 5))        # 17/28
    assert by_t[3.5]["normality"] == pytest.approx(root(0.0, 4, 4))        # 15/28
    for t in (4.0, 5.0, 6.0):
        assert by_t[t]["normality"] == pytest.approx(15 / 28)
    expected_last = {"geometry:fixed_in_place(table_1)"} | {
        f"geometry:{rule}({item})" for rule in ("not_on_floor", "unmoved_unattended")
        for item in FLOOR_ITEMS}
    assert set(by_t[6.0]["violations"]) == expected_last
    # worst first: the table's violation lowers the root by 1/4, each item's by 1/28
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
         "geometry", "--alert", "situation=0.8:0.9"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    lines = [json.loads(x) for x in run.stdout.splitlines()]
    alerts = [(line["t"], a["state"], a["node"]) for line in lines for a in line.get("alerts", [])]
    # the root first drops below 0.8 at the bump (t = 2.5, 0.75) and never recovers above 0.9
    assert alerts == [(2.5, "raised", "situation")]

    bad = subprocess.run(
        [sys.executable, "-m", "kb_expect", "replay", str(root / "worlds" / "breakfast.yaml"),
         str(root / "worlds" / "breakfast_bump.jsonl"), "--alert", "situation=lots"],
        capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.startswith("error: ") and "--alert" in bad.stderr


@pytest.mark.parametrize("text", ["situation=lots", "situation=0.8:0.5", "=0.5", "s=nan",
                                  "s=0.2:1.5"])
def test_a_bad_alert_rule_names_the_option(text: str) -> None:
    from kb_expect.errors import InputError
    from kb_expect.replay import parse_alert

    with pytest.raises(InputError) as caught:
        parse_alert(text)
    assert caught.value.field == "--alert" and repr(text) in str(caught.value)
