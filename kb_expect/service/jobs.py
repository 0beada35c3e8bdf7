"""Long-running jobs of the reasoning service: ``POST /project``, ``GET /jobs/{id}``,
``DELETE /jobs/{id}`` (SPEC §6).

The service names no source: the kinds of job come through the entry-point group
``kb_expect.jobs`` (:mod:`kb_expect.plugins.jobs`); the projection source provides
``project``, which runs ``kb-expect project``'s own code in worker processes.

:class:`JobManager` runs each job on a thread of its own (the job's worker processes do the
work, so the HTTP event loop and the scenes are never held up):

* **States.** ``queued`` (waiting for a free slot: at most ``running`` jobs run at once, in
  the order they came), ``running``, then one of ``done``, ``failed`` (the job as a whole
  could not run: its ``error`` says why; a world that fails is only that world's error line
  among the results, as in the command) or ``cancelled``.
* **Progress.** ``done`` of ``total``: the items finished (worlds projected), as they
  finish; ``results`` grows as results come, in the order of the request, so it may lag
  behind ``done`` while an earlier world is still running.
* **The limit on queued work.** At most ``max_queued`` jobs (8) are queued or running;
  one more is refused with :class:`QueueFull`, which the route answers with 429
  ``{"error": "jobs: ..."}``. Cancel a job or wait for one to finish.
* **Cancel.** :meth:`JobManager.cancel` (``DELETE /jobs/{id}``) cancels a queued job at
  once; a running one is told to stop, and it ends its worker processes (the projection
  at once: SIGTERM, then SIGKILL two seconds later). Its results so far are kept.
* **Retention.** A finished job (done, failed, cancelled) is kept for ``keep_for`` seconds
  (one hour), and at most ``keep`` (64) finished jobs are kept, the oldest forgotten first;
  a forgotten job is 404, as one that never was.

Examples
--------
The manager works without HTTP; the kinds may be given (here one that counts):

>>> from kb_expect.service.jobs import JobManager
>>> class Count:
...     def check(self, params):
...         return {"n": int(params["n"])}
...     def total(self, params):
...         return params["n"]
...     def run(self, params, emit, cancelled, progress):
...         for i in range(params["n"]):
...             progress()
...             emit({"i": i})
>>> jobs = JobManager(kinds={"count": Count()})
>>> job = jobs.submit("count", {"n": 3})
>>> jobs.wait(job, timeout=10)["results"]
[{'i': 0}, {'i': 1}, {'i': 2}]
>>> jobs.close()
"""

from __future__ import annotations

import json
import os
import threading
import time
import uuid
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from kb_expect.base.checks import reject_json_constant, unique_pairs
from kb_expect.errors import InputError, KbExpectError, NotFoundError
from kb_expect.plugins.jobs import RESERVED, Cancel, JobKind, job_kinds

__all__ = ["JobManager", "QueueFull", "job_routes", "STATES", "FINISHED", "ProjectRequest",
           "JobAccepted", "JobStatus", "JobCancelled", "JobError"]

STATES = ("queued", "running", "done", "failed", "cancelled")
"""Every state a job can be in, in the order it passes through them."""

FINISHED = frozenset({"done", "failed", "cancelled"})
"""The states after which a job changes no more."""

JOIN_TIMEOUT = 10.0
"""Seconds :meth:`JobManager.close` waits for each job's thread to end once cancelled."""


class QueueFull(KbExpectError):
    """Raised by :meth:`JobManager.submit` when ``max_queued`` jobs are queued or running
    already; the route answers it with 429 ``{"error": "jobs: ..."}``."""


@dataclass
class _Job:
    """One job: what it is, where it is, and what it gave so far."""

    id: str
    kind: str
    params: dict[str, Any]
    total: int
    cancel: Cancel = field(default_factory=Cancel)
    state: str = "queued"
    done: int = 0
    results: list[dict[str, Any]] = field(default_factory=list)
    error: str | None = None
    submitted: float = field(default_factory=time.time)
    finished: float | None = None  # time.monotonic() when it finished
    thread: threading.Thread | None = None

    def view(self) -> dict[str, Any]:
        """The SPEC §6 status (plus ``id``, ``kind`` and, when it failed, ``error``)."""
        out: dict[str, Any] = {"id": self.id, "kind": self.kind, "state": self.state,
                               "done": self.done, "total": self.total,
                               "results": list(self.results)}
        if self.error is not None:
            out["error"] = self.error
        return out


class JobManager:
    """The service's jobs (see the module docstring).

    Parameters
    ----------
    max_queued:
        The most jobs queued or running at once (8); one more is :class:`QueueFull`.
    workers:
        The most worker processes one job starts (default: the number of processors).
    running:
        The most jobs running at once (1); the others wait, in the order they came.
    mesh_roots:
        The folders a job's worlds may read meshes from (the service's ``--data``); none
        by default, so a world can use only the bundled meshes.
    keep, keep_for:
        At most ``keep`` (64) finished jobs are kept, each for ``keep_for`` seconds (3600).
    kinds:
        The job kinds by name (default: those installed, :func:`kb_expect.plugins.jobs.job_kinds`).
    """

    def __init__(self, max_queued: int = 8, workers: int | None = None, *, running: int = 1,
                 mesh_roots: tuple[str, ...] | list[str] = (), keep: int = 64,
                 keep_for: float = 3600.0, kinds: Mapping[str, JobKind] | None = None) -> None:
        for name, value in (("max_queued", max_queued), ("running", running), ("keep", keep)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"must be a whole number of at least 1, got {value!r}",
                                 field=name)
        if workers is None:
            workers = os.cpu_count() or 1
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError(f"must be a whole number of at least 1, got {workers!r}",
                             field="workers")
        self.max_queued = max_queued
        self.workers = workers
        self.running = running
        self.mesh_roots = [str(p) for p in mesh_roots]
        self.keep = keep
        self.keep_for = float(keep_for)
        self.kinds: dict[str, JobKind] = dict(job_kinds() if kinds is None else kinds)
        self._jobs: dict[str, _Job] = {}
        self._waiting: deque[str] = deque()  # queued jobs, first come first
        self._active = 0                       # jobs running now
        self._cond = threading.Condition()
        self._closed = False

    # -- the API -------------------------------------------------------------------------------
    def submit(self, kind: str, params: Mapping[str, Any]) -> str:
        """Queue a job of ``kind`` with ``params``; its id.

        Raises
        ------
        InputError
            An unknown ``kind``, or bad ``params`` (naming the field), or a parameter that
            only the service sets (``mesh_roots``, ``workers``).
        QueueFull
            ``max_queued`` jobs are queued or running already.
        """
        if kind not in self.kinds:
            raise InputError(f"unknown job kind {kind!r} (known: "
                             f"{', '.join(sorted(self.kinds)) or 'none installed'})",
                             field="kind")
        if not isinstance(params, Mapping):
            raise InputError(f"must be an object, got {type(params).__name__}", field="body")
        for key in RESERVED:
            if key in params:
                raise InputError("is set by the service, not by a request", field=key)
        job_kind = self.kinds[kind]
        cleaned = job_kind.check({**params, "mesh_roots": self.mesh_roots,
                                  "workers": self.workers})
        total = int(job_kind.total(cleaned))
        with self._cond:
            if self._closed:
                raise QueueFull("jobs: the service is shutting down")
            self._prune()
            busy = sum(j.state not in FINISHED for j in self._jobs.values())
            if busy >= self.max_queued:
                raise QueueFull(f"jobs: {busy} jobs are queued or running, the most this "
                                f"service takes (max_queued); cancel one or wait for one "
                                f"to finish")
            job = _Job(uuid.uuid4().hex, kind, cleaned, total)
            self._jobs[job.id] = job
            self._waiting.append(job.id)
            job.thread = threading.Thread(target=self._run, args=(job,), daemon=True,
                                          name=f"kb-expect:job-{job.id[:8]}")
            job.thread.start()
        return job.id

    def status(self, job_id: str) -> dict[str, Any]:
        """``{"id", "kind", "state", "done", "total", "results"}`` (and ``error`` when it
        failed); NotFoundError for an unknown (or forgotten) job."""
        with self._cond:
            self._prune()
            return self._get(job_id).view()

    def cancel(self, job_id: str) -> bool:
        """Cancel a job; whether it was queued or running (``False`` when it had finished
        already). NotFoundError for an unknown job."""
        with self._cond:
            job = self._get(job_id)
            if job.state in FINISHED:
                return False
            job.cancel.set()
            if job.state == "queued":
                self._finish(job, "cancelled")
            self._cond.notify_all()
            return True

    def wait(self, job_id: str, timeout: float | None = None) -> dict[str, Any]:
        """The job's status once it has finished, or after ``timeout`` seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            job = self._get(job_id)
            while job.state not in FINISHED:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    break
                self._cond.wait(left)
            return job.view()

    def jobs(self) -> list[dict[str, Any]]:
        """Every job kept, in the order they came (without their results)."""
        with self._cond:
            self._prune()
            return [{k: v for k, v in j.view().items() if k != "results"}
                    for j in self._jobs.values()]

    def close(self) -> None:
        """Cancel every job, wait for their threads (each job ends its processes), and take
        no more."""
        with self._cond:
            self._closed = True
            jobs = list(self._jobs.values())
        for job in jobs:
            try:
                self.cancel(job.id)
            except NotFoundError:
                pass
        for job in jobs:
            if job.thread is not None:
                job.thread.join(JOIN_TIMEOUT)

    # -- inside ------------------------------------------------------------------------------
    def _get(self, job_id: str) -> _Job:
        job = self._jobs.get(job_id)
        if job is None:
            raise NotFoundError(f"job: no job {job_id!r} (unknown, or finished and forgotten)")
        return job

    def _finish(self, job: _Job, state: str, error: str | None = None) -> None:
        """Mark ``job`` finished (with the lock held)."""
        job.state, job.error, job.finished = state, error, time.monotonic()
        if job.id in self._waiting:
            self._waiting.remove(job.id)
        self._cond.notify_all()

    def _prune(self) -> None:
        """Forget finished jobs beyond ``keep`` or older than ``keep_for`` (lock held)."""
        now = time.monotonic()
        finished = [j for j in self._jobs.values() if j.finished is not None]
        for i, job in enumerate(finished):
            assert job.finished is not None
            if len(finished) - i > self.keep or now - job.finished > self.keep_for:
                del self._jobs[job.id]

    def _start(self, job: _Job) -> bool:
        """Wait for a free slot, first come first; whether the job is to run (``False``
        once it was cancelled meanwhile). Takes the slot."""
        with self._cond:
            while not job.cancel.is_set():
                free = self.running - self._active
                if free > 0 and job.id in list(self._waiting)[:free]:
                    self._waiting.remove(job.id)
                    self._active += 1
                    job.state = "running"
                    return True
                self._cond.wait()
            return False

    def _run(self, job: _Job) -> None:
        """A job's thread: its turn, then its work, then its end."""
        if not self._start(job):
            with self._cond:
                if job.state not in FINISHED:
                    self._finish(job, "cancelled")
            job.cancel.close()
            return

        def emit(result: dict[str, Any]) -> None:
            with self._cond:
                job.results.append(result)

        def progress() -> None:
            with self._cond:
                job.done = min(job.total, job.done + 1)

        state, error = "done", None
        try:
            self.kinds[job.kind].run(job.params, emit, job.cancel, progress)
        except KbExpectError as exc:
            state, error = "failed", f"{job.kind}: {exc}"
        except Exception as exc:  # a bug of the kind: the job fails, the service goes on
            state, error = "failed", f"{job.kind}: internal error: {type(exc).__name__}: {exc}"
        with self._cond:
            self._active -= 1
            if state == "done" and job.cancel.is_set() and len(job.results) < job.total:
                state = "cancelled"
            self._finish(job, state, error)
        job.cancel.close()


# -- HTTP ------------------------------------------------------------------------------------
class ProjectRequest(BaseModel):
    """The body of ``POST /project``: the worlds and ``kb-expect project``'s settings."""

    worlds: list[dict[str, Any]] = Field(
        description="SPEC §2 worlds as JSON objects (1 to 256); meshes only from the "
                    "service's --data folder")
    horizon: float = Field(2.0, description="simulated seconds per rollout")
    samples: int = Field(16, description="the most noisy rollouts per world")
    seed: int = Field(0, description="seed of the pose noise: the same seed gives the same "
                                     "numbers")
    budget: float | None = Field(None, description="wall-clock seconds one world may take "
                                                   "before it is an error line (default 120)")


class JobAccepted(BaseModel):
    """The answer to ``POST /project``."""

    job: str = Field(description="the job's id, for GET and DELETE /jobs/{id}")


class JobStatus(BaseModel):
    """A job's state, progress and results so far."""

    id: str
    kind: str
    state: str = Field(description="queued, running, done, failed or cancelled")
    done: int = Field(description="items (worlds) finished")
    total: int = Field(description="items (worlds) in the job")
    results: list[dict[str, Any]] = Field(
        description="the result lines so far, in the order of the request: `kb-expect "
                    "project`'s JSON lines (a failed world: `{\"world\", \"error\"}`)")
    error: str | None = Field(None, description="why the job as a whole failed, if it did")


class JobCancelled(BaseModel):
    """The answer to ``DELETE /jobs/{id}``."""

    cancelled: bool = Field(description="whether the job was queued or running")
    state: str = Field(description="its state now")


class JobError(BaseModel):
    """Every error: ``{"error": "<field>: <what is wrong>"}``."""

    error: str


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": " ".join(message.split())}, status_code=status)


def _body(raw: bytes, content_type: str) -> Any:
    """The request's JSON body: strict JSON (no NaN, no key twice), else InputError."""
    media = content_type.split(";")[0].strip().lower()
    if media and media != "application/json" and not media.endswith("+json"):
        raise InputError(f"must be JSON (Content-Type: application/json), got {media!r}",
                         field="body")
    try:
        return json.loads(raw.decode("utf-8"), parse_constant=reject_json_constant,
                          object_pairs_hook=unique_pairs)
    except (UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"not valid JSON: {exc}", field="body") from None
    except RecursionError:  # json's decoder gives up on nesting thousands deep
        raise InputError("not valid JSON: nested too deeply", field="body") from None


def job_routes(manager: JobManager) -> APIRouter:
    """The routes of the jobs: ``POST /project``, ``GET /jobs/{id}`` and
    ``DELETE /jobs/{id}``. No authentication here: the app adds its token dependency when
    it includes the router.

    Answers: 202 ``{"job": id}``; 400 a body that is not a JSON object; 422 a bad field,
    named (``worlds[1].entities[0].mass: ...``); 429 ``{"error": "jobs: ..."}`` when
    ``max_queued`` jobs are queued or running; 404 an unknown job.
    """
    errors: dict[int | str, dict[str, Any]] = {
        code: {"model": JobError} for code in (400, 404, 413, 422, 429)}
    router = APIRouter(tags=["jobs"])

    @router.post("/project", status_code=202, response_model=JobAccepted, responses=errors,
                 openapi_extra={"requestBody": {"required": True, "content": {
                     "application/json": {"schema": ProjectRequest.model_json_schema()}}}})
    async def project(request: Request) -> Any:
        """Offline projection of worlds in worker processes, as ``kb-expect project``:
        202 with the job's id at once; follow it with ``GET /jobs/{id}``."""
        try:
            body = _body(await request.body(), request.headers.get("content-type", ""))
        except InputError as exc:
            return _error(400, exc.render())
        try:  # checking parses every world: off the event loop
            job_id = await run_in_threadpool(manager.submit, "project", body)
        except QueueFull as exc:
            return _error(429, str(exc))
        except InputError as exc:
            return _error(422, exc.render())
        return JSONResponse({"job": job_id}, status_code=202)

    @router.get("/jobs/{job_id}", response_model=JobStatus, responses=errors)
    def job(job_id: str) -> Any:
        """A job's state, its progress (``done`` of ``total``) and its results so far."""
        try:
            return manager.status(job_id)
        except NotFoundError as exc:
            return _error(404, str(exc))

    @router.delete("/jobs/{job_id}", response_model=JobCancelled, responses=errors)
    def cancel(job_id: str) -> Any:
        """Cancel a job: a running one ends its worker processes; its results so far stay."""
        try:
            cancelled = manager.cancel(job_id)
            return {"cancelled": cancelled, "state": manager.status(job_id)["state"]}
        except NotFoundError as exc:
            return _error(404, str(exc))

    return router
