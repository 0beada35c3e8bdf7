"""The shortcuts the naive-physics source takes for speed, each checked against the plain
computation it replaces: the fcl broadphase against every pair of boxes; the support of a
body standing unturned on one carrier against the general support; the rectangle margin and
a shape's own margin against the polygon margin."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from kb_expect.scene.graph import FLOOR_ID, Entity, SceneGraph
from kb_expect.scene.shapes import Box, Cylinder, Shape, Sphere, local_bounds
from kb_expect.scene.transforms import Pose

pytest.importorskip("fcl")

from kb_expect.sources.naive_physics import NaivePhysicsSource  # noqa: E402
from kb_expect.sources.naive_physics.analysis import own_margin  # noqa: E402
from kb_expect.sources.naive_physics.broadphase import Broadphase  # noqa: E402
from kb_expect.sources.naive_physics.contacts import local_face  # noqa: E402
from kb_expect.sources.naive_physics.support import (  # noqa: E402
    convex_hull,
    margin,
    rectangle_margin,
)

REACH = 1.5
"""The broadphase's reach in the tests below: with integer corners, gaps of 0 (touching), 1
and sqrt(2) are within it, 2 and sqrt(3) are not."""


def brute_pairs(lo: np.ndarray, hi: np.ndarray) -> list[tuple[str, str]]:
    """Every pair of boxes less than ``REACH`` apart, by the distance between them."""
    out = []
    for i, j in itertools.combinations(range(len(lo)), 2):
        gaps = np.maximum(0.0, np.maximum(lo[i] - hi[j], lo[j] - hi[i]))
        if float(np.sqrt((gaps ** 2).sum())) < REACH:
            out.append((f"b{i:02d}", f"b{j:02d}"))
    return out


def box_object(fcl: Any, lo: np.ndarray, hi: np.ndarray, i: int) -> Any:
    return fcl.CollisionObject(fcl.Box(*(hi[i] - lo[i]).tolist()),
                               fcl.Transform((lo[i] + hi[i]) / 2))


@pytest.mark.parametrize("seed", range(40))
def test_the_fcl_broadphase_finds_every_pair_within_its_reach(seed: int) -> None:
    import fcl

    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 60))
    # integer corners, so that boxes touching exactly (closed intervals) are common
    lo = rng.integers(0, 12, size=(n, 3)).astype(float)
    hi = lo + rng.integers(1, 4, size=(n, 3))
    if seed % 4 == 0 and n:  # one huge box, like the floor's
        lo[0], hi[0] = (-1000.0, -1000.0, -1000.0), (1000.0, 1000.0, 0.0)
    broad = Broadphase(fcl, REACH)
    objects = {f"b{i:02d}": [box_object(fcl, lo, hi, i)] for i in range(n)}
    pairs = broad.build(objects)
    assert pairs == sorted(set(pairs)) and all(a < b for a, b in pairs)
    assert set(brute_pairs(lo, hi)) <= set(pairs)
    if n < 2:
        return
    # move a few boxes: the manager updates them, and their partners follow
    for i in rng.choice(n, size=min(5, n), replace=False).tolist():
        shift = rng.integers(-3, 4, size=3).astype(float)
        lo[i] += shift
        hi[i] += shift
        id = f"b{i:02d}"
        objects[id][0].setTranslation((lo[i] + hi[i]) / 2)
        broad.move([id])
    expected = brute_pairs(lo, hi)
    for i in range(n):
        id = f"b{i:02d}"
        found = broad.partners(id)
        assert id not in found and found == sorted(found)
        assert {x for p in expected if id in p for x in p} - {id} <= set(found)


def test_the_broadphase_prunes_what_is_beyond_its_reach() -> None:
    """Far apart boxes are not all candidates: the traversal is bounded by the reach (fcl
    still reports sibling leaves of its tree, which the narrow phase sorts out)."""
    import fcl

    k = 30  # a row of unit cubes 2 m apart: no two within reach
    lo = np.array([[3.0 * i, 0.0, 0.0] for i in range(k)])
    hi = lo + 1.0
    broad = Broadphase(fcl, REACH)
    pairs = broad.build({f"b{i:02d}": [box_object(fcl, lo, hi, i)] for i in range(k)})
    assert len(pairs) < k  # of the 435 pairs, about one per pair of sibling leaves
    broad_far = Broadphase(fcl, 1e9)  # a reach past everything: every pair
    assert len(broad_far.build({f"b{i:02d}": [box_object(fcl, lo, hi, i)]
                                for i in range(k)})) == k * (k - 1) // 2


# -- support: the standing shortcut against the general computation --------------------------

def random_scene(seed: int) -> SceneGraph:
    """Unturned boxes, cylinders and spheres on an unturned table (some over its edge, some
    hovering or sunk by a few mm), a few stacked on others, one on the floor."""
    rng = np.random.default_rng(seed)
    scene = SceneGraph(f"random_{seed}")
    size = (float(rng.uniform(0.3, 1.5)), float(rng.uniform(0.3, 1.0)), 0.05)
    scene.add_entity(Entity("table", "Table", Pose(np.array([0.0, 0.0, 0.725])), Box(size),
                            0.0))
    top = 0.75
    for i in range(int(rng.integers(3, 12))):
        kind = int(rng.integers(0, 3))
        shape: Shape
        if kind == 0:
            shape = Box(tuple(float(v) for v in rng.uniform(0.02, 0.3, size=3)))
        elif kind == 1:
            shape = Cylinder(float(rng.uniform(0.01, 0.1)), float(rng.uniform(0.02, 0.3)))
        else:
            shape = Sphere(float(rng.uniform(0.01, 0.1)))
        lo, hi = local_bounds(shape)
        x = float(rng.uniform(-size[0] / 2 - 0.05, size[0] / 2 + 0.05))
        y = float(rng.uniform(-size[1] / 2 - 0.05, size[1] / 2 + 0.05))
        base = 0.0 if i == 0 else top
        z = base - float(lo[2]) + float(rng.uniform(-0.003, 0.003))
        scene.add_entity(Entity(f"obj_{i:02d}", "Thing", Pose(np.array([x, y, z])), shape,
                                float(rng.uniform(0.05, 1.0))))
        if kind == 0 and rng.random() < 0.5:  # a box on top of it
            cap = Box(tuple(float(v) for v in rng.uniform(0.02, 0.2, size=3)))
            clo, _ = local_bounds(cap)
            cz = z + float(hi[2]) - float(clo[2]) + float(rng.uniform(-0.002, 0.002))
            scene.add_entity(Entity(f"obj_{i:02d}_top", "Thing",
                                    Pose(np.array([x + float(rng.uniform(-0.1, 0.1)),
                                                   y + float(rng.uniform(-0.1, 0.1)), cz])),
                                    cap, float(rng.uniform(0.05, 1.0))))
    return scene


@pytest.mark.parametrize("seed", range(60))
def test_the_standing_shortcut_equals_the_general_support(seed: int) -> None:
    scene = random_scene(seed)
    analysis = NaivePhysicsSource().analysis(scene)
    model = analysis.model
    for id, body in sorted(model.bodies.items()):
        c = analysis.sole_carrier(id)
        if id == FLOOR_ID or body.fixed or c is None:
            continue
        assert c.below is not None
        fast = analysis._standing(body, model.bodies[c.below], c)
        slow = analysis._support_of(id)
        if fast is None:
            continue
        assert fast.corners == len(slow.polygon) == slow.corners  # before and after made
        assert analysis.support(id) == fast
        assert (fast.id, fast.carriers, fast.from_below, fast.com) == \
            (slow.id, slow.carriers, slow.from_below, slow.com)
        assert fast.patches == slow.patches and fast.polygon == slow.polygon
        assert fast.margin == pytest.approx(slow.margin, rel=1e-12, abs=1e-12)


def test_the_shortcut_is_taken_for_the_common_case() -> None:
    taken = carrying = 0
    for seed in range(20):
        analysis = NaivePhysicsSource().analysis(random_scene(seed))
        model = analysis.model
        for id, body in model.bodies.items():
            c = analysis.sole_carrier(id)
            if id != FLOOR_ID and not body.fixed and c is not None and c.below is not None:
                taken += analysis._standing(body, model.bodies[c.below], c) is not None
                carrying += any(d.below == id for d in model.contacts[id].values())
    assert taken >= 40 and carrying >= 5  # some carry others and still take it


rect_coord = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)


@given(rect_coord, rect_coord, st.floats(0.001, 3.0), st.floats(0.001, 3.0), rect_coord,
       rect_coord)
def test_the_rectangle_margin_equals_the_polygon_margin(x: float, y: float, w: float, h: float,
                                                        px: float, py: float) -> None:
    corners = convex_hull([(x, y), (x + w, y), (x + w, y + h), (x, y + h)])
    lo, hi = (min(p[0] for p in corners), min(p[1] for p in corners)), \
        (max(p[0] for p in corners), max(p[1] for p in corners))
    assert rectangle_margin((px, py), lo, hi) == \
        pytest.approx(margin((px, py), corners), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("shape", [Box((0.1, 0.2, 0.3)), Cylinder(0.04, 0.1), Sphere(0.05),
                                   Box((1.2, 0.8, 0.05))])
def test_a_shapes_own_margin_is_its_margin_anywhere(shape: Shape) -> None:
    face = local_face(shape, False, 0.005)
    rng = np.random.default_rng(3)
    for x, y in rng.uniform(-500.0, 500.0, size=(50, 2)).tolist():
        world = [(px + x, py + y) for px, py in face.points]
        assert own_margin(shape, 0.005) == pytest.approx(margin((x, y), world), abs=1e-9)


# -- the broadphase rows under updates: an incremental model equals a fresh one --------------

def test_an_updated_model_equals_a_fresh_one_through_moves_additions_and_removals() -> None:
    from kb_expect.sources.naive_physics.contacts import ContactModel

    rng = np.random.default_rng(11)
    scene = random_scene(5)
    config = NaivePhysicsSource().config
    model = ContactModel(scene, config)
    model.sync()
    made = 0
    for step in range(40):
        t = float(step + 1)
        movable = sorted(e.id for e in scene.entities() if e.shape is not None and not e.fixed)
        roll = rng.random()
        if roll < 0.2 or len(movable) < 3:  # a new body, somewhere on the table
            made += 1
            scene.add_entity(Entity(f"new_{made:02d}", "Thing",
                                    Pose(np.array([float(rng.uniform(-0.3, 0.3)),
                                                   float(rng.uniform(-0.2, 0.2)),
                                                   0.75 + float(rng.uniform(0.0, 0.05))])),
                                    Box((0.05, 0.05, 0.05)), 0.1))
        elif roll < 0.35:
            scene.remove(str(rng.choice(movable)))
        else:
            for id in rng.choice(movable, size=min(3, len(movable)), replace=False):
                p = scene.entity(str(id)).pose.position
                scene.set_pose(str(id), Pose(p + rng.normal(0.0, 0.02, 3)), t)
        model.sync()
        fresh = ContactModel(scene, config)
        fresh.sync()
        assert model.contacts == fresh.contacts, step
        assert {id: (b.lo, b.hi, b.com) for id, b in model.bodies.items()} == \
            {id: (b.lo, b.hi, b.com) for id, b in fresh.bodies.items()}


def test_an_analysis_and_its_triggers_are_freed_with_the_scene() -> None:
    import gc
    import weakref

    from kb_expect import ExpectationPool

    scene = SceneGraph("freed")
    scene.add_entity(Entity("table", "Table", Pose(np.array([0.0, 0.0, 0.725])),
                            Box((1.0, 1.0, 0.05)), 0.0))
    scene.add_entity(Entity("cup", "Cup", Pose(np.array([0.0, 0.0, 0.8])), Box((0.1,) * 3),
                            0.2))
    source = NaivePhysicsSource()
    pool = ExpectationPool()
    for e in source.generate(scene.view()):
        pool.add(e, source.category_of(e))
    pool.validate(scene.view(), 0.0)
    analysis = weakref.ref(source.analysis(scene))
    del pool, source, e, scene
    gc.collect()
    assert analysis() is None


# -- the garbage collector around a build -------------------------------------------------------

def test_paused_gc_moves_what_a_build_made_to_the_oldest_generation() -> None:
    import gc

    from kb_expect.sources.naive_physics.contacts import paused_gc

    assert gc.isenabled()
    with paused_gc(promote=True):
        assert not gc.isenabled()
        made = [[i] for i in range(100)]  # tracked containers, made young
    assert gc.isenabled()
    oldest = {id(o) for o in gc.get_objects(generation=2)}
    assert all(id(x) in oldest for x in made)
    young = {id(o) for o in gc.get_objects(generation=0)}
    assert not any(id(x) in young for x in made)


def test_paused_gc_leaves_a_process_that_froze_objects_as_it_was() -> None:
    import gc

    from kb_expect.sources.naive_physics.contacts import paused_gc

    gc.collect()
    kept = [[]]
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        with paused_gc(promote=True):
            made = [[i] for i in range(100)]
        assert gc.isenabled() and gc.get_freeze_count() == frozen
        young = {id(o) for o in gc.get_objects(generation=0)}
        assert all(id(x) in young for x in made)  # left to the collector as usual
        assert kept
    finally:
        gc.unfreeze()


def test_paused_gc_without_promote_leaves_the_generations_alone() -> None:
    import gc

    from kb_expect.sources.naive_physics.contacts import paused_gc

    gc.collect()
    with paused_gc():
        made = [[i] for i in range(100)]
    assert gc.isenabled()
    young = {id(o) for o in gc.get_objects(generation=0)}
    assert all(id(x) in young for x in made)  # an incremental update: the collector as usual


def test_only_a_build_promotes() -> None:
    import gc

    scene = random_scene(3)
    gc.collect()
    before_build = [[]]  # young when the build starts
    analysis = NaivePhysicsSource().analysis(scene)
    assert id(before_build) in {id(o) for o in gc.get_objects(generation=2)}
    first = sorted(analysis.model.bodies)[1]
    e = scene.entity(first)
    scene.set_pose(first, Pose(e.pose.position + np.array([0.01, 0.0, 0.0])), 1.0)
    before_update = [[]]  # young when the incremental update starts
    analysis.check(scene)
    assert analysis.model.revision == scene.revision
    assert id(before_update) not in {id(o) for o in gc.get_objects(generation=2)}
