"""``kb-expect batch check|replay`` with the process pool: the lines, the inputs (folder,
glob, manifest), the outputs, failing inputs, bad input, a lost worker, and a resume after
a kill. (Ray gives the same bytes: test_ray.py.)"""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from kb_expect.fleet.executor import Done, Failed
from kb_expect.fleet.process import ProcessExecutor
from kb_expect.fleet.run import run_batch

from .helpers import (
    box,
    cli,
    kill_after_lines,
    killer_module,
    replay_pair,
    small_fleet,
    write_world,
)

SOURCES = ("--source", "naive_physics")


def test_check_gives_one_line_per_world_in_input_order_with_final_and_lowest(
        tmp_path: Path) -> None:
    worlds = small_fleet(tmp_path / "fleet")
    status, out, err = cli("batch", "check", str(tmp_path / "fleet"), *SOURCES)
    assert (status, err) == (0, "")
    lines = [json.loads(x) for x in out.splitlines()]
    assert [x["id"] for x in lines] == [str(w) for w in worlds]
    for i, line in enumerate(lines):
        assert line["validations"] == 1 and line["lowest_t"] == 0.0
        assert line["final_normality"] == line["lowest_normality"]
        ids = [v["id"] for v in line["violations"]]
        if i % 3 == 1:  # the floating box
            assert line["final_normality"] < 1.0
            assert "naive_physics:supported(box_1)" in ids, ids
            assert all(v["source"] == "naive_physics" and v["duration"] is None
                       for v in line["violations"])
        else:
            assert line["final_normality"] == 1.0 and ids == []


def test_the_output_is_the_same_for_one_and_two_workers(tmp_path: Path) -> None:
    small_fleet(tmp_path / "fleet")
    one = cli("batch", "check", str(tmp_path / "fleet"), *SOURCES, "--jobs", "1")
    two = cli("batch", "check", str(tmp_path / "fleet"), *SOURCES, "--jobs", "2")
    assert one == two and one[0] == 0


def test_replay_sums_each_violation_s_intervals(tmp_path: Path) -> None:
    replay_pair(tmp_path / "runs")
    status, out, err = cli("batch", "replay", str(tmp_path / "runs" / "*.yaml"),
                           "--source", "geometry", "--out", str(tmp_path / "out"))
    assert (status, out, err) == (0, "", "")
    lines = [json.loads(x) for x in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    patrol = lines[1]
    assert patrol["events"].endswith("patrol.jsonl") and patrol["validations"] > 1
    # the same numbers as kb-expect replay's own lines of that world and log
    replayed = subprocess.run(
        [sys.executable, "-m", "kb_expect", "replay", patrol["world"], patrol["events"],
         "--source", "geometry"], capture_output=True, text=True, check=True)
    snaps = [json.loads(x) for x in replayed.stdout.splitlines()]
    assert patrol["final_normality"] == snaps[-1]["normality"]
    low = min(s["normality"] for s in snaps)
    assert patrol["lowest_normality"] == low
    assert patrol["lowest_t"] == next(s["t"] for s in snaps if s["normality"] == low)
    door = next(v for v in patrol["violations"] if v["id"] == "geometry:door_state(front_door)")
    listed = [s["t"] for s in snaps if door["id"] in s["violations"]]
    assert door["first"] == listed[0]
    # its intervals: from a snapshot listing it to the next one not listing it, or the end
    expected = 0.0
    for a, b in zip(snaps, snaps[1:] + [snaps[-1]]):
        if door["id"] in a["violations"]:
            expected += b["t"] - a["t"]
    assert door["duration"] == pytest.approx(expected) and door["duration"] > 0
    rows = list(csv.DictReader((tmp_path / "out" / "summary.csv").open()))
    assert [r["id"] for r in rows] == sorted(
        (x["id"] for x in lines), key=lambda i: next(x["lowest_normality"]
                                                      for x in lines if x["id"] == i))
    png = (tmp_path / "out" / "distribution.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


def test_a_manifest_names_worlds_and_logs_and_a_failing_input_gets_its_line(
        tmp_path: Path) -> None:
    pair = replay_pair(tmp_path / "runs")
    manifest = tmp_path / "runs.jsonl"
    manifest.write_text("# the night's runs\n" + "\n".join(json.dumps(x) for x in [
        {"id": "morning", "world": "runs/breakfast.yaml", "events": "runs/breakfast.jsonl"},
        {"id": "missing", "world": "runs/breakfast.yaml", "events": "runs/none.jsonl"},
        {"world": str(pair[1]), "events": str(tmp_path / "runs" / "patrol.jsonl")},
    ]) + "\n", encoding="utf-8")
    status, out, err = cli("batch", "replay", str(manifest), "--source", "geometry")
    assert status == 2
    lines = [json.loads(x) for x in out.splitlines()]
    assert [x["id"] for x in lines] == ["morning", "missing",
                                        f"{pair[1]} {tmp_path / 'runs' / 'patrol.jsonl'}"]
    assert lines[1] == {"id": "missing", "world": str(tmp_path / "runs" / "breakfast.yaml"),
                        "events": str(tmp_path / "runs" / "none.jsonl"),
                        "error": f"{tmp_path / 'runs' / 'none.jsonl'}: no such file"}
    assert "error" not in lines[0] and "error" not in lines[2]
    assert err == f"error: {lines[1]['error']}\n"


def test_a_world_that_cannot_be_loaded_is_its_error_line_and_the_rest_go_on(
        tmp_path: Path) -> None:
    good = write_world(tmp_path, "good", [box("box_1", 0.05)])
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "kb-expect/world@1", "entities": [{"id": 3}]}')
    status, out, err = cli("batch", "check", str(bad), str(good), str(tmp_path / "no.yaml"),
                           *SOURCES, "--jobs", "2")
    lines = [json.loads(x) for x in out.splitlines()]
    assert status == 2 and [x["id"] for x in lines] == [str(bad), str(good),
                                                        str(tmp_path / "no.yaml")]
    assert lines[0]["error"].startswith(f"{bad}: ") and "entities[0]" in lines[0]["error"]
    assert lines[1]["final_normality"] == 1.0
    assert lines[2]["error"] == f"{tmp_path / 'no.yaml'}: no such file"
    assert err.count("error: ") == 2


def test_under_a_progress_bar_the_errors_follow_the_erased_bar(tmp_path: Path) -> None:
    good = write_world(tmp_path, "good", [box("box_1", 0.05)])
    missing = tmp_path / "no.yaml"
    stdout, stderr = io.StringIO(), io.StringIO()
    status = run_batch("check", [str(missing), str(good)], sources=["naive_physics"],
                       stdout=stdout, stderr=stderr, progress=True)
    assert status == 2 and len(stdout.getvalue().splitlines()) == 2
    bar, after = stderr.getvalue().rsplit("\r", 1)
    assert "batch check [" in bar and "error" not in bar  # the error never split the bar
    assert after == f"error: {missing}: no such file\n"


@pytest.mark.parametrize(("args", "message"), [
    (["batch", "check"], "error: INPUT: is required"),
    (["batch", "check", "w.yaml", "--executor", "threads"], "error: --executor: invalid "
     "choice: 'threads' (choose from process, ray)"),
    (["batch", "check", "w.yaml", "--address", "auto"], "error: --address: is for "
     "--executor ray only (the process pool runs on this machine)"),
    (["batch", "check", "no/such/*.yaml"], "error: INPUTS: no/such/*.yaml: the pattern "
     "matches no file"),
    (["batch", "check", "w.yaml", "--jobs", "0"], "error: --jobs: must be at least 1, got 0"),
    (["batch", "replay", "w.yaml", "--period", "-1"], "error: --period: must be a finite "
     "number >= 0, got -1.0"),
])
def test_bad_input_exits_2_with_one_line(args: list[str], message: str) -> None:
    status, out, err = cli(*args)
    assert (status, out) == (2, "")
    assert err.splitlines()[-1] == message, err


def test_a_bad_manifest_field_names_the_manifest_line_and_field(tmp_path: Path) -> None:
    manifest = tmp_path / "m.jsonl"
    manifest.write_text('{"world": "a.yaml"}\n{"world": "b.yaml", "event": "b.jsonl"}\n')
    assert cli("batch", "check", str(manifest)) == (
        2, "", f"error: {manifest}:2: event: unknown field (a manifest line has id, world, "
               "events, topics)\n")
    manifest.write_text('{"id": "x", "world": "a.yaml"}\n{"id": "x", "world": "b.yaml"}\n')
    status, _, err = cli("batch", "check", str(manifest))
    assert status == 2 and "the input 'x' is given twice" in err


def test_a_lost_worker_is_retried_once_then_reported(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    tasks = killer_module(tmp_path, monkeypatch)
    items = [("a", str(tmp_path)), ("die_1", str(tmp_path)), ("b", str(tmp_path))]
    with ProcessExecutor(2) as pool:
        once = sorted(pool.run(tasks.kill_first, items), key=lambda o: o.index)
    assert once == [Done(0, "A"), Done(1, "DIE_1"), Done(2, "B")]
    assert (tmp_path / "die_1.seen").exists()  # it was killed once indeed
    with ProcessExecutor(2) as pool:
        twice = sorted(pool.run(tasks.kill_always, items), key=lambda o: o.index)
    assert twice[0] == Done(0, "A") and twice[2] == Done(2, "B")
    assert twice[1] == Failed(1, "its worker process was lost 2 times while working on it "
                                 "(signal SIGKILL)", lost=True)
    with ProcessExecutor(1) as pool:
        assert list(pool.run(tasks.boom, [1])) == [
            Failed(0, "MemoryError: cannot allocate 8 GiB")]


def test_resume_after_a_kill_gives_the_lines_of_an_uninterrupted_run(tmp_path: Path) -> None:
    small_fleet(tmp_path / "fleet", n=12)
    args = [sys.executable, "-m", "kb_expect", "batch", "check", str(tmp_path / "fleet"),
            *SOURCES, "--out"]
    subprocess.run([*args, str(tmp_path / "whole")], check=True, capture_output=True)
    whole = (tmp_path / "whole" / "results.jsonl").read_bytes()
    assert whole.count(b"\n") == 12
    cut = tmp_path / "cut"
    results = cut / "results.jsonl"
    kill_after_lines([*args, str(cut)], results, stdout=subprocess.DEVNULL,
                     stderr=subprocess.DEVNULL)
    kept = results.read_bytes()
    assert 2 <= kept.count(b"\n") < 12, "the kill came too late to test a resume"
    assert whole.startswith(kept)
    # a line cut in the middle of its write is dropped and redone
    results.write_bytes(kept + whole[len(kept):len(kept) + 20])
    done = subprocess.run([sys.executable, "-m", "kb_expect", "batch", "check",
                           str(tmp_path / "fleet"), *SOURCES, "--resume", str(cut)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert results.read_bytes() == whole
    assert (cut / "summary.csv").read_bytes() == (tmp_path / "whole" / "summary.csv").read_bytes()
