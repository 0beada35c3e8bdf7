"""``kb-expect project``: offline physics projection of many worlds, in parallel processes.

The command belongs to the projection source: the framework's CLI only wires it in (it
imports this module when the command runs), and no other framework module imports it.

Each world file is loaded, simulated forward by the ``projection`` source's Monte-Carlo
projection (:mod:`kb_expect.sources.projection.rollout`) and reported as one JSON line
(SPEC §4), in the order the worlds were given, whatever finished first. The worlds are
shared out to ``jobs`` worker processes started with the ``spawn`` method (nothing of the
parent is inherited; each worker opens its own PyBullet client per world, so no client is
ever shared across processes), also for ``jobs`` = 1, so that a crash inside PyBullet
takes down a worker, never the command. A world's numbers depend only on the world and the
settings: each sample draws its noise from its own seeded generator, and each world is
simulated in a fresh PyBullet world, so the output is the same for any ``jobs``.

A world that cannot be loaded, that PyBullet cannot build (a mesh it cannot read), or that
crashes its worker process, gives the line ``{"world": <file>, "error": <what>}`` and one
line ``error: <file>: <what>`` on standard error; the other worlds go on, and the exit
status is then 2.

This module imports PyBullet only inside the functions that simulate.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TextIO

from kb_expect.display import dumps
from kb_expect.errors import InputError, KbExpectError
from kb_expect.progress import Progress

__all__ = ["project_file", "run_projection"]


def project_file(path: str, config: Any, mesh_roots: Sequence[str] = ()) -> dict[str, Any]:
    """Project one world file; the SPEC §4 line, or ``{"world": path, "error": ...}``.

    ``config`` is a :class:`kb_expect.sources.projection.ProjectionConfig`. PyBullet's
    warnings are kept off standard output meanwhile (see
    :func:`kb_expect.sources.projection.world.stdout_muted`).
    """
    from kb_expect.world import load_world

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


def _crashed(path: str) -> dict[str, Any]:
    return {"world": path, "error": f"{path}: the worker process died while projecting it "
                                    "(PyBullet crashed on this world)"}


def _finished(paths: Sequence[str], config: Any, jobs: int, mesh_roots: Sequence[str],
              task: Task) -> Iterator[tuple[int, dict[str, Any]]]:
    """(index, line) for every world, as they finish, from ``jobs`` worker processes.

    A world that crashes its worker (a segmentation fault inside PyBullet) breaks the
    pool, and every world not finished then fails with it. Those are run again, one
    worker at a time: in a pool of one worker the worlds run in order, so the first that
    fails is the one that crashed it. It gets an error line; the others go on.
    """
    context = multiprocessing.get_context("spawn")
    todo = list(range(len(paths)))
    workers = min(jobs, len(todo))
    while todo:
        broken: list[int] = []
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers,
                                                    mp_context=context) as pool:
            futures = {pool.submit(task, paths[i], config, tuple(mesh_roots)): i
                       for i in todo}
            try:
                for f in concurrent.futures.as_completed(futures):
                    try:
                        line = f.result()
                    except concurrent.futures.process.BrokenProcessPool:
                        broken.append(futures[f])
                        continue
                    yield futures[f], line
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
        broken.sort()
        if broken and workers == 1:
            yield broken[0], _crashed(paths[broken[0]])
            broken = broken[1:]
        todo, workers = broken, 1


def _results(paths: Sequence[str], config: Any, jobs: int, mesh_roots: Sequence[str],
             done: Callable[[], None], task: Task = project_file
             ) -> Iterator[dict[str, Any]]:
    """The lines of ``paths`` in input order; ``done`` is called as each world finishes."""
    ready: dict[int, dict[str, Any]] = {}
    next_out = 0
    for i, line in _finished(paths, config, jobs, mesh_roots, task):
        ready[i] = line
        done()
        while next_out in ready:
            yield ready.pop(next_out)
            next_out += 1


def _text(line: dict[str, Any]) -> str:
    """A readable line for a terminal."""
    if "error" in line:
        return f"{line['world']}: error: {line['error']}"
    moving = [f"{id} {o['p_moved']:.2f} ({o['mean_displacement']:.3f} m)"
              for id, o in line["objects"].items() if o["p_moved"] > 0]
    head = (f"{line['world']}: p_any_moved {line['p_any_moved']:.2f}, normality "
            f"{line['normality']:.2f}")
    return head + (": " + ", ".join(moving) if moving else ": nothing moves")


def run_projection(paths: Sequence[str], config: Any, *, jobs: int = 1,
                   mesh_roots: Sequence[str] = (), json_lines: bool = True,
                   out: TextIO, err: TextIO, progress: bool | None = None) -> int:
    """Project every world, print one line each in input order; return the exit status
    (2 if any world failed). ``progress=None`` draws the bar only when ``err`` is a
    terminal."""
    errors: list[str] = []
    with Progress(len(paths), stream=err, enabled=progress, label="project",
                  leave=False) as bar:
        for line in _results(list(paths), config, jobs, mesh_roots, bar.update):
            if "error" in line:
                errors.append(f"error: {line['error']}")
                if not bar.enabled:  # under a bar, the errors follow once it is erased
                    print(errors[-1], file=err, flush=True)
            print(dumps(line) if json_lines else _text(line), file=out, flush=True)
    if bar.enabled:
        for message in errors:
            print(message, file=err, flush=True)
    return 2 if errors else 0
