"""Projection jobs over HTTP (``POST /project``, ``GET /jobs/{id}``, ``DELETE /jobs/{id}``):
the real :class:`JobManager`, the real projection in worker processes, the routes through an
in-process FastAPI app.

The results are ``kb-expect project``'s lines for the same worlds and seed, byte for byte
(the command line runs in a subprocess); progress counts up to the total; a cancel ends the
job's worker processes (they are gone); the limit on queued jobs is a 429; a bad body is a
422 (400 when it is not JSON) naming the field, and is not queued.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")
pytest.importorskip("pybullet")
pytest.importorskip("trimesh")

from fastapi import FastAPI  # noqa: E402
from fastapi.testclient import TestClient  # noqa: E402

from kb_expect.service.jobs import FINISHED, JobManager, QueueFull, job_routes  # noqa: E402
from kb_expect.tree.display import dumps  # noqa: E402

CUBE = {"box": {"size": [0.1, 0.1, 0.1]}}
CUP = {"cylinder": {"radius": 0.04, "height": 0.10}}
BALL = {"sphere": {"radius": 0.05}}
SETTINGS = {"horizon": 1.0, "samples": 8, "seed": 3}


def _body(id: str, position: list[float], shape: dict[str, Any] = CUBE) -> dict[str, Any]:
    return {"id": id, "type": "Box", "pose": {"position": position}, "shape": shape,
            "mass": 0.2, "friction": 0.5}


def _world(name: str, entities: list[dict[str, Any]]) -> dict[str, Any]:
    return {"format": "kb-expect/world@1", "name": name, "entities": entities}


WORLDS = [
    _world("resting", [_body("cup_1", [0.0, 0.0, 0.05], CUP)]),
    _world("tower", [_body(f"box_{i}", [0.033 * i, 0.0, 0.05 + 0.1 * i]) for i in range(3)]),
    _world("floating", [_body("cup_1", [0.0, 0.0, 0.6], CUP)]),
]

BALLS = _world("balls", [_body("ball_0", [0.0, 0.0, 0.05], BALL),
                         _body("ball_1", [0.001, 0.0, 0.15], BALL)])
"""A ball balanced on a ball: the top one falls off and rolls on for the whole horizon, so
a job of these runs for a long time (some ten seconds a world at a 60 s horizon)."""

LONG = {"worlds": [BALLS] * 4, "horizon": 120.0, "samples": 16}


@pytest.fixture
def manager() -> Iterator[JobManager]:
    jobs = JobManager(max_queued=2, workers=2)
    yield jobs
    jobs.close()


@pytest.fixture
def client(manager: JobManager) -> Iterator[TestClient]:
    app = FastAPI()
    app.include_router(job_routes(manager))
    with TestClient(app) as http:
        yield http


def _wait(client: TestClient, job: str, timeout: float = 180.0) -> list[dict[str, Any]]:
    """Every status seen while polling ``job`` until it finished (the last is the final)."""
    seen: list[dict[str, Any]] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        answer = client.get(f"/jobs/{job}")
        assert answer.status_code == 200, answer.text
        seen.append(answer.json())
        if seen[-1]["state"] in FINISHED:
            return seen
        time.sleep(0.1)
    raise AssertionError(f"job {job} did not finish in {timeout} s: {seen[-1]}")


def _command_line(folder: Path, worlds: list[dict[str, Any]]) -> list[str]:
    """``kb-expect project``'s JSON lines for ``worlds`` (written as files) with
    :data:`SETTINGS`, run as the real command in a subprocess."""
    files = []
    for world in worlds:
        path = folder / f"{world['name']}.json"
        path.write_text(json.dumps(world), encoding="utf-8")
        files.append(str(path))
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    done = subprocess.run([sys.executable, "-m", "kb_expect", "project", *files,
                           "--format", "json", "--jobs", "2",
                           *(x for k, v in SETTINGS.items() for x in (f"--{k}", str(v)))],
                          env=env, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()


def _workers() -> list[multiprocessing.process.BaseProcess]:
    return [p for p in multiprocessing.active_children() if p.name == "kb-expect:project"]


def _gone(pid: int) -> bool:
    return not Path(f"/proc/{pid}").exists()


def test_results_are_the_command_lines_and_progress_counts_up(client: TestClient,
                                                              tmp_path: Path) -> None:
    answer = client.post("/project", json={"worlds": WORLDS, **SETTINGS})
    assert answer.status_code == 202, answer.text
    job = answer.json()["job"]
    seen = _wait(client, job)
    final = seen[-1]
    assert final["state"] == "done" and final["error"] is None
    assert final["done"] == final["total"] == len(WORLDS)
    # progress: done and the results only grow, results never ahead of done
    for before, after in zip(seen, seen[1:], strict=False):
        assert before["done"] <= after["done"]
        assert before["results"] == after["results"][:len(before["results"])]
    assert all(len(s["results"]) <= s["done"] <= s["total"] == 3 for s in seen)
    # the same lines as the command line's, byte for byte, in the order of the request
    lines = _command_line(tmp_path, WORLDS)
    assert [dumps(r) for r in final["results"]] == lines
    assert [r["world"] for r in final["results"]] == ["resting", "tower", "floating"]
    resting, _, floating = final["results"]
    assert resting["objects"]["cup_1"]["p_moved"] == 0.0 and resting["seed"] == 3
    assert floating["objects"]["cup_1"]["p_moved"] == 1.0


def test_a_world_the_simulation_refuses_is_its_error_line_and_the_others_go_on(
        client: TestClient) -> None:
    inside = _world("inside", [_body("box_0", [0.0, 0.0, 0.05]),
                               _body("box_1", [0.0, 0.0, 0.05])])
    job = client.post("/project", json={"worlds": [WORLDS[0], inside], **SETTINGS}).json()
    final = _wait(client, job["job"])[-1]
    assert final["state"] == "done" and final["done"] == 2
    ok, bad = final["results"]
    assert ok["world"] == "resting" and "normality" in ok
    assert bad["world"] == "worlds[1]" and bad["error"].startswith("worlds[1]: ")
    assert "inside one another" in bad["error"]


def test_cancel_ends_the_worker_processes(client: TestClient, manager: JobManager) -> None:
    job = client.post("/project", json=LONG).json()["job"]
    deadline = time.monotonic() + 60
    while len(_workers()) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    workers = _workers()
    assert len(workers) == 2, "the job's two worker processes never started"
    pids = [p.pid for p in workers]
    assert all(pid is not None and not _gone(pid) for pid in pids)
    time.sleep(1.0)  # well into the first worlds, which take seconds each
    assert client.get(f"/jobs/{job}").json()["state"] == "running"
    started = time.monotonic()
    answer = client.delete(f"/jobs/{job}")
    assert answer.status_code == 200
    assert answer.json()["cancelled"] is True
    final = manager.wait(job, timeout=30)
    took = time.monotonic() - started
    assert final["state"] == "cancelled"
    assert final["done"] < final["total"] == 4 and final["results"] == []
    assert took < 10, f"the cancel took {took:.1f} s"
    assert all(_gone(pid) for pid in pids if pid is not None), "a worker outlived the cancel"
    assert _workers() == []
    # cancelling again, or a finished job, says it was not running
    again = client.delete(f"/jobs/{job}")
    assert again.status_code == 200 and again.json() == {"cancelled": False,
                                                          "state": "cancelled"}


def test_the_queue_limit_is_a_429_and_a_queued_job_cancels_at_once(
        client: TestClient, manager: JobManager) -> None:
    first = client.post("/project", json=LONG).json()["job"]
    second = client.post("/project", json={"worlds": WORLDS, **SETTINGS}).json()["job"]
    # one job runs at a time: the second waits its turn
    assert client.get(f"/jobs/{second}").json()["state"] == "queued"
    refused = client.post("/project", json={"worlds": WORLDS, **SETTINGS})
    assert refused.status_code == 429
    assert refused.json()["error"].startswith("jobs: 2 jobs are queued or running")
    with pytest.raises(QueueFull):
        manager.submit("project", {"worlds": WORLDS})
    assert len(manager.jobs()) == 2  # nothing of the refused ones was kept
    # a queued job is cancelled at once and never starts a process
    assert client.delete(f"/jobs/{second}").json() == {"cancelled": True,
                                                       "state": "cancelled"}
    status = client.get(f"/jobs/{second}").json()
    assert status["state"] == "cancelled" and status["done"] == 0
    # with a place free again, a job is taken
    third = client.post("/project", json={"worlds": WORLDS[:1], **SETTINGS})
    assert third.status_code == 202
    assert client.delete(f"/jobs/{first}").json()["cancelled"] is True
    assert _wait(client, third.json()["job"])[-1]["state"] == "done"
    assert manager.status(first)["state"] == "cancelled"


@pytest.mark.parametrize(("body", "field"), [
    ({}, "worlds: must be a list of worlds"),
    ({"worlds": []}, "worlds: must hold 1 to 256 worlds, got 0"),
    ({"worlds": "breakfast"}, "worlds: must be a list"),
    ({"worlds": [{"format": "nope"}]}, "worlds[0].format: must be"),
    ({"worlds": [WORLDS[0], {**WORLDS[1], "entities": [{**WORLDS[1]["entities"][0],
                                                         "mass": -1}]}]},
     "worlds[1].entities[0].mass: "),
    ({"worlds": WORLDS, "samples": 0}, "samples: "),
    ({"worlds": WORLDS, "samples": "8"}, "samples: "),
    ({"worlds": WORLDS, "samples": True}, "samples: "),
    ({"worlds": WORLDS, "samples": 10**9}, "samples: "),
    ({"worlds": WORLDS, "horizon": -1.0}, "horizon: "),
    ({"worlds": WORLDS, "horizon": 1e300}, "horizon: "),
    ({"worlds": WORLDS, "seed": -1}, "seed: "),
    ({"worlds": WORLDS, "seed": 1.5}, "seed: "),
    ({"worlds": WORLDS, "budget": 0}, "budget: "),
    ({"worlds": WORLDS, "jobs": 4}, "jobs: unknown field"),
    ({"worlds": WORLDS, "mesh_roots": ["/"]}, "mesh_roots: is set by the service"),
    ({"worlds": WORLDS, "workers": 64}, "workers: is set by the service"),
    ({"worlds": [_world("escape", [{**_body("m", [0.0, 0.0, 0.1]),
                                    "shape": {"mesh": {"file": "/etc/passwd"}}}])]},
     "worlds[0].entities[0].shape"),
    ({"worlds": [_world("escape", [{**_body("m", [0.0, 0.0, 0.1]),
                                    "shape": {"mesh": {"file": "../../../etc/passwd"}}}])]},
     "worlds[0].entities[0].shape"),
])
def test_a_bad_body_is_a_422_naming_the_field_and_nothing_is_queued(
        client: TestClient, manager: JobManager, body: dict[str, Any], field: str) -> None:
    answer = client.post("/project", json=body)
    assert answer.status_code == 422, answer.text
    assert list(answer.json()) == ["error"]
    assert answer.json()["error"].startswith(field), answer.json()
    assert "Traceback" not in answer.text and "/etc" not in answer.json()["error"][:30]
    assert manager.jobs() == []


def test_a_mesh_leaving_the_data_folder_is_refused(tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()
    (tmp_path / "outside.obj").write_text("v 0 0 0\n", encoding="utf-8")
    jobs = JobManager(workers=1, mesh_roots=[str(data)])
    try:
        world = _world("escape", [{**_body("m", [0.0, 0.0, 0.1]),
                                   "shape": {"mesh": {"file": "../outside.obj"}}}])
        with pytest.raises(Exception, match=r"worlds\[0\]\.entities\[0\]\.shape.*leaves the "
                                            r"allowed folders"):
            jobs.submit("project", {"worlds": [world]})
        assert jobs.jobs() == []
    finally:
        jobs.close()


@pytest.mark.parametrize(("raw", "content_type", "error"), [
    (b"{not json", "application/json", "body: not valid JSON"),
    (b'{"worlds": [], "horizon": NaN}', "application/json", "body: not valid JSON"),
    (b'{"worlds": [], "worlds": []}', "application/json", "body: not valid JSON"),
    (b"\xff\xfe", "application/json", "body: not valid JSON"),
    (b'{"worlds": []}', "text/plain", "body: must be JSON"),
    (b"[1, 2]", "application/json", "body: must be an object"),
])
def test_a_body_that_is_not_a_json_object_is_refused(
        client: TestClient, manager: JobManager, raw: bytes, content_type: str,
        error: str) -> None:
    answer = client.post("/project", content=raw, headers={"content-type": content_type})
    assert answer.status_code in (400, 422), answer.text
    assert answer.json()["error"].startswith(error), answer.json()
    assert manager.jobs() == []


def test_an_unknown_job_is_a_404(client: TestClient) -> None:
    for answer in (client.get("/jobs/nosuch"), client.delete("/jobs/nosuch")):
        assert answer.status_code == 404
        assert answer.json()["error"].startswith("job: no job 'nosuch'")


def test_the_openapi_schema_documents_the_routes(client: TestClient) -> None:
    schema = client.app.openapi()  # type: ignore[attr-defined]
    post = schema["paths"]["/project"]["post"]
    body = post["requestBody"]["content"]["application/json"]["schema"]
    assert {"worlds", "horizon", "samples", "seed"} <= set(body["properties"])
    assert body["required"] == ["worlds"]
    assert {"202", "422", "429"} <= set(post["responses"])
    assert {"get", "delete"} <= set(schema["paths"]["/jobs/{job_id}"])


def test_finished_jobs_are_kept_a_bounded_number(tmp_path: Path) -> None:
    jobs = JobManager(workers=1, keep=1)
    try:
        first = jobs.submit("project", {"worlds": WORLDS[:1], **SETTINGS})
        before = jobs.wait(first, timeout=120)
        assert before["state"] == "done"
        second = jobs.submit("project", {"worlds": WORLDS[:1], **SETTINGS})
        assert jobs.wait(second, timeout=120)["state"] == "done"
        assert jobs.status(second)["results"] == before["results"]  # the same seed
        with pytest.raises(KeyError, match="no job"):
            jobs.status(first)
    finally:
        jobs.close()
