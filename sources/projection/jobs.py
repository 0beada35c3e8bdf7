"""The ``project`` job kind: ``kb-expect project`` as a job of the reasoning service.

``POST /project`` (SPEC §6) hands its body to this kind through the entry-point group
``kb_expect.jobs`` (:mod:`kb_expect.plugins.jobs`), so the service names no source::

    [project.entry-points."kb_expect.jobs"]
    project = "kb_expect.sources.projection.jobs:ProjectionJob"

It is the command's own code, :mod:`kb_expect.sources.projection.command`: the same
:class:`~kb_expect.sources.projection.config.ProjectionConfig` checks, the same ``spawn``
worker processes with their per-world budget, and the same result lines, byte for byte
for the same worlds and seed (``samples_used`` and ``steps`` included), in the order the
worlds were given. What differs is where the worlds come from: they are SPEC §2 worlds as
JSON in the request, not files, so

* a world's error line names it ``worlds[<index>]`` where the command names its file, and
  a world that the framework refuses (a bad field) refuses the whole request instead, the
  field named as ``worlds[2].entities[0].mass``; what only the simulation finds (bodies
  that start inside one another, a crash, the budget) is that world's error line, as in
  the command, and the other worlds go on;
* a world's mesh files may come only from the host's ``mesh_roots`` (the service's
  ``--data`` folder), relative paths from the first of them; never from anywhere else on
  the server, and a world without ``name`` is called ``world``.

Parameters (:meth:`ProjectionJob.check`): ``worlds`` (1 to :data:`MAX_WORLDS`),
``horizon`` (2.0 s), ``samples`` (16), ``seed`` (0), ``budget`` (each world's wall-clock
seconds, :data:`~kb_expect.sources.projection.command.BUDGET`), and the host's
``mesh_roots`` and ``workers`` (1). Cancelling ends every worker process at once (SIGTERM,
then SIGKILL after two seconds), and no more lines come.

This module is imported when the service starts, so it imports nothing heavy: PyBullet
and the projection's modules come in when a job runs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kb_expect.base.checks import check_int, check_number
from kb_expect.base.files import check_folder
from kb_expect.errors import InputError, KbExpectError
from kb_expect.plugins.jobs import Cancel, Emit

__all__ = ["ProjectionJob", "MAX_WORLDS"]

MAX_WORLDS = 256
"""The most worlds one job may project."""

_FIELDS = {"worlds", "horizon", "samples", "seed", "budget", "mesh_roots", "workers"}


def _anchor(mesh_roots: Sequence[str]) -> Path | None:
    """The file a request's world is parsed as if it came from: inside the first mesh root,
    so relative mesh paths start there (its stem, ``world``, is the default name)."""
    return Path(mesh_roots[0]) / "world" if mesh_roots else None


def _parse(doc: Any, label: str, mesh_roots: Sequence[str]) -> Any:
    """The scene graph of world ``doc`` (types checked as the command checks them), or
    InputError naming ``label`` and the field, never a path of the server."""
    from kb_expect.io.world import parse_world
    from kb_expect.ontology.hierarchy import default_ontology

    try:
        return parse_world(doc, file=_anchor(mesh_roots), ontology=default_ontology(),
                           mesh_roots=[Path(p) for p in mesh_roots])
    except InputError as exc:
        field = f"{label}.{exc.field}" if exc.field else label
        raise InputError(exc.message, field=field) from None


@dataclass(frozen=True)
class _WorldTask:
    """What a worker does with one world of the job: the command's
    :func:`~kb_expect.sources.projection.command.project_file`, for a world given as JSON.
    ``label`` is ``worlds[<index>]``; the worker gets the worlds when it starts."""

    worlds: tuple[Any, ...]

    def __call__(self, label: str, config: Any, mesh_roots: Sequence[str]) -> dict[str, Any]:
        from .rollout import project_scene
        from .world import load_pybullet, stdout_muted

        index = int(label[len("worlds["):-1])
        try:
            scene = _parse(self.worlds[index], label, mesh_roots)
            load_pybullet()
            with stdout_muted():
                projection = project_scene(scene.entities(), config)
        except InputError as exc:
            return {"world": label, "error": exc.located(file=label).render()}
        except KbExpectError as exc:
            return {"world": label, "error": f"{label}: {exc}"}
        line: dict[str, Any] = projection.to_line(scene.name)
        return line


class ProjectionJob:
    """The ``project`` job kind (see the module docstring): a
    :class:`kb_expect.plugins.jobs.JobKind`."""

    def check(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """The job's parameters with the defaults filled in, every world parsed once here so
        that a bad one refuses the request; InputError naming the field otherwise."""
        from .command import BUDGET
        from .config import ProjectionConfig

        if not isinstance(params, Mapping):
            raise InputError(f"must be an object, got {type(params).__name__}", field="body")
        for key in params:
            if key not in _FIELDS:
                raise InputError(f"unknown field (expected {', '.join(sorted(_FIELDS))})",
                                 field=str(key))
        roots = params.get("mesh_roots", ())
        if isinstance(roots, (str, bytes)) or not isinstance(roots, Sequence):
            raise InputError("must be a list of folders", field="mesh_roots")
        roots = [str(check_folder(r, "mesh_roots")) for r in roots]
        workers = check_int(params.get("workers", 1), "workers", minimum=1)
        budget = check_number(params.get("budget", BUDGET), "budget", positive=True)
        config = ProjectionConfig(horizon=params.get("horizon", 2.0),
                                  samples=params.get("samples", 16),
                                  seed=params.get("seed", 0))
        worlds = params.get("worlds")
        if not isinstance(worlds, list):
            raise InputError(f"must be a list of worlds, got {type(worlds).__name__}",
                             field="worlds")
        if not 1 <= len(worlds) <= MAX_WORLDS:
            raise InputError(f"must hold 1 to {MAX_WORLDS} worlds, got {len(worlds)}",
                             field="worlds")
        for i, doc in enumerate(worlds):
            _parse(doc, f"worlds[{i}]", roots)
        return {"worlds": list(worlds), "horizon": config.horizon, "samples": config.samples,
                "seed": config.seed, "budget": budget, "mesh_roots": roots,
                "workers": workers}

    def total(self, params: Mapping[str, Any]) -> int:
        """One result a world."""
        return len(params["worlds"])

    def run(self, params: Mapping[str, Any], emit: Emit, cancelled: Cancel,
            progress: Callable[[], None]) -> None:
        """Project the worlds in ``params["workers"]`` worker processes, emitting their
        lines in input order; every worker has ended when this returns, also when
        ``cancelled`` was set."""
        from .command import _results
        from .config import ProjectionConfig

        if cancelled.is_set():
            return
        config = ProjectionConfig(horizon=params["horizon"], samples=params["samples"],
                                  seed=params["seed"])
        labels = [f"worlds[{i}]" for i in range(len(params["worlds"]))]
        outcomes = _results(labels, config, params["workers"], params["mesh_roots"],
                            progress, task=_WorldTask(tuple(params["worlds"])),
                            budget=params["budget"], stop=cancelled)
        try:
            for outcome in outcomes:
                emit(outcome.line)
        finally:
            outcomes.close()
