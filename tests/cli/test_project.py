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

from kb_expect.cli.main import main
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
        assert line["samples_used"] == 6  # fewer than a round (8): all of them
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


def test_sequential_sampling_says_how_many_ran_and_is_the_same_for_any_jobs(
        worlds: list[Path]) -> None:
    # the floating and the resting cup are clear after the first round of 8; the tower at
    # its critical offset is not (the noise decides), so it runs all 16
    args = [str(worlds[0]), str(worlds[1]), str(worlds[2]), "--horizon", "1.0",
            "--format", "json"]
    one, two = _run(*args, "--jobs", "1"), _run(*args, "--jobs", "2")
    assert one.returncode == 0 and two.returncode == 0, one.stderr + two.stderr
    assert one.stdout == two.stdout
    lines = [json.loads(line) for line in one.stdout.splitlines()]
    assert [(line["samples"], line["samples_used"]) for line in lines] == \
        [(16, 8), (16, 8), (16, 16)]
    assert lines[0]["p_any_moved"] == 1.0 and lines[1]["p_any_moved"] == 0.0
    assert 0.0 < lines[2]["p_any_moved"] < 1.0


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
        "resting: p_any_moved 0.00, normality 1.00 (1 of 1 samples): nothing moves"


def test_the_core_imports_no_pybullet() -> None:
    code = "import kb_expect, kb_expect.cli.main, kb_expect.sources.projection.command"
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
    outcomes = list(_results(paths, config, jobs, (), lambda: None, task=crashy_task.task))
    lines = [o.line for o in outcomes]
    assert [line["world"] for line in lines] == ["floating", str(crash), "resting", "leaning"]
    assert "worker process died" in lines[1]["error"] and "SIGSEGV" in lines[1]["error"]
    assert all("objects" in lines[i] for i in (0, 2, 3))
    assert [o.status for o in outcomes] == [0, 2, 0, 0]


# -- work limits, failing workers, the budget, worlds that cannot be simulated ----------------

LIMIT_CASES = {
    ("--samples", "1000000000"): 'error: --samples: 1000000000 is more than the limit of '
                                 '10000 (samples; KB_EXPECT_LIMITS="samples=..." changes it)',
    ("--horizon", "1e6"): 'error: --horizon: 1e+06 is more than the limit of 600 '
                          '(horizon; KB_EXPECT_LIMITS="horizon=..." changes it)',
    ("--yaw-noise", "1e308"): 'error: --yaw-noise: 1e+308 is more than the limit of '
                              '180 degrees (yaw_noise; KB_EXPECT_LIMITS="yaw_noise=..." '
                              'changes it)',
    ("--position-noise", "5"): 'error: --position-noise: 5 is more than the limit of 1 '
                               '(position_noise; KB_EXPECT_LIMITS="position_noise=..." '
                               'changes it)',
    ("--moved-angle", "400"): "error: --moved-angle: 400 degrees is more than the limit of "
                              "180 degrees",
    ("--moved-distance", "1e5"): 'error: --moved-distance: 100000 is more than the limit of '
                                 '10000 (coordinate; KB_EXPECT_LIMITS="coordinate=..." '
                                 'changes it)',
    ("--budget", "0"): "error: --budget: must be a positive number, got 0.0",
}


@pytest.mark.parametrize("option", list(LIMIT_CASES), ids=lambda o: " ".join(o))
def test_work_beyond_the_limits_is_refused_before_any_worker_starts(
        worlds: list[Path], option: tuple[str, str],
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["project", str(worlds[0]), *option]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err == LIMIT_CASES[option] + "\n"


def test_the_limits_hold_for_the_python_api_and_the_environment_raises_them(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from kb_expect.errors import InputError

    monkeypatch.delenv("KB_EXPECT_LIMITS", raising=False)
    with pytest.raises(InputError, match=r"^samples: 20000 is more than the limit of 10000"):
        ProjectionConfig(samples=20_000)
    with pytest.raises(InputError, match=r"^yaw_noise: 4 is more than the limit of 3.14159"):
        ProjectionConfig(yaw_noise=4.0)
    for field, value in (("time_step", 1e-7), ("solver_iterations", 10**6),
                         ("moved_angle", 4.0), ("gravity", 1e300)):
        with pytest.raises(InputError, match=f"^{field}: "):
            ProjectionConfig(**{field: value})
    monkeypatch.setenv("KB_EXPECT_LIMITS", "samples=20000,yaw_noise=4")
    assert ProjectionConfig(samples=20_000, yaw_noise=4.0).samples == 20_000


def test_the_help_states_the_default_budget() -> None:
    from kb_expect.cli.main import build_parser
    from kb_expect.sources.projection.command import BUDGET

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    text = sub.choices["project"].format_help()  # type: ignore[attr-defined]
    assert f"(default {BUDGET:g})" in " ".join(text.split())


FAILING = '''
from kb_expect.sources.projection.command import project_file

def task(path, config, mesh_roots):
    if path.endswith("bug.json"):  # a bug inside the worker, not an input error
        raise MemoryError("cannot allocate 8 GiB for the rollouts")
    if path.endswith("exit.json"):
        raise SystemExit(3)
    return project_file(path, config, mesh_roots)
'''


def test_any_failure_inside_a_worker_is_that_worlds_line_never_a_traceback(
        tmp_path: Path, worlds: list[Path], monkeypatch: pytest.MonkeyPatch,
        capfd: pytest.CaptureFixture[str]) -> None:
    from kb_expect.sources.projection.command import _results

    (tmp_path / "failing_task.py").write_text(FAILING, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    import failing_task  # type: ignore[import-not-found]

    bug = _world(tmp_path, "bug", [_box("box_1", [0.0, 0.0, 0.05])])
    leave = _world(tmp_path, "exit", [_box("box_1", [0.0, 0.0, 0.05])])
    paths = [str(bug), str(worlds[1]), str(leave), str(worlds[0])]
    outcomes = list(_results(paths, ProjectionConfig(samples=1, horizon=0.3), 2, (),
                             lambda: None, task=failing_task.task))
    assert [o.status for o in outcomes] == [1, 0, 1, 0]
    assert outcomes[0].line == {"world": str(bug), "error": (
        f"{bug}: internal error while projecting it: MemoryError: cannot allocate 8 GiB "
        "for the rollouts")}
    assert outcomes[2].line["error"] == \
        f"{leave}: internal error while projecting it: SystemExit: 3"
    assert [o.line["world"] for o in outcomes[1::2]] == ["resting", "floating"]
    out, err = capfd.readouterr()  # the workers' own file descriptors too
    assert "Traceback" not in out + err


def _slow_and_quick(folder: Path) -> tuple[Path, Path]:
    """A cube balanced on the edge of a table, its centre of mass right above the edge, so
    the noise decides whether it falls (p_moved about 0.47) and sequential sampling never
    finds the verdict clear: all 5000 samples are run, several seconds. And a world with
    nothing movable (its verdict is clear after the first round: a fraction of a
    second)."""
    slow = _world(folder, "slow", [
        {"id": "table_1", "type": "Table", "pose": {"position": [0, 0, 0.4]},
         "shape": {"box": {"size": [1, 1, 0.8]}}, "mass": 0},
        _box("box_1", [0.5, 0.0, 0.85])])
    quick = _world(folder, "quick", [{"id": "table_1", "type": "Table",
                                      "pose": {"position": [0, 0, 0.4]},
                                      "shape": {"box": {"size": [1, 1, 0.8]}}, "mass": 0}])
    return slow, quick


def test_a_world_over_its_budget_is_ended_and_the_others_go_on(tmp_path: Path) -> None:
    import time

    slow, quick = _slow_and_quick(tmp_path)
    began = time.monotonic()
    res = _run(str(slow), str(quick), "--samples", "5000", "--budget", "1.5", "--jobs", "1",
               "--format", "json")
    took = time.monotonic() - began
    assert res.returncode == 2
    lines = [json.loads(line) for line in res.stdout.splitlines()]
    assert lines[0] == {"world": str(slow), "error": (
        f"{slow}: projecting it took longer than the budget of 1.5 s, so its worker was "
        "ended (--budget sets the budget)")}
    assert lines[1]["world"] == "quick" and lines[1]["samples"] == 5000
    assert res.stderr == f"error: {lines[0]['error']}\n"
    assert took < 30, took  # not the seconds the slow world would take


def _pile(folder: Path, n: int, spacing: float) -> Path:
    return _world(folder, f"pile_{n}_{spacing:g}", [
        {"id": f"box_{i:03d}", "type": "Box", "mass": 1.0,
         "pose": {"position": [spacing * (i % 10), spacing * (i // 10), 0.5]},
         "shape": {"box": {"size": [1.0, 1.0, 1.0]}}} for i in range(n)])


def test_movable_bodies_that_start_inside_one_another_are_refused_at_once(
        tmp_path: Path) -> None:
    """500 unit boxes at one spot: PyBullet's first step alone would take hours (see
    kb_expect.sources.projection.world). 20 boxes side by side, 5 mm into each other (as
    perception puts them), are projected."""
    import time

    pile, row = _pile(tmp_path, 500, 0.0), _pile(tmp_path, 20, 0.995)
    began = time.monotonic()
    res = _run(str(pile), str(row), "--samples", "2", "--format", "json")
    assert time.monotonic() - began < 30
    assert res.returncode == 2
    refused, projected = (json.loads(line) for line in res.stdout.splitlines())
    assert refused["error"] == (
        f"{pile}: entities: movable bodies 'box_000' and 'box_001' start 1 m inside one "
        "another, more than half the thinner one's size (1 m); a physics projection needs "
        "bodies that at most touch")
    assert projected["world"] == "pile_20_0.995" and len(projected["objects"]) == 20


def test_a_world_with_more_bodies_than_the_limit_is_refused(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from kb_expect.sources.projection.command import project_file

    monkeypatch.setenv("KB_EXPECT_LIMITS", "project_bodies=30")
    path = _pile(tmp_path, 40, 2.0)
    assert project_file(str(path), ProjectionConfig(samples=1)) == {
        "world": str(path), "error": f'{path}: entities: 40 is more than the limit of '
                                     '30 bodies (project_bodies; '
                                     'KB_EXPECT_LIMITS="project_bodies=..." changes it)'}
