"""``kb-expect batch replay`` with ROS bags as the logs: the bundled patrol stream written
as a ROS 2 sqlite3 bag and as an MCAP bag (tests/bags/test_patrol.py's messages and topic
map), replayed from a manifest (each line with its map), from a glob of worlds with the
bag next to each (``--topics`` for all), and refused input by input: a bag without a map,
an events file given one, a map that is not a path, a missing ``bags`` extra.

Every bag's line must hold the numbers of the events file it was recorded from, and those
``kb-expect replay WORLD BAG --topics MAP`` prints."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from kb_expect.fleet.batch import Job, run_job
from kb_expect.fleet.inputs import BatchInput, gather
from kb_expect.io.bundled import bundled_file

from .helpers import bag_tests, cli

write_bag = bag_tests("writing").write_bag  # rosbags missing: an ImportError, not a skip
patrol = bag_tests("test_patrol")
TOPICS, patrol_records = patrol.TOPICS, patrol.patrol_records

SOURCES = ("--source", "geometry")
EVENTS = bundled_file("patrol_burglar.jsonl")
WORLD = bundled_file("patrol.yaml")
NUMBERS = ("final_normality", "lowest_normality", "lowest_t", "validations", "violations")


def numbers(line: dict[str, Any]) -> dict[str, Any]:
    """What a result line says about the run, without naming its input."""
    assert "error" not in line, line
    return {k: line[k] for k in NUMBERS}


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with the patrol world and events file, the topic map (``patrol_topics.yaml``)
    and the bags: ``bags/patrol_sqlite3`` and ``bags/patrol_mcap`` (ROS 2 folders)."""
    folder = tmp_path_factory.mktemp("site")
    shutil.copy(WORLD, folder / "patrol.yaml")
    shutil.copy(EVENTS, folder / "patrol_burglar.jsonl")
    (folder / "patrol_topics.yaml").write_text(yaml.safe_dump(TOPICS), encoding="utf-8")
    records = patrol_records()
    (folder / "bags").mkdir()
    for storage in ("sqlite3", "mcap"):
        write_bag(folder / "bags" / f"patrol_{storage}", records, storage)
    return folder


@pytest.fixture(scope="module")
def from_file(site: Path) -> dict[str, Any]:
    """The line of the patrol world replayed from its events file."""
    manifest = write_manifest(site / "file.jsonl", [
        {"world": "patrol.yaml", "events": "patrol_burglar.jsonl"}])
    status, out, err = cli("batch", "replay", str(manifest), *SOURCES)
    assert (status, err) == (0, ""), err
    line = json.loads(out)
    assert line["events"] == str(site / "patrol_burglar.jsonl")
    return numbers(line)


def write_manifest(path: Path, entries: list[dict[str, Any]]) -> Path:
    path.write_text("".join(json.dumps(e) + "\n" for e in entries), encoding="utf-8")
    return path


def batch(*args: str) -> subprocess.CompletedProcess[str]:
    """``kb-expect batch replay ARGS`` as a command, in a process of its own."""
    return subprocess.run([sys.executable, "-m", "kb_expect", "batch", "replay", *args,
                           *SOURCES], capture_output=True, text=True, timeout=600)


def test_bags_in_a_manifest_give_the_line_of_their_events_file(site: Path) -> None:
    manifest = write_manifest(site / "runs.jsonl", [
        {"id": "sqlite", "world": "patrol.yaml", "events": "bags/patrol_sqlite3",
         "topics": "patrol_topics.yaml"},
        {"id": "mcap", "world": "patrol.yaml", "events": "bags/patrol_mcap",
         "topics": "patrol_topics.yaml"},
        {"id": "file", "world": "patrol.yaml", "events": "patrol_burglar.jsonl"},
    ])
    done = batch(str(manifest), "--jobs", "2")
    assert (done.returncode, done.stderr) == (0, "")
    lines = [json.loads(x) for x in done.stdout.splitlines()]
    assert [x["id"] for x in lines] == ["sqlite", "mcap", "file"]
    assert lines[0]["events"] == str(site / "bags" / "patrol_sqlite3")
    file_numbers = numbers(lines[2])
    assert numbers(lines[0]) == file_numbers
    assert numbers(lines[1]) == file_numbers
    # the run is not a trivial one: the intruder and the open door are seen, for a while
    assert file_numbers["validations"] == 9 and file_numbers["final_normality"] < 1.0
    durations = {v["id"]: v["duration"] for v in file_numbers["violations"]}
    assert durations["geometry:door_state(front_door)"] > 0.0, durations

    # and kb-expect replay of the bag itself prints the same final and lowest normality
    for storage in ("sqlite3", "mcap"):
        replayed = subprocess.run(
            [sys.executable, "-m", "kb_expect", "replay", str(site / "patrol.yaml"),
             str(site / "bags" / f"patrol_{storage}"), "--topics",
             str(site / "patrol_topics.yaml"), *SOURCES, "--format", "json"],
            capture_output=True, text=True, timeout=600)
        assert replayed.returncode == 0, replayed.stderr
        snaps = [json.loads(x) for x in replayed.stdout.splitlines()]
        assert len(snaps) == file_numbers["validations"]
        low = min(s["normality"] for s in snaps)
        assert file_numbers["final_normality"] == snaps[-1]["normality"]
        assert file_numbers["lowest_normality"] == low
        assert file_numbers["lowest_t"] == next(s["t"] for s in snaps if s["normality"] == low)
        seen = {v for s in snaps for v in s["violations"]}
        assert seen == {v["id"] for v in file_numbers["violations"]}


def test_topics_on_the_command_line_for_a_glob_of_worlds_with_bags_next_to_them(
        site: Path, tmp_path: Path, from_file: dict[str, Any]) -> None:
    runs = tmp_path / "runs"
    runs.mkdir()
    for name in ("a", "b"):
        shutil.copy(WORLD, runs / f"{name}.yaml")
    shutil.copytree(site / "bags" / "patrol_sqlite3", runs / "a")  # a ROS 2 bag folder
    lone = sorted((site / "bags" / "patrol_mcap").glob("*.mcap"))
    assert len(lone) == 1
    shutil.copy(lone[0], runs / "b.mcap")  # a lone MCAP file
    done = batch(str(runs / "*.yaml"), "--topics", str(site / "patrol_topics.yaml"),
                 "--out", str(tmp_path / "out"))
    assert (done.returncode, done.stdout, done.stderr) == (0, "", "")
    lines = [json.loads(x) for x in
             (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    assert [(x["id"], x["events"]) for x in lines] == [
        (str(runs / "a.yaml"), str(runs / "a")), (str(runs / "b.yaml"), str(runs / "b.mcap"))]
    assert [numbers(x) for x in lines] == [from_file, from_file]


def test_a_glob_of_any_depth_takes_the_worlds_not_the_bags_metadata(site: Path) -> None:
    # site holds patrol.yaml, patrol_topics.yaml and bags/patrol_*/metadata.yaml
    found = [i.world for i in gather([str(site / "**" / "*.yaml")])]
    assert found == [str(site / "patrol.yaml"), str(site / "patrol_topics.yaml")]
    assert (site / "bags" / "patrol_mcap" / "metadata.yaml").is_file()
    named = site / "more" / "metadata.yaml"  # a world of that name is kept
    named.parent.mkdir(exist_ok=True)
    named.write_text(WORLD.read_text(encoding="utf-8"), encoding="utf-8")
    try:
        assert [i.world for i in gather([str(site / "more" / "*.yaml")])] == [str(named)]
    finally:
        shutil.rmtree(named.parent)


def test_a_bag_without_a_map_and_an_events_file_with_one_are_their_own_error_lines(
        site: Path, tmp_path: Path, from_file: dict[str, Any]) -> None:
    bag = site / "bags" / "patrol_sqlite3"
    manifest = write_manifest(tmp_path / "runs.jsonl", [
        {"id": "no map", "world": str(site / "patrol.yaml"), "events": str(bag)},
        {"id": "good", "world": str(site / "patrol.yaml"), "events": str(bag),
         "topics": str(site / "patrol_topics.yaml")},
        {"id": "file with map", "world": str(site / "patrol.yaml"),
         "events": str(site / "patrol_burglar.jsonl"),
         "topics": str(site / "patrol_topics.yaml")},
        {"id": "missing map", "world": str(site / "patrol.yaml"), "events": str(bag),
         "topics": "nowhere.yaml"},
    ])
    done = batch(str(manifest))
    assert done.returncode == 2, done.stderr
    lines = {x["id"]: x for x in map(json.loads, done.stdout.splitlines())}
    assert list(lines) == ["no map", "good", "file with map", "missing map"]
    assert numbers(lines["good"]) == from_file
    assert lines["no map"]["error"] == (
        f"{bag}: is a bag and has no topic map (which topic carries what): give its "
        "manifest line a 'topics', or batch replay --topics MAP.yaml for every bag")
    events = site / "patrol_burglar.jsonl"
    assert lines["file with map"]["error"] == (
        f"{events}: --topics: a topic map is for a bag; '{events}' is an events file")
    assert lines["missing map"]["error"].startswith(f"{tmp_path / 'nowhere.yaml'}: ")
    assert set(lines["no map"]) == {"id", "world", "events", "error"}
    # each failure is also on standard error, the good line is not
    assert done.stderr.count("error: ") == 3 and "good" not in done.stderr


def test_topics_on_the_command_line_are_not_given_to_events_files(
        site: Path, tmp_path: Path, from_file: dict[str, Any]) -> None:
    manifest = write_manifest(tmp_path / "runs.jsonl", [
        {"id": "file", "world": str(site / "patrol.yaml"),
         "events": str(site / "patrol_burglar.jsonl")}])
    status, out, err = cli("batch", "replay", str(manifest), "--topics",
                           str(site / "patrol_topics.yaml"), *SOURCES)
    assert (status, err) == (0, "")
    assert numbers(json.loads(out)) == from_file


def test_a_manifest_s_topics_must_be_a_path(tmp_path: Path) -> None:
    manifest = write_manifest(tmp_path / "runs.jsonl", [
        {"world": "patrol", "events": "run.mcap", "topics": "map.yaml"},
        {"world": "patrol", "events": "run.mcap", "topics": ["/tf", "/seen"]}])
    status, out, err = cli("batch", "replay", str(manifest), *SOURCES)
    assert (status, out) == (2, "")
    assert err == (f"error: {manifest}:2: topics: must be the path of a topic map file "
                   "(a string), got ['/tf', '/seen']\n")
    # a relative map is taken from the manifest's folder, as the other paths are
    write_manifest(manifest, [{"world": "patrol", "events": "run.mcap", "topics": "m.yaml"}])
    assert [i.topics for i in gather([str(manifest)], replay=True)] == [
        str(tmp_path / "m.yaml")]


def test_a_missing_bags_extra_is_the_input_s_error_line(
        site: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # rosbags cannot be imported here from now on: as if the bags extra were not installed
    for name in [m for m in sys.modules if m == "rosbags" or m.startswith("rosbags.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "rosbags", None)
    bag = site / "bags" / "patrol_mcap"
    item = BatchInput("x", str(site / "patrol.yaml"), str(bag),
                      str(site / "patrol_topics.yaml"))
    line = run_job(Job("replay", item, ("geometry",)))
    assert set(line) == {"id", "world", "events", "error"}
    assert line["error"].startswith(
        f"{bag}: is a ROS bag, and reading it needs the bags extra: rosbags.highlevel is "
        "not installed (")
    assert line["error"].endswith("pip install 'kb-expect[bags]'")
