"""Monte-Carlo projection: what will move, from noisy rollouts of one PyBullet world.

Each of the rollouts

1. starts from the world's saved state (the built poses, no velocities; PyBullet keeps the
   solver's contact cache, so a rollout after others differs from one in a fresh world by
   about 0.1 mm at most: :mod:`.world`);
2. places every movable body at its observed pose plus noise drawn from its own generator,
   ``numpy.random.default_rng([seed, sample])``: Gaussian x/y offsets (σ =
   ``position_noise``) and a Gaussian turn about z (σ = ``yaw_noise``), drawn for the
   movable bodies in the order of their sorted ids, so a sample's noise does not depend on
   the order of the samples, on ``--jobs`` or on dict order; fixed bodies go to their
   observed poses without noise (a bumped table is simulated where it is now);
3. steps until the horizon, or until every body has settled, each body sleeping once it has
   (:mod:`.settling`);
4. compares each body's final pose with its (noisy) start pose: it *moved* when it went
   more than ``moved_distance`` or turned more than ``moved_angle``.

**How many.** The rollouts run in rounds of ``min_samples`` (8) up to ``samples`` (16);
after each round but the last, sampling stops once every verdict is clear
(:mod:`.sequential`: an exact binomial test against ``expect_move_at``, with a stated
bound ``decision_error`` on the chance of stopping on the wrong side). A round's samples
run side by side, one per copy of the scene in the same world (:mod:`.world`), as one
batch when there are enough copies. Which samples run together is fixed (samples 0-7,
then 8-15), so the same seed gives the same numbers, for any ``--jobs``.

Per body, ``p_moved`` is the fraction of the rollouts run in which it moved and
``mean_displacement`` its mean final distance from its start pose (metres);
``p_any_moved`` is the fraction of rollouts in which any body moved; ``samples_used`` says
how many were run. For a body that moved in some rollout, ``expected_end`` is the mean of
its final positions over those rollouts and ``end_spread`` their root-mean-square distance
from that mean: where it is expected to end up. All thresholds are in
:class:`~kb_expect.sources.projection.config.ProjectionConfig`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from kb_expect.base.tolerances import DEFAULT_TOLERANCES
from kb_expect.scene.graph import Entity
from kb_expect.scene.transforms import Array, Pose, quaternion_multiply, yaw_quaternion

from .config import ProjectionConfig
from .sequential import sample
from .settling import Rollout, run_batch
from .world import BulletWorld

__all__ = ["Projection", "project", "project_scene", "rollout", "world_for"]


@dataclass(frozen=True)
class Projection:
    """The result of a projection (see the module docstring).

    Attributes
    ----------
    start:
        The observed poses the rollouts started from (before noise), by body id.
    p_moved, mean_displacement:
        Per movable body.
    p_any_moved:
        The fraction of rollouts in which any body moved.
    expected_end, end_spread:
        For each body that moved in at least one rollout: the mean final position over
        those rollouts and their RMS distance from it.
    steps:
        Simulation steps taken, over all rollouts (each rollout's steps until its bodies
        had settled).
    samples_used:
        The rollouts run (at most ``config.samples``; see :mod:`.sequential`).
    """

    config: ProjectionConfig
    start: Mapping[str, Pose]
    p_moved: Mapping[str, float]
    mean_displacement: Mapping[str, float]
    p_any_moved: float
    expected_end: Mapping[str, Array]
    end_spread: Mapping[str, float]
    steps: int
    samples_used: int

    def to_line(self, world: str) -> dict[str, object]:
        """The SPEC §4 ``project`` JSON line, plus ``samples_used`` and ``steps``."""
        cfg = self.config
        return {"world": world, "horizon": cfg.horizon, "samples": cfg.samples,
                "seed": cfg.seed,
                "objects": {id: {"p_moved": self.p_moved[id],
                                 "mean_displacement": round(self.mean_displacement[id], 6)}
                            for id in sorted(self.p_moved)},
                "p_any_moved": self.p_any_moved,
                "normality": round(1.0 - self.p_any_moved, DEFAULT_TOLERANCES.ndigits),
                "samples_used": self.samples_used, "steps": self.steps}


def _noisy(poses: Mapping[str, Pose], ids: tuple[str, ...], config: ProjectionConfig,
           sample: int) -> dict[str, Pose]:
    """The start poses of one sample: the observed ones plus that sample's noise."""
    rng = np.random.default_rng([config.seed, sample])
    xy = rng.normal(0.0, 1.0, size=(len(ids), 2)) * config.position_noise
    yaw = rng.normal(0.0, 1.0, size=len(ids)) * config.yaw_noise
    out = {}
    for k, id in enumerate(ids):
        pose = poses[id]
        position = pose.position + np.array([xy[k, 0], xy[k, 1], 0.0])
        orientation = quaternion_multiply(yaw_quaternion(float(yaw[k])), pose.orientation)
        out[id] = Pose(position, orientation)
    return out


def rollout(world: BulletWorld, start: Mapping[str, Pose], config: ProjectionConfig,
            fixed: Mapping[str, Pose] | None = None) -> tuple[dict[str, Pose], int]:
    """Run one rollout from ``start`` (the movable bodies' poses; fixed bodies at
    ``fixed``, or where they were built) in the world's first copy; return the movable
    bodies' final poses and the number of steps taken."""
    (one,) = run_batch(world, [start], config, fixed)
    return one.end, one.steps


def project(world: BulletWorld, observed: Mapping[str, Pose],
            config: ProjectionConfig) -> Projection:
    """Project ``world`` forward from the ``observed`` poses of its bodies (see the module
    docstring): movable bodies with noise, fixed ones (a table that was bumped) without.
    Bodies not in ``observed`` keep the pose they were built with."""
    ids = tuple(sorted(i for i in world.movable if i in observed))
    fixed = {i: observed[i] for i in sorted(observed)
             if i in world.bodies and i not in world.movable}
    outcomes: list[tuple[dict[str, Pose], Rollout]] = []

    def run(first: int, end: int) -> list[list[bool]]:
        """Rollouts ``first`` ... ``end`` − 1, as many at a time as the world has copies;
        whether each body moved in each."""
        rows = []
        for lo in range(first, end, world.copies):
            starts = [_noisy(observed, ids, config, k)
                      for k in range(lo, min(end, lo + world.copies))]
            for start, done in zip(starts, run_batch(world, starts, config, fixed)):
                outcomes.append((start, done))
                rows.append([config.moved(*start[id].distance(done.end[id])) for id in ids])
        return rows

    sample(run, config.samples, config.round_size, config.expect_move_at,
           config.decision_error)
    return _summary(world, observed, ids, config, outcomes)


def _summary(world: BulletWorld, observed: Mapping[str, Pose], ids: tuple[str, ...],
             config: ProjectionConfig,
             outcomes: Sequence[tuple[Mapping[str, Pose], Rollout]]) -> Projection:
    """The :class:`Projection` of these rollouts."""
    n = len(outcomes)
    moved = np.zeros((n, len(ids)), dtype=bool)
    distance = np.zeros((n, len(ids)))
    finals = np.zeros((n, len(ids), 3))
    for k, (start, done) in enumerate(outcomes):
        for j, id in enumerate(ids):
            d, a = start[id].distance(done.end[id])
            distance[k, j] = d
            moved[k, j] = config.moved(d, a)
            finals[k, j] = done.end[id].position
    p_moved = {id: float(moved[:, j].sum()) / n for j, id in enumerate(ids)}
    expected_end: dict[str, Array] = {}
    spread: dict[str, float] = {}
    for j, id in enumerate(ids):
        if moved[:, j].any():
            ends = finals[moved[:, j], j]
            mean = ends.mean(axis=0)
            expected_end[id] = mean
            spread[id] = float(np.sqrt(((ends - mean) ** 2).sum(axis=1).mean()))
    return Projection(config, {id: observed[id] for id in ids}, p_moved,
                      {id: float(distance[:, j].mean()) for j, id in enumerate(ids)},
                      float(moved.any(axis=1).sum()) / n if ids else 0.0,
                      expected_end, spread, sum(done.steps for _, done in outcomes), n)


def world_for(entities: Sequence[Entity], config: ProjectionConfig) -> BulletWorld:
    """A PyBullet world of ``entities`` with the configuration's physics, holding as many
    copies of the scene as :meth:`ProjectionConfig.copies_for` allows."""
    bodies = sum(1 for e in entities if e.shape is not None)
    return BulletWorld(entities, time_step=config.time_step,
                       solver_iterations=config.solver_iterations, gravity=config.gravity,
                       default_friction=config.default_friction,
                       floor_friction=config.floor_friction,
                       overlap_fraction=config.overlap_fraction,
                       overlap_slack=config.overlap_slack,
                       copies=config.copies_for(bodies),
                       solver_residual=config.solver_residual)


def project_entities(world: BulletWorld, entities: Sequence[Entity],
                     config: ProjectionConfig) -> Projection:
    """:func:`project` ``world`` from the poses of ``entities`` (those it simulates)."""
    return project(world, {e.id: e.pose for e in entities if e.id in world.bodies}, config)


def project_scene(entities: Iterable[Entity], config: ProjectionConfig) -> Projection:
    """Build a world from ``entities``, project it from their poses, and close it."""
    entities = list(entities)
    with world_for(entities, config) as world:
        return project_entities(world, entities, config)
