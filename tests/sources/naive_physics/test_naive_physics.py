"""The ``naive_physics`` source, scenario by scenario, on real python-fcl.

Each test writes a world file, loads it with :func:`kb_expect.io.world.load_world`, runs a
:class:`kb_expect.runtime.monitor.Monitor` with the source (which attaches its relation provider)
and
reads the validated tree. The table's top is at z = 0.75 m (centre 0.725, 5 cm thick) and
spans x in [0.4, 1.6], y in [0.6, 1.4].
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from kb_expect import testing
from kb_expect.expectations.status import Status
from kb_expect.io.events import parse_event
from kb_expect.io.world import load_world
from kb_expect.runtime.monitor import Monitor, Snapshot
from kb_expect.scene.graph import FLOOR_ID, SceneGraph
from kb_expect.scene.shapes import load_mesh
from kb_expect.scene.transforms import quaternion_to_matrix
from kb_expect.sources.geometry import GeometrySource
from kb_expect.sources.naive_physics import NaivePhysicsSource
from kb_expect.testing import leaf, modules_loaded, require_data, shared_data, step

pytest.importorskip("fcl")
pytest.importorskip("trimesh")

SOURCE = "naive_physics"
TABLE = dict(id="table_1", type="Table", pos=(1.0, 1.0, 0.725),
             shape="{box: {size: [1.2, 0.8, 0.05]}}", mass=0)
CUP_SHAPE = "{cylinder: {radius: 0.04, height: 0.10}}"
CUBE = "{box: {size: [0.1, 0.1, 0.1]}}"




MESHES = shared_data() / "meshes"


Boxes = list[tuple[tuple[float, float, float], tuple[float, float, float]]]
"""SPEC parts as boxes: each one's centre in the body and its size."""


def body(id: str, type: str, pos: tuple[float, float, float], shape: str | Boxes, mass: float,
         q: tuple[float, float, float, float] | None = None) -> dict[str, Any]:
    return dict(id=id, type=type, pos=pos, shape=shape, mass=mass, q=q)


def write_world(tmp_path: Path, bodies: list[dict[str, Any]], *, regions: str = "",
                name: str = "w") -> Path:
    lines = ["format: kb-expect/world@1", f"name: {name}"]
    if regions:
        lines += ["regions:", regions.rstrip("\n")]
    lines.append("entities:")
    for b in bodies:
        pose = f"position: [{', '.join(repr(float(v)) for v in b['pos'])}]"
        if b.get("q") is not None:
            pose += f", orientation: [{', '.join(repr(float(v)) for v in b['q'])}]"
        lines += [f"  - id: {b['id']}", f"    type: {b['type']}", f"    pose: {{{pose}}}",
                  f"    mass: {b['mass']}"]
        if isinstance(b["shape"], list):  # SPEC parts: boxes (centre, size) in the body
            lines.append("    parts:")
            lines += [f"      - {{shape: {{box: {{size: {list(size)}}}}}, "
                      f"pose: {{position: {list(at)}}}}}" for at, size in b["shape"]]
        else:
            lines.append(f"    shape: {b['shape']}")
    path = tmp_path / f"{name}.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def start(path: Path, *sources: Any, mesh_roots: tuple[Path, ...] = ()
          ) -> tuple[SceneGraph, Monitor, Snapshot]:
    return testing.start(path, *(sources or (NaivePhysicsSource(),)), mesh_roots=mesh_roots)


def value(snap: Snapshot, rule: str, id: str) -> float | None:
    node = leaf(snap, f"{SOURCE}:{rule}({id})")
    assert node.status is Status.VALID, node.validation
    return node.normality


def evidence(snap: Snapshot, rule: str, id: str) -> str:
    node = leaf(snap, f"{SOURCE}:{rule}({id})")
    assert node.validation is not None
    return node.validation.evidence


def violated(snap: Snapshot) -> list[str]:
    return [v.node.key for v in snap.violations]


# -- the cup on the table, and above it --------------------------------------------------------


def test_cup_resting_on_the_table(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, body("cup_1", "Cup", (1.0, 1.0, 0.80), CUP_SHAPE, 0.2)])
    scene, monitor, snap = start(path)
    assert violated(snap) == []
    assert snap.normality == 1.0
    for rule in ("supported", "not_floating", "no_interpenetration", "stack_stable"):
        node = leaf(snap, f"naive_physics:{rule}(cup_1)")
        assert node.normality == 1.0
        assert node.expectation is not None and node.expectation.source == SOURCE
        assert node.expectation.subjects == ("cup_1",)
    assert "0.040 m inside" in evidence(snap, "supported", "cup_1")
    assert "table_1" in evidence(snap, "supported", "cup_1")
    # fixed bodies need no support: the table has no expectations
    assert snap.tree.find("naive_physics:supported(table_1)") is None
    # the tree path is naive_physics/<rule>
    assert [c.name for c in snap.tree.children] == [SOURCE]
    assert sorted(c.name for c in snap.tree.children[0].children) == [
        "no_interpenetration", "not_floating", "stack_stable", "supported"]


def test_cup_floating_above_the_table(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, body("cup_1", "Cup", (1.0, 1.0, 1.10), CUP_SHAPE, 0.2)])
    _, _, snap = start(path)
    assert value(snap, "supported", "cup_1") == 0.0
    assert value(snap, "not_floating", "cup_1") == 0.0
    assert "touches nothing within 0.005 m" in evidence(snap, "not_floating", "cup_1")
    assert "nothing carries it" in evidence(snap, "supported", "cup_1")
    assert set(violated(snap)) == {"naive_physics:supported(cup_1)",
                                   "naive_physics:not_floating(cup_1)"}
    for v in snap.violations:
        assert v.to_dict()["source"] == SOURCE
        assert v.path[:2] == ("situation", SOURCE)
    assert value(snap, "no_interpenetration", "cup_1") == 1.0


def test_a_small_gap_is_contact(tmp_path: Path) -> None:
    # 3 mm above the table (perception noise) still counts as resting on it
    path = write_world(tmp_path, [TABLE, body("cup_1", "Cup", (1.0, 1.0, 0.803), CUP_SHAPE, 0.2)])
    scene, _, snap = start(path)
    assert value(snap, "supported", "cup_1") == 1.0
    assert value(snap, "not_floating", "cup_1") == 1.0
    assert "touches table_1 (largest gap 0.003 m)" in evidence(snap, "not_floating", "cup_1")
    assert scene.related("in_contact", "cup_1") == ("table_1",)


# -- a box over the table's edge ---------------------------------------------------------------


@pytest.mark.parametrize("x,low,high", [
    (1.65, 0.0, 0.0),     # centre of mass 5 cm beyond the edge at x = 1.6
    (1.60, 0.0, 0.0),     # exactly on the edge
    (1.595, 0.45, 0.55),  # 5 mm inside: half way to the full margin of 1 cm
    (1.55, 1.0, 1.0),     # 5 cm inside
])
def test_box_overhanging_the_edge(tmp_path: Path, x: float, low: float, high: float) -> None:
    path = write_world(tmp_path, [TABLE, body("box_1", "Box", (x, 1.0, 0.80), CUBE, 0.5)])
    scene, _, snap = start(path)
    n = value(snap, "supported", "box_1")
    assert n is not None and low <= n <= high, (n, evidence(snap, "supported", "box_1"))
    assert value(snap, "not_floating", "box_1") == 1.0
    text = evidence(snap, "supported", "box_1")
    margin = 1.6 - x
    assert f"{abs(margin):.3f} m {'inside' if margin >= 0 else 'outside'}" in text
    assert scene.related("supported_by", "box_1") == ("table_1",)
    # resting_on needs the centre of mass inside
    assert scene.related("resting_on", "box_1") == (("table_1",) if margin > 0 else ())


# -- interpenetration --------------------------------------------------------------------------


def test_two_interpenetrating_boxes(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, body("box_1", "Box", (1.0, 1.0, 0.80), CUBE, 0.5),
                                  body("box_2", "Box", (1.08, 1.0, 0.80), CUBE, 0.5)])
    _, _, snap = start(path)
    for id, other in (("box_1", "box_2"), ("box_2", "box_1")):
        assert value(snap, "no_interpenetration", id) == 0.0
        text = evidence(snap, "no_interpenetration", id)
        assert f"into {other}" in text and "0.0200 m" in text
    assert "naive_physics:no_interpenetration(box_1)" in violated(snap)
    # side by side on the table, neither carries the other
    assert value(snap, "supported", "box_1") == 1.0
    assert value(snap, "stack_stable", "box_1") == 1.0


def test_a_shallow_overlap_is_tolerated(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, body("box_1", "Box", (1.0, 1.0, 0.80), CUBE, 0.5),
                                  body("box_2", "Box", (1.095, 1.0, 0.80), CUBE, 0.5)])
    _, _, snap = start(path)
    assert value(snap, "no_interpenetration", "box_1") == 1.0
    assert "0.0050 m, into box_2" in evidence(snap, "no_interpenetration", "box_1")


def test_sinking_into_the_floor(tmp_path: Path) -> None:
    path = write_world(tmp_path, [body("box_1", "Box", (0.0, 0.0, 0.03), CUBE, 0.5)])
    _, _, snap = start(path)
    assert value(snap, "no_interpenetration", "box_1") == 0.0
    assert "0.0200 m, into floor" in evidence(snap, "no_interpenetration", "box_1")


# -- stacks ------------------------------------------------------------------------------------


def stack(offsets: list[float]) -> list[dict[str, Any]]:
    return [body(f"box_{i + 1}", "Box", (1.0 + dx, 1.0, 0.80 + 0.1 * i), CUBE, 0.5)
            for i, dx in enumerate(offsets)]


def test_stack_of_three_aligned_boxes(tmp_path: Path) -> None:
    scene, _, snap = start(write_world(tmp_path, [TABLE, *stack([0.0, 0.0, 0.0])]))
    assert violated(snap) == []
    for id in ("box_1", "box_2", "box_3"):
        assert value(snap, "supported", id) == 1.0
        assert value(snap, "stack_stable", id) == 1.0
    assert "with the 2 bodies it carries: box_2, box_3" in evidence(snap, "supported", "box_1")
    assert "2 bodies under it (box_1, box_2)" in evidence(snap, "stack_stable", "box_3")
    assert evidence(snap, "stack_stable", "box_1") == "stands on fixed bodies only"
    assert scene.related("supported_by", "box_3") == ("box_2",)
    assert scene.related("resting_on", "box_2") == ("box_1",)
    assert scene.related("in_contact", "box_2") == ("box_1", "box_3")


def test_stack_whose_top_box_is_past_the_one_below(tmp_path: Path) -> None:
    # the top box's centre is 6 cm off the middle one's: 1 cm past its edge
    _, _, snap = start(write_world(tmp_path, [TABLE, *stack([0.0, 0.0, 0.06])]))
    assert value(snap, "supported", "box_3") == 0.0
    assert "0.010 m outside" in evidence(snap, "supported", "box_3")
    assert "naive_physics:supported(box_3)" in violated(snap)
    assert value(snap, "supported", "box_2") == 1.0


def test_staircase_each_box_alone_supported_but_not_the_load(tmp_path: Path) -> None:
    # each box 4 cm further out: each alone 1 cm inside the one below, but the two top boxes
    # together (centre of mass 6 cm out) are past the middle one's footing (5 cm)
    _, _, snap = start(write_world(tmp_path, [TABLE, *stack([0.0, 0.04, 0.08])]))
    assert value(snap, "supported", "box_3") == 1.0
    assert value(snap, "supported", "box_2") == 0.0
    assert "with the 1 body it carries: box_3" in evidence(snap, "supported", "box_2")
    assert "0.010 m outside" in evidence(snap, "supported", "box_2")
    # the base bears all three 1 cm inside its edge
    assert value(snap, "supported", "box_1") == 1.0
    # the stack under the top box is not plausible, that under the middle one is
    assert value(snap, "stack_stable", "box_3") == 0.0
    assert "the worst, box_2" in evidence(snap, "stack_stable", "box_3")
    assert value(snap, "stack_stable", "box_2") == 1.0
    assert sorted(violated(snap)) == ["naive_physics:stack_stable(box_3)",
                                      "naive_physics:supported(box_2)"]


def test_a_counterweight_holds_an_overhanging_plank(tmp_path: Path) -> None:
    # the plank's own centre of mass is 10 cm past the table's edge, but a 2 kg box on its
    # other end keeps it down: together they are 10 cm inside
    plank = body("plank", "Box", (1.7, 1.0, 0.76), "{box: {size: [0.6, 0.1, 0.02]}}", 0.5)
    weight = body("weight", "Box", (1.45, 1.0, 0.82), CUBE, 2.0)
    scene, _, snap = start(write_world(tmp_path, [TABLE, plank, weight]))
    assert value(snap, "supported", "plank") == 1.0, evidence(snap, "supported", "plank")
    assert "with the 1 body it carries: weight" in evidence(snap, "supported", "plank")
    assert scene.related("resting_on", "plank") == ("table_1",)
    assert value(snap, "stack_stable", "weight") == 1.0
    # without the weight it tips over the edge
    _, _, alone = start(write_world(tmp_path, [TABLE, plank], name="alone"))
    assert value(alone, "supported", "plank") == 0.0


def _bridge(tmp_path: Path, centre: float, length: float) -> tuple[SceneGraph, Snapshot,
                                                                  NaivePhysicsSource]:
    """A 0.3 kg plank ``length`` long, centred at x = ``centre``, across two 0.5 kg cubes
    centred at x = 0.8 and 1.2 (their tops span 0.75–0.85 and 1.15–1.25)."""
    pillars = [body("pillar_1", "Box", (0.8, 1.0, 0.80), CUBE, 0.5),
               body("pillar_2", "Box", (1.2, 1.0, 0.80), CUBE, 0.5)]
    plank = body("plank", "Box", (centre, 1.0, 0.86),
                 f"{{box: {{size: [{length}, 0.1, 0.02]}}}}", 0.3)
    source = NaivePhysicsSource()
    scene, _, snap = start(write_world(tmp_path, [TABLE, *pillars, plank],
                                       name=f"bridge_{centre}"), source)
    return scene, snap, source


def test_a_bridge_shares_its_load(tmp_path: Path) -> None:
    # a plank across two boxes: each pillar bears half of it over the patch it touches
    scene, snap, source = _bridge(tmp_path, centre=1.0, length=0.5)
    assert violated(snap) == []
    assert scene.related("supported_by", "plank") == ("pillar_1", "pillar_2")
    # every rule of every body was worked out and met: a rule that fails (its leaf FAILED,
    # unknown) would leave violated() empty too, so each leaf's status is checked
    for id in ("plank", "pillar_1", "pillar_2"):
        for rule in ("supported", "not_floating", "no_interpenetration", "stack_stable"):
            assert value(snap, rule, id) == 1.0, evidence(snap, rule, id)
    assert "carried by pillar_1, pillar_2" in evidence(snap, "supported", "plank")
    assert "0.050 m inside" in evidence(snap, "supported", "plank")  # hull of both patches
    # each pillar bears half of the plank (0.15 kg), acting at the centre of its patch,
    # besides its own 0.5 kg at its own centre
    analysis = source.analysis(scene)
    for id, x in (("pillar_1", 0.8), ("pillar_2", 1.2)):
        share, at = analysis.share("plank", id)
        assert share == pytest.approx(0.15) and at == pytest.approx((x, 1.0))
        load = analysis.load(id)
        assert load.mass == pytest.approx(0.65) and load.at == pytest.approx((x, 1.0))
        assert load.above == ("plank",)
        assert "with the 1 body it carries: plank" in evidence(snap, "supported", id)


def test_an_off_centre_bridge_loads_the_nearer_pillar_more(tmp_path: Path) -> None:
    # a 0.6 m plank centred at x = 0.95 over pillars whose patches are centred at 0.8 and
    # 1.2: by the lever rule pillar_1 bears (1.2 − 0.95) / 0.4 = 5/8 of it, pillar_2 3/8
    scene, snap, source = _bridge(tmp_path, centre=0.95, length=0.6)
    assert violated(snap) == []
    analysis = source.analysis(scene)
    assert analysis.share("plank", "pillar_1")[0] == pytest.approx(0.3 * 5 / 8)
    assert analysis.share("plank", "pillar_2")[0] == pytest.approx(0.3 * 3 / 8)
    assert analysis.load("pillar_1").mass == pytest.approx(0.5 + 0.3 * 5 / 8)
    assert analysis.load("pillar_2").mass == pytest.approx(0.5 + 0.3 * 3 / 8)
    # the shares add up to the plank: nothing is lost or counted twice
    assert analysis.load("pillar_1").mass + analysis.load("pillar_2").mass == \
        pytest.approx(1.0 + 0.3)


# -- meshes, leaning, shelves, the floor -------------------------------------------------------


def _shared_meshes() -> list[Path]:
    return sorted(MESHES.rglob("*.obj")) if MESHES.is_dir() else []


@pytest.mark.parametrize("path", _shared_meshes(), ids=lambda p: p.relative_to(MESHES).as_posix())
def test_mesh_standing_on_the_table(tmp_path: Path, path: Path) -> None:
    low = float(load_mesh(path, 1.0, "mesh").vertices[:, 2].min())
    shape = f"{{mesh: {{file: {path.as_posix()}}}}}"
    world = write_world(tmp_path, [TABLE, body("thing", "Box", (1.0, 1.0, 0.75 - low), shape,
                                               0.3)])
    scene, _, snap = start(world, mesh_roots=(MESHES,))
    assert [v.node.key for v in snap.violations] == [], [
        (v.node.key, v.node.validation) for v in snap.violations]
    assert scene.related("resting_on", "thing") == ("table_1",)


def test_shared_meshes_are_there() -> None:
    require_data(MESHES)
    assert len(_shared_meshes()) == 14


def _leaning_plank(angle: float, face_x: float) -> tuple[float, float, float, float, float, float,
                                                          float]:
    """The pose of a 2 × 20 × 40 cm plank turned ``angle`` about y, its foot on the table top
    and its top edge touching the plane x = ``face_x``."""
    q = np.array([0.0, math.sin(angle / 2), 0.0, math.cos(angle / 2)])
    corners = np.array([[sx * 0.01, sy * 0.1, sz * 0.2] for sx in (-1, 1) for sy in (-1, 1)
                        for sz in (-1, 1)]) @ quaternion_to_matrix(q).T
    x = face_x - corners[:, 0].max()
    z = 0.75 - corners[:, 2].min()
    return (x, 1.0, z, *q.tolist())


def test_tilted_plank_leaning_on_a_cupboard(tmp_path: Path) -> None:
    x, y, z, *q = _leaning_plank(math.radians(20), face_x=1.3)
    plank = body("plank", "Box", (x, y, z), "{box: {size: [0.02, 0.2, 0.4]}}", 0.3,
                 q=tuple(q))  # type: ignore[arg-type]
    cupboard = body("cupboard", "Cupboard", (1.45, 1.0, 1.1), "{box: {size: [0.3, 0.6, 0.7]}}",
                    0)
    scene, _, snap = start(write_world(tmp_path, [TABLE, cupboard, plank]))
    assert value(snap, "supported", "plank") == 1.0, evidence(snap, "supported", "plank")
    assert scene.related("supported_by", "plank") == ("cupboard", "table_1")
    assert scene.related("resting_on", "plank") == ("table_1",)
    # without the cupboard the plank stands on an edge: it falls
    _, _, alone = start(write_world(tmp_path, [TABLE, plank], name="alone"))
    assert value(alone, "supported", "plank") == 0.0
    assert value(alone, "not_floating", "plank") == 1.0


SHELF_REGION = """\
  - id: cupboard_inside
    type: Cupboard
    box: {center: [3.0, 1.0, 1.0], size: [0.6, 0.4, 0.8]}
"""


def test_cup_on_a_shelf_inside_a_region(tmp_path: Path) -> None:
    shelf = body("shelf_1", "Shelf", (3.0, 1.0, 0.99), "{box: {size: [0.6, 0.4, 0.02]}}", 0)
    board = body("shelf_2", "Shelf", (3.0, 1.0, 1.31), "{box: {size: [0.6, 0.4, 0.02]}}", 0)
    cup = body("cup_1", "Cup", (3.0, 1.0, 1.05), CUP_SHAPE, 0.2)
    # a second cup pressed against the board above, touching nothing below: hanging, not
    # supported (the board is above it, not beside it)
    stuck = body("cup_2", "Cup", (3.2, 1.0, 1.25), CUP_SHAPE, 0.2)
    scene, _, snap = start(write_world(tmp_path, [shelf, board, cup, stuck],
                                       regions=SHELF_REGION))
    assert scene.regions_of("cup_1") == ("cupboard_inside",)
    assert value(snap, "supported", "cup_1") == 1.0
    assert scene.related("resting_on", "cup_1") == ("shelf_1",)
    assert value(snap, "not_floating", "cup_2") == 1.0
    assert scene.related("in_contact", "cup_2") == ("shelf_2",)
    assert value(snap, "supported", "cup_2") == 0.0
    assert scene.related("supported_by", "cup_2") == ()


def test_cup_on_the_floor(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, body("cup_1", "Cup", (2.0, 2.0, 0.05), CUP_SHAPE, 0.2)])
    scene, _, snap = start(path, NaivePhysicsSource(), GeometrySource())
    assert value(snap, "supported", "cup_1") == 1.0
    assert scene.related("resting_on", "cup_1") == (FLOOR_ID,)
    # that it should not be there is the geometry source's business
    assert leaf(snap, "geometry:not_on_floor(cup_1)").normality == 0.0
    assert [v.node.key for v in snap.violations] == ["geometry:not_on_floor(cup_1)"]


# -- relations through the scene graph ---------------------------------------------------------


def test_relations_follow_the_provider(tmp_path: Path) -> None:
    # the box overhangs with its centre of mass outside: the placeholder 'on' (footprints
    # overlap, gap 0) says it is on the table; naive physics says it rests on nothing
    path = write_world(tmp_path, [TABLE, body("box_1", "Box", (1.62, 1.0, 0.80), CUBE, 0.5),
                                  body("cup_1", "Cup", (1.0, 1.0, 0.80), CUP_SHAPE, 0.2)])
    plain = load_world(path)
    assert plain.on("box_1") == ("table_1",)
    assert not plain.provides("resting_on")
    scene, monitor, _ = start(path, NaivePhysicsSource(), GeometrySource())
    assert scene.provides("resting_on") and scene.provides("in_contact")
    assert scene.on("box_1") == ()
    assert scene.on("cup_1") == ("table_1",)
    view = monitor.view
    assert view.related("supported_by", "box_1") == ("table_1",)
    assert view.related("in_contact", "table_1") == ("box_1", "cup_1")
    assert view.related("supported_by", FLOOR_ID) == ()
    # cached against the revision: asked twice, the same tuple
    assert scene.related("in_contact", "cup_1") is scene.related("in_contact", "cup_1")


def test_expectations_and_ids_are_stable(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, *stack([0.0, 0.0, 0.06])])
    runs = []
    for _ in range(2):
        _, monitor, snap = start(path)
        runs.append(([e.id for e in sorted(monitor.expectations(), key=lambda e: e.id)],
                     [(v.node.key, v.node.normality) for v in snap.violations]))
    assert runs[0] == runs[1]
    assert runs[0][0][:4] == ["naive_physics:no_interpenetration(box_1)",
                              "naive_physics:no_interpenetration(box_2)",
                              "naive_physics:no_interpenetration(box_3)",
                              "naive_physics:not_floating(box_1)"]


# -- incremental updates -----------------------------------------------------------------------


def test_moving_the_table_away_leaves_the_cup_unsupported(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, body("cup_1", "Cup", (1.0, 1.0, 0.80), CUP_SHAPE, 0.2)])
    scene, monitor, snap = start(path)
    assert value(snap, "supported", "cup_1") == 1.0
    snap = step(monitor, {"t": 1.0, "pose": {"table_1": {"position": [3.0, 1.0, 0.725]}}})
    assert value(snap, "supported", "cup_1") == 0.0
    assert value(snap, "not_floating", "cup_1") == 0.0
    assert scene.on("cup_1") == ()


def test_a_new_supporter_is_followed(tmp_path: Path) -> None:
    # the cup moves from table 1 to table 2; then table 2 is taken away from under it: its
    # supporter changed after the expectations were made, and is still followed
    table_2 = body("table_2", "Table", (3.0, 1.0, 0.725), "{box: {size: [1.2, 0.8, 0.05]}}", 0)
    path = write_world(tmp_path, [TABLE, table_2,
                                  body("cup_1", "Cup", (1.0, 1.0, 0.80), CUP_SHAPE, 0.2)])
    scene, monitor, _ = start(path)
    snap = step(monitor, {"t": 1.0, "pose": {"cup_1": {"position": [3.0, 1.0, 0.80]}}})
    assert value(snap, "supported", "cup_1") == 1.0
    assert scene.related("supported_by", "cup_1") == ("table_2",)
    snap = step(monitor, {"t": 2.0, "pose": {"table_2": {"position": [5.0, 1.0, 0.725]}}})
    assert value(snap, "supported", "cup_1") == 0.0
    # and a table slid back under it makes it supported again
    snap = step(monitor, {"t": 3.0, "pose": {"table_2": {"position": [3.1, 1.0, 0.725]}}})
    assert value(snap, "supported", "cup_1") == 1.0


def test_moving_a_top_box_revalidates_the_base(tmp_path: Path) -> None:
    _, monitor, snap = start(write_world(tmp_path, [TABLE, *stack([0.0, 0.04, 0.04])]))
    assert value(snap, "supported", "box_1") == 1.0
    assert value(snap, "stack_stable", "box_2") == 1.0
    # box_3 slides further out: box_1 does not touch it, yet the load on box_1 changed
    # (the three centres of mass average 5.3 cm out, past box_1's edge at 5 cm)
    snap = step(monitor, {"t": 1.0, "pose": {"box_3": {"position": [1.12, 1.0, 1.0]}}})
    assert value(snap, "supported", "box_1") == 0.0
    assert value(snap, "supported", "box_2") == 0.0
    assert value(snap, "supported", "box_3") == 0.0
    # and box_2's stack_stable reads box_1, which box_3 never touched either
    assert value(snap, "stack_stable", "box_2") == 0.0


def test_added_and_removed_bodies(tmp_path: Path) -> None:
    scene, monitor, _ = start(write_world(tmp_path, [TABLE]))
    snap = step(monitor, {"t": 1.0, "add": [{"id": "cup_1", "type": "Cup",
                                              "pose": {"position": [1.0, 1.0, 0.8]},
                                              "shape": {"cylinder": {"radius": 0.04,
                                                                     "height": 0.1}},
                                              "mass": 0.2}]})
    assert value(snap, "supported", "cup_1") == 1.0
    assert scene.related("in_contact", "table_1") == ("cup_1",)
    snap = step(monitor, {"t": 2.0, "remove": ["cup_1"]})
    assert snap.tree.find("naive_physics:supported(cup_1)") is None
    assert scene.related("in_contact", "table_1") == ()


def test_incremental_equals_a_fresh_check(tmp_path: Path) -> None:
    """After random moves, the monitor's incrementally revalidated tree equals that of a
    fresh monitor on the same scene: nothing due was missed. (Normalities and statuses: the
    pool keeps a leaf whose evidence alone changed.)"""
    rng = np.random.default_rng(7)
    bodies = [TABLE]
    for i in range(30):
        x, y = 0.5 + 0.1 * (i % 10), 0.7 + 0.2 * (i // 10)
        bodies.append(body(f"cube_{i:02d}", "Box", (x, y, 0.80), CUBE, 0.3))
    for i in range(6):  # a few on top of others
        bodies.append(body(f"top_{i}", "Box", (0.5 + 0.1 * i, 0.7, 0.90), CUBE, 0.3))
    path = write_world(tmp_path, bodies)
    scene, monitor, snap = start(path)
    movable = sorted(b["id"] for b in bodies if b["mass"])
    before = {n.key: (n.normality, n.status) for _, n in snap.tree.walk() if n.is_leaf}
    changed = 0
    for t in range(1, 16):
        moved = rng.choice(movable, size=3, replace=False)
        poses = {}
        for id in moved:
            p = scene.entity(str(id)).pose.position
            poses[str(id)] = {"position": (p + rng.normal(0.0, 0.03, 3) *
                                           np.array([1.0, 1.0, 0.3])).tolist()}
        snap = step(monitor, {"t": float(t), "pose": poses})
        # the same poses in a scene of their own, checked from scratch
        other = load_world(path)
        everything = {id: {"position": scene.entity(id).pose.position.tolist()}
                      for id in movable}
        other_monitor = Monitor(other, [NaivePhysicsSource()])
        other_monitor.feed(parse_event(json.dumps({"t": float(t), "pose": everything}), other))
        fresh = other_monitor.validate()
        mine = {n.key: (n.normality, n.status) for _, n in snap.tree.walk() if n.is_leaf}
        full = {n.key: (n.normality, n.status) for _, n in fresh.tree.walk() if n.is_leaf}
        assert mine == full, t
        changed += sum(a != b for a, b in zip(before.values(), mine.values()))
        before = mine
    assert changed >= 10  # the moves did change verdicts, so the comparison means something


# -- packaging and the command line ------------------------------------------------------------


def test_the_source_module_imports_no_physics_library() -> None:
    assert modules_loaded("import kb_expect.sources.naive_physics", ["fcl", "trimesh"]) == []


def test_check_on_the_command_line(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, body("cup_1", "Cup", (1.0, 1.0, 1.10), CUP_SHAPE, 0.2),
                                  body("cup_2", "Cup", (1.2, 1.0, 0.80), CUP_SHAPE, 0.2)],
                       name="floating")
    proc = subprocess.run([sys.executable, "-m", "kb_expect", "check", str(path), "--source",
                           SOURCE, "--format", "json"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["world"] == "floating"
    assert report["tree"]["sources"] == [SOURCE]
    assert sorted(v["id"] for v in report["violations"]) == [
        "naive_physics:not_floating(cup_1)", "naive_physics:supported(cup_1)"]
    for v in report["violations"]:
        assert v["source"] == SOURCE and v["normality"] == 0.0 and v["subjects"] == ["cup_1"]
    assert 0.0 < report["normality"] < 1.0


def test_a_table_of_parts_standing_on_its_legs(tmp_path: Path) -> None:
    # a movable table: a top and four legs (SPEC parts); it stands on the floor on its legs,
    # and a cup stands on its top
    legs = [((sx * 0.5, sy * 0.3, -0.375), (0.05, 0.05, 0.7)) for sx in (-1, 1) for sy in (-1, 1)]
    table = body("table_1", "Table", (1.0, 1.0, 0.725),
                 [((0, 0, 0), (1.2, 0.8, 0.05)), *legs], 15)
    path = write_world(tmp_path, [table, body("cup_1", "Cup", (1.0, 1.0, 0.80), CUP_SHAPE,
                                              0.2)], name="parts")
    scene, _, snap = start(path)
    assert violated(snap) == []
    assert scene.related("resting_on", "table_1") == (FLOOR_ID,)
    assert "0.325 m inside" in evidence(snap, "supported", "table_1")  # the legs at y ± 0.325
    assert scene.related("resting_on", "cup_1") == ("table_1",)
    assert "1 body under it (table_1)" in evidence(snap, "stack_stable", "cup_1")


def test_a_ball_and_a_lying_can(tmp_path: Path) -> None:
    can = body("can", "Cup", (1.2, 1.0, 0.79), CUP_SHAPE, 0.3, q=(0.7071068, 0.0, 0.0, 0.7071068))
    ball = body("ball", "Box", (0.8, 1.0, 0.79), "{sphere: {radius: 0.04}}", 0.1)
    scene, _, snap = start(write_world(tmp_path, [TABLE, can, ball]))
    assert violated(snap) == [], [(v.node.key, v.node.validation) for v in snap.violations]
    assert scene.related("resting_on", "can") == ("table_1",)
    assert scene.related("resting_on", "ball") == ("table_1",)


def test_the_benchmark_runs(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve().parents[3] / "bench" /
                                               "naive_physics.py"),
                           "--sizes", "20,100", "--repeat", "1", "--rounds", "2"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out) >= {"scaling_1000_vs_100", "incremental_speedup",
                        "incremental_speedup_source", "overhead_vs_raw_fcl"}
    assert out["largest"] == 100
    row = out["sizes"][-1]
    assert row["objects"] == 100 and row["expectations"] == 400 and row["moved"] == 1
    assert row["full_ms"] > 0 and row["raw_fcl_ms"] > 0
    # the headline speedup is the pool path's (to the rounding of the printed times)
    assert row["incremental_speedup"] == pytest.approx(
        row["full_ms"] / row["pool_incremental_ms"], rel=0.05, abs=0.2)


@pytest.mark.parametrize("x,expected", [(1.55, 1.0), (1.62, 0.0)])
def test_a_turned_box_over_the_edge(tmp_path: Path, x: float, expected: float) -> None:
    # turned 45° about z: its bottom is a diamond, clipped by the table's edge at x = 1.6
    q = (0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8))
    box = body("box_1", "Box", (x, 1.0, 0.80), "{box: {size: [0.2, 0.2, 0.1]}}", 0.5, q=q)
    scene, _, snap = start(write_world(tmp_path, [TABLE, box]))
    assert value(snap, "supported", "box_1") == expected, evidence(snap, "supported", "box_1")
    margin = 1.6 - x
    assert f"{abs(margin):.3f} m {'inside' if margin > 0 else 'outside'}" in \
        evidence(snap, "supported", "box_1")
    assert scene.related("supported_by", "box_1") == ("table_1",)


def test_shapeless_entities_are_skipped(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, body("cup_1", "Cup", (1.0, 1.0, 0.80), CUP_SHAPE, 0.2)])
    text = path.read_text(encoding="utf-8") + (
        "  - id: ghost\n    type: Cup\n    pose: {position: [1.0, 1.0, 0.80]}\n    mass: 0.2\n")
    path.write_text(text, encoding="utf-8")
    scene, monitor, snap = start(path)
    assert not any("ghost" in e.id for e in monitor.expectations())
    assert scene.related("in_contact", "ghost") == ()
    assert scene.related("supported_by", "cup_1") == ("table_1",)
    assert violated(snap) == []


def test_an_analysis_follows_one_scene(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, body("cup_1", "Cup", (1.0, 1.0, 0.80), CUP_SHAPE, 0.2)])
    source = NaivePhysicsSource()
    first, second = load_world(path), load_world(path)
    expectation = next(iter(source.generate(first.view())))
    assert source.analysis(second) is not source.analysis(first)
    result = expectation.validate(second.view(), 0.0)
    assert result.normality is None and result.status is Status.FAILED
    assert "another scene graph" in result.evidence
    assert expectation.validate(first.view(), 0.0).normality == 1.0


def test_regenerating_hands_out_the_same_expectations(tmp_path: Path) -> None:
    path = write_world(tmp_path, [TABLE, body("cup_1", "Cup", (1.0, 1.0, 0.80), CUP_SHAPE, 0.2)])
    scene = load_world(path)
    source = NaivePhysicsSource()
    first = list(source.generate(scene.view()))
    assert [e.id for e in first] == [f"naive_physics:{r}(cup_1)" for r in (
        "supported", "not_floating", "no_interpenetration", "stack_stable")]
    monitor = Monitor(scene, [source])
    snap = step(monitor, {"t": 1.0, "add": [{"id": "cup_2", "type": "Cup",
                                              "pose": {"position": [1.2, 1.0, 0.8]},
                                              "shape": {"cylinder": {"radius": 0.04,
                                                                     "height": 0.1}},
                                              "mass": 0.2}]})
    again = list(source.generate(scene.view()))
    assert again[:4] == first and all(a is b for a, b in zip(again, first))
    assert [e.id for e in again[4:]] == [e.id.replace("cup_1", "cup_2") for e in first]
    assert value(snap, "supported", "cup_2") == 1.0
    step(monitor, {"t": 2.0, "remove": ["cup_1"]})
    assert [e.id for e in source.generate(scene.view())] == [e.id for e in again[4:]]


def test_a_cup_inside_a_hollow_cupboard_rests_on_its_bottom_board(tmp_path: Path) -> None:
    # a fixed cupboard of parts (bottom, top, back and side walls): its centre is half way
    # up, above the cup; the cup stands on the bottom board, so it rests on the cupboard
    boards = [((0, 0, -0.39), (0.4, 0.6, 0.02)), ((0, 0, 0.39), (0.4, 0.6, 0.02)),
              ((-0.19, 0, 0), (0.02, 0.6, 0.8)), ((0, -0.29, 0), (0.4, 0.02, 0.8)),
              ((0, 0.29, 0), (0.4, 0.02, 0.8))]
    cupboard = body("cupboard", "Cupboard", (2.0, 1.0, 0.4), boards, 0)
    path = write_world(tmp_path, [cupboard, body("cup_1", "Cup", (2.0, 1.0, 0.07), CUP_SHAPE,
                                                 0.2)], name="hollow")
    scene, _, snap = start(path)
    assert violated(snap) == [], [(v.node.key, v.node.validation) for v in snap.violations]
    assert scene.related("resting_on", "cup_1") == ("cupboard",)
    assert scene.related("supported_by", "cup_1") == ("cupboard",)
    assert "carried by cupboard" in evidence(snap, "supported", "cup_1")
