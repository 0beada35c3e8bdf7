"""The projector: runs the source's projections in the background, taken up at fixed points.

One :class:`Projector` belongs to one :class:`~kb_expect.sources.projection.ProjectionSource`
and serves all of its expectations. Its policy:

* **When to project.** At a validation, the projector starts a new projection when there is
  none yet, when the scene's structure changed (``structure``: something added or removed)
  since the current projection started, or when a body (a movable one, or a fixed one that
  was bumped) is more than the moved tolerance (2 cm / 5°) away from the pose the current
  projection started from *and has
  settled there* (:meth:`Projector.settled`: seen twice in a row within 1 cm / 3°, or not
  seen again for ``settle_time``, 1 s). Never on every tick: a scene at rest is projected
  once, and a body being carried or falling is not re-projected at every frame.
* **Where.** In the background, in the source's own single worker: a process by default
  (``background="process"``: ``ProcessPoolExecutor(max_workers=1)`` with ``spawn``, started
  at the first projection that runs in the background), or a thread
  (``background="thread"``). The worker keeps one PyBullet world and rebuilds it only when
  the structure changed. The job gets a snapshot of the entity records taken at the
  validation that started it (records are immutable), never the live scene. A first
  projection that is waited for anyway (``wait_for_first``) is computed in the calling
  thread, so ``kb-expect check`` starts no worker.
* **When a result is taken up.** Deterministically: a projection started at validation k
  is joined (waiting for it if it has not finished) at the next validation in which any of
  the source's expectations is validated, and the source's expectations are due at that
  validation (the projector is their :class:`kb_expect.expectations.hooks.Trigger`). Whether a
  result
  is taken up therefore never depends on how fast the machine is, and ``replay`` gives the
  same lines on every run. The first projection of a scene is waited for at once when
  ``wait_for_first`` is set (the default); otherwise the expectations are unknown
  (``unready``) until the next validation.
* **Validations in between** are judged against the current projection: an object that
  has fallen is judged against the projection made before it fell (``stays`` at once,
  ``ends_near`` once it has settled), and a new projection, started from where it has
  settled, is taken up at the validation after that.

Why a process: PyBullet does not release the GIL while it steps, so a worker thread shares
the interpreter with the monitor. Measured on this 2-core machine (a 64-sample projection
of the 20-object table of ``bench/projection.py``, the main thread counting meanwhile): with
a thread the main thread ran at 29-50 % of its speed, with the worker process at 100 %.
The process costs about 1.1 s more to start, once. Like every ``spawn`` worker, it
re-imports the main module: a script that drives a monitor must guard its entry point with
``if __name__ == "__main__":``. A worker process that dies (a crash inside PyBullet) makes
the source's expectations unknown (``failed``), and the next projection starts a new one.
The worker dies with the monitor's process however that ends, and ignores SIGINT
(:mod:`kb_expect.sources.projection.workers`); the kernel ties the first to the thread
that started the worker, so drive a monitor whose projections run in a process from a
thread that outlives it (the main thread, say).

A projection that fails (PyBullet cannot build a body, or the worker process died) is
reported by every expectation of the source as unknown with status ``failed`` and the
reason; it is tried again under the same rules (the structure changed, a body moved).
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import multiprocessing
import os
from collections.abc import Collection, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from kb_expect.errors import KbExpectError
from kb_expect.expectations.expectation import SceneView
from kb_expect.scene.graph import Entity
from kb_expect.scene.shapes import Compound, Mesh, Shape
from kb_expect.scene.transforms import Pose

from .config import ProjectionConfig
from .rollout import Projection, project_entities, world_for
from .workers import worker_started
from .world import BulletWorld, load_pybullet, stdout_muted

__all__ = ["Projector", "Taken"]


@dataclass(frozen=True, slots=True)
class Taken:
    """A projection as the expectations see it: the result (or why there is none), the
    scene time and revision at which it was started, the poses of the movable bodies it
    started from, and its sequence number."""

    projection: Projection | None
    failure: str | None
    started_at: float
    revision: int
    number: int
    start: Mapping[str, Pose]


def _shape_key(shape: Shape | None) -> Any:
    """A value that is equal for equal shapes, also across processes (a mesh by its file,
    scale and vertices; boxes, cylinders and spheres are values already)."""
    if isinstance(shape, Mesh):
        return ("mesh", str(shape.file), shape.scale, shape.vertices.shape,
                hashlib.sha1(shape.vertices.tobytes() + shape.faces.tobytes()).hexdigest())
    if isinstance(shape, Compound):
        return ("parts", tuple((_shape_key(part), pose.position.tobytes(),
                                pose.orientation.tobytes()) for part, pose in shape.parts))
    return shape


def _structure(entities: Sequence[Entity]) -> tuple[Any, ...]:
    """What the PyBullet world is built from, apart from the poses."""
    return tuple((e.id, _shape_key(e.shape), e.mass, e.friction) for e in entities)


class _WorldCache:
    """One PyBullet world, rebuilt only when the structure it is asked for changes."""

    def __init__(self) -> None:
        self.world: BulletWorld | None = None
        self.key: tuple[Any, ...] | None = None
        self.muted = False  # a worker process's standard output points at the null device

    def project(self, entities: Sequence[Entity], cfg: ProjectionConfig) -> Projection:
        key = _structure(entities)
        if self.world is None or key != self.key:
            self.close()
            self.world = world_for(entities, cfg)
            self.key = key
        return project_entities(self.world, entities, cfg)

    def close(self) -> None:
        if self.world is not None:
            self.world.close()
            self.world = None


_PROCESS_CACHE = _WorldCache()
"""The world of a projector's worker process (each projector has a process of its own)."""


def _project_in_process(entities: Sequence[Entity], cfg: ProjectionConfig) -> Projection:
    """The job of a projector's worker process. The worker writes nothing of its own, so
    its standard output goes to the null device: PyBullet's C warnings (``b3Warning``)
    would land among the monitor's output lines."""
    if not _PROCESS_CACHE.muted:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
        _PROCESS_CACHE.muted = True
    load_pybullet()
    return _PROCESS_CACHE.project(entities, cfg)


class Projector:
    """Runs and hands out the projections of one scene (see the module docstring)."""

    def __init__(self, config: ProjectionConfig) -> None:
        self.config = config
        self._executor: concurrent.futures.Executor | None = None
        self._cache = _WorldCache()                   # used by the worker thread only
        self._pending: tuple[concurrent.futures.Future[Projection], float, int,
                             Mapping[str, Pose]] | None = None
        self._current: Taken | None = None
        self._stepped: tuple[int, float] | None = None  # (revision, t) of the last step
        self._count = 0
        self._seen: dict[str, tuple[float, Pose]] = {}  # id -> (last_seen, pose) observed
        self._settled: dict[str, bool] = {}
        self._moving: set[str] = set()  # beyond the tolerance, not settled yet
        self._revision = -1             # the scene's revision at the last step
        self._epoch = 0                 # bumped when a projection is started or taken up

    def _submit(self, entities: list[Entity]) -> concurrent.futures.Future[Projection]:
        if self.config.background == "process":
            if self._executor is None:  # the worker dies with this process, ignores SIGINT
                self._executor = concurrent.futures.ProcessPoolExecutor(
                    max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                    initializer=worker_started, initargs=(os.getpid(),))
            return self._executor.submit(_project_in_process, entities, self.config)
        if self._executor is None:
            load_pybullet()  # here, not in the worker: see load_pybullet
            self._executor = concurrent.futures.ThreadPoolExecutor(
                max_workers=1, thread_name_prefix="kb-expect:projection")
        return self._executor.submit(self._cache.project, entities, self.config)

    # -- the monitor's side ------------------------------------------------------------------
    @property
    def pending(self) -> bool:
        """Whether a projection was started and not yet taken up."""
        return self._pending is not None

    # -- as a trigger of the pool (kb_expect.expectations.hooks.Trigger)
    # ----------------------------------
    def mark(self) -> Hashable:
        """A token for the projections seen so far (started or taken up)."""
        return self._epoch

    def changed_since(self, token: Hashable) -> Collection[Hashable] | None:
        """Every expectation of the source is due (``None``) while a projection waits to be
        taken up or when one was started or taken up after ``token``; none otherwise."""
        return None if self._pending is not None or token != self._epoch else ()

    def _take(self) -> None:
        assert self._pending is not None
        self._epoch += 1
        future, started_at, revision, start = self._pending
        self._pending = None
        self._count += 1
        try:
            self._current = Taken(future.result(), None, started_at, revision, self._count,
                                  start)
        except KbExpectError as exc:
            self._current = Taken(None, str(exc), started_at, revision, self._count, start)
        except concurrent.futures.BrokenExecutor as exc:  # the worker process died
            self._executor = None
            self._current = Taken(None, f"the projection's worker process died ({exc})",
                                  started_at, revision, self._count, start)

    def settled(self, id: str, t: float) -> bool:
        """Whether body ``id`` is at rest as far as perception can tell at time ``t``: its
        latest observation was within ``settle_distance`` / ``settle_angle`` of the one
        before (a body seen once is settled), or it was made ``settle_time`` ago or more
        with no news since."""
        seen = self._seen.get(id)
        return seen is None or self._settled[id] or t - seen[0] >= self.config.settle_time

    def settles_at(self, id: str) -> float | None:
        """When body ``id``, moving now, counts as settled unless seen again (``None`` when
        it is settled already)."""
        seen = self._seen.get(id)
        if seen is None or self._settled[id]:
            return None
        return seen[0] + self.config.settle_time

    def _observe(self, scene: SceneView, ids: Iterable[str]) -> None:
        """Note the latest observations of the movable bodies among ``ids``."""
        cfg = self.config
        for id in ids:
            if id not in scene or scene.kind(id) != "entity":
                continue
            e = scene.entity(id)
            if e.mass == 0 or e.shape is None:
                continue
            seen = self._seen.get(id)
            if seen is None:
                self._settled[id] = True
            elif seen[0] != e.last_seen:
                d, a = seen[1].distance(e.pose)
                self._settled[id] = d <= cfg.settle_distance and a <= cfg.settle_angle
            else:
                continue
            self._seen[id] = (e.last_seen, e.pose)

    def _needs_projection(self, scene: SceneView, t: float, structure: bool,
                          ids: Iterable[str]) -> bool:
        """Whether to start a projection: none yet, the structure changed, or a body among
        ``ids`` (those observed since the last step) or among those still moving moved
        beyond the tolerance from the current projection's start and has settled."""
        current = self._current
        if current is None or structure:
            return True
        cfg = self.config  # a failed projection, too, is tried again once something moved
        start = current.start
        due = False
        for id in sorted({*ids, *self._moving}):
            if id not in start:
                continue
            d, a = start[id].distance(scene.entity(id).pose)
            if not cfg.moved(d, a):
                self._moving.discard(id)
            elif self.settled(id, t):
                due = True
            else:
                self._moving.add(id)
        return due

    def step(self, scene: SceneView, t: float) -> Taken | None:
        """The projection the expectations judge by at this validation (``None`` while
        there is none yet); takes up the pending one and starts a new one when needed.
        Called by every expectation; the work is done once per (revision, time)."""
        key = (scene.revision, t)
        if key == self._stepped:
            return self._current
        self._stepped = key
        changed = scene.changes_since(self._revision)  # costs what changed, not the scene
        self._revision = scene.revision
        structure = "structure" in changed
        if structure:
            ids: set[str] = {e.id for e in scene.entities()}
        else:
            ids = {k.split(":", 1)[1] for k in changed if k.startswith(("pose:", "seen:"))}
        self._observe(scene, ids)
        if self._pending is not None:
            self._take()
        if self._needs_projection(scene, t, structure, ids):
            self._moving.clear()
            entities = [e for e in scene.entities() if e.shape is not None or e.id == "floor"]
            entities.sort(key=lambda e: e.id)
            start = {e.id: e.pose for e in entities if e.shape is not None}
            if self._current is None and self.config.wait_for_first:
                self._count += 1  # waited for at once: computed here, no worker needed
                try:
                    load_pybullet()
                    with stdout_muted():  # no worker runs yet: nothing else can print
                        projection = self._cache.project(entities, self.config)
                    self._current = Taken(projection, None, t, scene.revision, self._count,
                                          start)
                except KbExpectError as exc:
                    self._current = Taken(None, str(exc), t, scene.revision, self._count,
                                          start)
                if self.config.background == "process":
                    self._cache.close()  # the worker process keeps its own world
            else:
                self._pending = (self._submit(entities), t, scene.revision, start)
            self._epoch += 1
        return self._current

    def close(self) -> None:
        """Release the worker and the PyBullet worlds: the worker process (or thread) ends
        after the job it runs, the process's world with it, and the world kept in this
        process (the thread worker's, or the first projection's when it was waited for
        with ``background="thread"``) is closed. A second call does nothing; a projection
        asked for afterwards would start a new worker."""
        executor, self._executor = self._executor, None
        if executor is not None:
            if isinstance(executor, concurrent.futures.ThreadPoolExecutor):
                executor.submit(self._cache.close)  # on the thread that uses it
            executor.shutdown(wait=True)
        self._cache.close()  # no worker thread uses it any more
