"""Monte-Carlo projection: what will move, from noisy rollouts of one PyBullet world.

Each of the ``samples`` rollouts

1. restores the world's saved state (no velocities, no contacts: every rollout starts the
   same, whatever ran before it);
2. places every movable body at its observed pose plus noise drawn from its own generator,
   ``numpy.random.default_rng([seed, sample])``: Gaussian x/y offsets (σ =
   ``position_noise``) and a Gaussian turn about z (σ = ``yaw_noise``), drawn for the
   movable bodies in the order of their sorted ids, so a sample's noise does not depend on
   the order of the samples, on ``--jobs`` or on dict order; fixed bodies go to their
   observed poses without noise (a bumped table is simulated where it is now);
3. steps until the horizon, or until every body has been at rest for ``rest_time``;
4. compares each body's final pose with its (noisy) start pose: it *moved* when it went
   more than ``moved_distance`` or turned more than ``moved_angle``.

Per body, ``p_moved`` is the fraction of rollouts in which it moved and
``mean_displacement`` its mean final distance from its start pose (metres); ``p_any_moved``
is the fraction of rollouts in which any body moved. For a body that moved in some
rollout, ``expected_end`` is the mean of its final positions over those rollouts and
``end_spread`` their root-mean-square distance from that mean: where it is expected to end
up. All thresholds are in :class:`~kb_expect.sources.projection.config.ProjectionConfig`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from kb_expect.scene import Entity
from kb_expect.transforms import Array, Pose, quaternion_multiply, yaw_quaternion

from .config import ProjectionConfig
from .world import BulletWorld

__all__ = ["Projection", "project", "project_scene", "rollout"]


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
        Simulation steps taken, over all rollouts.
    """

    config: ProjectionConfig
    start: Mapping[str, Pose]
    p_moved: Mapping[str, float]
    mean_displacement: Mapping[str, float]
    p_any_moved: float
    expected_end: Mapping[str, Array]
    end_spread: Mapping[str, float]
    steps: int

    def to_line(self, world: str) -> dict[str, object]:
        """The SPEC §4 ``project`` JSON line (plus ``steps``)."""
        cfg = self.config
        return {"world": world, "horizon": cfg.horizon, "samples": cfg.samples,
                "seed": cfg.seed,
                "objects": {id: {"p_moved": self.p_moved[id],
                                 "mean_displacement": round(self.mean_displacement[id], 6)}
                            for id in sorted(self.p_moved)},
                "p_any_moved": self.p_any_moved,
                "normality": round(1.0 - self.p_any_moved, 12),
                "steps": self.steps}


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
    ``fixed``, or where they were built); return the movable bodies' final poses and the
    number of steps taken."""
    world.restore()
    if fixed:
        world.place(fixed)
    world.place(start)
    max_steps, every = config.max_steps, config.rest_check_steps
    rest_steps = max(1, math.ceil(config.rest_time / config.time_step))
    rest_since: int | None = None
    steps = 0
    while steps < max_steps:
        world.step()
        steps += 1
        if steps % every == 0:
            if world.at_rest(config.rest_speed, config.rest_spin):
                if rest_since is None:
                    rest_since = steps
                if steps >= rest_steps and steps - rest_since >= rest_steps:
                    break
            else:
                rest_since = None
    return world.poses(start), steps


def project(world: BulletWorld, observed: Mapping[str, Pose],
            config: ProjectionConfig) -> Projection:
    """Project ``world`` forward from the ``observed`` poses of its bodies (see the module
    docstring): movable bodies with noise, fixed ones (a table that was bumped) without.
    Bodies not in ``observed`` keep the pose they were built with."""
    ids = tuple(sorted(i for i in world.movable if i in observed))
    fixed = {i: observed[i] for i in sorted(observed)
             if i in world.bodies and i not in world.movable}
    n = config.samples
    moved = np.zeros((n, len(ids)), dtype=bool)
    distance = np.zeros((n, len(ids)))
    finals = np.zeros((n, len(ids), 3))
    steps = 0
    for k in range(n):
        start = _noisy(observed, ids, config, k)
        end, taken = rollout(world, start, config, fixed)
        steps += taken
        for j, id in enumerate(ids):
            d, a = start[id].distance(end[id])
            distance[k, j] = d
            moved[k, j] = config.moved(d, a)
            finals[k, j] = end[id].position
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
                      expected_end, spread, steps)


def world_for(entities: Sequence[Entity], config: ProjectionConfig) -> BulletWorld:
    """A PyBullet world of ``entities`` with the configuration's physics."""
    return BulletWorld(entities, time_step=config.time_step,
                       solver_iterations=config.solver_iterations, gravity=config.gravity,
                       default_friction=config.default_friction,
                       floor_friction=config.floor_friction,
                       overlap_fraction=config.overlap_fraction,
                       overlap_slack=config.overlap_slack)


def project_entities(world: BulletWorld, entities: Sequence[Entity],
                     config: ProjectionConfig) -> Projection:
    """:func:`project` ``world`` from the poses of ``entities`` (those it simulates)."""
    return project(world, {e.id: e.pose for e in entities if e.id in world.bodies}, config)


def project_scene(entities: Iterable[Entity], config: ProjectionConfig) -> Projection:
    """Build a world from ``entities``, project it from their poses, and close it."""
    entities = list(entities)
    with world_for(entities, config) as world:
        return project_entities(world, entities, config)
