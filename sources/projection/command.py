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
* it crashes its worker process (a segmentation fault inside PyBullet) twice: the worker
  is replaced and the world run once more, then reported, status 2;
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

**The pool** is the framework's :class:`~kb_expect.fleet.process.ProcessExecutor` (the one
``kb-expect batch`` uses), which knows which world each worker is on, to kill that one
worker when its budget is spent and to name the world a crash belongs to (a
``ProcessPoolExecutor`` breaks as a whole when one worker dies, and cannot kill one). The
projection asks it for three things more than ``batch`` does: a worker imports PyBullet
before it says ``ready`` (its ``warm_up``: so the budget counts only the world's own
work), and the ``budget``. A world whose worker was lost (a crash inside PyBullet, a
killed process) is run once more in a fresh worker, as with Ray, and reported if it is
lost again. Workers die with the parent however it ends (:mod:`kb_expect.fleet.workers`:
``PR_SET_PDEATHSIG`` on Linux), and the parent ends them (SIGTERM, SIGKILL after 2 s)
whenever it leaves :func:`run_projection`, on an exception too: ``kb-expect``'s SIGTERM
and SIGINT become exceptions, so after either no worker and no resource tracker is left
running. The service's projection jobs (:mod:`kb_expect.sources.projection.jobs`) run the
same pool, given their job's cancel event as its ``stop``.

**With** ``--executor ray`` (:func:`run_projection`'s ``executor="ray"``), the same
:func:`project_file` runs as Ray tasks instead (:class:`kb_expect.fleet.ray_executor.
RayExecutor`: a local Ray of ``jobs`` processors, or the cluster at ``address``), and the
lines are printed in the same input order, so the output is byte for byte that of the
process pool. Ray runs a task whose worker was lost (a crash inside PyBullet) once more;
lost twice, the world gets the crash line above (status 2). The budget is the process
pool's: a Ray task is not timed (a cluster's tasks may wait for a processor).

**Resuming** (``--resume OUT``, :func:`run_projection`'s ``resume``) continues a run
whose output, ``kb-expect project WORLD... > OUT``, a kill or a crash cut short, with
either executor. Since the lines are written in input order, one a world, the complete
lines of OUT are those of the first worlds: line ``k`` must be the line of the ``k``-th
WORLD (an error line's ``world`` is the file as given, a result line's the world's
``name``, read from the file without building the world), else the command refuses OUT
(exit status 2, ``OUT:k: is the line of 'a', not of b.json: not a run of these inputs``)
and leaves it as it was. A last line without its line break (killed while writing it) is
cut off OUT and its world projected again. The worlds after the kept lines are projected
and their lines appended to OUT (standard output gets nothing; their errors go to
standard error as always), so that OUT ends, byte for byte, as the output of one
uninterrupted run; a complete OUT is left alone, and a missing one is started. The exit
status is that of all the lines, the kept ones too. The reading is ``kb-expect batch
--resume``'s (:func:`kb_expect.fleet.run.read_results`).

This module imports PyBullet only inside the functions that simulate, and Ray only when
``executor="ray"`` runs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from kb_expect.base.checks import check_number
from kb_expect.base.files import os_problem
from kb_expect.errors import InputError, KbExpectError
from kb_expect.fleet import executor as fleet
from kb_expect.runtime.progress import Progress
from kb_expect.tree.display import dumps

__all__ = ["project_file", "run_projection", "BUDGET", "Outcome"]

BUDGET = 120.0
"""Wall-clock seconds one world may take in its worker by default (see the module
docstring); ``kb-expect project --budget S`` sets another."""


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


def _warm_up() -> None:
    """Import what a world needs, so that a world's budget counts its own work only."""
    import kb_expect.io.world  # noqa: F401

    from . import rollout  # noqa: F401
    from .world import load_pybullet

    load_pybullet()


_INTERNAL = "internal error while projecting it"
"""What the error line of a bug inside the worker says after its file (exit status 1)."""


def _status(line: dict[str, Any]) -> int:
    """The exit status a line asks for, read off the line itself (for the lines of an
    earlier run that ``resume`` keeps): 0, 2 for an error line, 1 for an internal error's
    (see :func:`_outcome`)."""
    if "error" not in line:
        return 0
    return 1 if f": {_INTERNAL}: " in str(line["error"]) else 2


def _worst(a: int, b: int) -> int:
    """The exit status of two together: 1 (a bug) over 2 (a failed world) over 0."""
    return max(a, b, key=lambda s: (s == 1, s))


def _crashed(path: str, how: str = "") -> dict[str, Any]:
    how = f", {how}" if how else ""
    return {"world": path, "error": f"{path}: the worker process died while projecting it "
                                    f"(PyBullet crashed on this world{how})"}


def _over_budget(path: str, budget: float) -> dict[str, Any]:
    return {"world": path, "error": f"{path}: projecting it took longer than the budget of "
                                    f"{budget:g} s, so its worker was ended (--budget sets "
                                    "the budget)"}


class _Unpacked:
    """``task`` called with one item, a ``(path, config, mesh_roots)``: the function the
    executors run (picklable when ``task`` is)."""

    __slots__ = ("task",)

    def __init__(self, task: Task) -> None:
        self.task = task

    def __call__(self, item: tuple[str, Any, Sequence[str]]) -> dict[str, Any]:
        return self.task(*item)


def _outcome(outcome: fleet.Outcome, path: str) -> Outcome:
    """An executor's outcome for the world at ``path`` as its line and exit status: the
    line the task gave (0), the crash line for a lost worker or the budget's line (2), an
    internal error's line for whatever the task raised (1)."""
    if isinstance(outcome, fleet.OverBudget):
        return Outcome(outcome.index, _over_budget(path, outcome.budget), 2)
    if isinstance(outcome, fleet.Failed) and outcome.lost:
        return Outcome(outcome.index, _crashed(path, outcome.how or outcome.error), 2)
    if isinstance(outcome, fleet.Failed):
        return Outcome(outcome.index, {"world": path, "error": f"{path}: {_INTERNAL}: "
                                                               f"{outcome.error}"}, 1)
    return Outcome(outcome.index, outcome.value, 0)


def _results(paths: Sequence[str], config: Any, jobs: int, mesh_roots: Sequence[str],
             done: Callable[[], None], task: Task = project_file,
             budget: float = BUDGET, stop: Any = None) -> Generator[Outcome, None, None]:
    """The outcomes of ``paths`` in input order, from at most ``jobs`` worker processes of
    a :class:`~kb_expect.fleet.process.ProcessExecutor` (see the module docstring: a
    crashed world is reported at once, not run again; a world over ``budget`` seconds has
    its worker killed); ``done`` is called as each world finishes. ``stop``, if given, is
    anything :func:`multiprocessing.connection.wait` waits on (an object with
    ``fileno()``): once it is readable, the workers are ended and no more outcomes come.
    Every worker has ended when this returns, or when it is closed or interrupted."""
    from kb_expect.fleet.process import ProcessExecutor

    items = [(p, config, tuple(mesh_roots)) for p in paths]
    pool = ProcessExecutor(jobs, retries=fleet.RETRIES, budget=budget, warm_up=_warm_up,
                           name="kb-expect:project", purpose="the projection")
    with pool, contextlib.closing(pool.run(_Unpacked(task), items, stop=stop)) as finished:
        for outcome in fleet.in_order(finished, done=lambda _: done()):
            yield _outcome(outcome, paths[outcome.index])


def _ray_results(paths: Sequence[str], config: Any, jobs: int, mesh_roots: Sequence[str],
                 done: Callable[[], None], address: str | None = None,
                 task: Task = project_file) -> Generator[Outcome, None, None]:
    """The outcomes of ``paths`` in input order, from Ray tasks (see the module
    docstring); ``done`` is called as each world finishes."""
    from kb_expect.fleet.ray_executor import RayExecutor

    items = [(p, config, tuple(mesh_roots)) for p in paths]
    with RayExecutor(jobs, address=address) as executor, \
            contextlib.closing(executor.run(_Unpacked(task), items)) as finished:
        for outcome in fleet.in_order(finished, done=lambda _: done()):
            yield _outcome(outcome, paths[outcome.index])


def _text(line: dict[str, Any]) -> str:
    """A readable line for a terminal."""
    if "error" in line:
        return f"{line['world']}: error: {line['error']}"
    moving = [f"{id} {o['p_moved']:.2f} ({o['mean_displacement']:.3f} m)"
              for id, o in line["objects"].items() if o["p_moved"] > 0]
    head = (f"{line['world']}: p_any_moved {line['p_any_moved']:.2f}, normality "
            f"{line['normality']:.2f} ({line['samples_used']} of {line['samples']} samples)")
    return head + (": " + ", ".join(moving) if moving else ": nothing moves")


def _world_name(path: str) -> str | None:
    """The ``world`` of the result line of the world file at ``path``: the name the file
    gives, else its stem (as :func:`kb_expect.io.world.load_world` names the scene), read
    without building the world; ``None`` when the file cannot be read for one (its line
    can then only be an error line)."""
    from kb_expect.io.world import read_document

    try:
        doc = read_document(Path(path))
    except (KbExpectError, OSError):
        return None
    name = doc.get("name", Path(path).stem) if isinstance(doc, Mapping) else None
    return name if isinstance(name, str) and name else None


def _resumed(out: Path, paths: Sequence[str]) -> list[dict[str, Any]]:
    """The complete lines of ``out``, an interrupted run's output over ``paths``: line
    ``k`` must be the line of ``paths[k - 1]`` (an error line's ``world`` is the path, a
    result line's the world's name: :func:`_world_name`), else an :class:`InputError`
    names the line and ``out`` is left as it was; a half-written last line is cut off the
    file (:func:`kb_expect.fleet.run.read_results`)."""
    from kb_expect.fleet.run import read_results

    def check(number: int, line: dict[str, Any]) -> None:
        if number > len(paths):
            raise InputError(f"is a line past the last of the {len(paths)} inputs: not a "
                             "run of these inputs", file=str(out), line=number)
        path, world = paths[number - 1], line["world"]
        if world != (path if "error" in line else _world_name(path)):
            raise InputError(f"is the line of {world!r}, not of {path}: not a run of these "
                             "inputs", file=str(out), line=number)

    return read_results(out, key="world", command="kb-expect project", check=check)


def run_projection(paths: Sequence[str], config: Any, *, jobs: int = 1,
                   budget: float | None = None, mesh_roots: Sequence[str] = (),
                   json_lines: bool = True, out: TextIO, err: TextIO,
                   progress: bool | None = None, executor: str = "process",
                   address: str | None = None,
                   resume: str | os.PathLike[str] | None = None) -> int:
    """Project every world, print one line each in input order; return the exit status
    (0, or 2 if any world failed, 1 if one failed of a bug). ``budget`` is each world's
    wall-clock budget in seconds (default :data:`BUDGET`; the process pool's only).
    ``progress=None`` draws the bar only when ``err`` is a terminal. ``executor``:
    ``"process"`` (the pool of this module) or ``"ray"`` (Ray tasks, on a local Ray or the
    cluster at ``address``; see the module docstring).

    ``resume`` (``--resume OUT``) names the JSON lines of an earlier run over the same
    ``paths`` that was cut short (see the module docstring): its lines are kept, the
    worlds after them projected, and their lines appended to it instead of printed on
    ``out`` (which gets nothing); the status is that of all the lines, old and new."""
    budget = BUDGET if budget is None else check_number(budget, "budget", positive=True)
    fleet.check_executor(executor, address)
    status = 0
    todo = list(paths)
    with contextlib.ExitStack() as stack:
        if resume is not None:
            if not json_lines:
                raise InputError("continues a file of JSON lines: it cannot go with "
                                 "--format text", field="--resume")
            kept = _resumed(Path(resume), todo)
            for line in kept:
                status = _worst(status, _status(line))
            todo = todo[len(kept):]
            try:
                out = stack.enter_context(open(resume, "a", encoding="utf-8"))
            except OSError as exc:
                raise InputError(f"{resume}: cannot be written: {os_problem(exc)}",
                                 field="--resume") from None
        if todo:
            status = _worst(status, _project(todo, config, jobs=jobs, budget=budget,
                                             mesh_roots=mesh_roots, json_lines=json_lines,
                                             out=out, err=err, progress=progress,
                                             executor=executor, address=address))
    return status


def _project(paths: list[str], config: Any, *, jobs: int, budget: float,
             mesh_roots: Sequence[str], json_lines: bool, out: TextIO, err: TextIO,
             progress: bool | None, executor: str, address: str | None) -> int:
    """:func:`run_projection`'s work once its options are checked: every world of
    ``paths`` projected, its line printed on ``out``; the exit status."""
    status = 0
    with Progress(len(paths), stream=err, enabled=progress, label="project",
                  leave=False) as bar, \
            contextlib.closing(
                _results(paths, config, jobs, mesh_roots, bar.update, budget=budget)
                if executor == "process" else
                _ray_results(paths, config, jobs, mesh_roots, bar.update,
                             address=address)) as outcomes:
        for outcome in outcomes:
            line = outcome.line
            status = _worst(status, outcome.status or (2 if "error" in line else 0))
            if "error" in line:  # under a bar, once the bar is erased
                bar.message(f"error: {line['error']}")
            print(dumps(line) if json_lines else _text(line), file=out, flush=True)
    return status
