"""``kb-expect project``: offline physics projection of many worlds, in parallel processes.

The command belongs to the projection source: its options are in
:mod:`kb_expect.sources.projection.cli`, which plugs it into ``kb-expect`` through the
entry-point group ``kb_expect.commands`` and imports this module when the command runs; no
framework module imports either.

Each world file is loaded, simulated forward by the ``projection`` source's Monte-Carlo
projection (:mod:`kb_expect.sources.projection.rollout`) and reported as one JSON line
(SPEC §4, plus ``samples_used``, the rollouts run, at most ``--samples``: sequential
sampling stops once every verdict is clear, :mod:`kb_expect.sources.projection.sequential`;
and ``steps``), in the order the worlds were given, whatever finished first. The worlds are
shared out to ``jobs`` worker processes (at most four per processor) started with the
``spawn`` method (nothing of the parent is inherited; each worker opens its own PyBullet
client per world, so no client is ever shared across processes), also for ``jobs`` = 1,
so that a crash inside PyBullet takes down a worker, never the command. A world's numbers
depend only on the world and the settings: each sample draws its noise from its own seeded
generator, and each world is simulated in a fresh PyBullet world, so the output is the
same for any ``jobs``.

**A world that fails gives its error line** ``{"world": <file>, "error": <what>}`` and one
line ``error: <file>: <what>`` on standard error, and the other worlds go on:

* it cannot be loaded, or is refused (a bad value, more bodies than the limit, movable
  bodies that start inside one another: :mod:`kb_expect.sources.projection.world`), or
  PyBullet cannot build it: exit status 2;
* it crashes its worker process (a segmentation fault inside PyBullet): the worker is
  replaced, status 2;
* it takes longer than the **budget**, ``budget`` wall-clock seconds from the moment its
  worker started on it (:data:`BUDGET`, 120 s, by default; ``kb-expect project --budget
  S`` sets it): the parent kills the worker (a worker busy in a PyBullet step cannot
  notice anything itself) and replaces it, status 2. The budget is the last net under the
  work limits of :class:`~kb_expect.sources.projection.config.ProjectionConfig` and the
  refusal of bodies that start deep inside one another: a world within every limit can
  still take long, and no limit knows the machine. Measured on this 2-core machine: a
  bundled world or a 20-object table takes about a second at the default settings; 500
  unit boxes in an 8 × 8 × 8 lattice, each 40 cm into its neighbours (less than the
  refusal's half), take more than a minute for a single rollout (the first step's cost
  grows with the square of the contacts: :mod:`~kb_expect.sources.projection.world`);
  1,000 touching boxes side by side take 30 to 70 s a rollout. Two minutes is a hundred
  times the ordinary and short enough that such a world is reported rather than waited
  for; a world that large on purpose raises it;
* any exception inside the worker that is not an input error (a bug, ``MemoryError``)
  becomes the line ``<file>: internal error while projecting it: <Type>: <message>``,
  status 1. No traceback from a worker reaches the user.

**Why the parent keeps its own pool** instead of a ``ProcessPoolExecutor``: it must know
which world each worker is on, to kill that one worker when its budget is spent and to
name the world a crash belongs to (an executor breaks as a whole when one worker dies, and
cannot kill one). Each worker is a ``spawn`` process with one pipe to the parent; it says
``ready`` once it has imported PyBullet (so the budget counts only the world's own work),
then takes one world at a time. Workers die with the parent however it ends
(:mod:`kb_expect.sources.projection.workers`: ``PR_SET_PDEATHSIG`` on Linux), and the
parent ends them (SIGTERM, SIGKILL after 2 s) whenever it leaves :func:`run_projection`,
on an exception too: ``kb-expect``'s SIGTERM and SIGINT become exceptions, so after either
no worker and no resource tracker is left running.

**With** ``--executor ray`` (:func:`run_projection`'s ``executor="ray"``), the same
:func:`project_file` runs as Ray tasks instead (:class:`kb_expect.fleet.ray_executor.
RayExecutor`: a local Ray of ``jobs`` processors, or the cluster at ``address``), and the
lines are printed in the same input order, so the output is byte for byte that of the
process pool. Ray runs a task whose worker was lost (a crash inside PyBullet) once more;
lost twice, the world gets the crash line above (status 2). The budget is the process
pool's: a Ray task is not timed (a cluster's tasks may wait for a processor).

This module imports PyBullet only inside the functions that simulate, and Ray only when
``executor="ray"`` runs.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any, TextIO

from kb_expect.base.checks import check_number
from kb_expect.errors import InputError, KbExpectError, SourceError
from kb_expect.runtime.progress import Progress
from kb_expect.tree.display import dumps

from .workers import worker_started

__all__ = ["project_file", "run_projection", "BUDGET", "Outcome"]

BUDGET = 120.0
"""Wall-clock seconds one world may take in its worker by default (see the module
docstring); ``kb-expect project --budget S`` sets another."""

WORKERS_PER_CPU = 4
"""More workers than this many per processor are not started, whatever ``jobs`` says (the
output does not depend on the number of workers)."""

GRACE = 2.0
"""Seconds a worker is given to end after SIGTERM before it is killed."""


def project_file(path: str, config: Any, mesh_roots: Sequence[str] = ()) -> dict[str, Any]:
    """Project one world file; the SPEC §4 line, or ``{"world": path, "error": ...}``.

    ``config`` is a :class:`kb_expect.sources.projection.ProjectionConfig`. PyBullet's
    warnings are kept off standard output meanwhile (see
    :func:`kb_expect.sources.projection.world.stdout_muted`).
    """
    from kb_expect.io.world import load_world

    from .rollout import project_scene
    from .world import load_pybullet, stdout_muted

    try:
        scene = load_world(path, mesh_roots=[Path(p) for p in mesh_roots])
        load_pybullet()
        with stdout_muted():
            projection = project_scene(scene.entities(), config)
    except InputError as exc:
        return {"world": path, "error": exc.located(file=path).render()}
    except KbExpectError as exc:
        return {"world": path, "error": f"{path}: {exc}"}
    return projection.to_line(scene.name)


Task = Callable[[str, Any, Sequence[str]], dict[str, Any]]
"""What a worker does with one world: :func:`project_file`'s signature."""


@dataclass(frozen=True, slots=True)
class Outcome:
    """What became of world ``index``: its line, and the exit status it asks for (0 done,
    2 refused, crashed or over budget, 1 a bug inside the worker)."""

    index: int
    line: dict[str, Any]
    status: int


def _one_line(text: str, limit: int = 300) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else f"{text[:limit - 60]} ... {text[-50:]}"


def _warm_up() -> None:
    """Import what a world needs, so that a world's budget counts its own work only."""
    import kb_expect.io.world  # noqa: F401

    from . import rollout  # noqa: F401
    from .world import load_pybullet

    load_pybullet()


def _serve(conn: Connection, parent: int, task: Task) -> None:
    """A worker's life: die with the parent, warm up, say ``ready``, then answer each world
    sent (``(path, config, mesh_roots)``) with ``("done", line, status)`` until ``None``
    or the end of the pipe. Whatever the task raises becomes the world's error line."""
    worker_started(parent)
    with contextlib.suppress(Exception):  # the task reports what is missing, per world
        _warm_up()
    conn.send(("ready",))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        path, config, mesh_roots = job
        try:
            reply = ("done", task(path, config, mesh_roots), 0)
        except BaseException as exc:  # anything at all: this world's line, not a traceback
            reply = ("done", {"world": path, "error": f"{path}: internal error while "
                              f"projecting it: {type(exc).__name__}: {_one_line(str(exc))}"}, 1)
        try:
            conn.send(reply)
        except (OSError, ValueError):  # the parent is gone, or the line cannot be sent
            return


class _Worker:
    """One ``spawn`` worker process, its pipe, and the world it is on (if any)."""

    def __init__(self, context: Any, task: Task) -> None:
        self.conn, theirs = context.Pipe(duplex=True)
        self.process = context.Process(target=_serve, args=(theirs, os.getpid(), task),
                                       name="kb-expect:project", daemon=True)
        self.process.start()
        theirs.close()
        self.ready = False
        self.ended = False
        self.index: int | None = None
        self.since = 0.0

    def give(self, index: int, job: tuple[Any, ...]) -> None:
        self.conn.send(job)
        self.index, self.since = index, time.monotonic()

    def died(self) -> str:
        """How the process ended, in a few words."""
        self.process.join(GRACE)
        code = self.process.exitcode
        if code is not None and code < 0:
            try:
                return f"signal {signal.Signals(-code).name}"
            except ValueError:
                return f"signal {-code}"
        return f"exit status {code}"


def _end(workers: Sequence[_Worker], *, politely: bool = False) -> None:
    """End every worker: idle ones asked to stop when ``politely``, the rest (and those that
    do not stop) sent SIGTERM, then SIGKILL after :data:`GRACE` seconds. Ending a worker
    twice does nothing."""
    workers = [w for w in workers if not w.ended]
    if politely:
        for w in workers:
            if w.index is None:
                with contextlib.suppress(OSError, ValueError):
                    w.conn.send(None)
        deadline = time.monotonic() + GRACE
        for w in workers:
            if w.index is None:
                w.process.join(max(0.0, deadline - time.monotonic()))
    for w in workers:
        if w.process.is_alive():
            w.process.terminate()
    deadline = time.monotonic() + GRACE
    for w in workers:
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.process.is_alive():
            w.process.kill()
            w.process.join(GRACE)
        w.conn.close()
        with contextlib.suppress(ValueError):  # still running after SIGKILL: left to init
            w.process.close()
        w.ended = True


def _crashed(path: str, how: str = "") -> dict[str, Any]:
    how = f", {how}" if how else ""
    return {"world": path, "error": f"{path}: the worker process died while projecting it "
                                    f"(PyBullet crashed on this world{how})"}


def _over_budget(path: str, budget: float) -> dict[str, Any]:
    return {"world": path, "error": f"{path}: projecting it took longer than the budget of "
                                    f"{budget:g} s, so its worker was ended (--budget sets "
                                    "the budget)"}


def _finished(paths: Sequence[str], config: Any, jobs: int, mesh_roots: Sequence[str],
              task: Task, budget: float,
              stop: Any = None) -> Generator[Outcome, None, None]:
    """An :class:`Outcome` for every world, as they finish, from at most ``jobs`` worker
    processes (see the module docstring). Every worker has ended when this returns, or
    when it is closed or interrupted. ``stop``, if given, is anything
    :func:`multiprocessing.connection.wait` waits on (an object with ``fileno()``): once it
    is readable, the workers are ended and no more outcomes come."""
    context = multiprocessing.get_context("spawn")
    todo = deque(range(len(paths)))
    size = max(1, min(jobs, len(paths), WORKERS_PER_CPU * (os.cpu_count() or 1)))
    roots = tuple(mesh_roots)
    workers: list[_Worker] = []
    false_starts = 0
    try:
        while todo or any(w.index is not None for w in workers):
            busy = sum(w.index is not None for w in workers)
            while len(workers) < min(size, busy + len(todo)):
                workers.append(_Worker(context, task))
            for w in workers:
                if w.ready and w.index is None and todo:
                    i = todo.popleft()
                    w.give(i, (paths[i], config, roots))
            now = time.monotonic()
            left = [w.since + budget - now for w in workers if w.index is not None]
            ready = set(wait([w.conn for w in workers] + [w.process.sentinel for w in workers]
                             + ([stop] if stop is not None else []),
                             max(0.0, min(left)) if left else None))
            if stop is not None and stop in ready:
                return  # the finally below ends every worker
            for w in list(workers):
                if w.conn in ready:
                    try:
                        message = w.conn.recv()
                    except (EOFError, OSError):  # it died: below
                        pass
                    else:
                        if message[0] == "ready":
                            w.ready, false_starts = True, 0
                        else:
                            index, w.index = w.index, None
                            assert index is not None
                            yield Outcome(index, message[1], message[2])
                        continue
                elif w.process.sentinel not in ready:
                    continue
                workers.remove(w)  # it died
                how = w.died()
                _end([w])
                if w.index is not None:
                    yield Outcome(w.index, _crashed(paths[w.index], how), 2)
                elif not w.ready:
                    false_starts += 1
                    if false_starts >= 3:
                        raise SourceError(f"cannot start a worker process for the "
                                          f"projection: it ended at once ({how})")
            now = time.monotonic()
            for w in list(workers):
                if w.index is not None and now - w.since >= budget:
                    workers.remove(w)
                    _end([w])
                    yield Outcome(w.index, _over_budget(paths[w.index], budget), 2)
        _end(workers, politely=True)
    finally:
        _end(workers)


def _results(paths: Sequence[str], config: Any, jobs: int, mesh_roots: Sequence[str],
             done: Callable[[], None], task: Task = project_file,
             budget: float = BUDGET, stop: Any = None) -> Generator[Outcome, None, None]:
    """The outcomes of ``paths`` in input order; ``done`` is called as each world
    finishes. ``stop``: see :func:`_finished`."""
    ready: dict[int, Outcome] = {}
    next_out = 0
    with contextlib.closing(_finished(paths, config, jobs, mesh_roots, task,
                                      budget, stop)) as finished:
        for outcome in finished:
            ready[outcome.index] = outcome
            done()
            while next_out in ready:
                yield ready.pop(next_out)
                next_out += 1


def _project_item(item: tuple[str, Any, Sequence[str]]) -> dict[str, Any]:
    """:func:`project_file` on one ``(path, config, mesh_roots)``: a Ray task's work."""
    return project_file(*item)


def _ray_results(paths: Sequence[str], config: Any, jobs: int, mesh_roots: Sequence[str],
                 done: Callable[[], None], address: str | None = None,
                 task: Callable[[Any], dict[str, Any]] = _project_item
                 ) -> Generator[Outcome, None, None]:
    """The outcomes of ``paths`` in input order, from Ray tasks (see the module
    docstring); ``done`` is called as each world finishes. ``task`` is called with
    ``(path, config, mesh_roots)``."""
    from kb_expect.fleet.executor import Failed, in_order
    from kb_expect.fleet.ray_executor import RayExecutor

    items = [(p, config, tuple(mesh_roots)) for p in paths]
    with RayExecutor(jobs, address=address) as executor, \
            contextlib.closing(executor.run(task, items)) as finished:
        for outcome in in_order(finished, done=lambda _: done()):
            path = paths[outcome.index]
            if not isinstance(outcome, Failed):
                yield Outcome(outcome.index, outcome.value, 0)
            elif outcome.lost:
                yield Outcome(outcome.index, _crashed(path, outcome.error), 2)
            else:
                yield Outcome(outcome.index, {"world": path, "error": f"{path}: internal "
                                              f"error while projecting it: {outcome.error}"}, 1)


def _text(line: dict[str, Any]) -> str:
    """A readable line for a terminal."""
    if "error" in line:
        return f"{line['world']}: error: {line['error']}"
    moving = [f"{id} {o['p_moved']:.2f} ({o['mean_displacement']:.3f} m)"
              for id, o in line["objects"].items() if o["p_moved"] > 0]
    head = (f"{line['world']}: p_any_moved {line['p_any_moved']:.2f}, normality "
            f"{line['normality']:.2f} ({line['samples_used']} of {line['samples']} samples)")
    return head + (": " + ", ".join(moving) if moving else ": nothing moves")


def run_projection(paths: Sequence[str], config: Any, *, jobs: int = 1,
                   budget: float | None = None, mesh_roots: Sequence[str] = (),
                   json_lines: bool = True, out: TextIO, err: TextIO,
                   progress: bool | None = None, executor: str = "process",
                   address: str | None = None) -> int:
    """Project every world, print one line each in input order; return the exit status
    (0, or 2 if any world failed, 1 if one failed of a bug). ``budget`` is each world's
    wall-clock budget in seconds (default :data:`BUDGET`; the process pool's only).
    ``progress=None`` draws the bar only when ``err`` is a terminal. ``executor``:
    ``"process"`` (the pool of this module) or ``"ray"`` (Ray tasks, on a local Ray or the
    cluster at ``address``; see the module docstring)."""
    budget = BUDGET if budget is None else check_number(budget, "budget", positive=True)
    if executor not in ("process", "ray"):
        raise InputError(f"must be one of process, ray, got {executor!r}", field="--executor")
    if address is not None and executor != "ray":
        raise InputError("is for --executor ray only (the process pool runs on this "
                         "machine)", field="--address")
    errors: list[str] = []
    status = 0
    with Progress(len(paths), stream=err, enabled=progress, label="project",
                  leave=False) as bar, \
            contextlib.closing(
                _results(list(paths), config, jobs, mesh_roots, bar.update, budget=budget)
                if executor == "process" else
                _ray_results(list(paths), config, jobs, mesh_roots, bar.update,
                             address=address)) as outcomes:
        for outcome in outcomes:
            line = outcome.line
            failed = outcome.status or (2 if "error" in line else 0)
            status = max(status, failed, key=lambda s: (s == 1, s))  # 1 over 2 over 0
            if "error" in line:
                errors.append(f"error: {line['error']}")
                if not bar.enabled:  # under a bar, the errors follow once it is erased
                    print(errors[-1], file=err, flush=True)
            print(dumps(line) if json_lines else _text(line), file=out, flush=True)
    if bar.enabled:
        for message in errors:
            print(message, file=err, flush=True)
    return status
