"""Loading world files (SPEC §2) into the scene graph: counts, the floor, regions, shapes,
meshes (the shared third-party meshes), mesh folders and orientations."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from kb_expect.errors import InputError
from kb_expect.io.bundled import bundled_folder
from kb_expect.io.world import load_world, parse_world
from kb_expect.scene.graph import FLOOR_ID, Entity
from kb_expect.scene.shapes import Box, Compound, Cylinder, Mesh, Sphere, load_mesh
from kb_expect.testing import shared_data

ROOT = Path(__file__).resolve().parents[2]
WORLDS = ROOT / "worlds"




MESHES = shared_data() / "meshes"


def write_world(folder: Path, body: str, name: str = "w.yaml") -> Path:
    path = folder / name
    path.write_text("format: kb-expect/world@1\n" + body, encoding="utf-8")
    return path


CUP = """\
  - id: cup_1
    type: Cup
    pose: {position: [1.0, 1.0, 0.8]}
    shape: {cylinder: {radius: 0.04, height: 0.1}}
    mass: 0.2
"""

# -- the example worlds ------------------------------------------------------------------------


def test_breakfast_counts() -> None:
    scene = load_world(WORLDS / "breakfast.yaml")
    assert scene.name == "breakfast"
    assert scene.time == 0.0
    assert scene.context == {"phase": "breakfast"}
    assert [r.id for r in scene.regions()] == ["kitchen", "fridge_inside"]
    ids = [e.id for e in scene.entities()]
    # the implicit floor plus the eight bodies of the file, in the file's order
    assert ids == [FLOOR_ID, "table_1", "plate_1", "bowl_1", "fork_1", "knife_1", "jam_1",
                   "spread_1", "cereals_1"]
    assert [a.id for a in scene.agents()] == ["robot"]
    assert scene.agent("robot").type == "Robot"
    # the robot is given a pose: its ground point is the pose's position
    assert scene.agent("robot").position.tolist() == [2.2, 1.0, 0.0]


def test_breakfast_entities() -> None:
    scene = load_world(WORLDS / "breakfast.yaml")
    table = scene.entity("table_1")
    assert table.type == "Table" and table.fixed and table.mass == 0.0
    assert isinstance(table.shape, Box) and table.shape.size == (1.2, 0.8, 0.05)
    lo, hi = table.bounds()
    np.testing.assert_allclose(lo, [0.4, 0.6, 0.7])
    np.testing.assert_allclose(hi, [1.6, 1.4, 0.75])
    jam = scene.entity("jam_1")
    assert not jam.fixed and jam.mass == 0.35
    assert isinstance(jam.shape, Cylinder) and (jam.shape.radius, jam.shape.height) == (0.04, 0.11)
    # the reference (the map) and the anchor start at the file's pose
    assert jam.reference is not None and jam.anchor is not None
    assert jam.reference.position.tolist() == [0.9, 1.15, 0.805]
    assert jam.anchor.position.tolist() == [0.9, 1.15, 0.805]
    # every body of the file lies in the kitchen; none in the fridge
    for e in scene.entities():
        if e.id != FLOOR_ID:
            assert scene.regions_of(e.id) == ("kitchen",), e.id


def test_patrol_counts() -> None:
    scene = load_world(WORLDS / "patrol.yaml")
    assert scene.context == {"phase": "night"}
    assert [r.id for r in scene.regions()] == ["hallway", "living_room", "bedroom", "outside"]
    assert [e.id for e in scene.entities()] == [FLOOR_ID, "front_door", "tv_stand", "tv_1"]
    assert [a.id for a in scene.agents()] == ["resident", "robot"]
    assert dict(scene.entity("front_door").state) == {"open": False, "locked": True}
    assert scene.entity("tv_1").mass == 12.0
    # the resident sleeps in the bedroom; the robot starts in the hallway
    assert scene.regions_of("resident") == ("bedroom",)
    assert scene.regions_of("robot") == ("hallway",)
    # the door at x = 0 lies on the boundary of hallway and outside: both contain it,
    # the smaller (hallway, 15 m³ against 250 m³) first
    assert scene.regions_of("front_door") == ("hallway", "outside")


def test_json_world_is_accepted(tmp_path: Path) -> None:
    doc = yaml.safe_load((WORLDS / "breakfast.yaml").read_text(encoding="utf-8"))
    path = tmp_path / "breakfast.json"
    path.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    scene = load_world(path)
    ref = load_world(WORLDS / "breakfast.yaml")
    assert scene.name == ref.name
    assert [e.id for e in scene.entities()] == [e.id for e in ref.entities()]
    for e in ref.entities():
        np.testing.assert_array_equal(scene.entity(e.id).pose.position, e.pose.position)


def test_name_defaults_to_file_stem(tmp_path: Path) -> None:
    scene = load_world(write_world(tmp_path, "entities:\n" + CUP, name="kitchen_7.yaml"))
    assert scene.name == "kitchen_7"


# -- the floor -----------------------------------------------------------------------------


def test_implicit_floor(tmp_path: Path) -> None:
    scene = load_world(write_world(tmp_path, "entities:\n" + CUP))
    floor = scene.entity(FLOOR_ID)
    assert floor.id == "floor" and floor.type == "Floor"
    assert floor.fixed and floor.mass == 0.0
    assert scene.kind("floor") == "entity"
    assert scene.has_floor
    assert [e.id for e in scene.entities()] == ["floor", "cup_1"]


def test_floor_none_removes_it(tmp_path: Path) -> None:
    scene = load_world(write_world(tmp_path, "floor: none\nentities:\n" + CUP))
    assert "floor" not in scene
    assert not scene.has_floor
    assert [e.id for e in scene.entities()] == ["cup_1"]


def test_own_floor_only_with_floor_none(tmp_path: Path) -> None:
    own = """\
  - id: floor
    type: Floor
    pose: {position: [0, 0, -0.05]}
    shape: {box: {size: [10, 10, 0.1]}}
    mass: 0
"""
    with pytest.raises(InputError):
        load_world(write_world(tmp_path, "entities:\n" + own, name="a.yaml"))
    scene = load_world(write_world(tmp_path, "floor: none\nentities:\n" + own, name="b.yaml"))
    assert isinstance(scene.entity("floor").shape, Box)


def test_cup_on_floor_rests_on_floor(tmp_path: Path) -> None:
    body = CUP.replace("[1.0, 1.0, 0.8]", "[1.0, 1.0, 0.05]")  # height 0.1: bottom at z = 0
    scene = load_world(write_world(tmp_path, "entities:\n" + body))
    assert scene.on("cup_1") == ("floor",)


# -- regions -------------------------------------------------------------------------------


def test_yawed_region_contains_and_excludes(tmp_path: Path) -> None:
    # a long, thin box (2 m by 0.2 m) turned 45° about z, centred at the origin: its long
    # axis runs along the diagonal x = y
    body = f"""\
regions:
  - id: corridor
    type: Hallway
    box: {{center: [0.0, 0.0, 1.0], size: [2.0, 0.2, 2.0], yaw: {math.pi / 4!r}}}
  - id: plain
    type: Kitchen
    box: {{center: [0.0, 0.0, 1.0], size: [2.0, 0.2, 2.0]}}
"""
    scene = load_world(write_world(tmp_path, body))
    corridor = scene.region("corridor")
    assert corridor.yaw == pytest.approx(math.pi / 4)
    # 0.6·√2 = 0.85 m along the long axis (half-length 1.0), 0 across: inside
    assert corridor.contains([0.6, 0.6, 1.0])
    assert corridor.contains([-0.6, -0.6, 1.0])
    # 0.85 m across the axis (half-width 0.1): outside, though inside the unturned box's
    # x range
    assert not corridor.contains([0.6, -0.6, 1.0])
    # (0.9, 0): 0.64 m along and 0.64 m across: outside the turned box, inside the plain one
    assert not corridor.contains([0.9, 0.0, 1.0])
    assert scene.region("plain").contains([0.9, 0.0, 1.0])
    # along the diagonal up to the corner (0.707, 0.707) is inside, beyond is not
    assert corridor.contains([0.70, 0.70, 1.0])
    assert not corridor.contains([0.72, 0.72, 1.0])
    # height is untouched by the yaw
    assert not corridor.contains([0.0, 0.0, 2.1])
    assert scene.regions_at(np.array([0.6, 0.6, 1.0])) == ("corridor",)
    assert set(scene.regions_at(np.array([0.0, 0.0, 1.0]))) == {"corridor", "plain"}


def test_yaw_quarter_turn_swaps_extents(tmp_path: Path) -> None:
    body = f"""\
regions:
  - id: r
    type: Kitchen
    box: {{center: [5.0, 5.0, 1.0], size: [4.0, 1.0, 2.0], yaw: {math.pi / 2!r}}}
"""
    r = load_world(write_world(tmp_path, body)).region("r")
    assert r.contains([5.0, 6.9, 1.0])      # 1.9 m along y: within the half-length 2.0
    assert not r.contains([6.9, 5.0, 1.0])  # 1.9 m along x: beyond the half-width 0.5
    assert r.contains([5.45, 5.0, 1.0])


def test_entity_in_region_by_centre(tmp_path: Path) -> None:
    body = """\
regions:
  - id: shelf
    type: Kitchen
    box: {center: [0.0, 0.0, 1.0], size: [1.0, 1.0, 1.0]}
entities:
  - id: plank
    type: Table
    pose: {position: [0.45, 0.0, 1.0]}
    shape: {box: {size: [0.5, 0.1, 0.1]}}
    mass: 0
"""
    scene = load_world(write_world(tmp_path, body))
    # the plank sticks out of the shelf, but its centre is inside: it is *in* the shelf
    assert scene.regions_of("plank") == ("shelf",)


# -- shapes and parts ----------------------------------------------------------------------


def test_primitive_shapes(tmp_path: Path) -> None:
    body = """\
entities:
  - id: b
    type: Table
    pose: {position: [0, 0, 1]}
    shape: {box: {size: [1, 2, 3]}}
    mass: 0
  - id: c
    type: Cup
    pose: {position: [0, 0, 1]}
    shape: {cylinder: {radius: 0.5, height: 2}}
    mass: 1
  - id: s
    type: Cup
    pose: {position: [3, 0, 1]}
    shape: {sphere: {radius: 0.25}}
    mass: 1
"""
    scene = load_world(write_world(tmp_path, body))
    assert isinstance(scene.entity("b").shape, Box)
    assert isinstance(scene.entity("c").shape, Cylinder)
    assert isinstance(scene.entity("s").shape, Sphere)
    lo, hi = scene.entity("s").bounds()
    np.testing.assert_allclose(lo, [2.75, -0.25, 0.75])
    np.testing.assert_allclose(hi, [3.25, 0.25, 1.25])
    lo, hi = scene.entity("c").bounds()
    # z exactly from the height; x, y at least the radius and within 2 % of it
    np.testing.assert_allclose([lo[2], hi[2]], [0.0, 2.0])
    assert 0.5 <= hi[0] <= 0.51 and -0.51 <= lo[1] <= -0.5


def test_parts_shape(tmp_path: Path) -> None:
    # two 0.2 m cubes left and right of the body's origin, the right one raised by 0.3 m,
    # and a 0.4 × 0.1 × 0.1 bar turned a quarter about z (so 0.1 × 0.4 in x, y)
    body = """\
entities:
  - id: chair_1
    type: Table
    pose: {position: [1.0, 2.0, 1.0]}
    parts:
      - shape: {box: {size: [0.2, 0.2, 0.2]}}
        pose: {position: [-0.5, 0.0, 0.0]}
      - shape: {box: {size: [0.2, 0.2, 0.2]}}
        pose: {position: [0.5, 0.0, 0.3]}
      - shape: {box: {size: [0.4, 0.1, 0.1]}}
        pose: {position: [0.0, 0.0, 0.0],
               orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]}
      - shape: {sphere: {radius: 0.05}}
    mass: 0
"""
    scene = load_world(write_world(tmp_path, body))
    shape = scene.entity("chair_1").shape
    assert isinstance(shape, Compound)
    assert len(shape.parts) == 4
    assert [type(s) for s, _ in shape.parts] == [Box, Box, Box, Sphere]
    # a part without a pose sits at the body's origin
    np.testing.assert_array_equal(shape.parts[3][1].position, [0.0, 0.0, 0.0])
    lo, hi = scene.entity("chair_1").bounds()
    # x: 1 - 0.5 - 0.1 .. 1 + 0.5 + 0.1; y: the turned bar reaches 2 ± 0.2;
    # z: 1 - 0.1 .. 1 + 0.3 + 0.1
    np.testing.assert_allclose(lo, [0.4, 1.8, 0.9], atol=1e-9)
    np.testing.assert_allclose(hi, [1.6, 2.2, 1.4], atol=1e-9)


@pytest.mark.parametrize("entity,problem", [
    ("    shape: {box: {size: [1, 1, 1]}}\n    parts:\n      - shape: {box: {size: [1, 1, 1]}}\n",
     "shape and parts"),
    ("    parts: []\n", "empty parts"),
    ("    parts:\n      - pose: {position: [0, 0, 0]}\n", "part without shape"),
    ("    shape: {box: {size: [1, 0, 1]}}\n", "zero size"),
    ("    shape: {cylinder: {radius: 0.1}}\n", "missing height"),
    ("    shape: {sphere: {radius: 0.1, height: 2}}\n", "extra field"),
    ("    shape: {box: {size: [1, 1, 1]}, sphere: {radius: 1}}\n", "two shapes"),
])
def test_bad_shapes_are_refused(tmp_path: Path, entity: str, problem: str) -> None:
    body = ("entities:\n  - id: x\n    type: Table\n    pose: {position: [0, 0, 1]}\n"
            + entity + "    mass: 0\n")
    path = write_world(tmp_path, body)
    with pytest.raises(InputError) as info:
        load_world(path)
    assert info.value.file == str(path)
    assert info.value.line is not None and 2 <= info.value.line <= body.count("\n") + 1


# -- meshes --------------------------------------------------------------------------------


def _shared_meshes() -> list[Path]:
    return sorted(p for p in MESHES.rglob("*") if p.suffix.lower() in (".obj", ".stl"))


def test_shared_meshes_are_there() -> None:
    files = _shared_meshes()
    names = {p.relative_to(MESHES).as_posix() for p in files}
    # robosuite: milk, cereal, bread, can, bottle, lemon, each as .obj and .stl;
    # ocrtoc: eight objects, each with a collision.obj
    robosuite = {n for n in names if n.startswith("robosuite/")}
    ocrtoc = {n for n in names if n.startswith("ocrtoc/")}
    for obj in ("milk", "cereal", "bread", "can", "bottle", "lemon"):
        for ext in ("obj", "stl"):
            assert any(n.endswith(f"/{obj}.{ext}") for n in robosuite), (obj, ext)
    assert {n.split("/")[1] for n in ocrtoc} == {"bowl", "plate", "mug", "fork", "knife",
                                                 "spoon", "blue_cup", "pitcher"}
    assert all(n.endswith("/collision.obj") for n in ocrtoc)


@pytest.mark.parametrize("path", _shared_meshes(), ids=lambda p: p.relative_to(MESHES).as_posix())
def test_every_shared_mesh_loads(path: Path) -> None:
    mesh = load_mesh(path, 1.0, "mesh")
    v, f = mesh.vertices, mesh.faces
    assert v.ndim == 2 and v.shape[1] == 3 and len(v) >= 4
    assert np.isfinite(v).all()
    assert f.ndim == 2 and f.shape[1] == 3 and len(f) >= 4
    assert f.min() >= 0 and f.max() < len(v)
    # household objects: between 1 cm and 50 cm across in their largest extent
    extent = np.ptp(v, axis=0)
    assert 0.01 < extent.max() < 0.5, extent
    # read-only data: nobody downstream may change a loaded mesh
    assert not v.flags.writeable
    half = load_mesh(path, 0.5, "mesh")
    np.testing.assert_allclose(half.vertices, v * 0.5)


def _copy_mesh(tmp_path: Path, rel: str) -> Path:
    src = MESHES / rel
    dst = tmp_path / "meshes" / Path(rel).name
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
    return dst


def test_world_with_mesh_in_its_folder(tmp_path: Path) -> None:
    _copy_mesh(tmp_path, "robosuite/meshes/milk.obj")
    _copy_mesh(tmp_path, "ocrtoc/bowl/collision.obj")
    body = """\
entities:
  - id: milk_1
    type: Milk
    pose: {position: [1.0, 1.0, 0.9]}
    shape: {mesh: {file: meshes/milk.obj, scale: 0.9}}
    mass: 1.0
  - id: bowl_1
    type: Bowl
    pose: {position: [0.5, 1.0, 0.9], orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]}
    shape: {mesh: {file: meshes/collision.obj}}
    mass: 0.3
"""
    scene = load_world(write_world(tmp_path, body))
    milk = scene.entity("milk_1")
    assert isinstance(milk.shape, Mesh)
    assert milk.shape.scale == 0.9
    assert milk.shape.file == (tmp_path / "meshes" / "milk.obj").resolve()
    raw = load_mesh(MESHES / "robosuite/meshes/milk.obj", 1.0, "m").vertices
    np.testing.assert_allclose(milk.shape.vertices, raw * 0.9)
    lo, hi = milk.bounds()
    np.testing.assert_allclose(lo, raw.min(axis=0) * 0.9 + [1.0, 1.0, 0.9])
    np.testing.assert_allclose(hi, raw.max(axis=0) * 0.9 + [1.0, 1.0, 0.9])
    # the bowl is turned a quarter about z: x extents become y extents
    bowl_raw = load_mesh(MESHES / "ocrtoc/bowl/collision.obj", 1.0, "m").vertices
    lo, hi = scene.entity("bowl_1").bounds()
    np.testing.assert_allclose(hi - lo, np.ptp(bowl_raw, axis=0)[[1, 0, 2]], atol=1e-9)


def test_mesh_in_a_subfolder_tree_is_allowed(tmp_path: Path) -> None:
    (tmp_path / "worlds").mkdir()
    _copy_mesh(tmp_path, "robosuite/meshes/can.stl")
    body = """\
entities:
  - id: can_1
    type: Cup
    pose: {position: [1.0, 1.0, 0.9]}
    shape: {mesh: {file: ../meshes/can.stl}}
    mass: 0.3
"""
    # ../meshes leaves the world file's folder: refused ...
    with pytest.raises(InputError):
        load_world(write_world(tmp_path / "worlds", body))
    # ... while from the parent folder meshes/can.stl is inside its tree
    scene = load_world(write_world(tmp_path, body.replace("../meshes/", "meshes/")))
    assert isinstance(scene.entity("can_1").shape, Mesh)


def test_mesh_outside_allowed_folders_is_refused(tmp_path: Path) -> None:
    inner = tmp_path / "a" / "b"
    inner.mkdir(parents=True)
    body = """\
entities:
  - id: m
    type: Cup
    pose: {position: [1.0, 1.0, 0.9]}
    shape: {mesh: {file: ../../etc/passwd.obj}}
    mass: 0.3
"""
    path = write_world(inner, body)
    with pytest.raises(InputError) as info:
        load_world(path)
    assert info.value.file == str(path)
    assert info.value.line == 3  # the entity begins on line 3 of the file


def test_symlink_out_of_the_tree_is_refused(tmp_path: Path) -> None:
    (tmp_path / "w").mkdir()
    (tmp_path / "w" / "meshes").mkdir()
    (tmp_path / "w" / "meshes" / "milk.obj").symlink_to(MESHES / "robosuite/meshes/milk.obj")
    body = """\
entities:
  - id: milk_1
    type: Milk
    pose: {position: [1.0, 1.0, 0.9]}
    shape: {mesh: {file: meshes/milk.obj}}
    mass: 1.0
"""
    with pytest.raises(InputError):
        load_world(write_world(tmp_path / "w", body))


def test_mesh_roots_allow_the_shared_folder(tmp_path: Path) -> None:
    milk = (MESHES / "robosuite/meshes/milk.stl").resolve()
    body = f"""\
entities:
  - id: milk_1
    type: Milk
    pose: {{position: [1.0, 1.0, 0.9]}}
    shape: {{mesh: {{file: {json.dumps(str(milk))}, scale: 0.9}}}}
    mass: 1.0
"""
    path = write_world(tmp_path, body)
    with pytest.raises(InputError):
        load_world(path)  # the shared folder is not the world's tree
    scene = load_world(path, mesh_roots=[MESHES])
    shape = scene.entity("milk_1").shape
    assert isinstance(shape, Mesh) and shape.file == milk
    assert np.isfinite(shape.vertices).all()


def test_the_allowed_mesh_folders(tmp_path: Path) -> None:
    """The world file's folder, the bundled worlds' folder (found through the installed
    package, not from a checkout path), then the mesh roots, in that order."""
    path = write_world(tmp_path, "entities: []\n")
    assert load_world(path).meta["allowed"] == (tmp_path.resolve(), bundled_folder())
    scene = load_world(path, mesh_roots=[MESHES])
    assert scene.meta["allowed"] == (tmp_path.resolve(), bundled_folder(), MESHES)
    assert parse_world({"format": "kb-expect/world@1"}).meta["allowed"] == (bundled_folder(),)
    assert (bundled_folder() / "breakfast.yaml").is_file()


@pytest.mark.parametrize("file,problem", [("meshes/none.obj", "missing"),
                                          ("meshes/notes.txt", "not obj/stl"),
                                          ("meshes/garbage.obj", "not a mesh")])
def test_unusable_mesh_files_are_refused(tmp_path: Path, file: str, problem: str) -> None:
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "notes.txt").write_text("v 0 0 0\n", encoding="utf-8")
    (tmp_path / "meshes" / "garbage.obj").write_text("this is not a mesh\n", encoding="utf-8")
    body = f"""\
entities:
  - id: m
    type: Cup
    pose: {{position: [1.0, 1.0, 0.9]}}
    shape: {{mesh: {{file: {file}}}}}
    mass: 0.3
"""
    with pytest.raises(InputError):
        load_world(write_world(tmp_path, body))


# -- types ---------------------------------------------------------------------------------


def test_unknown_type_and_declared_type(tmp_path: Path) -> None:
    body = "entities:\n" + CUP.replace("type: Cup", "type: Spaceship")
    with pytest.raises(InputError, match="Spaceship"):
        load_world(write_world(tmp_path, body, name="a.yaml"))
    scene = load_world(write_world(tmp_path, "types: {Spaceship: [Furniture]}\n" + body,
                                   name="b.yaml"))
    assert scene.entity("cup_1").type == "Spaceship"
    assert scene.is_a("Spaceship", "Furniture")
    assert not scene.is_a("Spaceship", "KitchenItem")


def test_type_check_can_be_skipped(tmp_path: Path) -> None:
    body = "entities:\n" + CUP.replace("type: Cup", "type: Spaceship")
    scene = load_world(write_world(tmp_path, body), ontology=None)
    assert scene.entity("cup_1").type == "Spaceship"


# -- orientations --------------------------------------------------------------------------


@pytest.mark.parametrize("given,unit", [
    ([0, 0, 0, 2], [0.0, 0.0, 0.0, 1.0]),
    ([0, 0, 1, 1], [0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)]),
    ([0, 0, 0, -3], [0.0, 0.0, 0.0, 1.0]),          # the same rotation as [0, 0, 0, 1]
    ([1, 2, 2, 4], [0.2, 0.4, 0.4, 0.8]),             # norm 5
])
def test_orientation_is_normalised(tmp_path: Path, given: list[float], unit: list[float]) -> None:
    body = "entities:\n" + CUP.replace("{position: [1.0, 1.0, 0.8]}",
                                       f"{{position: [1.0, 1.0, 0.8], orientation: {given}}}")
    scene = load_world(write_world(tmp_path, body))
    q = scene.entity("cup_1").pose.orientation
    assert np.linalg.norm(q) == pytest.approx(1.0)
    np.testing.assert_allclose(q, unit, atol=1e-12)


def test_orientation_left_out_is_identity(tmp_path: Path) -> None:
    scene = load_world(write_world(tmp_path, "entities:\n" + CUP))
    np.testing.assert_array_equal(scene.entity("cup_1").pose.orientation, [0, 0, 0, 1])


def test_large_quaternion_is_normalised_or_refused(tmp_path: Path) -> None:
    """[1e200, 1e200, 0, 0] is finite and names a rotation (half a turn about the x = y
    axis); its squared norm overflows a float. The loader must either normalise it to
    [√½, √½, 0, 0] or refuse it, never accept a quaternion that is not of unit norm."""
    body = "entities:\n" + CUP.replace(
        "{position: [1.0, 1.0, 0.8]}",
        "{position: [1.0, 1.0, 0.8], orientation: [1.0e+200, 1.0e+200, 0, 0]}")
    path = write_world(tmp_path, body)
    try:
        scene = load_world(path)
    except InputError:
        return
    q = scene.entity("cup_1").pose.orientation
    assert np.linalg.norm(q) == pytest.approx(1.0), q
    np.testing.assert_allclose(q, [math.sqrt(0.5), math.sqrt(0.5), 0, 0], atol=1e-12)


@pytest.mark.parametrize("orientation", ["[0, 0, 0, 0]", "[0, 0, 1]", "[0, 0, .nan, 1]",
                                         "[0, 0, .inf, 1]", "[a, b, c, d]"])
def test_bad_orientation_is_refused(tmp_path: Path, orientation: str) -> None:
    body = "entities:\n" + CUP.replace(
        "{position: [1.0, 1.0, 0.8]}", f"{{position: [1.0, 1.0, 0.8], orientation: {orientation}}}")
    path = write_world(tmp_path, body)
    with pytest.raises(InputError) as info:
        load_world(path)
    assert "orientation" in str(info.value)
    assert info.value.line == 3


# -- errors carry file and line, and nothing is half-built ----------------------------------


def test_error_names_file_line_and_field(tmp_path: Path) -> None:
    body = "entities:\n" + CUP + CUP.replace("cup_1", "cup_2").replace("mass: 0.2", "mass: -1")
    path = write_world(tmp_path, body)
    with pytest.raises(InputError) as info:
        load_world(path)
    err = info.value
    assert err.file == str(path)
    # cup_2 begins on line 8: 'format' (1), 'entities:' (2), cup_1 (3-7)
    assert err.line == 8
    assert err.field == "entities[1].mass"
    assert str(err).startswith(f"{path}:8: entities[1].mass")


@pytest.mark.parametrize("top", ["time: .nan\n", "context: {temperature: .inf}\n",
                                 "format2: x\n", "floor: sometimes\n"])
def test_bad_top_level_is_refused(tmp_path: Path, top: str) -> None:
    with pytest.raises(InputError):
        load_world(write_world(tmp_path, top + "entities:\n" + CUP))


def test_wrong_format_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "w.yaml"
    path.write_text("format: kb-expect/world@2\nentities:\n" + CUP, encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_world(path)
    assert info.value.line == 1


def test_loaded_entities_are_entities(tmp_path: Path) -> None:
    scene = load_world(write_world(tmp_path, "entities:\n" + CUP))
    assert all(isinstance(e, Entity) for e in scene.entities())


def test_json_world_with_a_duplicate_key_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "dup.json"
    path.write_text('{"format": "kb-expect/world@1", "name": "a", "name": "b"}')
    with pytest.raises(InputError, match="'name' appears twice"):
        load_world(path)


def test_yaml_keys_are_names_as_written(tmp_path: Path) -> None:
    # YAML 1.1 would read `on` as True and `1` as an integer; facts keep the written name
    path = tmp_path / "keys.yaml"
    path.write_text("format: kb-expect/world@1\nname: keys\ncontext: {on: true, 1: one}\n")
    scene = load_world(path)
    assert scene.context == {"on": True, "1": "one"}
