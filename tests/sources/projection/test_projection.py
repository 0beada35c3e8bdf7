"""The Monte-Carlo projection on small scenes, with real PyBullet: what falls, what stays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kb_expect.errors import InputError
from kb_expect.io.world import load_world
from kb_expect.scene.shapes import local_bounds
from kb_expect.testing import require_data, shared_data

from .helpers import CUBE, CUP, TABLE, TABLE_TOP, body, tower, write_world

pytest.importorskip("pybullet")
pytest.importorskip("trimesh")

from kb_expect.sources.projection import ProjectionConfig  # noqa: E402
from kb_expect.sources.projection.rollout import _noisy, project_scene  # noqa: E402
from kb_expect.sources.projection.world import BulletWorld, PhysicsLoadError  # noqa: E402

FEW = ProjectionConfig(samples=4, horizon=1.5)
MESHES = shared_data() / "meshes"


def projected(tmp_path: Path, entities: list[dict[str, object]],
              config: ProjectionConfig = FEW, **kwargs: object) -> dict[str, object]:
    scene = load_world(write_world(tmp_path, entities), **kwargs)  # type: ignore[arg-type]
    return project_scene(scene.entities(), config).to_line(scene.name)


def p_moved(line: dict[str, object]) -> dict[str, float]:
    objects = line["objects"]
    assert isinstance(objects, dict)
    return {id: o["p_moved"] for id, o in objects.items()}


def test_a_floating_cup_falls_and_a_resting_cup_stays(tmp_path: Path) -> None:
    line = projected(tmp_path, [TABLE, body("cup_float", "Cup", [1.0, 1.0, 1.2], CUP, 0.2),
                                body("cup_rest", "Cup", [1.3, 1.0, TABLE_TOP + 0.05], CUP,
                                     0.2)])
    assert p_moved(line) == {"cup_float": 1.0, "cup_rest": 0.0}
    objects = line["objects"]
    assert isinstance(objects, dict)
    # it falls 0.35 m onto the table (it may roll a little after)
    assert 0.3 < objects["cup_float"]["mean_displacement"] < 0.6
    assert objects["cup_rest"]["mean_displacement"] < 0.005
    assert line["p_any_moved"] == 1.0 and line["normality"] == 0.0
    assert set(line) >= {"world", "horizon", "samples", "seed", "objects", "p_any_moved",
                         "normality"}


def test_an_aligned_stack_stays(tmp_path: Path) -> None:
    line = projected(tmp_path, tower(0.0))
    assert p_moved(line) == {"box_0": 0.0, "box_1": 0.0, "box_2": 0.0}
    assert line["p_any_moved"] == 0.0 and line["normality"] == 1.0


@pytest.mark.parametrize(("x", "falls"), [(1.62, True), (1.58, False), (1.50, False)])
def test_a_box_past_the_table_edge_falls(tmp_path: Path, x: float, falls: bool) -> None:
    # the table ends at x = 1.6: the cube's centre of mass 2 cm past it, 2 or 10 cm inside
    line = projected(tmp_path, [TABLE, body("box_1", "Box", [x, 1.0, TABLE_TOP + 0.05],
                                            CUBE, 0.3)])
    assert p_moved(line) == {"box_1": 1.0 if falls else 0.0}


@pytest.mark.parametrize(("offset", "unstable"),
                         [(0.0, False), (0.02, False), (0.026, False), (0.04, True),
                          (0.045, True), (0.06, True)])
def test_a_tower_topples_beyond_the_critical_offset(tmp_path: Path, offset: float,
                                                    unstable: bool) -> None:
    # critical offset 1/30 m (see helpers.tower); the noise (σ 2 mm) blurs only near it
    line = projected(tmp_path, tower(offset))
    moved = p_moved(line)
    assert moved["box_0"] == 0.0  # the lowest cube stays in every case
    if unstable:
        assert line["p_any_moved"] == 1.0 and moved["box_2"] == 1.0
    else:
        assert line["p_any_moved"] == 0.0


def test_the_same_seed_gives_the_same_numbers_and_another_seed_other_noise(
        tmp_path: Path) -> None:
    entities = tower(0.033)  # at the critical offset: the noise decides
    config = ProjectionConfig(samples=6, horizon=1.0, seed=3)
    first = projected(tmp_path, entities, config)
    assert projected(tmp_path, entities, config) == first
    assert 0.0 < first["p_any_moved"] < 1.0  # type: ignore[operator]
    ids = ("box_1", "box_2")
    poses = {id: load_world(write_world(tmp_path, entities)).entity(id).pose for id in ids}
    a, b = _noisy(poses, ids, config, 0), _noisy(poses, ids, config, 1)
    assert a["box_1"].position.tolist() != b["box_1"].position.tolist()
    # a sample's noise does not depend on how many samples there are, nor on their order
    more = ProjectionConfig(samples=12, horizon=1.0, seed=3)
    assert _noisy(poses, ids, more, 1)["box_2"].position.tolist() == \
        b["box_2"].position.tolist()
    # z is never noisy: a body resting on another neither sinks nor floats
    assert a["box_2"].position[2] == poses["box_2"].position[2]


def test_restoring_makes_a_sample_independent_of_the_samples_before(tmp_path: Path) -> None:
    scene = load_world(write_world(tmp_path, tower(0.045)))
    entities = scene.entities()
    cfg = FEW
    kwargs = dict(time_step=cfg.time_step, solver_iterations=cfg.solver_iterations)
    ids = ("box_0", "box_1", "box_2")
    observed = {id: scene.entity(id).pose for id in ids}
    from kb_expect.sources.projection.rollout import rollout

    with BulletWorld(entities, **kwargs) as world:  # type: ignore[arg-type]
        after_others = [rollout(world, _noisy(observed, ids, cfg, k), cfg)[0]
                        for k in range(3)][2]
    with BulletWorld(entities, **kwargs) as world:  # type: ignore[arg-type]
        alone = rollout(world, _noisy(observed, ids, cfg, 2), cfg)[0]
    for id in ids:
        assert after_others[id].position.tolist() == alone[id].position.tolist()


def test_shared_meshes_load_rest_and_fall(tmp_path: Path) -> None:
    mug_file = MESHES / "ocrtoc" / "mug" / "collision.obj"
    milk_file = MESHES / "robosuite" / "meshes" / "milk.stl"
    require_data(mug_file, milk_file)
    from kb_expect.scene.shapes import load_mesh

    mug_bottom = float(local_bounds(load_mesh(mug_file, 1.0, "mug"))[0][2])
    entities = [TABLE,
                body("mug_1", "Cup", [1.0, 1.0, TABLE_TOP - mug_bottom + 0.001],
                     {"mesh": {"file": str(mug_file)}}, 0.1, 0.3),
                body("milk_1", "Milk", [1.3, 1.1, 1.3],
                     {"mesh": {"file": str(milk_file), "scale": 0.9}}, 0.3)]
    line = projected(tmp_path, entities, ProjectionConfig(samples=2, horizon=1.0),
                     mesh_roots=[MESHES])
    assert p_moved(line) == {"milk_1": 1.0, "mug_1": 0.0}


def test_an_ascii_stl_that_would_crash_pybullet_is_simulated(tmp_path: Path) -> None:
    # PyBullet's own STL reader segfaults on ASCII STL; meshes reach it as OBJ we write
    corners = [(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)]
    facets = "".join("facet normal 0 0 1\nouter loop\n" +
                     "".join(f"vertex {x} {y} {z}\n" for x, y, z in (corners[i] for i in f))
                     + "endloop\nendfacet\n"
                     for f in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)))
    (tmp_path / "wedge.stl").write_text(f"solid w\n{facets}endsolid w\n", encoding="ascii")
    line = projected(tmp_path, [body("wedge", "Box", [0.0, 0.0, 0.5],
                                     {"mesh": {"file": "wedge.stl"}}, 0.2)])
    assert p_moved(line) == {"wedge": 1.0}


def test_parts_become_one_compound_body(tmp_path: Path) -> None:
    # a dumbbell of two spheres on a bar, dropped: it falls as one body and lands level
    parts = [{"shape": {"sphere": {"radius": 0.05}}, "pose": {"position": [-0.2, 0, 0]}},
             {"shape": {"sphere": {"radius": 0.05}}, "pose": {"position": [0.2, 0, 0]}},
             {"shape": {"cylinder": {"radius": 0.01, "height": 0.4}},
              "pose": {"position": [0, 0, 0], "orientation": [0, 0.7071068, 0, 0.7071068]}}]
    entity = {"id": "dumbbell", "type": "Box", "pose": {"position": [0.0, 0.0, 0.3]},
              "parts": parts, "mass": 1.0}
    scene = load_world(write_world(tmp_path, [entity]))
    projection = project_scene(scene.entities(), ProjectionConfig(samples=2, horizon=1.0))
    assert projection.p_moved == {"dumbbell": 1.0}
    end = projection.expected_end["dumbbell"]
    assert abs(end[2] - 0.05) < 0.01  # resting on its spheres
    assert np.hypot(end[0], end[1]) < 0.05


def test_a_mesh_without_faces_is_refused_before_pybullet(tmp_path: Path) -> None:
    (tmp_path / "cloud.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n",
                                        encoding="ascii")
    with pytest.raises(InputError):  # trimesh finds no usable mesh: refused at load
        load_world(write_world(tmp_path, [body("c", "Box", [0, 0, 1],
                                               {"mesh": {"file": "cloud.obj"}}, 0.1)]))


def test_a_body_pybullet_cannot_build_names_the_entity(tmp_path: Path) -> None:
    from dataclasses import replace

    from kb_expect.scene.shapes import Shape

    scene = load_world(write_world(tmp_path, [body("box_1", "Box", [0, 0, 0.05], CUBE,
                                                   0.2)]))
    entity = scene.entity("box_1")
    broken = replace(entity, shape=Shape())
    with pytest.raises(PhysicsLoadError, match="box_1"):
        BulletWorld([broken], time_step=1 / 240, solver_iterations=10)


def test_a_body_is_built_where_its_entity_is_whatever_its_centre_of_mass(
        tmp_path: Path) -> None:
    # two cubes as parts, 30 cm apart: the centre of mass is 15 cm from the entity's frame.
    # createMultiBody places the body's own frame, not the centre of mass; building at the
    # centre of mass put the body 15 cm off, where the start-overlap check then looked
    parts = [{"shape": CUBE, "pose": {"position": [0.3, 0.0, 0.0]}},
             {"shape": CUBE, "pose": {"position": [0.0, 0.0, 0.0]}}]
    entity = {"id": "lump", "type": "Box", "parts": parts, "mass": 1.0,
              "pose": {"position": [1.0, 2.0, 0.5], "orientation": [0, 0, 0.7071068, 0.7071068]}}
    scene = load_world(write_world(tmp_path, [entity]))
    with BulletWorld(scene.entities(), time_step=1 / 480, solver_iterations=35) as world:
        built = world.poses(["lump"])["lump"]
    assert np.abs(built.position - scene.entity("lump").pose.position).max() < 1e-9
