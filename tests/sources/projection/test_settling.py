"""Samples side by side in one world, and bodies that sleep once they have settled.

Copies of a scene in one PyBullet world must give what a world of its own gives for the
same noise draw (to within Bullet's solver tolerance, ~10 µm), must never touch one
another, and a batch must not depend on the batches before it. Per-body settling must give
the verdicts of rollouts in which nothing sleeps before everything rests, and a sleeping
body must be woken by what comes near it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kb_expect.io.world import load_world
from kb_expect.scene.graph import Entity
from kb_expect.scene.transforms import Pose

from .helpers import CUBE, CUP, TABLE, TABLE_TOP, body, tower, write_world

pytest.importorskip("pybullet")

from kb_expect.sources.projection import ProjectionConfig  # noqa: E402
from kb_expect.sources.projection.rollout import _noisy, project_scene, world_for  # noqa: E402
from kb_expect.sources.projection.settling import run_batch  # noqa: E402
from kb_expect.sources.projection.world import BulletWorld  # noqa: E402

EIGHT = ProjectionConfig(copies=8, copy_bodies=1000)


def _entities(tmp_path: Path, entities: list[dict[str, object]], name: str) -> list[Entity]:
    return load_world(write_world(tmp_path, entities, name)).entities()  # type: ignore[arg-type]


def _table_scene(tmp_path: Path) -> list[Entity]:
    """A cup that falls flat onto the table, one resting beside it, a box past the edge
    (it falls off) and an aligned stack of two cubes (it stays)."""
    x0, y0 = 1.0, 1.0
    return _entities(tmp_path, [
        TABLE,
        body("cup_falling", "Cup", [x0 - 0.3, y0, TABLE_TOP + 0.25], CUP, 0.2, 0.5),
        body("cup_resting", "Cup", [x0, y0, TABLE_TOP + 0.05], CUP, 0.2, 0.5),
        body("box_edge", "Box", [1.63, y0 + 0.2, TABLE_TOP + 0.05], CUBE, 0.3, 0.5),
        body("cube_low", "Box", [x0 + 0.3, y0 - 0.2, TABLE_TOP + 0.05], CUBE, 0.3, 0.5),
        body("cube_high", "Box", [x0 + 0.3, y0 - 0.2, TABLE_TOP + 0.15], CUBE, 0.3, 0.5),
    ], "table_scene")


def _observed(entities: list[Entity]) -> dict[str, Pose]:
    return {e.id: e.pose for e in entities if e.shape is not None and not e.fixed}


def test_copies_give_what_a_world_of_their_own_gives(tmp_path: Path) -> None:
    entities = _table_scene(tmp_path)
    observed = _observed(entities)
    ids = tuple(sorted(observed))
    starts = [_noisy(observed, ids, EIGHT, k) for k in range(8)]
    with world_for(entities, EIGHT) as world:
        assert world.copies == 8
        together = run_batch(world, starts, EIGHT)
    alone = []
    one = ProjectionConfig(copies=1)
    for start in starts:
        with world_for(entities, one) as world:
            assert world.copies == 1
            alone.extend(run_batch(world, [start], one))
    for start, a, b in zip(starts, together, alone):
        for id in ids:
            moved_a = EIGHT.moved(*start[id].distance(a.end[id]))
            moved_b = EIGHT.moved(*start[id].distance(b.end[id]))
            assert moved_a == moved_b, id
            assert np.abs(a.end[id].position - b.end[id].position).max() < 1e-4, id
        assert abs(a.steps - b.steps) <= 30  # the rest checks may see a jitter differently
    falls = [EIGHT.moved(*s["cup_falling"].distance(r.end["cup_falling"])) for s, r in
             zip(starts, together)]
    assert all(falls)


def test_bodies_of_different_copies_never_touch(tmp_path: Path) -> None:
    # copy 1's cube put exactly where copy 0's is: touching, they would fly apart
    entities = _entities(tmp_path, [body("box_1", "Box", [0.0, 0.0, 0.05], CUBE, 0.2)],
                         "overlap")
    with BulletWorld(entities, time_step=1 / 480, solver_iterations=35, copies=2) as world:
        assert world.spacing >= 100.0
        here = world.poses(["box_1"], 0)["box_1"]
        world.restore()
        world.place({"box_1": here}, 0)
        world.place({"box_1": Pose(here.position - world.offsets[1], here.orientation)}, 1)
        for _ in range(240):
            world.step()
        first = world.poses(["box_1"], 0)["box_1"]
        second = world.poses(["box_1"], 1)["box_1"]
    assert np.abs(first.position - here.position).max() < 1e-3
    assert np.abs(second.position + world.offsets[1] - here.position).max() < 1e-3


def test_a_batch_hardly_depends_on_the_batches_before(tmp_path: Path) -> None:
    entities = [*_table_scene(tmp_path)]
    observed = _observed(entities)
    ids = tuple(sorted(observed))
    config = ProjectionConfig(copies=4, copy_bodies=1000)
    first = [_noisy(observed, ids, config, k) for k in range(4)]
    second = [_noisy(observed, ids, config, k) for k in range(4, 7)]  # a partial batch
    with world_for(entities, config) as world:
        run_batch(world, first, config)
        after = run_batch(world, second, config)
    with world_for(entities, config) as world:
        fresh = run_batch(world, second, config)
    # PyBullet's restoreState restores poses and velocities, not the contact cache that
    # warm-starts the solver, so a batch after others is the same to within ~0.1 mm
    for start, a, b in zip(second, after, fresh):
        assert abs(a.steps - b.steps) <= 30
        for id in ids:
            assert config.moved(*start[id].distance(a.end[id])) == \
                config.moved(*start[id].distance(b.end[id]))
            assert np.abs(a.end[id].position - b.end[id].position).max() < 1e-3
    with world_for(entities, config) as world:  # and the same batches give the same bytes
        run_batch(world, first, config)
        again = run_batch(world, second, config)
    assert [r.end[id].position.tolist() for r in again for id in ids] == \
        [r.end[id].position.tolist() for r in after for id in ids]


@pytest.mark.parametrize("scene", ["table", "tower"])
def test_per_body_settling_gives_the_verdicts_of_settling_all_at_once(
        tmp_path: Path, scene: str) -> None:
    if scene == "table":
        entities = _table_scene(tmp_path)
    else:  # a toppling tower beside a resting cup: the cup sleeps while the tower falls
        entities = _entities(tmp_path, [*tower(0.045),
                                        body("cup_1", "Cup", [-0.4, 0.0, 0.05], CUP, 0.2)],
                             "tower_and_cup")
    by_body = project_scene(entities, ProjectionConfig(min_samples=16))
    at_once = project_scene(entities, ProjectionConfig(min_samples=16, settle="scene"))
    assert by_body.p_moved == at_once.p_moved
    for id, d in by_body.mean_displacement.items():
        assert abs(d - at_once.mean_displacement[id]) < 0.05, id


def test_a_sleeping_body_is_woken_by_what_comes_near(tmp_path: Path) -> None:
    # a light box rests on the table (it sleeps after 0.05 s); a heavy ball dropped from
    # 20 cm above its top lands on its edge 0.2 s later and knocks it half a metre away
    entities = _entities(tmp_path, [
        TABLE,
        body("box_1", "Box", [1.0, 1.0, TABLE_TOP + 0.05], CUBE, 0.05, 0.5),
        body("ball", "Box", [1.08, 1.0, TABLE_TOP + 0.3], {"sphere": {"radius": 0.05}},
             2.0, 0.5)], "knock")
    config = ProjectionConfig(copies=1, position_noise=0.0, yaw_noise=0.0)
    observed = _observed(entities)
    with world_for(entities, config) as world:
        (done,) = run_batch(world, [observed], config)
    assert done.wakes >= 1
    distance, _ = observed["box_1"].distance(done.end["box_1"])
    assert distance > 0.3  # knocked away, as without sleeping
    with world_for(entities, ProjectionConfig(copies=1, settle="scene")) as world:
        (awake,) = run_batch(world, [observed], ProjectionConfig(settle="scene"))
    assert awake.wakes == 0
    assert abs(observed["box_1"].distance(awake.end["box_1"])[0] - distance) < 0.01


def test_a_large_scene_gets_fewer_copies() -> None:
    config = ProjectionConfig()
    assert config.copies_for(3) == 8 and config.copies_for(11) == 2
    assert config.copies_for(22) == 1 and config.copies_for(1000) == 1
    assert ProjectionConfig(samples=4).copies_for(3) == 4  # never more than a round
