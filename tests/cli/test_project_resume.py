"""``kb-expect project WORLD... --resume OUT``: a run killed with SIGKILL, its output cut in
the middle of a line, then resumed, ends as the bytes of an uninterrupted run; an OUT of
other inputs is refused and left as it was; a complete OUT is left alone.

Every run is a real ``kb-expect project`` subprocess (real PyBullet, the process pool).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.fleet.helpers import kill_after_lines

pytest.importorskip("pybullet")

ARGS = ("--samples", "2", "--jobs", "1", "--format", "json")


def _box(id: str, x: float, z: float) -> dict[str, object]:
    return {"id": id, "type": "Box", "pose": {"position": [x, 0.0, z]},
            "shape": {"box": {"size": [0.1, 0.1, 0.1]}}, "mass": 0.2, "friction": 0.5}


@pytest.fixture(scope="module")
def worlds(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    """Six world files, the second of them broken (its line is an error line); towers of
    one to four boxes, each a little off the one below. The files are named ``w<i>.json``
    but their worlds ``tower_<i>``, so that a line's ``world`` is not its file's stem."""
    folder = tmp_path_factory.mktemp("resume")
    paths = []
    for i in range(6):
        path = folder / f"w{i}.json"
        boxes = [_box(f"box_{j}", 0.02 * j, 0.05 + 0.1 * j) for j in range(i % 4 + 1)]
        text = json.dumps({"format": "kb-expect/world@1", "name": f"tower_{i}",
                           "entities": boxes})
        path.write_text(text if i != 1 else text[:40], encoding="utf-8")
        paths.append(str(path))
    return paths


def _project(*args: str, stdout: int | None = subprocess.PIPE
             ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "kb_expect", "project", *args, *ARGS],
                          stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=300)


@pytest.fixture(scope="module")
def whole(worlds: list[str]) -> bytes:
    """The output of one uninterrupted run over ``worlds``."""
    done = _project(*worlds)
    assert done.returncode == 2, done.stderr  # the broken world
    assert done.stdout.count("\n") == 6
    return done.stdout.encode("utf-8")


def test_a_killed_run_resumed_ends_as_the_bytes_of_an_uninterrupted_run(
        worlds: list[str], whole: bytes, tmp_path: Path) -> None:
    out = tmp_path / "out.jsonl"
    with out.open("wb") as sink:
        kill_after_lines([sys.executable, "-m", "kb_expect", "project", *worlds, *ARGS], out,
                         stdout=sink, stderr=subprocess.DEVNULL)
    kept = out.read_bytes()
    assert 2 <= kept.count(b"\n") < 6, "the kill came too late to test a resume"
    assert whole.startswith(kept)
    # a line cut in the middle of its write is dropped and its world projected again
    out.write_bytes(kept + whole[len(kept):len(kept) + 30])
    done = _project(*worlds, "--resume", str(out))
    assert (done.returncode, done.stdout) == (2, "")  # the kept error line still counts
    assert out.read_bytes() == whole
    # the error line kept from the first run is not printed again
    assert f"{worlds[1]}:" not in done.stderr


def test_a_missing_out_is_started_and_a_complete_one_left_alone(
        worlds: list[str], whole: bytes, tmp_path: Path) -> None:
    out = tmp_path / "new.jsonl"
    started = _project(*worlds, "--resume", str(out))
    assert (started.returncode, started.stdout) == (2, "")
    assert out.read_bytes() == whole
    before = out.stat().st_mtime_ns
    again = _project(*worlds, "--resume", str(out))
    assert (again.returncode, again.stdout, again.stderr) == (2, "", "")  # as before
    assert out.read_bytes() == whole and out.stat().st_mtime_ns == before
    # without the broken world: every line a result, status 0
    good = [worlds[0], *worlds[2:]]
    out.write_bytes(whole.splitlines(keepends=True)[0])
    assert _project(*good, "--resume", str(out)).returncode == 0
    assert _project(*good).stdout.encode("utf-8") == out.read_bytes()


def test_an_out_of_other_inputs_is_refused_and_left_as_it_was(
        worlds: list[str], whole: bytes, tmp_path: Path) -> None:
    out = tmp_path / "out.jsonl"
    torn = whole[:whole.index(b"\n", whole.index(b"tower_3")) - 10]  # four lines, a torn one
    cases = [
        # the third world is not the third line's
        ([*worlds[:2], worlds[3], worlds[2], *worlds[4:]],
         f"error: {out}:3: is the line of 'tower_2', not of {worlds[3]}: not a run of "
         "these inputs"),
        # an error line belongs to its file as given, not to another file
        ([worlds[0], worlds[2], worlds[1], *worlds[3:]],
         f"error: {out}:2: is the line of '{worlds[1]}', not of {worlds[2]}: not a run of "
         "these inputs"),
        # fewer inputs than OUT's complete lines
        (worlds[:2], f"error: {out}:3: is a line past the last of the 2 inputs: not a run "
                     "of these inputs"),
    ]
    for inputs, message in cases:
        out.write_bytes(torn)
        done = _project(*inputs, "--resume", str(out))
        assert (done.returncode, done.stdout, done.stderr) == (2, "", message + "\n")
        assert out.read_bytes() == torn  # not even the torn line was cut
    out.write_bytes(b'{"id": "a", "final_normality": null}\n')  # kb-expect batch's
    done = _project(*worlds, "--resume", str(out))
    assert (done.returncode, done.stderr) == (
        2, f"error: {out}:1: is not a line of kb-expect project (a JSON object with the "
           "field 'world')\n")


def test_resume_goes_with_json_lines_only(worlds: list[str], tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "kb_expect", "project", *worlds,
                           "--format", "text", "--resume", str(tmp_path / "o.jsonl")],
                          capture_output=True, text=True, timeout=120)
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == ("error: --resume: continues a file of JSON lines: it cannot go "
                           "with --format text\n")
    assert not (tmp_path / "o.jsonl").exists()
