"""Rollouts side by side, with per-body settling: a body that has come to rest stops costing.

:func:`run_batch` simulates a batch of samples at once, sample ``c`` in copy ``c`` of the
world (:class:`~kb_expect.sources.projection.world.BulletWorld` with ``copies``), all
stepped by one ``stepSimulation``. Every ``rest_check_steps`` (3) steps it reads the
velocity of every awake movable body, and at every ``settle_check``-th (4th) of those checks,
a *look* (every 1/40 s), also its bounding box. It decides:

1. **At rest.** A body is *at rest* while it moves slower than ``rest_speed`` and turns
   slower than ``rest_spin``; it has *settled* once it has been at rest at every check for
   ``rest_time`` (and ``rest_time`` has passed since the start: every body starts at rest).
2. **Asleep.** At a look, a settled body is put to sleep (Bullet then neither moves it nor
   solves its contacts) unless a body of its copy that has not settled is *near*: their
   bounding boxes, the moving one's grown by ``settle_margin`` (5 cm) plus twice the
   distance it covers between two looks at its current speed, overlap. So the cup that
   falls on a table of twenty resting things costs what the cup costs, once the twenty
   have been at rest for ``rest_time``. A copy all of whose bodies have settled sleeps at
   once, at any check.
3. **Woken.** At a look, a sleeping body that a moving body has come near is woken, before
   they touch (the margin is larger than what the moving body covers before the next look),
   and has to settle again before it sleeps again.
4. **Done.** A sample ends once every movable body of its copy sleeps, or at the horizon. A
   sample's ``steps`` are those until then.

With ``settle="scene"`` (:class:`~kb_expect.sources.projection.config.ProjectionConfig`)
bodies do not sleep one by one: a copy is put to sleep as a whole once all of its bodies
have settled at the same time (the rule of a rollout that stops early once everything rests;
measured, it gives the same *moved* verdicts and costs more wherever only part of a scene
moves).

Why sleeping is safe here: Bullet keeps a sleeping body's contacts and wakes nothing by
itself (its own sleeping is disabled), and a sleeping body is woken before anything reaches
it, so an awake body never meets a body that does not respond. Measured against
``settle="scene"`` (one world per sample, the same noise): the same *moved* verdict in all
1,520 sample-body pairs of the benchmark scenes (a table at rest, a cup falling onto it, a
toppling tower, a cup bouncing off a stack of cubes: 16 samples each) and of 40 random
three-box towers (4 samples each); final positions within 30 µm at rest and 0.5 mm for the
falling cup, and as different as chaotic motion makes two runs where things topple or
bounce (1.5 cm in the toppling tower, 24 cm for the bouncing cup). What sleeping changes is
the solver's work: Bullet solves all contacts of a step together and stops at one residual,
so a body's jitter at rest depends a little on which others are still awake.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from kb_expect.scene.transforms import Pose

from .config import ProjectionConfig
from .world import BulletWorld

__all__ = ["Rollout", "run_batch"]


@dataclass(frozen=True, slots=True)
class Rollout:
    """One sample's outcome: the movable bodies' final poses, the steps it took, and how
    many times one of its sleeping bodies was woken (by something that came near)."""

    end: dict[str, Pose]
    steps: int
    wakes: int = 0


def run_batch(world: BulletWorld, starts: Sequence[Mapping[str, Pose]],
              config: ProjectionConfig,
              fixed: Mapping[str, Pose] | None = None) -> list[Rollout]:
    """Simulate ``starts[c]`` (the movable bodies' start poses) in copy ``c`` of ``world``,
    all at once, each until its bodies have settled or the horizon (see the module
    docstring); fixed bodies go to ``fixed`` (or stay where they were built). Copies beyond
    ``len(starts)`` sleep throughout. Every batch starts from the world's saved state
    (:meth:`BulletWorld.restore`)."""
    n_copies = len(starts)
    if not 1 <= n_copies <= world.copies:
        raise ValueError(f"a batch of {n_copies} samples needs 1 to {world.copies} of them")
    ids = world.movable  # every movable body is simulated; those in a start are placed
    pb, client = world.pb, world.client
    world.restore()
    for c, start in enumerate(starts):
        if fixed:
            world.place(fixed, c)
        world.place(start, c)
    m = len(ids)
    uids = [world.bodies[i].uids[c] for c in range(n_copies) for i in ids]
    world.sleep(world.bodies[i].uids[c] for c in range(n_copies, world.copies)
                for i in ids)
    rows = len(uids)
    copy_of = np.repeat(np.arange(n_copies), m)
    awake = np.ones(rows, dtype=bool)
    awake_rows = list(range(rows))
    rest_since = np.full(rows, -1, dtype=np.int64)
    boxes = np.zeros((rows, 6))
    speed = np.zeros(rows)
    done_at = np.zeros(n_copies, dtype=np.int64)
    wakes = np.zeros(n_copies, dtype=np.int64)
    max_steps, every = config.max_steps, config.rest_check_steps
    rest_steps = max(1, math.ceil(config.rest_time / config.time_step))
    s2, w2 = config.rest_speed ** 2, config.rest_spin ** 2
    look_every = every * config.settle_check  # steps between two looks for neighbours
    travel = 2.0 * look_every * config.time_step  # twice the time between two looks
    by_body = config.settle == "body"
    steps = 0
    while steps < max_steps and awake_rows:
        pb.stepSimulation(physicsClientId=client)
        steps += 1
        if steps % every:
            continue
        look = by_body and steps % look_every == 0
        for r in awake_rows:
            uid = uids[r]
            (vx, vy, vz), (wx, wy, wz) = pb.getBaseVelocity(uid, physicsClientId=client)
            v2 = vx * vx + vy * vy + vz * vz
            if v2 < s2 and wx * wx + wy * wy + wz * wz < w2:
                if rest_since[r] < 0:
                    rest_since[r] = steps
            else:
                rest_since[r] = -1
            if look:
                speed[r] = math.sqrt(v2)
                lo, hi = pb.getAABB(uid, physicsClientId=client)
                boxes[r, :3] = lo
                boxes[r, 3:] = hi
        if steps < rest_steps:
            continue
        settled = awake & (rest_since >= 0) & (steps - rest_since >= rest_steps)
        moving = awake & ~settled
        busy = np.zeros(n_copies, dtype=bool)  # copies with a body that has not settled
        busy[copy_of[moving]] = True
        to_sleep = settled & ~busy[copy_of]  # a copy whose bodies have all settled: done
        to_wake = np.zeros(rows, dtype=bool)
        if look:
            near = _near(boxes, speed * travel + config.settle_margin, moving, copy_of)
            to_sleep |= settled & ~near
            to_wake = ~awake & near
        if to_sleep.any() or to_wake.any():
            world.sleep(uids[r] for r in np.flatnonzero(to_sleep).tolist())
            world.wake(uids[r] for r in np.flatnonzero(to_wake).tolist())
            awake = (awake & ~to_sleep) | to_wake
            rest_since[to_wake] = -1
            np.add.at(wakes, copy_of[to_wake], 1)
            awake_rows = np.flatnonzero(awake).tolist()
            done_at[(done_at == 0) & ~busy & ~np.isin(np.arange(n_copies),
                                                      copy_of[awake])] = steps
    done_at[done_at == 0] = steps
    return [Rollout(world.poses(sorted(start), c), int(done_at[c]), int(wakes[c]))
            for c, start in enumerate(starts)]


def _near(boxes: np.ndarray, reach: np.ndarray, moving: np.ndarray,
          copy_of: np.ndarray) -> np.ndarray:
    """For every body that is not moving: whether the bounding box of a moving body of
    the same copy, grown by that body's ``reach``, overlaps its own."""
    near = np.zeros(len(boxes), dtype=bool)
    quiet = ~moving
    if not moving.any() or not quiet.any():
        return near
    m_idx, q_idx = np.flatnonzero(moving), np.flatnonzero(quiet)
    grow = reach[m_idx, None]
    lo, hi = boxes[m_idx, :3] - grow, boxes[m_idx, 3:] + grow
    q = boxes[q_idx]
    overlap = ((q[:, None, :3] <= hi[None]) & (q[:, None, 3:] >= lo[None])).all(axis=2)
    overlap &= copy_of[q_idx, None] == copy_of[None, m_idx]
    near[q_idx] = overlap.any(axis=1)
    return near
