"""``kb-expect project`` end to end: SPEC §4 lines in input order, the same numbers for any
``--jobs``, a broken world reported while the others go on, bad options, the progress bar."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from kb_expect.cli import main
from kb_expect.testing import modules_loaded

pytest.importorskip("pybullet")
pytest.importorskip("trimesh")

from kb_expect.sources.projection import ProjectionConfig  # noqa: E402
from kb_expect.sources.projection.command import run_projection  # noqa: E402

CUBE = {"box": {"size": [0.1, 0.1, 0.1]}}
CUP = {"cylinder": {"radius": 0.04, "height": 0.10}}
SPEC_FIELDS = ["world", "horizon", "samples", "seed", "objects", "p_any_moved", "normality"]


def _world(folder: Path, name: str, entities: list[dict[str, Any]]) -> Path:
    path = folder / f"{name}.json"
    path.write_text(json.dumps({"format": "kb-expect/world@1", "name": name,
                                "entities": entities}), encoding="utf-8")
    return path


def _box(id: str, position: list[float], shape: dict[str, Any] = CUBE) -> dict[str, Any]:
    return {"id": id, "type": "Box", "pose": {"position": position}, "shape": shape,
            "mass": 0.2, "friction": 0.5}


@pytest.fixture(scope="module")
def worlds(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    d = tmp_path_factory.mktemp("project")
    return [
        _world(d, "floating", [_box("cup_1", [0.0, 0.0, 0.6], CUP)]),
        _world(d, "resting", [_box("cup_1", [0.0, 0.0, 0.05], CUP)]),
        _world(d, "tower", [_box(f"box_{i}", [0.033 * i, 0.0, 0.05 + 0.1 * i])
                            for i in range(3)]),
        _world(d, "leaning", [_box("box_0", [0.0, 0.0, 0.05]),
                              _box("box_1", [0.06, 0.0, 0.15])]),
    ]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([sys.executable, "-m", "kb_expect", "project", *args], env=env,
                          capture_output=True, text=True, timeout=180)


def test_the_same_seed_gives_identical_lines_for_jobs_1_and_2(worlds: list[Path]) -> None:
    args = [*map(str, worlds), "--samples", "6", "--horizon", "1.0", "--seed", "5",
            "--format", "json"]
    one, two = _run(*args, "--jobs", "1"), _run(*args, "--jobs", "2")
    assert one.returncode == 0 and two.returncode == 0, one.stderr + two.stderr
    assert one.stdout == two.stdout and one.stdout
    assert one.stderr == "" and two.stderr == ""  # no banner, no warnings, no bar (piped)
    lines = [json.loads(line) for line in one.stdout.splitlines()]
    assert [line["world"] for line in lines] == ["floating", "resting", "tower", "leaning"]
    for line in lines:
        assert list(line)[:len(SPEC_FIELDS)] == SPEC_FIELDS
        assert (line["horizon"], line["samples"], line["seed"]) == (1.0, 6, 5)
        assert line["normality"] == pytest.approx(1.0 - line["p_any_moved"])
    floating, resting, tower, leaning = lines
    assert floating["objects"]["cup_1"]["p_moved"] == 1.0
    assert floating["objects"]["cup_1"]["mean_displacement"] > 0.5
    assert resting["objects"] == {"cup_1": {"p_moved": 0.0,
                                            "mean_displacement": pytest.approx(0, abs=0.005)}}
    assert 0.0 < tower["p_any_moved"] < 1.0  # at the critical offset, the noise decides
    assert leaning["objects"]["box_1"]["p_moved"] == 1.0  # its centre is 1 cm past the edge
    assert leaning["objects"]["box_0"]["p_moved"] == 0.0
    # another seed draws other noise: the borderline tower comes out differently
    other = _run(*map(str, worlds[2:3]), "--samples", "6", "--horizon", "1.0", "--seed", "6",
                 "--format", "json")
    assert json.loads(other.stdout)["objects"] != tower["objects"]


def test_a_broken_world_is_reported_and_the_others_go_on(tmp_path: Path,
                                                         worlds: list[Path]) -> None:
    (tmp_path / "garbage.obj").write_text("this is not a mesh\n\x00\x01\x02", encoding="latin-1")
    broken = _world(tmp_path, "broken", [_box("thing", [0, 0, 0.5],
                                              {"mesh": {"file": "garbage.obj"}})])
    missing = tmp_path / "missing.yaml"
    res = _run(str(worlds[0]), str(broken), str(missing), str(worlds[1]), "--samples", "2",
               "--horizon", "0.5", "--jobs", "2", "--format", "json")
    assert res.returncode == 2
    lines = [json.loads(line) for line in res.stdout.splitlines()]
    assert [line["world"] for line in lines] == ["floating", str(broken), str(missing),
                                                 "resting"]
    assert "objects" in lines[0] and "objects" in lines[3]
    assert set(lines[1]) == {"world", "error"} and "garbage.obj" in lines[1]["error"]
    assert lines[2]["error"] == f"{missing}: no such file"
    errors = res.stderr.splitlines()
    assert len(errors) == 2
    assert errors[0].startswith(f"error: {broken}") and "garbage.obj" in errors[0]
    assert errors[1] == f"error: {missing}: no such file"


@pytest.mark.parametrize(("option", "value"),
                         [("--samples", "0"), ("--horizon", "-1"), ("--jobs", "0"),
                          ("--seed", "-2"), ("--moved-distance", "-0.1")])
def test_bad_options_exit_2_naming_the_option(worlds: list[Path], option: str, value: str,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["project", str(worlds[0]), option, value]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith(f"error: {option}: must be") and err.count("\n") == 1


def test_the_progress_bar_goes_to_a_terminal_only(worlds: list[Path]) -> None:
    config = ProjectionConfig(samples=1, horizon=0.2)
    out, err = io.StringIO(), io.StringIO()
    assert run_projection([str(w) for w in worlds[:2]], config, out=out, err=err,
                          progress=True) == 0
    assert "project [" in err.getvalue() and "2/2" in err.getvalue()
    assert [json.loads(line)["world"] for line in out.getvalue().splitlines()] == \
        ["floating", "resting"]
    out, err = io.StringIO(), io.StringIO()
    run_projection([str(w) for w in worlds[:2]], config, out=out, err=err, json_lines=False)
    assert err.getvalue() == ""  # not a terminal: no bar
    assert out.getvalue().splitlines()[0].startswith("floating: p_any_moved 1.00")
    assert out.getvalue().splitlines()[1] == \
        "resting: p_any_moved 0.00, normality 1.00: nothing moves"


def test_the_core_imports_no_pybullet() -> None:
    code = "import kb_expect, kb_expect.cli, kb_expect.sources.projection.command"
    assert modules_loaded(code, ["pybullet"]) == []


CRASHY = '''
import os, signal
from kb_expect.sources.projection.command import project_file

def task(path, config, mesh_roots):
    if path.endswith("crash.json"):  # as PyBullet does on a file it cannot read
        os.kill(os.getpid(), signal.SIGSEGV)
    return project_file(path, config, mesh_roots)
'''


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_world_that_crashes_its_worker_is_reported_and_the_others_go_on(
        tmp_path: Path, worlds: list[Path], monkeypatch: pytest.MonkeyPatch, jobs: int) -> None:
    from kb_expect.sources.projection.command import _results

    (tmp_path / "crashy_task.py").write_text(CRASHY, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))  # the spawned workers inherit sys.path
    import crashy_task  # type: ignore[import-not-found]

    crash = _world(tmp_path, "crash", [_box("box_1", [0.0, 0.0, 0.05])])
    paths = [str(worlds[0]), str(crash), str(worlds[1]), str(worlds[3])]
    config = ProjectionConfig(samples=1, horizon=0.3)
    lines = list(_results(paths, config, jobs, (), lambda: None, task=crashy_task.task))
    assert [line["world"] for line in lines] == ["floating", str(crash), "resting", "leaning"]
    assert "worker process died" in lines[1]["error"]
    assert all("objects" in lines[i] for i in (0, 2, 3))
