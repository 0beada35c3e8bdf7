"""The projector: runs the source's projections in the background, taken up at fixed points.

One :class:`Projector` belongs to one :class:`~kb_expect.sources.projection.ProjectionSource`
and serves all of its expectations. Its policy:

* **When to project.** At a validation, the projector starts a new projection when there is
  none yet, when the scene's structure changed (``structure``: something added or removed)
  since the current projection started, or when a movable body is more than the moved
  tolerance (2 cm / 5°) away from the pose the current projection started from. Never on
  every tick: a scene at rest is projected once.
* **Where.** In the background, on the source's own single worker thread
  (``ThreadPoolExecutor(max_workers=1)``), which keeps one PyBullet world and rebuilds it
  only when the structure changed. The job reads a snapshot of the entity records taken
  at the validation that started it (records are immutable), never the live scene.
* **When a result is taken up.** Deterministically: a projection started at validation k
  is joined (waiting for it if it has not finished) at the next validation in which any of
  the source's expectations is validated, and the source's expectations are due at that
  validation (:class:`ProjectionDue`). Whether a result is taken up therefore never depends
  on how fast the machine is, and ``replay`` gives the same lines on every run. The first
  projection of a scene is waited for at once when ``wait_for_first`` is set (the default);
  otherwise the expectations are unknown (``unready``) until the next validation.
* **Validations in between** are judged against the current projection: an object that
  has just fallen is judged against the projection made before it fell, and a new
  projection, started from where it lies now, is taken up at the next validation.

PyBullet does not release the GIL while it steps, so the background thread shares the
interpreter with the monitor (it runs between the monitor's bytecodes, in slices of the
interpreter's switch interval): it keeps the monitor responsive, not faster. The job runs
only when the scene changed in a way that matters, which is what keeps its cost low.

A projection that fails (PyBullet cannot build a body) is reported by every expectation of
the source as unknown with status ``failed`` and the reason, until the structure changes.
"""

from __future__ import annotations

import concurrent.futures
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from kb_expect.errors import KbExpectError
from kb_expect.expectation import SceneView
from kb_expect.scene import Entity

from .config import ProjectionConfig
from .rollout import Projection, project
from .world import BulletWorld, load_pybullet

__all__ = ["Projector", "ProjectionDue", "Taken"]


@dataclass(frozen=True, slots=True)
class Taken:
    """A projection as the expectations see it: the result (or why there is none), the
    scene time and revision at which it was started, and its sequence number."""

    projection: Projection | None
    failure: str | None
    started_at: float
    revision: int
    number: int


def _structure(entities: Sequence[Entity]) -> tuple[Any, ...]:
    """What the PyBullet world is built from, apart from the poses."""
    return tuple((e.id, e.shape, e.mass, e.friction) for e in entities)


class Projector:
    """Runs and hands out the projections of one scene (see the module docstring)."""

    def __init__(self, config: ProjectionConfig) -> None:
        self.config = config
        self._executor: concurrent.futures.ThreadPoolExecutor | None = None
        self._world: BulletWorld | None = None       # touched by the worker thread only
        self._built_for: tuple[Any, ...] | None = None
        self._pending: tuple[concurrent.futures.Future[Projection], float, int] | None = None
        self._current: Taken | None = None
        self._taken_at = float("-inf")                 # scene time a result was taken up
        self._stepped: tuple[int, float] | None = None  # (revision, t) of the last step
        self._count = 0

    # -- the worker's side -------------------------------------------------------------------
    def _run(self, entities: Sequence[Entity]) -> Projection:
        cfg = self.config
        key = _structure(entities)
        if self._world is None or key != self._built_for:
            if self._world is not None:
                self._world.close()
                self._world = None
            self._world = BulletWorld(entities, time_step=cfg.time_step,
                                      solver_iterations=cfg.solver_iterations,
                                      gravity=cfg.gravity,
                                      default_friction=cfg.default_friction,
                                      floor_friction=cfg.floor_friction)
            self._built_for = key
        world = self._world
        return project(world, {e.id: e.pose for e in entities if e.id in world.bodies}, cfg)

    # -- the monitor's side ------------------------------------------------------------------
    @property
    def pending(self) -> bool:
        """Whether a projection was started and not yet taken up."""
        return self._pending is not None

    def due_since(self, last_time: float) -> bool:
        """Whether an expectation last validated at ``last_time`` must be validated again:
        a projection waits to be taken up, or one was taken up since."""
        return self._pending is not None or self._taken_at >= last_time

    def _take(self) -> None:
        assert self._pending is not None
        future, started_at, revision = self._pending
        self._pending = None
        self._count += 1
        try:
            self._current = Taken(future.result(), None, started_at, revision, self._count)
        except KbExpectError as exc:
            self._current = Taken(None, str(exc), started_at, revision, self._count)

    def _needs_projection(self, scene: SceneView) -> bool:
        current = self._current
        if current is None:
            return True
        if "structure" in scene.changes_since(current.revision):
            return True
        if current.projection is None:
            return False  # a failed world is tried again when its structure changes
        cfg = self.config
        for id, start in current.projection.start.items():
            d, a = start.distance(scene.entity(id).pose)
            if d > cfg.moved_distance or a > cfg.moved_angle:
                return True
        return False

    def step(self, scene: SceneView, t: float) -> Taken | None:
        """The projection the expectations judge by at this validation (``None`` while
        there is none yet); takes up the pending one and starts a new one when needed.
        Called by every expectation; the work is done once per (revision, time)."""
        key = (scene.revision, t)
        if key == self._stepped:
            return self._current
        self._stepped = key
        if self._pending is not None:
            self._take()
            self._taken_at = t
        if self._needs_projection(scene):
            entities = [e for e in scene.entities() if e.shape is not None or e.id == "floor"]
            entities.sort(key=lambda e: e.id)
            if self._executor is None:
                load_pybullet()  # here, not in the worker: see load_pybullet
                self._executor = concurrent.futures.ThreadPoolExecutor(
                    max_workers=1, thread_name_prefix="kb-expect:projection")
            future = self._executor.submit(self._run, entities)
            self._pending = (future, t, scene.revision)
            if self._current is None and self.config.wait_for_first:
                self._take()
                self._taken_at = t
        return self._current

    def close(self) -> None:
        """Stop the worker thread (after the job it runs) and close its PyBullet world."""
        if self._executor is not None:
            self._executor.submit(self._close_world)
            self._executor.shutdown(wait=True)
            self._executor = None

    def _close_world(self) -> None:
        if self._world is not None:
            self._world.close()
            self._world = None


class ProjectionDue:
    """A hook: due when the projector has a projection to take up, or took one up since the
    expectation was last validated, so the expectations follow the projection even when
    their own poses did not change."""

    __slots__ = ("projector",)

    def __init__(self, projector: Projector) -> None:
        self.projector = projector

    def due(self, *, last_time: float, t: float, changed: frozenset[str] | None,
            events: frozenset[str], reads: frozenset[str]) -> bool:
        return self.projector.due_since(last_time)
